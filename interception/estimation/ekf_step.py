"""The EKF's pieces, and one whole EKF step, as casadi Functions.

Every model formula is a generated function (``relative_step*``,
``process_noise``, ``measure_*``, ``range_bearing_*``); this module only
arranges their scalar outputs into matrices and composes them with the
extended Kalman filter's algebra, written operation for operation as
filterpy 2.0's ``ExtendedKalmanFilter.predict`` and ``update`` (Joseph form),
which is the reference the tests compare against.

State order, as in eq. (7): x = [v_tx^R, v_ty^R, xi1, xi2].
"""

import functools

import casadi as ca
import numpy as np

from interception import generated as G

PROCESS_MODELS = ("derived", "paper")
MEASUREMENT_MODELS = ("range-bearing", "cartesian")

_STEP = {"derived": ("relative_step", "relative_step_jacobian"),
         "paper": ("relative_step_paper", "relative_step_jacobian_paper")}
_MEASURE = {"range-bearing": ("measure_range_bearing", "measure_range_bearing_jacobian"),
            "cartesian": ("measure_position", "measure_position_jacobian")}


def _rows(entries, rows, cols):
    """A rows x cols SX matrix from row-major scalar outputs."""
    return ca.reshape(ca.vertcat(*entries), cols, rows).T


def _symmetric(M):
    return (M + M.T) / 2


def _function(name, inputs, outputs, input_names, output_names):
    """A casadi Function with dense outputs (so that buffers and numpy see every entry)."""
    return ca.Function(name, inputs, [ca.densify(o) for o in outputs], input_names, output_names)


@functools.cache
def predict_function(process="derived"):
    """(x, v, omega, T, q) -> (x_next, F, Q): the state after T, its Jacobian, the process noise."""
    step, jacobian = (G.load(n) for n in _STEP[process])
    x = ca.SX.sym("x", 4)
    v, omega, T, q = (ca.SX.sym(n) for n in ("v", "omega", "T", "q"))
    args = [*ca.vertsplit(x), v, omega, T]
    x_next = ca.vertcat(*step(*args))
    F = _rows(jacobian(*args), 4, 4)
    Q = _rows(G.process_noise(T, q), 4, 4)
    return _function(f"ekf_predict_{process}", [x, v, omega, T, q], [x_next, F, Q],
                       ["x", "v", "omega", "T", "q"], ["x_next", "F", "Q"])


@functools.cache
def measure_function(measurement="range-bearing"):
    """The predicted measurement h, its Jacobian H and the noise covariance R at the state x.

    range-bearing: (x, noise) -> (h, H, R), noise = (sigma_d0, c_d, sigma_b); R is
    the camera's noise model at the predicted depth. cartesian: (x, R) -> (h, H, R),
    R given (for example the camera's noise converted to (xi1, xi2)).
    """
    h_fn, H_fn = (G.load(n) for n in _MEASURE[measurement])
    x = ca.SX.sym("x", 4)
    h = ca.vertcat(*h_fn(*ca.vertsplit(x)))
    H = _rows(H_fn(*ca.vertsplit(x)), 2, 4)
    if measurement == "range-bearing":
        noise = ca.SX.sym("noise", 3)
        R = ca.diag(ca.vertcat(*G.range_bearing_variance(h[0], *ca.vertsplit(noise))))
        return _function("ekf_measure_range_bearing", [x, noise], [h, H, R], ["x", "noise"], ["h", "H", "R"])
    R_in = ca.SX.sym("R", 2, 2)
    return _function("ekf_measure_cartesian", [x, R_in], [h, H, R_in], ["x", "R_in"], ["h", "H", "R"])


@functools.cache
def residual_function(measurement="range-bearing"):
    """(z, h) -> z - h, with the bearing difference wrapped for range-bearing."""
    z, h = ca.SX.sym("z", 2), ca.SX.sym("h", 2)
    if measurement == "range-bearing":
        y = ca.vertcat(*G.range_bearing_residual(z[0], z[1], h[0], h[1]))
    else:
        y = z - h
    return _function(f"ekf_residual_{measurement.replace('-', '_')}", [z, h], [y], ["z", "h"], ["y"])


@functools.cache
def innovation_function(measurement="range-bearing"):
    """(x, z, noise or R) -> (h, H, R, y): measure_function and residual_function in one call."""
    x, z = ca.SX.sym("x", 4), ca.SX.sym("z", 2)
    noise = ca.SX.sym("noise", 3) if measurement == "range-bearing" else ca.SX.sym("R_in", 2, 2)
    h, H, R = measure_function(measurement)(x, noise)
    y = residual_function(measurement)(z, h)
    return _function(f"ekf_innovation_{measurement.replace('-', '_')}", [x, z, noise], [h, H, R, y],
                       ["x", "z", "noise" if measurement == "range-bearing" else "R_in"],
                       ["h", "H", "R", "y"])


@functools.cache
def covariance_predict_function(process="derived"):
    """filterpy's ``predict()`` with the state propagated through the model:
    (x, P, v, omega, T, q) -> (x_next, P_next), P_next = F P F' + Q, symmetrised."""
    x, P = ca.SX.sym("x", 4), ca.SX.sym("P", 4, 4)
    v, omega, T, q = (ca.SX.sym(n) for n in ("v", "omega", "T", "q"))
    x_prior, F, Q = predict_function(process)(x, v, omega, T, q)
    P_prior = _symmetric(ca.mtimes([F, P, F.T]) + Q)
    return _function(f"ekf_covariance_predict_{process}", [x, P, v, omega, T, q], [x_prior, P_prior],
                     ["x", "P", "v", "omega", "T", "q"], ["x_next", "P_next"])


@functools.cache
def coast_function(process="derived"):
    """:func:`covariance_predict_function` and, in the same call, a point at rest
    in F_W seen from the robot over the step (the generated ``relative_step`` of
    zero velocity; the last confirmed position that TargetEKF.predict moves):
    (x, P, v, omega, T, q, held) -> (x_next, P_next, held_next)."""
    x, P, held = ca.SX.sym("x", 4), ca.SX.sym("P", 4, 4), ca.SX.sym("held", 2)
    v, omega, T, q = (ca.SX.sym(n) for n in ("v", "omega", "T", "q"))
    x_prior, P_prior = covariance_predict_function(process)(x, P, v, omega, T, q)
    held_next = ca.vertcat(*G.relative_step(0, 0, held[0], held[1], v, omega, T)[2:])
    return _function(f"ekf_coast_{process}", [x, P, v, omega, T, q, held], [x_prior, P_prior, held_next],
                     ["x", "P", "v", "omega", "T", "q", "held"], ["x_next", "P_next", "held_next"])


@functools.cache
def track_function():
    """What the controller's track inputs need of a filter, in one call:
    (x, P, held) -> (bearing, held_bearing, sigma_pos, sigma_r, sigma_c): the estimate's bearing
    and that of the point ``held`` (the generated ``measure_range_bearing``),
    the position's deviation along its worst direction (``position_deviation``), and
    the deviations of the distance and of the closing speed along the line of sight
    (:func:`line_of_sight_deviation`)."""
    x, P, held = ca.SX.sym("x", 4), ca.SX.sym("P", 4, 4), ca.SX.sym("held", 2)
    bearing = G.measure_range_bearing(*ca.vertsplit(x))[1]
    held_bearing = G.measure_range_bearing(0, 0, held[0], held[1])[1]
    sigma_pos = G.position_deviation(P[2, 2], P[2, 3], P[3, 3])
    sigma_r, sigma_c = line_of_sight_deviation(x, P)
    return _function("ekf_track", [x, P, held], [bearing, held_bearing, sigma_pos, sigma_r, sigma_c],
                     ["x", "P", "held"], ["bearing", "held_bearing", "sigma_pos", "sigma_r", "sigma_c"])


def line_of_sight_deviation(x, P):
    """(sigma_r, sigma_c) of a state x = [vtx_R, vty_R, xi1, xi2] and its covariance P (4 x 4,
    casadi or numpy): the generated ``line_of_sight_deviation``, the standard deviations of
    the estimated distance and of the estimated closing speed along the line of sight."""
    return G.line_of_sight_deviation(x[2], x[3], x[0], x[1], P[0, 0], P[0, 1], P[1, 1], P[0, 2], P[0, 3],
                                     P[1, 2], P[1, 3], P[2, 2], P[2, 3], P[3, 3])


def _leading_minors_positive(M):
    """Sylvester's criterion: M (symmetric) is positive definite iff its leading principal minors are > 0."""
    n = M.shape[0]
    out = M[0, 0] > 0
    for k in range(2, n + 1):
        out = ca.logic_and(out, ca.det(M[:k, :k]) > 0)
    return out


@functools.cache
def update_function(measurement="range-bearing"):
    """filterpy's ``update()`` (Joseph form), symmetrised, at the prior (x, P):
    (x, P, z, noise) -> (x_post, P_post, nis, log_det_S, definite), noise as in
    :func:`measure_function`; ``nis`` the normalised innovation squared y' S^-1 y,
    ``log_det_S`` the logarithm of det S (the clutter test), ``definite`` 1 when
    P_post is positive definite (its leading principal minors are > 0)."""
    x, P, z = ca.SX.sym("x", 4), ca.SX.sym("P", 4, 4), ca.SX.sym("z", 2)
    noise_name = "noise" if measurement == "range-bearing" else "R"
    noise = ca.SX.sym(noise_name, 3) if measurement == "range-bearing" else ca.SX.sym(noise_name, 2, 2)
    h, H, R = measure_function(measurement)(x, noise)
    PHT = ca.mtimes(P, H.T)
    S = ca.mtimes(H, PHT) + R
    SI = ca.inv(S)
    K = ca.mtimes(PHT, SI)
    y = residual_function(measurement)(z, h)
    x_post = x + ca.mtimes(K, y)
    I_KH = ca.SX.eye(4) - ca.mtimes(K, H)
    P_post = _symmetric(ca.mtimes([I_KH, P, I_KH.T]) + ca.mtimes([K, R, K.T]))
    nis = ca.mtimes([y.T, SI, y])
    log_det_S = ca.log(S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0])
    return _function(f"ekf_update_{measurement.replace('-', '_')}", [x, P, z, noise],
                     [x_post, P_post, nis, log_det_S, _leading_minors_positive(P_post)],
                     ["x", "P", "z", noise_name], ["x_post", "P_post", "nis", "log_det_S", "definite"])


#: The state a fused step reads and writes, one flat vector: x (4), P (16, column-major), and
#: ``held`` (2), the last confirmed position in F_R (TrackMemory.confirmed_position).
FUSED_STATE = 22
#: What a fused step reports beside the state: the track's ``bearing``, ``held_bearing``,
#: ``sigma_pos``, ``sigma_r`` and ``sigma_c`` at the new state (:func:`track_function`); then, of an update, ``nis``,
#: ``log_det_S``, ``accepted`` (1: the detection passes the gate and the clutter test) and
#: ``definite`` (1: the posterior P is positive definite).
FUSED_INFO = ("bearing", "held_bearing", "sigma_pos", "sigma_r", "sigma_c", "nis", "log_det_S", "accepted",
              "definite")


def _split_state(s):
    return s[0:4], ca.reshape(s[4:20], 4, 4), s[20:22]


def _track_info(x, P, held):
    return track_function()(x, P, held)


@functools.cache
def fused_coast_function(process="derived"):
    """TargetEKF.predict as one call on the flat state (``FUSED_STATE``):
    (s, command = (v, omega, T), q) -> (s_next, info), :func:`coast_function`
    and, at the predicted state, :func:`track_function` (the first five of
    ``FUSED_INFO``)."""
    s, command, q = ca.SX.sym("s", FUSED_STATE), ca.SX.sym("command", 3), ca.SX.sym("q")
    x, P, held = _split_state(s)
    x_next, P_next, held_next = coast_function(process)(x, P, *ca.vertsplit(command), q, held)
    s_next = ca.vertcat(x_next, ca.vec(P_next), held_next)
    info = ca.vertcat(*_track_info(x_next, P_next, held_next))
    return _function(f"ekf_fused_coast_{process}", [s, command, q], [s_next, info], ["s", "command", "q"],
                     ["s_next", "info"])


@functools.cache
def fused_step_function(process="derived", measurement="range-bearing", predict=True):
    """TargetEKF.predict (``predict``; else none) and the gated update of a live
    track as one call on the flat state (``FUSED_STATE``):
    (s, command = (v, omega, T), q, z, noise or R, gate, bound, confirm) -> (s_next, info).

    The update is :func:`update_function` at the predicted state; it is applied
    when the detection passes the gate and the clutter test, TargetEKF.update's
    ``not (nis > gate or nis + log_det_S > bound)`` (``bound``: the clutter test's
    bound for this z, TargetEKF._clutter_bound), and P stays positive definite;
    else s_next is the predicted state. With the update applied and ``confirm``
    1 (the track is confirmed by it), ``held`` becomes the posterior position
    (TrackMemory._keep_confirmed). ``info``: ``FUSED_INFO`` at s_next.
    """
    s, command, q, z = ca.SX.sym("s", FUSED_STATE), ca.SX.sym("command", 3), ca.SX.sym("q"), ca.SX.sym("z", 2)
    noise_name = "noise" if measurement == "range-bearing" else "R"
    noise = ca.SX.sym(noise_name, 3) if measurement == "range-bearing" else ca.SX.sym(noise_name, 2, 2)
    gate, bound, confirm = ca.SX.sym("gate"), ca.SX.sym("bound"), ca.SX.sym("confirm")
    x, P, held = _split_state(s)
    if predict:
        x, P, held = coast_function(process)(x, P, *ca.vertsplit(command), q, held)
    x_post, P_post, nis, log_det_S, definite = update_function(measurement)(x, P, z, noise)
    accepted = ca.logic_not(ca.logic_or(nis > gate, nis + log_det_S > bound))
    applied = ca.logic_and(accepted, definite)
    x_next = ca.if_else(applied, x_post, x)
    P_next = ca.if_else(applied, P_post, P)
    held_next = ca.if_else(ca.logic_and(applied, confirm), x_post[2:4], held)
    s_next = ca.vertcat(x_next, ca.vec(P_next), held_next)
    info = ca.vertcat(*_track_info(x_next, P_next, held_next), nis, log_det_S, accepted, definite)
    name = f"ekf_fused_{'step' if predict else 'update'}_{process}_{measurement.replace('-', '_')}"
    return _function(name, [s, command, q, z, noise, gate, bound, confirm], [s_next, info],
                     ["s", "command", "q", "z", noise_name, "gate", "bound", "confirm"], ["s_next", "info"])


@functools.cache
def step_function(process="derived", measurement="range-bearing"):
    """One EKF step, predict + gated update, as one casadi Function.

    Inputs: ``x`` (4), ``P`` (4x4), ``z`` (2), ``noise`` (3: sigma_d0, c_d,
    sigma_b) for range-bearing or ``R`` (2x2) for cartesian, ``detected``
    (1: a measurement is given, 0: predict only), ``v``, ``omega`` (the
    command during the step), ``T``, ``q``, ``gate`` (the NIS threshold),
    ``clutter`` (the bound of the clutter test ``NIS + ln det S <= clutter``,
    :func:`~interception.estimation.ekf.clutter_bound`, per m rad; for cartesian
    measurements it is raised by 2 ln |z|, the density per m^2 being lower by
    the depth; inf: no test).
    Outputs: ``x_next``, ``P_next``, ``nis`` (of the innovation, also when it
    is rejected; 0 without a measurement), ``accepted`` (1 or 0).

    x and P come first in and out, so that ``mapaccum`` runs whole episodes.
    The predict is :func:`covariance_predict_function`, the update :func:`update_function`.
    """
    x, P, z = ca.SX.sym("x", 4), ca.SX.sym("P", 4, 4), ca.SX.sym("z", 2)
    noise_name = "noise" if measurement == "range-bearing" else "R"
    noise = ca.SX.sym(noise_name, 3) if measurement == "range-bearing" else ca.SX.sym(noise_name, 2, 2)
    detected, v, omega, T, q, gate, clutter = (ca.SX.sym(n) for n in ("detected", "v", "omega", "T", "q", "gate",
                                                                      "clutter"))
    x_prior, P_prior = covariance_predict_function(process)(x, P, v, omega, T, q)
    x_post, P_post, nis, log_det_S, _ = update_function(measurement)(x_prior, P_prior, z, noise)

    # The chi-square gate on the normalised innovation squared, and the clutter test.
    bound = clutter + 2 * ca.log(ca.fmax(ca.norm_2(z), 1e-3)) if measurement == "cartesian" else clutter
    likely = nis + log_det_S <= bound
    accepted = ca.logic_and(detected != 0, ca.logic_and(nis <= gate, likely))
    x_next = ca.if_else(accepted, x_post, x_prior)
    P_next = ca.if_else(accepted, P_post, P_prior)
    nis = ca.if_else(detected != 0, nis, 0)
    return _function(
        f"ekf_step_{process}_{measurement.replace('-', '_')}",
        [x, P, z, noise, detected, v, omega, T, q, gate, clutter], [x_next, P_next, nis, accepted],
        ["x", "P", "z", noise_name, "detected", "v", "omega", "T", "q", "gate", "clutter"],
        ["x_next", "P_next", "nis", "accepted"],
    )


class NumpyFunction:
    """A casadi Function called with numpy arrays through preallocated buffers.

    Plain calls convert every argument and result between numpy and casadi
    (about 40 us for the functions here); writing into and reading from
    buffers that casadi evaluates in place takes about 2 us. Matrices are kept
    in column-major (Fortran) order, casadi's own.
    """

    def __init__(self, function):
        self.function = function
        self._buffer, self._evaluate = function.buffer()
        self._args = [np.zeros(function.nnz_in(i)) for i in range(function.n_in())]
        self._res = [np.zeros(function.size_out(i), order="F") for i in range(function.n_out())]
        for i, a in enumerate(self._args):
            if function.nnz_in(i) != function.numel_in(i):
                raise ValueError(f"{function.name()}: input {i} is sparse; only dense inputs are supported")
            self._buffer.set_arg(i, memoryview(a))
        for i, r in enumerate(self._res):
            if function.nnz_out(i) != function.numel_out(i):
                raise ValueError(f"{function.name()}: output {i} is sparse; only dense outputs are supported")
            self._buffer.set_res(i, memoryview(r.reshape(-1, order="F")))

    def __call__(self, *args):
        for buffer, value in zip(self._args, args, strict=True):
            if buffer.size == 1:
                buffer[0] = value
            else:
                buffer[:] = np.ravel(value, order="F")
        self._evaluate()
        return tuple(r.copy() for r in self._res)
