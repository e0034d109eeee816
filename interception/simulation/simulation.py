"""The closed loop, one episode at a time: the readable reference.

Each control step of period T: the person's true state; the sensing turns it
into the robot's estimate of the relative state (eqs. 3, 5) and the state of
its track (age, confirmation, position uncertainty); the controller computes
(v, omega) from both; the robot moves by the exact solution of eq. (9) over T.

When the controller enters its safety stop (the arrival), the person stops
too: they have been intercepted and are being served. The stop is latched:
the robot keeps its place from then on. The episode runs on while the robot
finishes turning to face them, and ends when it does (or
after ``FINAL_TURN_TIMEOUT``), or at the scenario's time limit.
"""

from dataclasses import dataclass, field

import numpy as np

from interception import generated as G
from interception.simulation import metrics
from interception.simulation.camera import CameraConfig, fitted_controller
from interception.control.controller import FRESH_TRACK, ControllerConfig, InterceptionController

#: How long the robot may take to face the person after arriving, s.
FINAL_TURN_TIMEOUT = 5.0
#: The final turn is complete when the person's bearing is below this, rad.
FACING_TOLERANCE = np.deg2rad(0.1)


class PerfectSensing:
    """The true relative state (eqs. 3, 5), as if measured without error."""

    def reset(self, seed=None):
        pass

    def estimate(self, t, pose, person_position, person_velocity, command, T):
        return tuple(float(o) for o in G.relative_state(*pose, *person_position, *person_velocity))

    def track(self):
        return dict(FRESH_TRACK)

    def summary(self):
        return {"sensing": "perfect"}


@dataclass
class Episode:
    """One simulated episode: time series (one row per control step) and metrics."""

    scenario: object
    config: ControllerConfig
    t: np.ndarray
    pose: np.ndarray  #: robot (x, y, theta) in F_W
    person: np.ndarray  #: person position in F_W
    person_velocity: np.ndarray
    estimate: np.ndarray  #: (xi1, xi2, vtx_R, vty_R) given to the controller
    command: np.ndarray  #: (v, omega) applied during the step
    mode: np.ndarray  #: controller mode names
    errors: np.ndarray  #: (e, alpha, theta_e, sigma) of the controller
    V: np.ndarray  #: eq. (17) along the run
    distance: np.ndarray  #: true robot-person distance
    bearing: np.ndarray  #: true bearing of the person from the robot
    saturation: np.ndarray  #: common saturation factor lambda
    arrival_index: int | None
    sensing: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    #: the track given to the controller: (track_age s, track_confirmed 0/1, sigma_pos m, sigma_r m,
    #: sigma_c m/s) per step
    track: np.ndarray = None


def fitted_to_sensing(config, sensing):
    """``config`` narrowed to what the sensing's camera allows, as the closed loop runs it:
    :func:`interception.simulation.camera.fitted_controller` of the camera's configuration
    (``view_limit`` to what the camera can see, so that the controller keeps the person
    in view, and ``unseen_after`` to its interval between detections, so that a track
    older than that counts as late). Unchanged for a sensing without a camera. Build
    another controller from it to run it in the same loop:
    ``interceptors.controller(name, fitted_to_sensing(config, sensing))``."""
    camera_config = getattr(getattr(sensing, "config", None), "camera", None)
    if isinstance(camera_config, CameraConfig):
        return fitted_controller(config, camera_config)
    return config


def simulate(scenario, config=None, sensing=None, duration=None, controller=None):
    """Run one closed-loop episode of ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        Start pose, walker, controller settings, time limit.
    config : ControllerConfig, optional
        Overrides the scenario's controller settings.
    sensing : object, optional
        Gives the controller its estimate each step; :class:`PerfectSensing` by
        default. Interface: ``reset(seed)``, ``estimate(t, pose,
        person_position, person_velocity, command, T) -> (xi1, xi2, vtx_R,
        vty_R)``, ``summary() -> dict``, and optionally ``track() -> dict``
        (the controller's track inputs after the estimate; a fresh confirmed
        track without it).
    duration : float, optional
        Overrides the scenario's time limit, s.
    controller : object, optional
        Another controller (e.g. ``interception.interceptors.controller(name,
        fitted_to_sensing(config, sensing))``): ``reset()`` and ``__call__(xi1, xi2,
        vtx_R, vty_R) -> Command``; the ``InterceptionController`` of
        :func:`fitted_to_sensing` ``(config, sensing)`` by default.

    Returns
    -------
    Episode
    """
    config = config or scenario.controller
    sensing = sensing or PerfectSensing()
    if controller is None:
        config = fitted_to_sensing(config, sensing)
        controller = InterceptionController(config)
    sensing.reset(scenario.seed)
    controller.reset()
    T = config.T
    steps = int(round((duration or scenario.duration) / T))
    pose = np.array(scenario.robot_start, float)
    command = (0.0, 0.0)
    halted_at = None
    arrival = None
    rows = []
    for k in range(steps + 1):
        t = k * T
        if halted_at is None:
            position, velocity = scenario.walker.state(t)
        else:
            position, velocity = halted_at, np.zeros(2)
        estimate = sensing.estimate(t, tuple(pose), tuple(position), tuple(velocity), command, T)
        track = sensing.track() if hasattr(sensing, "track") else dict(FRESH_TRACK)
        cmd = controller(*estimate, **track)
        xi = G.relative_state(*pose, *position, *velocity)
        distance, bearing = (float(o) for o in G.error_coordinates(xi[0], xi[1], xi[2], xi[3], 0)[:2])
        V = float(G.lyapunov(cmd.e, cmd.alpha, cmd.theta_e, cmd.v, cmd.omega)[0])
        rows.append((t, *pose, *position, *velocity, *estimate, cmd.v, cmd.omega, cmd.mode,
                     cmd.e, cmd.alpha, cmd.theta_e, cmd.sigma, V, distance, bearing, cmd.saturation,
                     track["track_age"], float(track["track_confirmed"]), track["sigma_pos"], track["sigma_r"],
                     track["sigma_c"]))
        if arrival is None and cmd.mode == "stop":
            arrival, halted_at = k, position
        if arrival is not None and (abs(bearing) < FACING_TOLERANCE or t - arrival * T >= FINAL_TURN_TIMEOUT):
            break
        command = (cmd.v, cmd.omega)
        pose = np.array([float(o) for o in G.unicycle_step(*pose, cmd.v, cmd.omega, T)])
    return _episode(scenario, config, rows, arrival, sensing)


def _episode(scenario, config, rows, arrival, sensing):
    columns = list(zip(*rows))

    def block(i, j):
        return np.array(columns[i:j], dtype=float).T

    episode = Episode(
        scenario=scenario, config=config,
        t=np.array(columns[0]), pose=block(1, 4), person=block(4, 6), person_velocity=block(6, 8),
        estimate=block(8, 12), command=block(12, 14), mode=np.array(columns[14]),
        errors=block(15, 19), V=np.array(columns[19]), distance=np.array(columns[20]),
        bearing=np.array(columns[21]), saturation=np.array(columns[22]),
        arrival_index=arrival, sensing=sensing.summary(), track=block(23, 28),
    )
    episode.metrics = metrics.summarize(episode)
    return episode


def compare_labels(scenario, duration=None):
    """The scenario simulated with the consistent labels and with the paper's.

    Returns ``{"consistent": Episode, "paper": Episode}``: the demonstration
    of the labelling erratum (eqs. 11-13).
    """
    base = scenario.controller
    return {labels: simulate(scenario, base.replace(labels=labels), duration=duration)
            for labels in ("consistent", "paper")}
