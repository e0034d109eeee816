"""The control policy: the generated functions composed into one casadi Function.

One call per control step: prediction (8) -> error coordinates (10)-(12) ->
law (14), with the switch law near the goal, the safety stop, and the
common-factor saturation, and the track gate: the robot drives only on a
confirmed, fresh and precise track of a person its camera can see. Every formula is a call of a generated function;
what is written here is only the choice between them.
"""

import functools

import casadi as ca

from interception import generated as G
from interception.estimation import turning

#: Inputs of the policy after the state: the parameters, in this order.
PARAMETERS = ("beta", "tau", "k1", "k2", "v_max", "omega_max", "d_stop", "e_switch", "v_walk_min", "T",
              "v_plan", "tau_max", "brake", "stop_margin", "max_track_age", "max_sigma_pos", "view_limit",
              "a_max", "alpha_max", "allow_reverse", "v_person_max", "unseen_after", "turn_fade", "reach_width",
              "sight_radius")
#: The track's state, inputs of the policy after ``stopped``.
TRACK = ("track_age", "track_confirmed", "sigma_pos", "sigma_r", "sigma_c")
#: Inputs of the policy after the parameters: where the re-acquire turn aims, rad
#: in F_R: the estimate's bearing while the track is fresh, else the bearing of
#: the last confirmed detection (``TargetEKF.reacquire_bearing``), never a coasting
#: prediction's; beyond +-pi (e.g. ``ekf.NO_TRACK``) when there is none: then the estimate's.
AIM = ("reacquire_bearing",)
#: Inputs of the policy after the parameters: the person's estimated turn rate, rad/s
#: (0: a straight walker, the goal of eq. 8 exactly as without it).
TURN = ("omega_t",)
#: Outputs of the policy.
OUTPUTS = ("v", "omega", "mode", "e", "alpha", "theta_e", "sigma", "vt_norm", "distance", "bearing", "lambda",
           "horizon")
#: Modes: eq. (14); the switch law near the goal; the safety stop at the person;
#: standing and turning to re-acquire the person (no usable track).
APPROACH, SETTLE, STOP, REACQUIRE = 0, 1, 2, 3
MODES = ("approach", "settle", "stop", "reacquire")
LABELS = ("consistent", "paper")
#: The predictions: the derived eq. (8) (over an arc for a turning person), the paper's,
#: and the derived one with the person's turn fading at ``turn_fade`` (a spiral).
PREDICTIONS = ("target", "paper", "fade")
GOALS = ("stand-off", "person")
HORIZONS = ("fixed", "time-to-go", "continuous")
#: What the turning goal changes of the straight one (:func:`turning_goal`).
TURNED = ("tau", "xs1", "xs2", "e", "alpha", "theta_e", "sigma", "vt")


@functools.cache
def policy(labels="consistent", prediction="target", goal="stand-off", horizon="continuous", turning=True):
    """The policy as a casadi Function (``turning`` False: for a person walking
    straight, without the arc; the same Function at ``omega_t = 0``, bit for
    bit, its ``omega_t`` ignored).

    Inputs: the relative estimate (xi1, xi2, vtx_R, vty_R), the previous
    command (v_prev, omega_prev; used only by the paper's prediction), the
    latched stop, the track's state (``TRACK``: the time since its last
    accepted detection, s; 1 if it is confirmed, else 0; its position's
    standard deviation along the worst direction, m; the standard deviations
    along the line of sight of the estimated distance, m, and of the estimated
    speed of the person towards the robot, m/s, generated
    ``line_of_sight_deviation``), the parameters
    named in ``PARAMETERS``, ``AIM``, then the person's estimated turn rate
    ``omega_t`` (rad/s; with 0 the goal is eq. 8's; otherwise, with the
    derived prediction, it is predicted along the arc, see
    :func:`turning_goal`). Outputs: ``OUTPUTS``.

    The track gate: the robot drives only while the track is confirmed, its
    age at most ``max_track_age``, its sigma_pos at most ``max_sigma_pos``
    and the person's bearing within ``view_limit`` (where the camera can
    still see them: pan limit + half the field of view). The speed falls
    linearly to 0 as the age goes from ``max_track_age / 2`` to
    ``max_track_age`` (and likewise sigma_pos), by one common factor on (v,
    omega), so V_dot <= 0 still holds; with the gate shut the robot stands
    (mode ``reacquire``) and turns by the switch law towards
    ``reacquire_bearing`` (a fresh track's bearing, else the last confirmed
    one: never a coasting estimate's), so
    that the camera can find them again, and the stop cannot latch on an
    estimate that is not trusted. Where the person's bearing leaves
    ``view_limit`` the robot therefore stands and turns to keep them in view
    (it does not merely slow).

    ``labels="paper"`` uses the paper's assignment of alpha and theta_e (eqs.
    11-12 as printed); ``prediction="paper"`` the paper's xi + xi_dot n T.
    Both exist to demonstrate the errata; the defaults are the derived forms.
    ``prediction="fade"`` is the derived prediction with the person's turn
    fading at the parameter ``turn_fade`` (:func:`turning_goal`): only this
    variant builds the spiral, so that the others do not carry its graph
    (``turn_fade`` is an input of every variant, read only by this one).

    ``goal="person"`` aims at the predicted person, as the paper does;
    ``"stand-off"`` at the point d_stop in front of them along the desired
    heading. ``horizon="fixed"`` predicts ``tau`` ahead (n T, the paper's);
    ``"time-to-go"`` predicts as far as a robot at ``v_plan`` needs to reach
    the goal (generated ``time_to_go``; ``tau_max`` where it cannot be met, a
    leap of the goal at that boundary): for a target of constant velocity that
    goal then moves slowly in F_W, at v_t (1 + dtau/dt), near the case Theorem
    1 covers. ``"continuous"``, the default, is the same where the goal can be
    met, and elsewhere the least-lag time (generated ``goal_horizon``), with the
    slow-walker switch blended (``walking_weight``): a goal continuous in the
    estimate. Where the goal cannot be met, near the arrival (the point within
    2 d of the robot, d = d_stop + stop_margin), its desired heading turns
    continuously to the goal's line of sight (generated ``out_of_reach_weight``,
    over ``reach_width``), so that the robot drives onto it rather than turning
    on the spot beside the person's path (see the book's prediction chapter). And
    where the robot is on the far side of the person from the arrival ray, the goal
    is led round them (generated ``detour_standoff_point``) so that the robot
    circles them at 2 d and comes in along the ray, instead of passing them within
    the stop band at the wrong angle: only where the straight path to the ray's
    point at 2 d would cut inside that circle (elsewhere the stand-off point bit
    for bit), with the heading bent towards the person where the circle's tangent
    would leave them more than ``view_limit / 2`` off it (pi/2 for a camera that
    sees all round), pointing at them from about ``3/4 view_limit``: the robot
    going round keeps the person in the camera's view.
    With ``sight_radius`` > 0 the line of sight of the point is also the desired
    heading where the point is within ``sight_radius`` of the robot, in reach or
    not, its weight falling to 0 at twice that (generated ``arrival_sight_weight``):
    the robot drives onto the point, and the final turn faces the person (see the
    book's chapter on people who turn, the failures on Zara01).
    """
    state = [ca.SX.sym(n) for n in ("xi1", "xi2", "vtx_R", "vty_R")]
    previous = [ca.SX.sym(n) for n in ("v_prev", "omega_prev")]
    latched = ca.SX.sym("stopped")
    track = {n: ca.SX.sym(n) for n in TRACK}
    p = {n: ca.SX.sym(n) for n in PARAMETERS}
    aim = {n: ca.SX.sym(n) for n in AIM}
    omega_t = ca.SX.sym("omega_t")
    xi1, xi2, vtx, vty = state

    inputs = {"xi1": xi1, "xi2": xi2, "vtx_R": vtx, "vty_R": vty, "v_prev": previous[0],
              "omega_prev": previous[1], **p}
    g = predicted_goal(inputs, labels, prediction, goal, horizon)
    if prediction != "paper" and turning:  # a turning person: the goal along the arc, or the spiral
        g = turning_goal(inputs, omega_t, g, labels, goal, horizon, fade=prediction == "fade")
    elif prediction != "paper":  # turning_goal's selection at omega_t = 0 adds +0.0: -0.0 becomes +0.0
        plus_zero = ca.fmin(ca.fabs(xi1), 0)  # +0.0 at run time (casadi folds the addition of a constant 0)
        g = {n: value + plus_zero if n in TURNED else value for n, value in g.items()}
    e, alpha, theta_e, sigma, vt = (g[n] for n in ("e", "alpha", "theta_e", "sigma", "vt"))
    distance, bearing, tau = g["distance"], g["bearing"], g["tau"]

    # Eq. (14), and the switch law where eq. (14) is singular (e -> 0).
    v, omega = G.control_law(e, alpha, theta_e, sigma, vt, p["k1"], p["k2"])

    # At the goal (e < e_switch, where eq. 14 loses its meaning) the switch law
    # turns the robot to face the person; the envelope does the rest.
    omega_face = G.switch_law(bearing, sigma, vt, p["k1"])
    mode = ca.if_else(e < p["e_switch"], SETTLE, APPROACH)
    x = {"xi1": xi1, "xi2": xi2, "vtx_R": vtx, "vty_R": vty, "v_prev": previous[0], "omega_prev": previous[1],
         "stopped": latched, **track, **p,
         **aim}
    v, omega, mode, lam = envelope(x, v, omega, mode, omega_face, tau)

    outputs = [v, omega, mode, e, alpha, theta_e, sigma, vt, distance, bearing, lam, tau]
    return ca.Function(
        f"policy_{labels}_{prediction}_{goal}_{horizon}".replace("-", "_"),
        [*state, *previous, latched, *track.values(), *p.values(), *aim.values(), omega_t], outputs,
        ["xi1", "xi2", "vtx_R", "vty_R", "v_prev", "omega_prev", "stopped", *TRACK, *PARAMETERS, *AIM, *TURN],
        list(OUTPUTS),
    )


def predicted_goal(x, labels="consistent", prediction="target", goal="stand-off", horizon="continuous"):
    """The goal of eq. (8) and its error coordinates (10)-(12), on casadi symbols.

    ``x``: the policy's inputs by name (a dict; only those the variant reads);
    the variants as in :func:`policy`. Returns a dict: ``distance``,
    ``bearing`` (of the person now), ``sigma_now``, ``vt_now`` (eq. 12 now),
    ``tau`` (the horizon), ``xs1``, ``xs2`` (the goal in F_R), and ``e``,
    ``alpha``, ``theta_e``, ``sigma``, ``vt`` at the goal. Every interceptor
    that predicts as ours does calls this.
    """
    xi1, xi2, vtx, vty = x["xi1"], x["xi2"], x["vtx_R"], x["vty_R"]
    continuous = horizon == "continuous"
    # The point to predict: the person, or the stand-off point in front of
    # them (sigma of eq. 12 depends on the target velocity only; for a target
    # with no walking direction, the line of sight).
    distance, bearing, _, sigma_walk, vt_now = G.error_coordinates(xi1, xi2, vtx, vty, x["beta"])
    # where the robot will stop: d_stop widened by the margin for sensing error
    d = x["d_stop"] + x["stop_margin"]
    if continuous:
        # The walking direction's weight rises from 0 at v_walk_min to 1 at
        # 2 v_walk_min: the stand-off point is a blend, continuous in the estimate.
        w = G.walking_weight(vtx, vty, x["v_walk_min"])
        d_goal = d if goal == "stand-off" else 0
        s1, s2, sigma_now = G.blended_standoff_point(xi1, xi2, sigma_walk, bearing, w, d_goal)
        # led round the person where the robot is on the far side of them (not without
        # prediction, tau_max = 0: there the goal is where the person is now; nor for the
        # goal at the person, which has no stand-off point to come round to)
        turn = 0
        if goal == "stand-off":
            r1, r2, sigma_round, turn = G.detour_standoff_point(xi1, xi2, sigma_walk, bearing, w, d_goal,
                                                                  x["view_limit"])
            planned = x["tau_max"] > 0
            s1, s2, sigma_now = (ca.if_else(planned, a, b) for a, b in ((r1, s1), (r2, s2), (sigma_round, sigma_now)))
            turn = ca.if_else(planned, turn, 0)
    else:
        sigma_now = ca.if_else(vt_now < x["v_walk_min"], bearing, sigma_walk)
        s1, s2 = G.standoff_point(xi1, xi2, sigma_now, d)
    if goal != "stand-off":
        s1, s2 = xi1, xi2
    if continuous:
        # the meeting time, or where there is none the least-lag time: continuous
        tau = G.goal_horizon(s1, s2, vtx, vty, x["v_plan"], x["tau_max"])
    elif horizon == "time-to-go":
        tau = G.time_to_go(s1, s2, vtx, vty, x["v_plan"], x["tau_max"])
    else:
        tau = x["tau"]

    # Eq. (8): the goal is that point predicted tau ahead.
    if prediction != "paper":
        xs1, xs2 = G.predict_goal(s1, s2, vtx, vty, tau)
    else:
        xs1, xs2 = G.predict_goal_paper(s1, s2, vtx, vty, x["v_prev"], x["omega_prev"], tau)

    # Eqs. (10)-(12). A target slower than v_walk_min has no reliable walking
    # direction: the desired heading is then the line of sight (as if it walked
    # straight at the robot, beta = 0), so the robot approaches it directly;
    # with the continuous horizon, between v_walk_min and 2 v_walk_min the heading of the blend.
    coordinates = G.error_coordinates if labels == "consistent" else G.error_coordinates_paper
    goal_point = {"s1": s1, "s2": s2}
    if continuous:
        # where the point cannot be met, near the arrival, no more the heading of eq. (12)
        # but the goal's line of sight, by a weight continuous in the estimate (0 where it
        # can be met; and without prediction, tau_max = 0, where nothing is planned to be met)
        reach = G.out_of_reach_weight(s1, s2, vtx, vty, x["v_plan"], x["reach_width"], d)
        reach = ca.if_else(x["tau_max"] > 0, reach, 0)
        # near the arrival: onto the point first (generated arrival_sight_weight); the impact-angle
        # and MPC interceptors predict with their own inputs, without sight_radius
        if "sight_radius" in x:
            reach = G.arrival_sight_weight(s1, s2, reach, x["sight_radius"])
        goal_point.update(walk=w, reach=reach, turn=turn)
        e, alpha, theta_e, sigma, vt = continuous_heading(coordinates, xs1, xs2, vtx, vty, x["beta"],
                                                          goal_point["walk"], goal_point["reach"], turn)
    else:
        e, alpha, theta_e, sigma, vt = walking_or_sight(coordinates, xs1, xs2, vtx, vty, x["beta"], x["v_walk_min"])

    return {"distance": distance, "bearing": bearing, "sigma_now": sigma_now, "vt_now": vt_now, "tau": tau,
            "xs1": xs1, "xs2": xs2, "e": e, "alpha": alpha, "theta_e": theta_e, "sigma": sigma, "vt": vt,
            **goal_point}


def turning_goal(x, omega_t, straight, labels="consistent", goal="stand-off", horizon="continuous", fade=False):
    """The goal of eq. (8) for a person turning at ``omega_t``, on casadi symbols.

    ``x``: the policy's inputs by name; ``straight``: :func:`predicted_goal`'s
    dict, returned unchanged where ``omega_t == 0`` (exactly, not in the
    limit). Otherwise the point to predict (the person, or the stand-off
    point, fixed in their walking frame and so turning with them,
    ``turn_standoff_velocity``) moves on an arc: the horizon is the time to go
    over the arc (``turning.arc_time_to_go``) and the goal
    the point there (``turn_predict``), its desired heading (eq. 12) that of
    the person's velocity there. For a person who keeps turning at omega_t
    the goal is then at rest in F_W, as for the straight walker.

    With ``fade`` (the policy's ``prediction="fade"``) the turn is predicted
    to fade, omega_t exp(-turn_fade t): the point and the person along that
    spiral (``fade_predict``, ``turning.fade_time_to_go``), in place of the
    arc (with turn_fade = 0 the arc, by the spiral's quadrature). With ``horizon =
    "continuous"`` the horizon is the first meeting where there is one, else
    the least-lag time (``turning.arc_goal_horizon``,
    ``turning.fade_goal_horizon``), and the stand-off point and the heading's
    weights (the walking direction's and, out of reach, the line of sight's:
    :func:`continuous_heading`) are the straight goal's, so that the goal tends to
    it as omega_t -> 0.
    """
    xi1, xi2, vtx, vty = x["xi1"], x["xi2"], x["vtx_R"], x["vty_R"]
    sigma_now = straight["sigma_now"]
    continuous = horizon == "continuous"
    if continuous:  # the straight goal's (blended) stand-off point: continuous as omega_t -> 0
        s1, s2 = straight["s1"], straight["s2"]
    elif goal == "stand-off":
        s1, s2 = G.standoff_point(xi1, xi2, sigma_now, x["d_stop"] + x["stop_margin"])
    else:
        s1, s2 = xi1, xi2
    timed = horizon in ("time-to-go", "continuous")  # else the fixed horizon tau
    # where no meeting exists within tau_max: tau_max, or (continuous) the least-lag time
    if fade:  # a turn that fades at turn_fade (1/s): the stand-off point and the person along the spiral
        rate = x["turn_fade"]
        spiral = turning.fade_goal_horizon() if continuous else turning.fade_time_to_go()
        tau = spiral(xi1, xi2, vtx, vty, omega_t, rate, s1, s2, x["v_plan"], x["tau_max"]) if timed else x["tau"]
        xs1, xs2, _, _, w1, w2 = G.fade_predict(xi1, xi2, vtx, vty, omega_t, rate, s1, s2, tau)
    else:
        u1, u2 = G.turn_standoff_velocity(xi1, xi2, vtx, vty, omega_t, s1, s2)
        arc = turning.arc_goal_horizon() if continuous else turning.arc_time_to_go()
        tau = arc(s1, s2, u1, u2, omega_t, x["v_plan"], x["tau_max"]) if timed else x["tau"]
        xs1, xs2, _, _ = G.turn_predict(s1, s2, u1, u2, omega_t, tau)
        _, _, w1, w2 = G.turn_predict(xi1, xi2, vtx, vty, omega_t, tau)  # the person's velocity there

    coordinates = G.error_coordinates if labels == "consistent" else G.error_coordinates_paper
    if continuous:  # the straight goal's weights, with the walking direction there
        e, alpha, theta_e, sigma, vt = continuous_heading(coordinates, xs1, xs2, w1, w2, x["beta"],
                                                          straight["walk"], straight["reach"], straight["turn"])
    else:
        e, alpha, theta_e, sigma, vt = walking_or_sight(coordinates, xs1, xs2, w1, w2, x["beta"], x["v_walk_min"])
    arc = dict(zip(TURNED, (tau, xs1, xs2, e, alpha, theta_e, sigma, vt)))
    straight_walker = omega_t == 0
    return {n: ca.if_else(straight_walker, value, arc[n]) if n in arc else value for n, value in straight.items()}


def continuous_heading(coordinates, xs1, xs2, w1, w2, beta, walk, reach, turn=0):
    """Eqs. (10)-(12) at the goal (xs1, xs2) in F_R of a person walking at (w1, w2),
    with the continuous horizon's desired heading: the blend (generated
    ``blended_standoff_point``) of the walking direction's heading (eq. 12), turned by
    ``turn`` (generated ``detour_standoff_point``: towards the tangent of the circle the
    robot goes round the person on; 0 on the arrival side), by the
    weight ``walk * (1 - reach)``, and of the goal's line of sight. ``walk``: the
    walking direction's weight (generated ``walking_weight``); ``reach``: the line of
    sight's where the goal is out of reach (generated ``out_of_reach_weight``).
    ``coordinates``: the generated ``error_coordinates`` (or the paper's labels).
    Returns e, alpha, theta_e, sigma, vt on casadi symbols."""
    e, _, _, _, vt = coordinates(xs1, xs2, w1, w2, beta)
    _, sight, _, sigma_walk, _ = G.error_coordinates(xs1, xs2, w1, w2, beta)  # sight: the goal's bearing
    sigma = G.blended_standoff_point(xs1, xs2, sigma_walk + turn, sight, walk * (1 - reach), 0)[2]
    # the desired heading sigma is that of a target walking at the robot along -sigma, with beta = 0
    _, alpha, theta_e, sigma, _ = coordinates(xs1, xs2, -ca.cos(sigma), -ca.sin(sigma), 0)
    return e, alpha, theta_e, sigma, vt


def walking_or_sight(coordinates, xs1, xs2, w1, w2, beta, v_walk_min):
    """Eqs. (10)-(12) at the goal (xs1, xs2) in F_R of a person walking at (w1, w2), with
    the slow-walker switch: below ``v_walk_min`` the walking direction is not reliable,
    and the desired heading is the line of sight (as for a person walking straight at
    the robot, beta = 0). ``coordinates``: the generated ``error_coordinates`` (or the
    paper's labels). Returns e, alpha, theta_e, sigma, vt on casadi symbols."""
    e, alpha, theta_e, sigma, vt = coordinates(xs1, xs2, w1, w2, beta)
    _, alpha0, theta_e0, sigma0, _ = coordinates(xs1, xs2, -xs1, -xs2, 0)
    slow = vt < v_walk_min
    return e, ca.if_else(slow, alpha0, alpha), ca.if_else(slow, theta_e0, theta_e), ca.if_else(slow, sigma0, sigma), vt


def envelope(x, v, omega, mode, omega_face, horizon=0.0):
    """The safety envelope of every interceptor, on casadi symbols.

    ``x``: the policy's inputs by name (a dict); ``v, omega``: the law's raw
    command; ``mode``: ``APPROACH`` or ``SETTLE`` (at its goal: stand and
    turn); ``omega_face``: the turn that faces the person; ``horizon``: the
    prediction horizon of the law's goal, s (0 for a law without one). In this order: the
    safety stop (latched), the speed limit near the person, the common-factor
    saturation, the track gate, and last the motion limits: no reversing
    unless ``allow_reverse`` (> 0.5), and the change of v and omega from the
    previous command (``v_prev``, ``omega_prev``) within ``a_max T`` and
    ``alpha_max T``. Returns ``v, omega, mode, lambda``.

    The stop band reaches farther behind or beside a moving person, by the generated
    ``arrival_trailing`` and ``arrival_widening`` (where eq. 14 keeps pace with its goal, behind them or
    alongside, and the brake limit's, see ``derivations/arrival.py``), so that a
    robot trailing them arrives; and the
    speed limit near the person includes the generated ``stopping_speed``, from
    which braking at ``a_max`` still stops outside d_stop, planned on the clearance
    less the generated ``braking_margin``: ``stop_margin``, and where the deceleration
    limit binds within one sample (a_max T < v_max) at least 3 ``sigma_r``, the
    estimate's error of the distance along the line of sight to a Gaussian one-sided
    quantile of 0.99865; the stop band is as deep. There the person's speed towards
    the robot is planned as the estimate's plus 2.2 ``sigma_c`` (generated
    ``planned_closing``), its standard deviation along the line of sight: the measured
    errors of that speed exceed 2.2 sigma_c as rarely as a Gaussian's exceed 3. Both act on the
    generated ``unseen_clearance`` (``derivations/unseen.py``): the clearance a
    person last seen ``track_age`` s ago may have left, had they closed on the
    robot at up to ``v_person_max`` faster than estimated while unseen beyond
    ``unseen_after``; where it is used up the approach stands still (v = omega
    = 0, the common factor 0).
    """
    p = x  # the parameters among them, by name
    latched, track_age, confirmed, sigma_pos = x["stopped"], x["track_age"], x["track_confirmed"], x["sigma_pos"]
    sigma_r, sigma_c = x["sigma_r"], x["sigma_c"]
    distance, bearing, _, sigma_now, vt_now = G.error_coordinates(x["xi1"], x["xi2"], x["vtx_R"], x["vty_R"],
                                                                  p["beta"])
    if_reverse = p["allow_reverse"] > 0.5
    v = ca.if_else(if_reverse, v, ca.fmax(v, 0))
    # The safety stop: v = 0 and the switch law turns the robot to face the person.
    # The stop band is e_switch deep, so that a robot converging on the
    # stand-off point enters it, widened by stop_margin, an allowance for the
    # error of the estimated distance, and acts one sample early, so that one
    # more sample at full speed cannot bring the robot inside d_stop.
    # The track gate (see the docstring): trusted in [0, 1], 0 shuts it.
    ramp_age = _ramp(track_age, p["max_track_age"])
    ramp_sigma = _ramp(sigma_pos, p["max_sigma_pos"])
    in_view = ca.fabs(bearing) <= p["view_limit"]
    trusted = ca.if_else(ca.logic_and(confirmed > 0.5, in_view), ca.fmin(ramp_age, ramp_sigma), 0)
    # Behind a person who walks away the robot settles up to the lag of eq. (14)
    # or the brake limit's beyond the stand-off: the band reaches past it there
    # (only there: the arrival direction is the stand-off point's, see sigma_now).
    arrival_sigma = ca.if_else(vt_now < p["v_walk_min"], bearing, sigma_now)
    trailing, walk_angle = G.arrival_trailing(x["xi1"], x["xi2"], x["vtx_R"], x["vty_R"],
                                              x["xi1"] - ca.cos(arrival_sigma), x["xi2"] - ca.sin(arrival_sigma))
    widening = G.arrival_widening(trailing, walk_angle, horizon, p["k1"], p["brake"], p["stop_margin"],
                                  p["e_switch"], p["k2"], p["d_stop"], p["v_plan"])
    # The stop band is as deep as the braking plan's margin (generated braking_margin:
    # stop_margin, and with a deceleration limit that binds within one sample at least
    # 3 sigma_r, the estimated distance's standard deviation along the line of sight), so
    # that the plan, which stands where the clearance less that margin is used up, reaches it.
    margin = G.braking_margin(p["stop_margin"], sigma_r, p["a_max"], p["T"], p["v_max"])
    near = distance <= p["d_stop"] + margin + p["e_switch"] + p["v_max"] * p["T"] + widening
    # Once stopped, the stop is latched: a noisy estimate that puts the person
    # back outside the band must not creep the robot closer. It is entered only
    # on a trusted track: an estimate that is not trusted must not end the approach.
    stop = ca.logic_or(latched, ca.logic_and(trusted > 0, near))
    halt = ca.logic_or(stop, mode == SETTLE)
    mode = ca.if_else(stop, STOP, mode)
    v = ca.if_else(halt, 0, v)
    omega = ca.if_else(halt, omega_face, omega)

    # Near the person the speed limit falls with the clearance, brake (d - d_stop):
    # the robot arrives slowly enough for its estimate of the distance to keep up,
    # and (brake T < 1) never covers the remaining clearance within one sample.
    # With a deceleration limit, also no faster than braking at a_max can stand from
    # before the person, walking on towards the robot, uses up the clearance.
    # The clearance is the worst case for a person not seen for track_age: one who
    # closed on the robot at up to v_person_max faster than estimated while unseen
    # (generated unseen_clearance; d - d_stop on a fresh track).
    clearance = G.unseen_clearance(distance, p["d_stop"], track_age, p["v_person_max"], p["unseen_after"])
    approach = -(x["xi1"] * x["vtx_R"] + x["xi2"] * x["vty_R"]) / ca.fmax(distance, 1e-9)
    # (the clearance less the braking margin, the allowance for the estimate's error: braking
    # is planned on the estimated distance, which may be that much too long; and with a
    # deceleration limit, against a person closing 2.2 sigma_c faster than estimated)
    closing = G.planned_closing(approach, sigma_c, p["a_max"], p["T"], p["v_max"])
    v_stop = G.stopping_speed(ca.fmax(clearance - margin, 0), closing, p["T"], p["a_max"])
    room = ca.fmin(p["brake"] * clearance, v_stop)
    v_limit = ca.fmin(p["v_max"], ca.fmax(room, 1e-9))
    # One common factor keeps V_dot <= 0 (eq. 18 is linear in v and omega); it
    # changes the speed along the path, not the path.
    v, omega, lam = G.saturate(v, omega, v_limit, p["omega_max"])
    # With no room left (the clearance used up) the approach stands still: the
    # common factor 0 exactly, not the floor that keeps the saturation defined.
    standstill = ca.logic_and(ca.logic_not(halt), room <= 0)
    v = ca.if_else(standstill, 0, v)
    omega = ca.if_else(standstill, 0, omega)

    # The track gate: one more common factor; shut, the robot stands and turns
    # towards reacquire_bearing (a fresh track's, or the last confirmed one) to
    # re-acquire the person, a point at rest (the switch law with v_t = 0); without
    # one, the estimate's (once stopped, the final turn goes on).
    reacquire = ca.logic_and(ca.logic_not(stop), trusted <= 0)
    aim = x["reacquire_bearing"]
    omega_aim = ca.if_else(ca.fabs(aim) <= ca.pi, G.switch_law(aim, 0, 0, p["k1"]), omega_face)
    omega_turn = ca.fmin(ca.fmax(omega_aim, -p["omega_max"]), p["omega_max"])
    v = ca.if_else(stop, v, ca.if_else(reacquire, 0, trusted * v))
    omega = ca.if_else(stop, omega, ca.if_else(reacquire, omega_turn, trusted * omega))
    mode = ca.if_else(reacquire, REACQUIRE, mode)

    # The motion limits of the base: the change from the previous command
    # within one sample's acceleration (not a common factor: the path changes).
    dv, dw = p["a_max"] * p["T"], p["alpha_max"] * p["T"]
    v = ca.fmin(ca.fmax(v, x["v_prev"] - dv), x["v_prev"] + dv)
    omega = ca.fmin(ca.fmax(omega, x["omega_prev"] - dw), x["omega_prev"] + dw)

    return v, omega, mode, lam


def _ramp(x, limit):
    """1 up to limit / 2, falling linearly to 0 at limit (and beyond)."""
    return ca.fmin(ca.fmax(2 - 2 * x / limit, 0), 1)
