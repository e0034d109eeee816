"""What counts as an interception, and how well it went: defined once, here.

* Arrival: the first control step at which the controller enters its safety
  stop, i.e. the person is within the stand-off band
  ``d_stop + stop_margin + e_switch`` (plus one sample of travel at ``v_max``). The arrival time is that step's time.
* Approach-angle error: at arrival, the angle at the person between their
  walking direction turned by beta and the line from the person to the robot
  (generated ``approach_angle_error``; zero for a perfect head-on arrival
  with beta = 0). A person slower than the controller's ``v_walk_min`` has no
  reliable walking direction (the controller then approaches along the line of
  sight): the error is then undefined (None).
* Intercepted: arrived before the time limit, with an approach-angle error of
  at most ``ANGLE_TOLERANCE`` (when defined), and facing the person after
  the final turn (heading error within ``ANGLE_TOLERANCE``).
* Heading error: after the final turn (at the end of the episode), the
  bearing of the person seen from the robot: zero when the robot faces them.
* Minimum distance: the smallest true robot-person distance over the episode.
* Minimum distance while moving (``min_distance_robot_moving_m``): the
  smallest true distance over the steps at which the robot's own motion
  closes on the person, v cos(bearing) > 0 (None if it never does): what
  the robot is responsible for, whatever the person does.
* Blind driving (``blind_driving_s``): time with v > 0 while the track is
  stale (no accepted detection for more than ``STALE_TRACK_AGE``) or not
  confirmed.
* Track lost (``track_lost_s``): time without a confirmed track.
* Phantom (``phantom_s``): time during which the track is confirmed and its
  position estimate more than ``PHANTOM_DISTANCE`` from the person.
* Path length: the length of the robot's path.
"""

import numpy as np

from interception.evaluate import evaluate

#: Largest approach-angle error that still counts as arriving from the specified angle,
#: and largest heading error that counts as facing the person after the final turn.
ANGLE_TOLERANCE = np.deg2rad(15.0)
#: A track whose last accepted detection is older than this is stale (blind driving), s.
STALE_TRACK_AGE = 0.5
#: A confirmed estimate this far from the person (m) or farther is a phantom.
PHANTOM_DISTANCE = 1.0
#: The tracking figures of an episode that never had a track to lose (perfect sensing).
TRACKING_KEYS = ("min_distance_robot_moving_m", "blind_driving_s", "track_lost_s", "phantom_s")


def closing(v, bearing):
    """Whether the robot's own motion closes on the person: v cos(bearing) > 0."""
    return np.asarray(v) * np.cos(bearing) > 0


def blind(v, track_age, confirmed):
    """Whether the robot drives (v > 0) on a stale or unconfirmed track."""
    return (np.asarray(v) > 0) & ((np.asarray(track_age) > STALE_TRACK_AGE) | (np.asarray(confirmed) <= 0.5))


def phantom(confirmed, position_error):
    """Whether a confirmed track's position estimate is PHANTOM_DISTANCE or more from the person."""
    return (np.asarray(confirmed) > 0.5) & (np.asarray(position_error) > PHANTOM_DISTANCE)


def tracking(T, v, distance, bearing, track_age, confirmed, position_error):
    """The tracking figures (``TRACKING_KEYS``) of per-step arrays: the command v,
    the true distance and bearing of the person, the controller's track inputs,
    and the distance between the estimated and the true position (m)."""
    moving = closing(v, bearing)
    return {
        "min_distance_robot_moving_m": float(np.min(np.asarray(distance)[moving])) if moving.any() else None,
        "blind_driving_s": float(np.sum(blind(v, track_age, confirmed)) * T),
        "track_lost_s": float(np.sum(np.asarray(confirmed) <= 0.5) * T),
        "phantom_s": float(np.sum(phantom(confirmed, position_error)) * T),
    }


def approach_angle_error(robot_xy, person_xy, person_velocity, beta, min_speed=0.0):
    """The approach-angle error in rad, or None for a person standing still
    (no faster than ``min_speed``, m/s)."""
    speed = np.hypot(*person_velocity)
    if speed == 0.0 or speed < min_speed:
        return None
    return evaluate("approach_angle_error", *robot_xy, *person_xy, *person_velocity, beta)[0]


def path_length(xy):
    """Length of a polyline of points (N, 2), m."""
    return float(np.sum(np.hypot(*np.diff(np.asarray(xy), axis=0).T)))


def outcome(name, config, arrival, final_bearing, min_distance, path, duration, tracked=None):
    """The metrics from an episode's figures, as a JSON-ready dict (degrees
    for angles): the one definition, for the readable loop and the batch engine.

    ``arrival`` is None, or ``(time, robot_xy, person_xy, person_velocity)`` at
    the arrival step; ``final_bearing`` is the person's bearing at the end (rad);
    ``min_distance``, ``path`` and ``duration`` are in m, m and s; ``tracked``
    the :func:`tracking` figures.
    """
    angle = None
    if arrival is not None:
        _, robot_xy, person_xy, velocity = arrival
        angle = approach_angle_error(robot_xy, person_xy, velocity, config.beta, config.v_walk_min)
    arrived = arrival is not None
    facing = abs(final_bearing) <= ANGLE_TOLERANCE
    intercepted = arrived and (angle is None or abs(angle) <= ANGLE_TOLERANCE) and facing
    tracked = tracked or {}
    return {
        "scenario": name,
        "intercepted": bool(intercepted),
        "arrived": bool(arrived),
        "arrival_time_s": float(arrival[0]) if arrived else None,
        "approach_angle_error_deg": None if angle is None else float(np.rad2deg(angle)),
        "heading_error_deg": float(np.rad2deg(final_bearing)),
        "min_distance_m": float(min_distance),
        "d_stop_m": config.d_stop,
        "path_length_m": float(path),
        "duration_s": float(duration),
        "angle_tolerance_deg": float(np.rad2deg(ANGLE_TOLERANCE)),
        "facing": bool(facing),
        **{key: tracked.get(key) for key in TRACKING_KEYS},
    }


def summarize(episode):
    """The metrics of an episode (:func:`outcome` of its time series)."""
    k = episode.arrival_index
    arrival = None if k is None else (episode.t[k], episode.pose[k, :2], episode.person[k], episode.person_velocity[k])
    return outcome(episode.scenario.name, episode.config, arrival, episode.bearing[-1], np.min(episode.distance),
                   path_length(episode.pose[:, :2]), episode.t[-1], episode_tracking(episode))


def episode_tracking(episode):
    """The :func:`tracking` figures of an episode's time series."""
    track = episode.track if episode.track is not None else np.tile([0.0, 1.0, 0.0], (len(episode.t), 1))
    xi1, xi2 = (np.asarray(o, float) for o in evaluate(
        "relative_state", episode.pose[:, 0], episode.pose[:, 1], episode.pose[:, 2], episode.person[:, 0],
        episode.person[:, 1], episode.person_velocity[:, 0], episode.person_velocity[:, 1])[:2])
    error = np.hypot(episode.estimate[:, 0] - xi1, episode.estimate[:, 1] - xi2)
    return tracking(episode.config.T, episode.command[:, 0], episode.distance, episode.bearing, track[:, 0],
                    track[:, 1], error)


# ---------------------------------------------------------------- over time
def approach_angle_errors(episode):
    """The approach-angle error at every step (rad; nan while the person is
    slower than ``v_walk_min``): the angle at the person between their walking
    direction turned by beta and the line to the robot, as at arrival. After
    arrival the person stands still; their walking direction is then the one
    they had at arrival. This is the curve of the paper's Fig. 4."""
    velocity = np.array(episode.person_velocity, float)
    if episode.arrival_index is not None:
        velocity[episode.arrival_index:] = velocity[episode.arrival_index]
    angle = np.asarray(evaluate("approach_angle_error", episode.pose[:, 0], episode.pose[:, 1],
                                episode.person[:, 0], episode.person[:, 1], velocity[:, 0], velocity[:, 1],
                                episode.config.beta)[0], float)
    slow = np.hypot(*velocity.T) < max(episode.config.v_walk_min, np.finfo(float).tiny)
    return np.where(slow, np.nan, angle)


# ---------------------------------------------------------------- outcomes
#: A track counts as lost when the filter had no track of the person for this long in total, s.
LOST_TRACK_TIME = 1.0
#: Why an episode is not an interception; tested in the order out of reach, unreachable,
#: lost track, timeout, approach angle, not facing.
FAILURES = ("out of reach", "lost track", "timeout", "approach angle", "not facing", "unreachable")


def reachable(episode):
    """Whether a robot driving straight at ``v_max`` could have come within
    d_stop of the person at some step (a bound that ignores turning: if it is
    False, no controller could have intercepted)."""
    start = episode.pose[0, :2]
    gap = np.hypot(*(episode.person - start).T) - episode.config.d_stop
    return bool(np.any(gap <= episode.config.v_max * episode.t))


def catchable(pose, person, velocity, v_max, d_stop):
    """Whether a robot at ``pose`` (x, y, theta) driving at ``v_max`` could ever come
    within ``d_stop`` of a person at ``person`` who walks on at ``velocity`` (F_W):
    |xi + v_t t| <= d_stop + v_max t for some t >= 0 (generated ``catchable``)."""
    xi = evaluate("relative_state", *pose, *person, *velocity)
    return catchable_quadratic(*(float(o) for o in evaluate("meeting_quadratic", *(float(o) for o in xi),
                                                               v_max, d_stop)))


def catchable_quadratic(a, b, c):
    """Whether q(t) = a t^2 + b t + c (generated ``meeting_quadratic``) is <= 0 for some t >= 0."""
    return bool(c <= 0 or a < 0 or (b < 0 and (a == 0 or b * b >= 4 * a * c)))


def failure(episode):
    """Why the episode is not an interception (one of ``FAILURES``), or None.

    * out of reach: not even a robot driving straight at v_max could have
      reached the stand-off in time (:func:`reachable`);
    * unreachable: the robot did not arrive, and at the end of the episode the
      person, walking on at their velocity then, could not be caught at all:
      no robot at v_max from the robot's final position ever comes within
      d_stop of them (:func:`catchable`, derivations/arrival.py; a person faster than the robot who
      walks away from it);
    * lost track: the camera + EKF had no track of the person for at least
      ``LOST_TRACK_TIME`` s;
    * timeout: the person was reachable and tracked but the robot did not
      arrive before the time limit (for a recorded person: the end of their track);
    * approach angle: arrived, with an approach-angle error above ``ANGLE_TOLERANCE``;
    * not facing: arrived from the right angle, but not facing the person
      after the final turn.
    """
    m = episode.metrics
    tracked = episode.sensing.get("tracked_fraction")
    lost = None if tracked is None else (1.0 - tracked) * len(episode.t) * episode.config.T
    angle = m["approach_angle_error_deg"]
    angle_ok = angle is None or abs(angle) <= np.rad2deg(ANGLE_TOLERANCE)
    c = episode.config
    final = m["arrived"] or catchable(episode.pose[-1], episode.person[-1], episode.person_velocity[-1],
                                      c.v_max, c.d_stop)
    return failure_reason(m["intercepted"], m["arrived"], m["arrived"] or reachable(episode), lost, angle_ok,
                          final)


def failure_reason(intercepted, arrived, could_reach, lost_time, angle_ok=False, catchable_at_end=True):
    """The reason of :func:`failure` from the figures: whether the episode
    intercepted, arrived, whether the person was reachable (:func:`reachable`),
    for how long the track was lost in total (s; None with perfect sensing),
    whether the approach angle was within the tolerance, and whether the person
    could still be caught at the end (:func:`catchable`)."""
    if intercepted:
        return None
    if not arrived and not could_reach:
        return "out of reach"
    if not arrived and not catchable_at_end:
        return "unreachable"
    if lost_time is not None and lost_time >= LOST_TRACK_TIME:
        return "lost track"
    if not arrived:
        return "timeout"
    return "not facing" if angle_ok else "approach angle"


# ---------------------------------------------------------------- many episodes
def distribution(values):
    """Summary of a sample (None entries dropped): n, mean, std (ddof=1; 0 for
    one value), min, 10th percentile, median, 90th percentile, max. The
    statistics are None for an empty sample."""
    x = np.array([v for v in values if v is not None], float)
    if x.size == 0:
        return {"n": 0, **dict.fromkeys(("mean", "std", "min", "p10", "median", "p90", "max"))}
    return {
        "n": int(x.size), "mean": float(np.mean(x)), "std": float(np.std(x, ddof=1)) if x.size > 1 else 0.0,
        "min": float(np.min(x)), "p10": float(np.percentile(x, 10)), "median": float(np.median(x)),
        "p90": float(np.percentile(x, 90)), "max": float(np.max(x)),
    }


def aggregate(results):
    """Figures over many episodes, from their metrics dicts (each with a
    ``failure`` entry, see :func:`failure`): success rate, the distributions of
    arrival time and of the absolute approach-angle error (degrees, over the
    episodes that arrived and have one), the smallest minimum distance, the
    tracking figures (:func:`tracking_totals`), and the failure counts by reason."""
    n = len(results)
    angles = [None if r["approach_angle_error_deg"] is None else abs(r["approach_angle_error_deg"])
              for r in results if r["arrived"]]
    reasons = [r.get("failure") for r in results]
    return {
        "episodes": n,
        "success_rate": (sum(bool(r["intercepted"]) for r in results) / n) if n else None,
        "min_distance_m": min((r["min_distance_m"] for r in results), default=None),
        "arrival_time_s": distribution(r["arrival_time_s"] for r in results),
        "approach_angle_error_deg": distribution(angles),
        **tracking_totals(results),
        "failure_counts": {reason: reasons.count(reason) for reason in FAILURES},
    }


def tracking_totals(results):
    """The tracking figures over many episodes: the smallest
    ``min_distance_robot_moving_m`` (None if the robot never closed on anyone)
    and the totals of ``blind_driving_s``, ``track_lost_s`` and ``phantom_s``."""
    moving = [r.get("min_distance_robot_moving_m") for r in results]
    moving = [m for m in moving if m is not None]
    return {"min_distance_robot_moving_m": min(moving) if moving else None,
            **{key: float(sum(r.get(key) or 0.0 for r in results)) for key in TRACKING_KEYS[1:]}}


def goal_world(episode):
    """The controller's goal at each step, in F_W (N, 2): the point at
    distance e and bearing alpha from the robot (theta_e with the paper's
    labels), placed by eq. (2)."""
    e, alpha, theta_e, _ = np.asarray(episode.errors, float).T
    bearing = theta_e if episode.config.labels == "paper" else alpha
    g1, g2 = evaluate("range_bearing_position", e, bearing, 0.0, 0.0)[:2]
    x, y, theta = np.asarray(episode.pose, float).T
    return np.column_stack([np.asarray(o, float).ravel() for o in evaluate("world_point", x, y, theta, g1, g2)])


def max_goal_step(episode):
    """``max_goal_step_m``: the largest change of the predicted goal in F_W
    between consecutive control steps, both with a confirmed track, up to the
    arrival (afterwards the person is held still and the goal is no longer
    predicted); None if there is no such pair."""
    k = len(episode.t) if episode.arrival_index is None else episode.arrival_index + 1
    track = episode.track if episode.track is not None else np.tile([0.0, 1.0, 0.0], (len(episode.t), 1))
    confirmed = np.asarray(track, float)[:k, 1] > 0.5
    pairs = confirmed[1:] & confirmed[:-1]
    if not pairs.any():
        return None
    steps = np.hypot(*np.diff(goal_world(episode)[:k], axis=0).T)
    return float(np.max(steps[pairs]))
