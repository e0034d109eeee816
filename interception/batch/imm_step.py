"""The tracked IMM's step as casadi graphs, for the batch engine.

``imm.TrackedIMM`` (the sensing models ``"imm"`` and
``"ct"``) over one control step, written as a pure function of the episode's
state, as :mod:`~interception.batch.episode_step` writes ``TargetEKF``'s. Every
formula of the person's motion is a generated function of the turning walker
(``turn_*``, through ``turning.predict_function`` and
``turning.innovation_function``); this module composes
them with the EKF's algebra on the 5-state, operation for operation as
filterpy 2.0's ``ExtendedKalmanFilter`` (Joseph form, P symmetrised after each
step, as ``imm._ModelFilter``), and with filterpy's ``IMMEstimator``:

* the transition matrix of the step, p_stay = exp(-T / sojourn)
  (``imm.IMMConfig.transition``);
* the mixing probabilities omega_ij = M_ij mu_i / cbar_j, cbar = mu M, and
  the mixed state of each model x_0j = sum_i omega_ij x_i, P_0j = sum_i
  omega_ij ((x_i - x_0j)(x_i - x_0j)' + P_i), summed in the models' order;
* the predicted mode probabilities cbar kept when no detection is accepted
  (``TurningIMM.predict``);
* the gate and clutter test on the model that explains the detection best
  (the smallest NIS, the first on a tie: ``TurningIMM.gate_innovation``);
* each model's likelihood N(y; 0, S) as filterpy computes it (the logarithm
  of scipy's density, exp of it, floored at the smallest normal double where
  it underflows to 0), mu = cbar L / sum(cbar L);
* the combined estimate sum_j mu_j x_j with its covariance, as filterpy's
  ``_compute_state_estimate`` (also right after the initialisation, where it
  is mu_0 x + mu_1 x, not exactly x).

The turning walker's EKF alone (``"ct"``, ``TurningIMM`` with the models
``("ct",)``) is the same graph with the parameter ``turn_only`` = 1: the
turning model's state is taken unmixed, the gate is its own and its
probability stays 1, so one compiled Function serves both.

The IMM of three models (``"imm3"``: cv, ct and the steady turn st, the
coordinated turn with its own noises ``q_st``, ``q_turn_st``) is the same
algebra over three blocks: the number of models is that of the state's
``imm_mu`` (``IMM3_STATE``, ``FILTER_STATE3``), and the transition matrix
shares each model's leaving probability equally among the others.

The model states are the last fields of the episode's state (``IMM_STATE``:
``imm_x``, ``imm_P``, ``imm_mu``; models in the order cv, ct[, st]); the episode's
``x`` and ``P`` hold the combined estimate's first four states. The IMM's
parameters (``imm.IMMConfig``) are the last of
``PARAMETERS`` (``IMM_PARAMETERS``).
"""

import functools
import sys

import casadi as ca

from interception import generated as G
from interception.batch import episode_step as es
from interception.estimation import ekf_step, turning

#: The models, in the order of their blocks in the state; with three, the steady turn last.
MODELS = ("cv", "ct")
MODELS3 = ("cv", "ct", "st")


def fields(models=MODELS):
    """The IMM's fields of the episode's state: each model's x (5), P (5 x 5, column-major), mu."""
    return (("imm_x", 5 * len(models)), ("imm_P", 25 * len(models)), ("imm_mu", len(models)))


FIELDS, FIELDS3 = fields(MODELS), fields(MODELS3)
#: The IMM's parameters (``IMMConfig``'s), and ``turn_only``: 1 for the turning walker's EKF alone.
PARAMETERS = ("q_cv", "q_ct", "q_turn", "sojourn_cv", "sojourn_ct", "mu_ct", "sigma_turn0", "turn_only")
#: The steady turn's parameters (``IMMConfig``'s), used by the IMM of three models only.
STEADY_PARAMETERS = ("q_st", "q_turn_st", "sojourn_st", "mu_st")
#: filterpy's floor of a likelihood that underflows (``sys.float_info.min``).
LIKELIHOOD_FLOOR = sys.float_info.min
_LOG_2PI = 1.8378770664093453  # log(2 pi), as scipy's multivariate_normal takes it


def _symmetric(M):
    return (M + M.T) / 2


@functools.cache
def covariance_predict_function(model):
    """filterpy's ``predict()`` of one model on the 5-state with the generated
    step: (x, P, v, omega, T, q, q_omega) -> (x_next, P_next), P_next = F P F' + Q, symmetrised."""
    x, P = ca.SX.sym("x", 5), ca.SX.sym("P", 5, 5)
    v, omega, T, q, q_omega = (ca.SX.sym(n) for n in ("v", "omega", "T", "q", "q_omega"))
    x_next, F, Q = turning.predict_function(model)(x, v, omega, T, q, q_omega)
    P_next = _symmetric(ca.mtimes([F, P, F.T]) + Q)
    return ekf_step._function(f"imm_covariance_predict_{model}", [x, P, v, omega, T, q, q_omega],
                              [x_next, P_next], ["x", "P", "v", "omega", "T", "q", "q_omega"],
                              ["x_next", "P_next"])


@functools.cache
def update_function(measurement="range-bearing"):
    """filterpy's ``update()`` (Joseph form) on the 5-state, symmetrised, at the prior (x, P):
    (x, P, z, noise) -> (x_post, P_post, nis, log_det_S, log_likelihood), noise as in
    ``turning.innovation_function``; ``nis`` the NIS y' S^-1 y,
    ``log_likelihood`` that of N(y; 0, S) (filterpy's ``log_likelihood``)."""
    rb = measurement == "range-bearing"
    x, P, z = ca.SX.sym("x", 5), ca.SX.sym("P", 5, 5), ca.SX.sym("z", 2)
    noise = ca.SX.sym("noise", 3) if rb else ca.SX.sym("R", 2, 2)
    h, H, R, y = turning.innovation_function(measurement)(x, z, noise)
    PHT = ca.mtimes(P, H.T)
    S = ca.mtimes(H, PHT) + R
    SI = ca.inv(S)
    K = ca.mtimes(PHT, SI)
    x_post = x + ca.mtimes(K, y)
    I_KH = ca.SX.eye(5) - ca.mtimes(K, H)
    P_post = _symmetric(ca.mtimes([I_KH, P, I_KH.T]) + ca.mtimes([K, R, K.T]))
    nis = ca.mtimes([y.T, SI, y])
    log_det_S = ca.log(S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0])
    log_likelihood = -0.5 * (2 * _LOG_2PI + log_det_S + nis)
    return ekf_step._function(f"imm_update_{measurement.replace('-', '_')}", [x, P, z, noise],
                              [x_post, P_post, nis, log_det_S, log_likelihood],
                              ["x", "P", "z", "noise" if rb else "R"],
                              ["x_post", "P_post", "nis", "log_det_S", "log_likelihood"])


# ---------------------------------------------------------------- the IMM's algebra (filterpy's)
def _weighted(xs, Ps, w):
    """sum_j w_j x_j and sum_j w_j ((x_j - x)(x_j - x)' + P_j), in the models' order
    (filterpy's ``_compute_state_estimate``, and the mixing of its ``predict``)."""
    x = xs[0] * w[0]
    for xj, wj in zip(xs[1:], w[1:]):
        x = x + xj * wj
    P = None
    for xj, Pj, wj in zip(xs, Ps, w):
        y = xj - x
        term = wj * (ca.mtimes(y, y.T) + Pj)
        P = term if P is None else P + term
    return x, P


def transition(T, p, models=MODELS):
    """The model transition matrix of a step of T seconds (row i: from ``models[i]``),
    ``IMMConfig.transition``: p_stay on the diagonal, the rest shared equally by the others."""
    n = len(models)
    stay = [ca.exp(-T / p[f"sojourn_{m}"]) for m in models]
    return [[stay[i] if i == j else (1 - stay[i]) / (n - 1) for j in range(n)] for i in range(n)]


def _models(n):
    """The models of an IMM of n blocks."""
    return {2: MODELS, 3: MODELS3}[n]


def _mixing(mu, M):
    """(cbar, omega): cbar = mu M, omega_ij = M_ij mu_i / cbar_j (filterpy's ``_compute_mixing_probabilities``)."""
    n = len(mu)
    cbar = []
    for j in range(n):
        c = mu[0] * M[0][j]
        for i in range(1, n):
            c = c + mu[i] * M[i][j]
        cbar.append(c)
    omega = [[(M[i][j] * mu[i]) / cbar[j] for j in range(n)] for i in range(n)]
    return cbar, omega


def _blocks(f):
    """Each model's (x 5 x 1, P 5 x 5) and mu (a list) from the state's IMM fields."""
    n = f["imm_mu"].numel()
    xs = [f["imm_x"][5 * j:5 * j + 5] for j in range(n)]
    Ps = [ca.reshape(f["imm_P"][25 * j:25 * j + 25], 5, 5) for j in range(n)]
    return xs, Ps, list(ca.vertsplit(f["imm_mu"]))


def _fields(xs, Ps, mu):
    return {"imm_x": ca.vertcat(*xs), "imm_P": ca.vertcat(*(ca.reshape(P, 25, 1) for P in Ps)),
            "imm_mu": ca.vertcat(*mu)}


def _combined(xs, Ps, mu, p):
    """The combined estimate (``TurningIMM.x``, ``.P``): the mixture, or the turning model's alone."""
    x, P = _weighted(xs, Ps, mu)
    return es._where(p["turn_only"], xs[1], x), es._where(p["turn_only"], Ps[1], P)


def _predict(f, applied, p):
    """``TurningIMM.predict`` over the last step with the applied command: this
    step's transition matrix, the mixing, each model's predict, mu = cbar."""
    xs, Ps, mu = _blocks(f)
    models = _models(len(mu))
    cbar, omega = _mixing(mu, transition(p["T"], p, models))
    # the steady turn is the coordinated turn with its own noises
    q = {"cv": ("cv", p["q_cv"], p["q_turn"]), "ct": ("ct", p["q_ct"], p["q_turn"])}
    if "st" in models:
        q["st"] = ("ct", p["q_st"], p["q_turn_st"])
    out_x, out_P = [], []
    for j, model in enumerate(models):
        x0, P0 = _weighted(xs, Ps, [omega[i][j] for i in range(len(models))])
        # the turning walker alone: its own state, unmixed
        x0, P0 = es._where(p["turn_only"], xs[1], x0), es._where(p["turn_only"], Ps[1], P0)
        propagation, q_model, q_turn = q[model]
        x1, P1 = covariance_predict_function(propagation)(x0, P0, applied[0], applied[1], p["T"], q_model, q_turn)
        out_x.append(x1)
        out_P.append(P1)
    mu = [es._where(p["turn_only"], float(m == "ct"), c) for m, c in zip(models, cbar)]
    return out_x, out_P, mu


def _update(xs, Ps, mu, z, noise, p, bound, measurement):
    """``TrackedIMM.update``'s gate and clutter test on the best model, and the IMM's
    update (each model's, the likelihoods, the mode probabilities): ``(accepted, xs,
    Ps, mu)`` after it (the posterior, used where ``accepted``)."""
    update = update_function(measurement)
    posts = [update(x, P, z, noise) for x, P in zip(xs, Ps)]
    # the gate's NIS: H P H' + R at each model's prior (TurningIMM.gate_innovation), the same S
    nis = [post[2] for post in posts]
    log_det = [post[3] for post in posts]
    best = es._where(p["turn_only"], ca.inf, nis[0])  # the turning walker alone has no straight model
    best_log_det = log_det[0]
    for j in range(1, len(posts)):  # the first on a tie
        better = nis[j] < best
        best, best_log_det = es._where(better, nis[j], best), es._where(better, log_det[j], best_log_det)
    accepted = ca.logic_and(best <= p["gate"], best + best_log_det <= bound)
    likelihood = []
    for post in posts:
        L = ca.exp(post[4])
        likelihood.append(es._where(L == 0, LIKELIHOOD_FLOOR, L))
    weights = [c * L for c, L in zip(mu, likelihood)]
    total = weights[0]
    for w in weights[1:]:
        total = total + w
    mu_post = [es._where(p["turn_only"], float(m == "ct"), w / total) for m, w in zip(_models(len(mu)), weights)]
    return accepted, [post[0] for post in posts], [post[1] for post in posts], mu_post


def _initial(depth, bearing, p, n=2):
    """``TurningIMM._initialise``: each of the n models at the detection's position with its
    covariance, velocity 0 +- sigma_velocity0, turn rate 0 +- sigma_turn0; mu
    (1 - mu_ct, mu_ct) (``IMMConfig.initial_mu``; with three models (1 - mu_ct - mu_st,
    mu_ct, mu_st)), normalised as filterpy's ``IMMEstimator`` does."""
    x4, P4, (c1, c2, C) = es._initial_state(depth, bearing, p)
    x = ca.vertcat(x4, 0)
    P = ca.densify(ca.diagcat(P4, p["sigma_turn0"] ** 2))
    if n == 2:
        a, b = 1 - p["mu_ct"], p["mu_ct"]
        total = a + b
        mu = [es._where(p["turn_only"], 0.0, a / total), es._where(p["turn_only"], 1.0, b / total)]
    else:
        w = [1 - p["mu_ct"] - p["mu_st"], p["mu_ct"], p["mu_st"]]
        total = w[0] + w[1] + w[2]
        mu = [wj / total for wj in w]
    return [x] * n, [P] * n, mu, (c1, c2, C)


# ---------------------------------------------------------------- TrackedIMM over one step
def predicted(f, applied, p):
    """After the predict over the last step: where the camera points, whether the
    track is fresh, whether it is lost (``episode_step._predicted``, on the IMM),
    and the predicted model states (xs, Ps, mu) the step's update starts from."""
    xs, Ps, mu = _predict(f, applied, p)
    since = es._where(f["acquired"], f["since"] + p["T"], f["since"])
    x, _ = _combined(xs, Ps, mu, p)
    bearing = G.measure_range_bearing(*ca.vertsplit(x[:4]))[1]
    lost = ca.logic_and(f["acquired"], es._lost(since, f["rejections"], f["hits"], p))
    fresh = ca.logic_and(ca.logic_and(f["acquired"], ca.logic_not(lost)), since <= p["confirm_window"])
    held = es._held(f, applied, p)
    aim = es._where(fresh, bearing, G.measure_range_bearing(0, 0, held[0], held[1])[1])
    return aim, fresh, lost, (xs, Ps, mu)


def filter_step(f, z_depth, z_bearing, detected, applied, p, measurement, prediction):
    """``TrackedIMM`` over one step (``episode_step._filter``'s bookkeeping, on the
    IMM): from the predicted model states ``prediction`` (:func:`predicted`),
    with a detection initialise (the first one, and after a loss) or gate and
    update. Returns the filter's next state, the estimate (xi1, xi2, vtx_R,
    vty_R), whether it tracks, the track (``policy.TRACK``), the
    re-acquire bearing and ``omega_t`` (``TrackedIMM.track``)."""
    acquired = f["acquired"]
    since = es._where(acquired, f["since"] + p["T"], f["since"])
    lost = ca.logic_and(acquired, es._lost(since, f["rejections"], f["hits"], p))
    old_x, old_P, old_mu = _blocks(f)
    xs, Ps, mu = prediction
    xs = [es._where(acquired, a, b) for a, b in zip(xs, old_x)]
    Ps = [es._where(acquired, a, b) for a, b in zip(Ps, old_P)]
    mu = [es._where(acquired, a, b) for a, b in zip(mu, old_mu)]
    init_x, init_P, init_mu, (c1, c2, C) = _initial(z_depth, z_bearing, p, len(mu))
    initialise = ca.logic_and(detected, ca.logic_or(ca.logic_not(acquired), lost))
    use = ca.logic_and(ca.logic_and(detected, acquired), ca.logic_not(lost))
    if measurement == "range-bearing":
        z = ca.vertcat(z_depth, z_bearing)
        noise = ca.vertcat(p["filter_sigma_depth0"], p["filter_depth_fraction"], p["filter_sigma_bearing"])
        bound = p["clutter"]
    else:  # CameraEKF._apply: the detection as a point with the covariance of the noise model
        z, noise = ca.vertcat(c1, c2), C
        bound = p["clutter"] + 2 * ca.log(ca.fmax(ca.norm_2(z), 1e-3))
    passed, post_x, post_P, post_mu = _update(xs, Ps, mu, z, noise, p, bound, measurement)
    accepted = ca.logic_and(use, passed)

    def pick(new, kept, start):
        return [es._where(initialise, s, es._where(accepted, a, b)) for s, a, b in zip(start, new, kept)]

    xs, Ps, mu = pick(post_x, xs, init_x), pick(post_P, Ps, init_P), pick(post_mu, mu, init_mu)
    x, P = _combined(xs, Ps, mu, p)
    fresh = ca.logic_or(initialise, accepted)
    rejections = es._where(fresh, 0, es._where(use, f["rejections"] + 1, f["rejections"]))
    counted = es._where(since > p["confirm_window"], 1, ca.fmin(f["hits"] + 1, p["confirm_hits"]))
    # the lock-on (the first detection) confirms the track (CameraEKF: TrackedIMM.confirm)
    hits = es._where(initialise, es._where(acquired, 1, p["confirm_hits"]), es._where(accepted, counted, f["hits"]))
    since = es._where(fresh, 0, since)
    acquired = ca.logic_or(acquired, initialise)
    tracked = ca.logic_and(acquired, ca.logic_not(es._lost(since, rejections, hits, p)))
    confirmed = ca.logic_and(tracked, ca.logic_and(hits >= p["confirm_hits"], since <= p["confirm_window"]))
    track = es.track_vector(tracked, since, confirmed, acquired, x, P)
    confirmed_xy = es._where(ca.logic_and(fresh, confirmed), x[2:4], es._held(f, applied, p))
    held = es._where(acquired, G.measure_range_bearing(0, 0, confirmed_xy[0], confirmed_xy[1])[1], es.NO_TRACK)
    recent = ca.logic_and(tracked, since <= p["confirm_window"])
    aim = es._where(recent, G.measure_range_bearing(*ca.vertsplit(x[:4]))[1], held)
    # the turn rate the policy predicts with: the turning models', weighted by their probabilities
    turn = mu[1] * xs[1][4]
    for j in range(2, len(mu)):
        turn = turn + mu[j] * xs[j][4]
    omega_t = es._where(tracked, turn, 0)
    state = {"x": x[:4], "P": ca.reshape(P[:4, :4], 16, 1), "since": since, "rejections": rejections,
             "acquired": acquired, "hits": hits, "confirmed_xy": confirmed_xy, **_fields(xs, Ps, mu)}
    return state, ca.vertcat(x[2], x[3], x[0], x[1]), tracked, track, aim, omega_t


def camera_imm(s, person, velocity, draws, frame, occluded, p, measurement):
    """``CameraEKF.estimate`` with the tracked IMM: point the camera, take the
    detection, run the filter (``episode_step._camera_ekf``'s camera, the IMM's
    filter). Returns (estimate, state, tracked, track, aim, invalid, omega_t)."""
    acquired = s["acquired"]
    aim, fresh, lost, prediction = predicted(s, s["applied"], p)
    scan_pan, scan_direction = es._scan(s["pan"], s["scan"], p)
    point_pan, point_direction = es._point(s["pan"], aim, s["scan"], p)
    point_direction = es._where(fresh, point_direction, s["scan"])
    pan = es._where(lost, scan_pan, point_pan)
    direction = es._where(lost, scan_direction, point_direction)

    depth, bearing = es._truth(s["pose"], person, velocity)
    lock_pan = es._clip(bearing, -p["pan_limit"], p["pan_limit"])
    lock_depth, lock_bearing = es._noisy(depth, bearing, draws[2], draws[3], p)
    invalid = ca.logic_not(ca.logic_and(ca.logic_and(depth >= p["min_range"], depth <= p["max_range"]),
                                        es._visible(depth, bearing, lock_pan, p)))
    in_frame, frame_depth, frame_bearing = es._frame(pan, depth, bearing, draws, p)
    detected = es._where(acquired, ca.logic_and(ca.logic_and(frame, in_frame), ca.logic_not(occluded)), 1)
    z_depth = es._where(acquired, frame_depth, lock_depth)
    z_bearing = es._where(acquired, frame_bearing, lock_bearing)
    pan = es._where(acquired, pan, lock_pan)
    direction = es._where(acquired, direction, s["scan"])

    state, estimate, tracked, track, aim, omega_t = filter_step(s, z_depth, z_bearing, detected, s["applied"], p,
                                                                measurement, prediction)
    state.update(pan=pan, scan=direction)
    return estimate, state, tracked, track, aim, es._where(acquired, 0, invalid), omega_t


# ---------------------------------------------------------------- the filter alone (the C library's)
#: The tracked IMM's own state: ``episode_step.FILTER_STATE`` (the combined estimate and the
#: track's bookkeeping), then each model's x and P and the mode probabilities (``FIELDS``).
FILTER_STATE = es.Layout(*es.FILTER_STATE.fields, *FIELDS)
#: Its parameters: ``episode_step.FILTER_PARAMETERS`` but the constant-velocity EKF's ``q``
#: (the IMM's models have their own), then ``IMMConfig``'s; ``turn_only`` is fixed by the model.
FILTER_PARAMETERS = es.Layout(*(f for f in es.FILTER_PARAMETERS.fields if f[0] != "q"),
                              *((n, 1) for n in PARAMETERS if n != "turn_only"))
#: The same of the IMM of three models: its three blocks, and the steady turn's parameters.
FILTER_STATE3 = es.Layout(*es.FILTER_STATE.fields, *FIELDS3)
FILTER_PARAMETERS3 = es.Layout(*FILTER_PARAMETERS.fields, *((n, 1) for n in STEADY_PARAMETERS))
#: The models of the person's motion this filter serves (``EstimationConfig.model``), and turn_only.
TURN_ONLY = {"imm": 0.0, "ct": 1.0, "imm3": 0.0}


def layouts(model="imm"):
    """(state, parameters) layouts of the filter of ``model`` ("imm", "ct" or "imm3")."""
    return (FILTER_STATE3, FILTER_PARAMETERS3) if model == "imm3" else (FILTER_STATE, FILTER_PARAMETERS)


@functools.cache
def filter_function(measurement="range-bearing", model="imm"):
    """The tracked IMM's step as a casadi Function, as ``episode_step.filter_function``
    is the constant-velocity EKF's: ``(filter_state, z, detected, applied, parameters)
    -> (filter_state_next, estimate, tracked, track, reacquire_bearing, omega_t)``
    with z = (depth, bearing), applied = (v, omega) over the last step and
    ``omega_t`` the turn rate the policy predicts with. ``model``: "imm", "ct"
    (the turning walker's EKF alone) or "imm3" (with the steady turn). Layouts:
    ``FILTER_STATE``, ``FILTER_PARAMETERS`` (``FILTER_STATE3``, ``FILTER_PARAMETERS3``
    for "imm3": :func:`layouts`)."""
    if model not in TURN_ONLY:
        raise ValueError(f"model must be one of {', '.join(TURN_ONLY)}, got {model!r}")
    state_layout, parameter_layout = layouts(model)
    fs, z, detected, applied = (ca.SX.sym("filter_state", state_layout.size), ca.SX.sym("z", 2),
                                ca.SX.sym("detected"), ca.SX.sym("applied", 2))
    parameters = ca.SX.sym("parameters", parameter_layout.size)
    f, p = state_layout.split(fs), parameter_layout.split(parameters)
    p["turn_only"] = TURN_ONLY[model]
    prediction = predicted(f, applied, p)[3]
    state, estimate, tracked, track, aim, omega_t = filter_step(f, z[0], z[1], detected, applied, p, measurement,
                                                                prediction)
    return ca.Function(f"filter_{model}_{measurement}".replace("-", "_"), [fs, z, detected, applied, parameters],
                       [state_layout.join(state), estimate, tracked, track, aim, omega_t],
                       ["filter_state", "z", "detected", "applied", "parameters"],
                       ["filter_state_next", "estimate", "tracked", "track", "reacquire_bearing", "omega_t"])
