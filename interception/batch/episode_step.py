"""One control step of a closed-loop episode as one casadi Function.

This is :func:`~interception.simulation.simulation.simulate` with :class:`~interception.simulation.sensing.CameraEKF` (or
``PerfectSensing``), one loop iteration, written as a pure function of the
episode's state so that whole episodes run inside casadi
(:mod:`interception.batch.batch`). Step order, as in the reference:

1. the person: the walker's state at t, or standing where they were at the
   arrival;
2. sensing: predict the EKF over the last step with the applied command;
   point the camera at the estimated bearing while the track is fresh, else
   at the last confirmed bearing (sweep it while there is no track); take the
   frame if one is due, from its pre-drawn random numbers
   (:func:`~interception.simulation.camera.frame_draws`), unless the camera is occluded; gate (and
   test against clutter) and update the filter, or start a tentative track
   (the first detection, and after a loss); the track's age, confirmation
   (M of N) and position uncertainty;
3. the policy (:func:`~interception.control.policy.policy`) on the estimate and the track, with the
   stop latched after arrival;
4. metrics of the row (true distance and bearing, path, arrival, the tracking figures);
5. the end of the episode after the final turn; the robot's exact step (9).

Every formula is a generated function or a casadi Function of
:mod:`~interception.control.policy` / :mod:`~interception.estimation.ekf_step`; what is written here is the camera's and the
episode's logic (pointing, visibility, misses, latching), mirrored from
:mod:`~interception.simulation.camera`, :mod:`~interception.simulation.sensing` and :mod:`~interception.simulation.simulation`, and checked against them
to 1e-9 by the tests. Once the episode has ended, the state is frozen and the
rows are marked inactive: a fixed-length rollout masks the loop's ``break``.

Camera latency (sensing ``"camera-ekf-latency"``): a frame's detection reaches
the filter ``lag`` steps after its frame, where the reference restores the
filter at the frame's step, applies it and predicts again up to now
(:class:`~interception.simulation.sensing.CameraEKF`); here the filter at the frame's
step is carried along, and the current one is it predicted over the last
``lag`` steps' commands (``_late_filter``), the same operations in the
same order. Up to ``LAG`` steps.

With the sensing models "imm" and "ct" the filter is the tracked IMM
(``imm.TrackedIMM``, :mod:`~interception.batch.imm_step`), whose
turn rate the policy predicts with (``omega_t``).

The filter's part and the controller's part are also casadi Functions of
their own (:func:`filter_function`, :func:`control_function`), which the
python-control systems of :mod:`~interception.batch.systems` call.
"""

import functools

import casadi as ca

from interception.estimation import ekf_step
from interception import generated as G
from interception.simulation import metrics as _metrics
from interception.control import policy as _policy
from interception.control.controller import FRESH_TRACK


class Layout:
    """Named blocks of a flat column vector (one casadi input or output)."""

    def __init__(self, *fields):
        self.fields = tuple(fields)
        self.offsets, offset = {}, 0
        for name, size in self.fields:
            self.offsets[name] = (offset, offset + size)
            offset += size
        self.size = offset
        self.names = tuple(name for name, _ in self.fields)

    def split(self, vector):
        """{name: block} of a vector (scalars for blocks of one)."""
        return {name: vector[a] if b - a == 1 else vector[a:b] for name, (a, b) in self.offsets.items()}

    def join(self, blocks):
        """The vector of ``blocks`` (a dict with every name), in layout order."""
        return ca.vertcat(*(blocks[name] for name in self.names))

    def slice(self, name):
        a, b = self.offsets[name]
        return slice(a, b)


#: The longest camera latency the batch engine replays, in control steps: the length of its ring of
#: lagged frames and commands (``_late_filter``).
LAG = 16
#: The episode's state, carried from step to step. P is column-major.
STATE = Layout(
    ("pose", 3), ("applied", 2), ("last", 2),  # robot; command applied last step; the policy's previous output
    ("x", 4), ("P", 16), ("since", 1), ("rejections", 1),  # EKF: state, covariance, loss bookkeeping
    ("pan", 1), ("scan", 1), ("acquired", 1),  # camera
    ("arrived", 1), ("t_arrival", 1), ("halted", 2), ("done", 1), ("invalid", 1),  # episode
    ("min_distance", 1), ("path", 1), ("previous_xy", 2), ("bearing", 1), ("t_last", 1),  # metrics
    ("rows", 1), ("lost_rows", 1), ("reachable", 1),
    ("arrival_xy", 2), ("arrival_person", 2), ("arrival_velocity", 2),
    ("hits", 1),  # EKF: accepted detections towards confirmation (M of N)
    ("min_moving", 1), ("blind_rows", 1), ("unconfirmed_rows", 1), ("phantom_rows", 1),  # tracking metrics
    ("confirmed_xy", 2),  # EKF: the last confirmed position in F_R (TargetEKF.confirmed_position)
    ("meeting", 3),  # the meeting quadratic of metrics.catchable at the last row
)
#: The state of the step with camera latency (sensing ``"camera-ekf-latency"``): ``STATE``, then the
#: filter at the step of the frame that arrives now and the last LAG steps' applied commands and
#: frames (detected, depth, bearing), newest first. Kept apart so that the other steps carry none of it.
LATE_STATE = Layout(*STATE.fields, ("late_x", 4), ("late_P", 16), ("late_since", 1), ("late_rejections", 1),
                    ("late_hits", 1), ("late_confirmed_xy", 2), ("ring_applied", 2 * LAG), ("ring_frames", 3 * LAG))


#: The state of the step with the tracked IMM (sensing ``"camera-imm"``, ``imm_step.FIELDS``): ``STATE``,
#: then each model's x and P and the mode probabilities. Kept apart as ``LATE_STATE`` is.
IMM_STATE = Layout(*STATE.fields, ("imm_x", 10), ("imm_P", 50), ("imm_mu", 2))
#: The same with the IMM of three models (sensing ``"camera-imm3"``, ``imm_step.FIELDS3``).
IMM3_STATE = Layout(*STATE.fields, ("imm_x", 15), ("imm_P", 75), ("imm_mu", 3))


def state_layout(sensing):
    """The state's layout of the step with ``sensing``: ``LATE_STATE`` with camera latency,
    ``IMM_STATE`` with the tracked IMM (``IMM3_STATE`` with three models), else ``STATE``."""
    return {"camera-ekf-latency": LATE_STATE, "camera-imm": IMM_STATE, "camera-imm3": IMM3_STATE}.get(sensing, STATE)


#: What changes from step to step: time, the walker's state, whether a frame is
#: due, its random numbers (:func:`~interception.simulation.camera.frame_draws`), and whether the step is
#: within the episode's time limit.
INPUTS = Layout(("t", 1), ("person", 2), ("person_velocity", 2), ("frame", 1), ("draws", 6), ("live", 1),
                ("occluded", 1))
CAMERA = ("fov", "pan_limit", "pan_rate", "min_range", "max_range", "sigma_depth0", "depth_fraction",
          "sigma_bearing", "p_miss", "p_outlier")
FILTER = ("q", "gate", "sigma_velocity0", "reinit_after", "max_rejections", "filter_sigma_depth0",
          "filter_depth_fraction", "filter_sigma_bearing", "confirm_hits", "confirm_window", "clutter")
#: The tracked IMM's parameters (imm_step.PARAMETERS).
IMM = ("q_cv", "q_ct", "q_turn", "sojourn_cv", "sojourn_ct", "mu_ct", "sigma_turn0", "turn_only")
#: The steady turn's parameters (imm_step.STEADY_PARAMETERS), of the IMM of three models.
IMM3 = ("q_st", "q_turn_st", "sojourn_st", "mu_st")
#: What is constant over an episode: the policy's parameters, the camera's, the filter's, the episode's.
PARAMETERS = Layout(*((n, 1) for n in _policy.PARAMETERS), *((n, 1) for n in CAMERA), *((n, 1) for n in FILTER),
                    ("final_turn_timeout", 1), ("facing_tolerance", 1), ("start_xy", 2),
                    ("lag", 1),  # camera latency in control steps (1 to LAG; "camera-ekf-latency" only)
                    *((n, 1) for n in IMM), *((n, 1) for n in IMM3))
#: One row of the episode, as :class:`~interception.simulation.simulation.Episode` stores it, and whether the row exists.
ROW = Layout(("t", 1), ("pose", 3), ("person", 2), ("person_velocity", 2), ("estimate", 4), ("command", 2),
             ("mode", 1), ("errors", 4), ("V", 1), ("distance", 1), ("bearing", 1), ("saturation", 1),
             ("tracked", 1), ("active", 1), ("track", len(_policy.TRACK)))
#: "camera-imm": the camera with the tracked IMM (:mod:`~interception.batch.imm_step`) of the sensing models "imm" and "ct";
#: "camera-imm3": with the IMM of three models (the sensing model "imm3").
SENSING = ("camera-ekf", "perfect", "camera-ekf-latency", "camera-imm", "camera-imm3")


def _clip(x, low, high):
    """np.clip(x, low, high)."""
    return ca.fmin(ca.fmax(x, low), high)


def _where(condition, a, b):
    return ca.if_else(condition, a, b)


# ---------------------------------------------------------------- camera
def _truth(pose, person, velocity):
    """Camera.truth: the person's true (depth, bearing) in F_R."""
    xi1, xi2, vtx, vty = G.relative_state(pose[0], pose[1], pose[2], person[0], person[1], velocity[0], velocity[1])
    return G.measure_range_bearing(vtx, vty, xi1, xi2)


def _visible(depth, bearing, pan, p):
    """Camera.visible."""
    in_range = ca.logic_and(depth >= p["min_range"], depth <= p["max_range"])
    return ca.logic_and(in_range, ca.fabs(G.wrap_angle(bearing - pan)) <= p["fov"] / 2)


def _noisy(depth, bearing, n_depth, n_bearing, p):
    """Camera._noisy: the detector's depth and bearing with their noise."""
    var_d, var_b = G.range_bearing_variance(depth, p["sigma_depth0"], p["depth_fraction"], p["sigma_bearing"])
    return ca.fmax(depth + ca.sqrt(var_d) * n_depth, 1e-3), G.wrap_angle(bearing + ca.sqrt(var_b) * n_bearing)


def _point(pan, bearing, direction, p):
    """Camera.point: turn the pan towards the bearing, at most pan_rate T; a
    bearing beyond the limits holds the pan at the limit on its side
    (camera.pan_target). Also the scan direction it leaves (camera.scan_direction)."""
    b, limit = G.wrap_angle(bearing), p["pan_limit"]
    side = _where(pan >= 0, limit, -limit)
    beyond = _where(ca.fabs(G.wrap_angle(b - side)) <= p["fov"] / 2, side, _where(b > 0, limit, -limit))
    target = _where(ca.fabs(b) <= limit, b, beyond)
    turn = ca.sign(G.wrap_angle(bearing - pan))
    step = p["pan_rate"] * p["T"]
    return pan + _clip(target - pan, -step, step), _where(turn != 0, turn, direction)


def _scan(pan, direction, p):
    """Camera.scan: sweep between the pan limits."""
    moved = pan + direction * p["pan_rate"] * p["T"]
    at_limit = ca.fabs(moved) >= p["pan_limit"]
    clipped = _where(at_limit, _clip(moved, -p["pan_limit"], p["pan_limit"]), moved)
    direction_next = _where(at_limit, -ca.sign(clipped), direction)
    fixed = p["pan_limit"] == 0
    return _where(fixed, pan, clipped), _where(fixed, direction, direction_next)


def _frame(pan, depth, bearing, draws, p):
    """Camera._frame: (detected, depth, bearing) of a frame from its draws."""
    u_miss, u_outlier, n_depth, n_bearing, u_depth, u_bearing = ca.vertsplit(draws)
    outlier = u_outlier < p["p_outlier"]
    clutter_depth = p["min_range"] + u_depth * (p["max_range"] - p["min_range"])
    clutter_bearing = G.wrap_angle(pan + (u_bearing - 0.5) * p["fov"])
    seen_depth, seen_bearing = _noisy(depth, bearing, n_depth, n_bearing, p)
    seen = ca.logic_and(_visible(depth, bearing, pan, p), u_miss >= p["p_miss"])
    return (ca.logic_or(outlier, seen), _where(outlier, clutter_depth, seen_depth),
            _where(outlier, clutter_bearing, seen_bearing))


# ---------------------------------------------------------------- filter
def _initial_state(depth, bearing, p):
    """TargetEKF._initialise: position from the detection with its covariance, velocity 0."""
    var_d, var_b = G.range_bearing_variance(depth, p["filter_sigma_depth0"], p["filter_depth_fraction"],
                                            p["filter_sigma_bearing"])
    xi1, xi2, p11, p12, p22 = G.range_bearing_position(depth, bearing, var_d, var_b)
    s2 = p["sigma_velocity0"] ** 2
    P = ca.blockcat([[s2, 0, 0, 0], [0, s2, 0, 0], [0, 0, p11, p12], [0, 0, p12, p22]])
    return ca.vertcat(0, 0, xi1, xi2), P, (xi1, xi2, ca.blockcat([[p11, p12], [p12, p22]]))


def _lost(since, rejections, hits, p):
    """TargetEKF.lost, for an initialised filter."""
    tentative_died = ca.logic_and(hits < p["confirm_hits"], since > p["confirm_window"])
    return ca.logic_or(ca.logic_or(since > p["reinit_after"], rejections >= p["max_rejections"]), tentative_died)


#: The filter's part of the state (CameraEKF's TargetEKF).
FILTER_STATE = Layout(("x", 4), ("P", 16), ("since", 1), ("rejections", 1), ("acquired", 1), ("hits", 1),
                      ("confirmed_xy", 2))
#: The track's age and position uncertainty without a track (ekf.NO_TRACK).
NO_TRACK = 1e9
#: The filter's parameters: the period and ``FILTER``.
FILTER_PARAMETERS = Layout(("T", 1), *((n, 1) for n in FILTER))


def track_vector(tracked, since, confirmed, acquired, x, P):
    """The controller's track inputs (``policy.TRACK``) of a filter, as TargetEKF.track gives
    them: the age (``NO_TRACK`` without a track), whether it is confirmed, and of the state x
    and its covariance P (eq. 7's order) sigma_pos, sigma_r and sigma_c (``NO_TRACK`` before
    the first detection): the generated ``position_deviation`` and ``line_of_sight_deviation``."""
    sigma_pos = G.position_deviation(P[2, 2], P[2, 3], P[3, 3])
    sigma_r, sigma_c = ekf_step.line_of_sight_deviation(x, P)
    return ca.vertcat(_where(tracked, since, NO_TRACK), confirmed,
                      *(_where(acquired, s, NO_TRACK) for s in (sigma_pos, sigma_r, sigma_c)))


def _held(f, applied, p):
    """The last confirmed position after the predict over the last step: a point
    at rest in F_W seen from the moving robot (TargetEKF.predict)."""
    moved = ca.vertcat(*G.relative_step(0, 0, f["confirmed_xy"][0], f["confirmed_xy"][1], applied[0], applied[1],
                                        p["T"])[2:])
    return _where(f["acquired"], moved, f["confirmed_xy"])


def _predicted(f, applied, p, process):
    """After the predict over the last step: where the camera points (the
    estimated bearing while the track is fresh, TargetEKF.fresh; else the last
    confirmed bearing, TargetEKF.reacquire_bearing), whether it points at a
    fresh track, and whether the track is lost (then the camera sweeps)."""
    since = _where(f["acquired"], f["since"] + p["T"], f["since"])
    x, _, _ = ekf_step.predict_function(process)(f["x"], applied[0], applied[1], p["T"], p["q"])
    bearing = G.measure_range_bearing(*ca.vertsplit(x))[1]
    lost = ca.logic_and(f["acquired"], _lost(since, f["rejections"], f["hits"], p))
    fresh = ca.logic_and(ca.logic_and(f["acquired"], ca.logic_not(lost)), since <= p["confirm_window"])
    held = _held(f, applied, p)
    return _where(fresh, bearing, G.measure_range_bearing(0, 0, held[0], held[1])[1]), fresh, lost


def _filter(f, z_depth, z_bearing, detected, applied, p, process, measurement):
    """CameraEKF's filter over one step: predict with the command applied over
    the last step (once acquired); then, with a detection, initialise (the
    first one, and after a loss) or gate and update. Returns the filter's next
    state, the estimate (xi1, xi2, vtx_R, vty_R), whether it tracks, the
    track (``policy.TRACK``) and the re-acquire bearing as TargetEKF.track gives them."""
    acquired = f["acquired"]
    P = ca.reshape(f["P"], 4, 4)
    since = _where(acquired, f["since"] + p["T"], f["since"])  # the predict's bookkeeping
    lost = ca.logic_and(acquired, _lost(since, f["rejections"], f["hits"], p))
    x0, P0, (c1, c2, C) = _initial_state(z_depth, z_bearing, p)
    initialise = ca.logic_and(detected, ca.logic_or(ca.logic_not(acquired), lost))
    use = ca.logic_and(ca.logic_and(detected, acquired), ca.logic_not(lost))
    if measurement == "range-bearing":
        z = ca.vertcat(z_depth, z_bearing)
        noise = ca.vertcat(p["filter_sigma_depth0"], p["filter_depth_fraction"], p["filter_sigma_bearing"])
    else:  # CameraEKF._apply: the detection as a point with the covariance of the noise model
        z, noise = ca.vertcat(c1, c2), C
    x_f, P_f, _, accepted = ekf_step.step_function(process, measurement)(
        f["x"], P, z, noise, use, applied[0], applied[1], p["T"], p["q"], p["gate"], p["clutter"])
    x = _where(initialise, x0, _where(acquired, x_f, f["x"]))
    P = _where(initialise, P0, _where(acquired, P_f, P))
    fresh = ca.logic_or(initialise, accepted)
    rejections = _where(fresh, 0, _where(use, f["rejections"] + 1, f["rejections"]))
    counted = _where(since > p["confirm_window"], 1, ca.fmin(f["hits"] + 1, p["confirm_hits"]))
    # the lock-on (the first detection) confirms the track (CameraEKF: TargetEKF.confirm)
    hits = _where(initialise, _where(acquired, 1, p["confirm_hits"]), _where(accepted, counted, f["hits"]))
    since = _where(fresh, 0, since)
    acquired = ca.logic_or(acquired, initialise)
    tracked = ca.logic_and(acquired, ca.logic_not(_lost(since, rejections, hits, p)))
    confirmed = ca.logic_and(tracked, ca.logic_and(hits >= p["confirm_hits"], since <= p["confirm_window"]))
    track = track_vector(tracked, since, confirmed, acquired, x, P)
    # the last confirmed position: a confirmed track's at each detection it takes, else moved with the robot
    confirmed_xy = _where(ca.logic_and(fresh, confirmed), x[2:4], _held(f, applied, p))
    # where the re-acquire turn aims (TargetEKF.reacquire_bearing): a fresh track's bearing, else that position's
    held = _where(acquired, G.measure_range_bearing(0, 0, confirmed_xy[0], confirmed_xy[1])[1], NO_TRACK)
    recent = ca.logic_and(tracked, since <= p["confirm_window"])
    aim = _where(recent, G.measure_range_bearing(*ca.vertsplit(x))[1], held)
    state = {"x": x, "P": ca.reshape(P, 16, 1), "since": since, "rejections": rejections, "acquired": acquired,
             "hits": hits, "confirmed_xy": confirmed_xy}
    return state, ca.vertcat(x[2], x[3], x[0], x[1]), tracked, track, aim


@functools.cache
def filter_function(process="derived", measurement="range-bearing"):
    """The filter's step as a casadi Function: ``(filter_state, z, detected,
    applied, parameters) -> (filter_state_next, estimate, tracked, track,
    reacquire_bearing)``, with z = (depth, bearing) and applied = (v, omega)
    over the last step. Layouts: ``FILTER_STATE``, ``FILTER_PARAMETERS``."""
    fs, z, detected, applied = (ca.SX.sym("filter_state", FILTER_STATE.size), ca.SX.sym("z", 2),
                                ca.SX.sym("detected"), ca.SX.sym("applied", 2))
    parameters = ca.SX.sym("parameters", FILTER_PARAMETERS.size)
    state, estimate, tracked, track, aim = _filter(FILTER_STATE.split(fs), z[0], z[1], detected, applied,
                                                   FILTER_PARAMETERS.split(parameters), process, measurement)
    return ca.Function(f"filter_{process}_{measurement}".replace("-", "_"),
                       [fs, z, detected, applied, parameters],
                       [FILTER_STATE.join(state), estimate, tracked, track, aim],
                       ["filter_state", "z", "detected", "applied", "parameters"],
                       ["filter_state_next", "estimate", "tracked", "track", "reacquire_bearing"])


def _track_outputs(f, p):
    """The estimate, tracked, track (``policy.TRACK``) and re-acquire
    bearing of a filter state, as TargetEKF.track gives them (the tail of :func:`_filter`)."""
    acquired, since, hits, x = f["acquired"], f["since"], f["hits"], f["x"]
    P = ca.reshape(f["P"], 4, 4)
    tracked = ca.logic_and(acquired, ca.logic_not(_lost(since, f["rejections"], hits, p)))
    confirmed = ca.logic_and(tracked, ca.logic_and(hits >= p["confirm_hits"], since <= p["confirm_window"]))
    track = track_vector(tracked, since, confirmed, acquired, x, P)
    held = _where(acquired, G.measure_range_bearing(0, 0, f["confirmed_xy"][0], f["confirmed_xy"][1])[1], NO_TRACK)
    recent = ca.logic_and(tracked, since <= p["confirm_window"])
    aim = _where(recent, G.measure_range_bearing(*ca.vertsplit(x))[1], held)
    return ca.vertcat(x[2], x[3], x[0], x[1]), tracked, track, aim


_LATE = ("x", "P", "since", "rejections", "hits", "confirmed_xy")


def _coast(f, applied, p, process):
    """TargetEKF.predict of an initialised filter: x and P over T, the time since
    the last accepted detection, the last confirmed position moved with the robot."""
    x, P = ekf_step.covariance_predict_function(process)(f["x"], ca.reshape(f["P"], 4, 4), applied[0], applied[1],
                                                         p["T"], p["q"])
    moved = ca.vertcat(*G.relative_step(0, 0, f["confirmed_xy"][0], f["confirmed_xy"][1], applied[0], applied[1],
                                        p["T"])[2:])
    return dict(f, x=x, P=ca.reshape(P, 16, 1), since=f["since"] + p["T"], confirmed_xy=moved)


def _late_filter(s, z_depth, z_bearing, detected, applied, p, process, measurement, quiet=False, replayed=None):
    """:func:`_filter` for a camera whose detections reach the filter ``lag``
    steps after their frame (CameraEKF with latency, which replays them).

    The filter at step k = j - lag (``late_*``) takes the step of the frame that
    arrives now (its command and detection from the rings, or the lock-on at
    step 0, which is used at once); the current filter is it predicted over the
    commands of steps k + 1 .. j, as the reference predicts again after
    applying a late detection (and, between arrivals, one predict a step: the
    same operations). The frame taken now joins the ring.

    ``quiet``: the step of an acquired filter at which no detection arrives
    (the batch engine selects it then): the filter at step k only predicts,
    and the current filter is the last step's predicted once more, the
    operations its recomputation from the ring would repeat, without the ring's
    predicts.

    ``replayed``: (late, acquired, current), the filter at step k after its
    step (``_LATE``'s fields), whether it is acquired, and the current filter
    after the ring's predicts, computed apart (:func:`arrival_parts`), where
    this step would compute them."""
    lag, j, acquired = p["lag"], s["rows"], s["acquired"]
    commands, frames = ca.reshape(s["ring_applied"], 2, LAG), ca.reshape(s["ring_frames"], 3, LAG)
    if replayed is not None:
        late, acquired_next, current = replayed
    else:
        late, acquired_next = _late_step(s, z_depth, z_bearing, 0 if quiet else detected, applied, p, process,
                                         measurement, quiet)
        current = {n: s[n] for n in _LATE} if quiet else _replayed(late, s, p, process)
    coasted = _coast(current, applied, p, process)
    current = {n: _where(acquired, coasted[n], current[n]) for n in _LATE}
    current["acquired"] = acquired_next
    estimate, tracked, track, aim = _track_outputs(current, p)
    frame = ca.vertcat(ca.logic_and(acquired, detected), z_depth, z_bearing)
    state = dict(current)
    state.update({"late_" + n: late[n] for n in _LATE})
    state["ring_applied"] = ca.vec(ca.horzcat(applied, commands[:, :LAG - 1]))
    state["ring_frames"] = ca.vec(ca.horzcat(frame, frames[:, :LAG - 1]))
    return state, estimate, tracked, track, aim


def _late_step(s, z_depth, z_bearing, detected, applied, p, process, measurement, quiet=False):
    """The filter at step k = j - lag after the step of the frame that arrives now
    (``_LATE``'s fields; the lock-on at step 0), and whether it is acquired (see
    :func:`_late_filter`). ``quiet``: no detection arrives."""
    lag, j, acquired = p["lag"], s["rows"], s["acquired"]
    commands, frames = ca.reshape(s["ring_applied"], 2, LAG), ca.reshape(s["ring_frames"], 3, LAG)

    def slot(ring, i):  # ring[:, i] for a symbolic i in 0 .. LAG - 1
        out = ring[:, 0]
        for n in range(1, LAG):
            out = _where(i == n, ring[:, n], out)
        return out

    arriving, command = slot(frames, lag - 1), slot(commands, lag - 1)  # step k's
    late = {n: s["late_" + n] for n in _LATE}
    late["acquired"] = acquired
    # the lock-on at step 0; then, from k = 1, step k's frame (the filter stays at step 0 until then)
    use_z = [_where(acquired, arriving[1], z_depth), _where(acquired, arriving[2], z_bearing)]
    arrives = 0 if quiet else _where(acquired, arriving[0], detected)
    stepped, _, _, _, _ = _filter(late, use_z[0], use_z[1], arrives, _where(acquired, command, applied), p,
                                  process, measurement)
    advance = ca.logic_or(ca.logic_not(acquired), j >= lag + 1)
    return {n: _where(advance, stepped[n], late[n]) for n in _LATE}, stepped["acquired"]


def _replayed(late, s, p, process):
    """The current filter: the filter at step k = j - lag predicted over the
    ring's commands of steps max(k, 0) + 1 .. j - 1 (:func:`replay_uses` says which)."""
    commands = ca.reshape(s["ring_applied"], 2, LAG)
    current = dict(late)
    for i, use in replay_uses(s["rows"], p["lag"]):
        coasted = _coast(current, commands[:, i], p, process)
        current = {n: _where(use, coasted[n], current[n]) for n in _LATE}
    return current


def replay_uses(j, lag):
    """The ring's slots whose commands the current filter is predicted over at step
    ``j`` with the lag ``lag`` (any casadi type), in the order applied: ``[(slot,
    used), ...]``; slot i holds step j - 1 - i's command."""
    return [(i, ca.logic_and(i <= lag - 2, j - 1 - i >= 1)) for i in range(LAG - 2, -1, -1)]


#: The filter's fields that the ring's predicts carry (``_LATE``), as one vector.
REPLAYED = Layout(("x", 4), ("P", 16), ("since", 1), ("rejections", 1), ("hits", 1), ("confirmed_xy", 2))


@functools.cache
def arrival_parts(process="derived", measurement="range-bearing"):
    """The step with latency at which a detection arrives, of an acquired filter,
    in parts, so that the ring's predicts it does not use are not evaluated:

    * ``late``: ``(state, parameters) -> (late, acquired)``, the filter at the
      arriving frame's step after it (``REPLAYED``) and whether it is acquired;
    * ``coast``: ``(filter, command, parameters) -> filter`` (``REPLAYED``), one
      predict over a command of the ring;
    * then :func:`replay_uses` says which slots of the ring are predicted over,
      and ``step_function(..., replayed=True)`` is the rest of the step.

    The same operations as the step (``LATE_STATE``), in the same order."""
    state, parameters = ca.SX.sym("state", LATE_STATE.size), ca.SX.sym("parameters", PARAMETERS.size)
    s, p = LATE_STATE.split(state), PARAMETERS.split(parameters)
    s["acquired"] = ca.SX(1)
    late, acquired = _late_step(s, 0, 0, 0, s["applied"], p, process, measurement)
    late_function = ca.Function(f"late_step_{process}_{measurement}".replace("-", "_"), [state, parameters],
                                [REPLAYED.join(late), acquired], ["state", "parameters"], ["late", "acquired"],
                                {"cse": True})
    f, command = ca.SX.sym("filter", REPLAYED.size), ca.SX.sym("command", 2)
    coasted = _coast(REPLAYED.split(f), command, p, process)
    coast_function = ca.Function(f"replay_coast_{process}", [f, command, parameters], [REPLAYED.join(coasted)],
                                 ["filter", "command", "parameters"], ["filter_next"], {"cse": True})
    return late_function, coast_function


def arriving_detection(state, lag):
    """Whether a detection reaches the filter at this step, for the state of the
    step with latency (``LATE_STATE``; any casadi type) and the lag (1 .. LAG):
    the detected flag of the ring's frame of ``lag`` steps ago."""
    frames = LATE_STATE.slice("ring_frames").start
    out = 0
    for i in range(LAG):
        out = out + (lag == i + 1) * state[frames + 3 * i]
    return out


def _camera_ekf(s, person, velocity, draws, frame, occluded, p, process, measurement, late=False, quiet=False,
                replayed=None):
    """CameraEKF.estimate: point the camera, take the detection, run the filter
    (``late``: the filter of a camera with latency, ``_late_filter``, ``quiet`` and ``replayed`` as there)."""
    acquired = s["acquired"]
    # Pointing (before the frame): at the predicted bearing of a fresh track, else
    # at the last confirmed bearing (keeping the scan's side), or sweeping while lost.
    aim, fresh, lost = _predicted(s, s["applied"], p, process)
    scan_pan, scan_direction = _scan(s["pan"], s["scan"], p)
    point_pan, point_direction = _point(s["pan"], aim, s["scan"], p)
    point_direction = _where(fresh, point_direction, s["scan"])
    pan = _where(lost, scan_pan, point_pan)
    direction = _where(lost, scan_direction, point_direction)

    # The detection: the lock-on at the first step (pan turned to the person, never
    # missed), else this step's frame, if one is due.
    depth, bearing = _truth(s["pose"], person, velocity)
    lock_pan = _clip(bearing, -p["pan_limit"], p["pan_limit"])
    lock_depth, lock_bearing = _noisy(depth, bearing, draws[2], draws[3], p)
    invalid = ca.logic_not(ca.logic_and(ca.logic_and(depth >= p["min_range"], depth <= p["max_range"]),
                                        _visible(depth, bearing, lock_pan, p)))
    in_frame, frame_depth, frame_bearing = _frame(pan, depth, bearing, draws, p)
    detected = _where(acquired, ca.logic_and(ca.logic_and(frame, in_frame), ca.logic_not(occluded)), 1)
    z_depth = _where(acquired, frame_depth, lock_depth)
    z_bearing = _where(acquired, frame_bearing, lock_bearing)
    pan = _where(acquired, pan, lock_pan)
    direction = _where(acquired, direction, s["scan"])

    if late:
        state, estimate, tracked, track, aim = _late_filter(s, z_depth, z_bearing, detected, s["applied"], p,
                                                            process, measurement, quiet, replayed)
    else:
        state, estimate, tracked, track, aim = _filter(s, z_depth, z_bearing, detected, s["applied"], p, process,
                                                       measurement)
    state.update(pan=pan, scan=direction)
    return estimate, state, tracked, track, aim, _where(acquired, 0, invalid)


def _perfect(s, person, velocity):
    return ca.vertcat(*G.relative_state(s["pose"][0], s["pose"][1], s["pose"][2], person[0], person[1],
                                        velocity[0], velocity[1]))


# ---------------------------------------------------------------- control
def _control(estimate, last, arrived, track, p, labels, prediction, goal, horizon, controller=None, aim=NO_TRACK,
             omega_t=0):
    """InterceptionController on the estimate and the track (``policy.TRACK``; the last
    confirmed bearing ``aim``): the policy's outputs, its
    stop latched once the episode has arrived.
    ``controller``: another interceptor's casadi Function instead of the policy
    (``interception.interceptors.interceptor``: the policy's inputs by name,
    outputs ``interceptors.OUTPUTS``), as its ``interceptors.Controller``
    calls it: the previous command and the latched stop are its own."""
    policy = _policy.policy(labels, prediction, goal, horizon) if controller is None else controller
    x = dict(zip(("xi1", "xi2", "vtx_R", "vty_R"), ca.vertsplit(estimate)))
    x.update(v_prev=last[0], omega_prev=last[1], stopped=arrived, **dict(zip(_policy.TRACK, ca.vertsplit(track))),
             reacquire_bearing=aim, omega_t=omega_t)  # omega_t: 0 with the constant-velocity EKF, straight
    x.update({n: p[n] for n in _policy.PARAMETERS})
    unknown = set(policy.name_in()) - set(x)
    if unknown:
        raise ValueError(f"controller {policy.name()}: unknown inputs {sorted(unknown)}")
    return policy.call({n: x[n] for n in policy.name_in()})


#: The controller's parameters: ``policy.PARAMETERS``.
CONTROL_PARAMETERS = Layout(*((n, 1) for n in _policy.PARAMETERS))


@functools.cache
def control_function(labels="consistent", prediction="target", goal="stand-off", horizon="continuous",
                     controller=None, turning=False):
    """The controller with the latched stop as a casadi Function: ``(estimate,
    last, arrived, parameters, track, reacquire_bearing) -> (command, mode,
    last_next)``: the command applied (v, omega), the mode (``policy.MODES``),
    and the policy's own output (for the paper's prediction at the next step);
    ``track`` is ``policy.TRACK`` (track_age, track_confirmed, sigma_pos, sigma_r, sigma_c);
    ``reacquire_bearing`` as ``policy.AIM``. ``controller``: an interceptor's
    casadi Function instead of the policy (see ``_control``). ``turning``: one more
    input, ``omega_t``, the person's turn rate (rad/s) a turning walker's filter
    gives (``imm_step.filter_function``); without it the goal is predicted straight."""
    estimate, last, arrived = ca.SX.sym("estimate", 4), ca.SX.sym("last", 2), ca.SX.sym("arrived")
    parameters, track = ca.SX.sym("parameters", CONTROL_PARAMETERS.size), ca.SX.sym("track", len(_policy.TRACK))
    aim = ca.SX.sym("reacquire_bearing")
    omega_t = ca.SX.sym("omega_t") if turning else 0
    out = _control(estimate, last, arrived, track, CONTROL_PARAMETERS.split(parameters), labels, prediction,
                   goal, horizon, controller, aim, omega_t)
    name = f"control_{labels}_{prediction}_{goal}_{horizon}".replace("-", "_")
    if controller is not None:
        name = f"control_{controller.name()}"
    inputs = [estimate, last, arrived, parameters, track, aim] + ([omega_t] if turning else [])
    names = ["estimate", "last", "arrived", "parameters", "track", "reacquire_bearing"] + (
        ["omega_t"] if turning else [])
    return ca.Function(name + ("_turning" if turning else ""), inputs,
                       [ca.vertcat(out["v"], out["omega"]), out["mode"],
                        ca.vertcat(out["v"], out["omega"])],
                       names, ["command", "mode", "last_next"])


# ---------------------------------------------------------------- the step
@functools.cache
def step_function(labels="consistent", prediction="target", goal="stand-off", horizon="continuous",
                  process="derived", measurement="range-bearing", sensing="camera-ekf", controller=None,
                  quiet=False, replayed=False):
    """The step as a casadi Function ``(state, inputs, parameters) -> (state_next, row)``.

    The structural choices (the policy's, the filter's models, the sensing)
    select the Function; everything numeric is an input (``PARAMETERS``), so
    one compiled Function serves a whole sweep. Layouts: ``STATE`` (``LATE_STATE``
    for ``"camera-ekf-latency"``, :func:`state_layout`),
    ``INPUTS``, ``PARAMETERS``, ``ROW``. ``controller``: a closed-form
    interceptor's casadi Function (``interception.interceptors``) in place
    of the policy, the episode of ``simulate(controller=...)`` with its
    controller object (the MPC, a solver in Python, is not one). ``quiet``
    (``"camera-ekf-latency"`` only): the step at which no detection arrives,
    of an acquired filter (``_late_filter``; :func:`arriving_detection` says when).
    ``replayed`` (``"camera-ekf-latency"`` only): the step with three more inputs,
    ``late``, ``late_acquired`` and ``current`` (``REPLAYED``, 1, ``REPLAYED``), the
    filter at the arriving frame's step and the current filter after the ring's
    predicts, computed apart (:func:`arrival_parts`), of an acquired filter.
    """
    if sensing not in SENSING:
        raise ValueError(f"sensing must be one of {', '.join(SENSING)}, got {sensing!r}")
    if quiet and sensing != "camera-ekf-latency":
        raise ValueError(f"quiet: a step of the sensing camera-ekf-latency only, got the sensing {sensing!r}")
    if replayed and (quiet or sensing != "camera-ekf-latency"):
        raise ValueError(f"replayed: a step of the sensing camera-ekf-latency only, not quiet, got the sensing "
                         f"{sensing!r}{' and quiet' if quiet else ''}")
    layout = state_layout(sensing)
    state, inputs, parameters = ca.SX.sym("state", layout.size), ca.SX.sym("inputs", INPUTS.size), \
        ca.SX.sym("parameters", PARAMETERS.size)
    s, u, p = layout.split(state), INPUTS.split(inputs), PARAMETERS.split(parameters)
    extra, parts = [], None
    if replayed:
        extra = [ca.SX.sym("late", REPLAYED.size), ca.SX.sym("late_acquired"), ca.SX.sym("current", REPLAYED.size)]
        parts = (REPLAYED.split(extra[0]), extra[1], REPLAYED.split(extra[2]))
    t, arrived = u["t"], s["arrived"]
    active = ca.logic_and(u["live"], ca.logic_not(s["done"]))

    # 1. The person: intercepted, they stand where they were at the arrival.
    person = _where(arrived, s["halted"], u["person"])
    velocity = _where(arrived, ca.DM.zeros(2), u["person_velocity"])

    # 2. Sensing.
    new = dict(s)
    if sensing in ("camera-ekf", "camera-ekf-latency"):
        estimate, sensed, tracked, track, aim, invalid = _camera_ekf(s, person, velocity, u["draws"], u["frame"],
                                                                     u["occluded"], p, process, measurement,
                                                                     late=sensing == "camera-ekf-latency",
                                                                     quiet=quiet, replayed=parts)
        new.update(sensed)
        new["invalid"] = ca.logic_or(s["invalid"], invalid)
    elif sensing in ("camera-imm", "camera-imm3"):
        from interception.batch import imm_step

        estimate, sensed, tracked, track, aim, invalid, omega_t = imm_step.camera_imm(
            s, person, velocity, u["draws"], u["frame"], u["occluded"], p, measurement)
        new.update(sensed)
        new["invalid"] = ca.logic_or(s["invalid"], invalid)
    else:
        # the controller's fresh track, as the readable loop gives it
        track, aim = ca.vertcat(*(FRESH_TRACK[n] for n in _policy.TRACK)), FRESH_TRACK["reacquire_bearing"]
        estimate, tracked = _perfect(s, person, velocity), 1

    # 3. The policy; after the arrival its stop is latched.
    out = _control(estimate, s["last"], arrived, track, p, labels, prediction, goal, horizon, controller, aim,
                   omega_t if sensing in ("camera-imm", "camera-imm3") else 0)
    v, omega, mode, saturation = out["v"], out["omega"], out["mode"], out["lambda"]
    new["last"] = ca.vertcat(out["v"], out["omega"])

    # 4. The row's truth and metrics.
    pose = s["pose"]
    xi = G.relative_state(pose[0], pose[1], pose[2], person[0], person[1], velocity[0], velocity[1])
    distance, bearing = G.error_coordinates(*xi, 0)[:2]
    V = G.lyapunov(out["e"], out["alpha"], out["theta_e"], v, omega)[0]
    first = s["rows"] == 0
    new["min_distance"] = _where(first, distance, ca.fmin(s["min_distance"], distance))
    new["path"] = s["path"] + _where(first, 0, ca.norm_2(pose[:2] - s["previous_xy"]))
    new["previous_xy"] = pose[:2]
    new["bearing"], new["t_last"] = bearing, t
    new["rows"] = s["rows"] + 1
    new["lost_rows"] = s["lost_rows"] + ca.logic_not(tracked)
    # the tracking figures (metrics.tracking)
    age, confirmed = track[0], track[1]
    new["min_moving"] = _where(v * ca.cos(bearing) > 0, ca.fmin(s["min_moving"], distance), s["min_moving"])
    blind = ca.logic_and(v > 0, ca.logic_or(age > _metrics.STALE_TRACK_AGE, confirmed <= 0.5))
    new["blind_rows"] = s["blind_rows"] + blind
    new["unconfirmed_rows"] = s["unconfirmed_rows"] + (confirmed <= 0.5)
    error = ca.sqrt((estimate[0] - xi[0]) ** 2 + (estimate[1] - xi[1]) ** 2)
    new["phantom_rows"] = s["phantom_rows"] + ca.logic_and(confirmed > 0.5, error > _metrics.PHANTOM_DISTANCE)
    gap = ca.norm_2(person - p["start_xy"]) - p["d_stop"]
    new["reachable"] = ca.logic_or(s["reachable"], gap <= p["v_max"] * t)
    new["meeting"] = ca.vertcat(*G.meeting_quadratic(*xi, p["v_max"], p["d_stop"]))

    # The arrival: the first step in the stop.
    arrives = ca.logic_and(ca.logic_not(arrived), mode == _policy.STOP)
    for name, value in (("t_arrival", t), ("halted", person), ("arrival_xy", pose[:2]),
                        ("arrival_person", person), ("arrival_velocity", velocity)):
        new[name] = _where(arrives, value, s[name])
    new["arrived"] = ca.logic_or(arrived, arrives)

    # 5. The end after the final turn; else the robot moves by eq. (9) over T.
    facing = ca.fabs(bearing) < p["facing_tolerance"]
    timeout = t - new["t_arrival"] >= p["final_turn_timeout"]
    new["done"] = ca.logic_and(new["arrived"], ca.logic_or(facing, timeout))
    new["applied"] = ca.vertcat(v, omega)
    new["pose"] = ca.vertcat(*G.unicycle_step(pose[0], pose[1], pose[2], v, omega, p["T"]))

    state_next = _where(active, layout.join(new), state)
    row = ROW.join({"t": t, "pose": pose, "person": person, "person_velocity": velocity, "estimate": estimate,
                    "command": ca.vertcat(v, omega), "mode": mode,
                    "errors": ca.vertcat(out["e"], out["alpha"], out["theta_e"], out["sigma"]), "V": V,
                    "distance": distance, "bearing": bearing, "saturation": saturation, "tracked": tracked,
                    "active": active, "track": track})
    name = "_".join(("episode_step", labels, prediction, goal, horizon, process, measurement, sensing))
    if controller is not None:
        name = "_".join(("episode_step", controller.name(), process, measurement, sensing))
    if quiet:
        name += "_quiet"
    if replayed:
        name += "_replayed"
    return ca.Function(name.replace("-", "_"), [state, inputs, parameters, *extra], [state_next, row],
                       ["state", "inputs", "parameters", "late", "late_acquired", "current"][:3 + len(extra)],
                       ["state_next", "row"])
