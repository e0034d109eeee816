"""The arrival onto the point (``ControllerConfig.sight_radius``): near the stand-off point
the desired heading is its line of sight, so that the robot drives onto it rather than
turning on the spot, and the final turn faces the person."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import examples
from interception import generated as G
from interception.control.controller import ControllerConfig, InterceptionController
from interception.people import pedestrians
from interception.people.walkers import RecordedWalker
from interception.simulation import scenarios, simulation

D = 1.1  # d_stop + stop_margin of the default configuration: where the stand-off point is


@settings(max_examples=examples(300), deadline=None)
@given(st.floats(-4, 4), st.floats(-4, 4), st.floats(0, 1), st.just(0.0) | st.floats(1e-3, 3))
def test_arrival_sight_weight_against_an_independent_computation(x1, x2, w_reach, radius):
    """The generated weight: the out-of-reach weight, or 1 within sight_radius of the point,
    0 beyond twice that, linear between, whichever is larger; the out-of-reach weight alone
    for sight_radius = 0 (radii from 1 mm: the divisor's floor is 1e-12 m)."""
    near = np.clip(2 - np.hypot(x1, x2) / radius, 0, 1) if radius > 0 else 0.0
    assert float(G.arrival_sight_weight(x1, x2, w_reach, radius)) == pytest.approx(max(w_reach, near), abs=1e-12)


def _command(sight_radius, xi, velocity):
    controller = InterceptionController(ControllerConfig(sight_radius=sight_radius))
    return controller(*xi, *velocity)


@pytest.mark.parametrize("lateral", [0.0, 0.3, -0.25])
def test_within_the_radius_the_heading_is_the_line_of_sight_of_the_goal(lateral):
    """A person walking at the robot at 1.2 m/s, their stand-off point 0.4-0.5 m away and in
    reach (crossing the line of sight at 0.72 m/s at most, v_plan 0.8 m/s): with sight_radius 0.7 m the desired heading sigma is the goal's bearing alpha (the
    goal at e (cos alpha, sin alpha) in F_R); with 0 it is eq. (12)'s, facing the person
    (the walking direction reversed, beta = 0). The goal itself is the same."""
    xi, velocity = (1.5, lateral), (-1.2, 0.0)
    on, off = _command(0.7, xi, velocity), _command(0.0, xi, velocity)
    assert np.hypot(xi[0] - D, xi[1]) < 0.7
    assert (on.e, on.alpha, on.horizon) == pytest.approx((off.e, off.alpha, off.horizon), abs=1e-12)
    assert np.angle(np.exp(1j * (on.sigma - on.alpha))) == pytest.approx(0.0, abs=1e-9)
    assert np.angle(np.exp(1j * (off.sigma - np.arctan2(-velocity[1], -velocity[0])))) == pytest.approx(0.0, abs=1e-9)


def test_beyond_twice_the_radius_the_heading_is_unchanged():
    """The stand-off point 3.9 m away, beyond 2 sight_radius (1.1 m): every output as with
    sight_radius 0, bit for bit."""
    xi, velocity = (5.0, 0.4), (-1.2, 0.1)
    on, off = _command(0.55, xi, velocity), _command(0.0, xi, velocity)
    assert (on.v, on.omega, on.sigma, on.e, on.alpha) == (off.v, off.omega, off.sigma, off.e, off.alpha)


def test_sight_radius_is_checked():
    for bad in (-0.1, float("nan"), 11.0):
        with pytest.raises(ValueError, match="sight_radius"):
            ControllerConfig(sight_radius=bad)


def _late_turn(turn_deg=15.0, t_turn=3.0, speed=1.2, duration=12.0):
    """A person walking straight at ``speed`` who turns by ``turn_deg`` over 0.8 s from
    ``t_turn``, annotated every 0.4 s as the recordings are."""
    dt = 0.01
    t = np.arange(0.0, duration + dt / 2, dt)
    heading = -np.pi / 2 + np.deg2rad(turn_deg) * np.clip((t - t_turn) / 0.8, 0, 1)
    xy = np.vstack([[0.0, 10.0], [0.0, 10.0] + np.cumsum(speed * dt * np.c_[np.cos(heading), np.sin(heading)],
                                                           axis=0)[:-1]])
    every = slice(None, None, int(round(0.4 / dt)))
    return RecordedWalker(t[every], xy[every], label="late turn")


def test_a_late_turn_is_met_closer_to_the_approach_angle():
    """A person who turns by 15 deg 3 s in, when the robot has lined up on their path 3-4 m
    ahead (the robot's start by the recordings' rule, perfect sensing): with the heading of
    eq. (12) up to the arrival the robot turns on the spot and arrives 12.5 deg off, with
    sight_radius 0.55 m it drives onto the point and arrives 5.4 deg off and sooner
    (measured). Either way the closest true distance while it moves towards the person is
    at least d_stop, and the final turn faces the person."""
    walker = _late_turn()
    s = scenarios.get("recorded").replace(walker=walker, robot_start=pedestrians.robot_start(walker),
                                         duration=walker.duration, seed=0)
    runs = {}
    for radius in (0.0, 0.55):
        ep = simulation.simulate(s, s.controller.replace(sight_radius=radius), sensing=s.sensing(perfect=True))
        runs[radius] = ep.metrics
        assert ep.metrics["min_distance_robot_moving_m"] >= s.controller.d_stop
        assert ep.metrics["facing"]
    before, after = (abs(runs[r]["approach_angle_error_deg"]) for r in (0.0, 0.55))
    assert before > 10.0
    assert after < 0.6 * before
    assert runs[0.55]["arrival_time_s"] <= runs[0.0]["arrival_time_s"]


@pytest.mark.parametrize("name", ["eth_hotel", "ucy_zara01"])
def test_the_arrival_onto_the_point_keeps_the_safety_figures_on_recorded_people(name):
    """Camera + EKF, sight_radius 0.55 m, a tenth of each recording's people with a track of
    12 s or more (seed = person id): the closest true distance while the robot moves towards
    the person is at least d_stop, and the robot never drives on a track the camera does not see."""
    from interception.comparison import experiments

    tasks = []
    for p in pedestrians.people(name, 12.0)[::10]:
        s = scenarios.recorded(name, p, seed=p, min_duration=12.0)
        tasks.append((s, s.controller.replace(sight_radius=0.55), False))
    results = experiments.run_tasks(tasks, processes=1, progress=False)
    moving = [r["min_distance_robot_moving_m"] for r in results if r["min_distance_robot_moving_m"] is not None]
    assert moving and min(moving) >= 1.0
    assert max(r["blind_driving_s"] for r in results) == 0.0


@pytest.mark.parametrize("radius", [0.55, 2.0])
def test_the_stop_and_the_speed_limit_hold_with_the_arrival_onto_the_point(radius):
    """The premises of the safety proof on the shipped policy with sight_radius > 0, over
    random estimates near and around the stop band (the claim safety-policy-rule's sampling,
    inputs by name): v = 0 where the estimated distance is at most the stop threshold or the
    stop is latched, and |v| <= min(v_max, brake (d - d_stop)) elsewhere."""
    from interception.control import policy as P

    cfg = ControllerConfig(sight_radius=radius)
    fn = P.policy(prediction=cfg.policy_prediction, horizon=cfg.horizon_mode)
    rng = np.random.default_rng(7)
    n = 4000
    D = cfg.d_stop + cfg.stop_margin + cfg.e_switch + cfg.v_max * cfg.T
    dist = np.abs(np.concatenate([rng.uniform(0.0, 3 * D, n // 2), D + rng.normal(0, 0.01, n - n // 2)]))
    bearing, heading = rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n)
    speed = rng.uniform(0, 2.0, n)
    latched = (rng.random(n) < 0.2).astype(float)
    args = {"xi1": dist * np.cos(bearing), "xi2": dist * np.sin(bearing), "vtx_R": speed * np.cos(heading),
            "vty_R": speed * np.sin(heading), "v_prev": np.zeros(n), "omega_prev": np.zeros(n), "stopped": latched}
    args = {k: v.reshape(1, -1) for k, v in args.items()}
    args.update({name: value for name, value in zip(P.PARAMETERS, InterceptionController(cfg).parameters)})
    args.update(track_age=0.0, track_confirmed=1.0, sigma_pos=0.05, sigma_r=0.05, sigma_c=0.1, reacquire_bearing=10.0,
                omega_t=0.0)
    v = np.asarray(fn.map(n)(**args)["v"]).ravel()
    limit = np.minimum(cfg.v_max, np.maximum(cfg.brake * (dist - cfg.d_stop), 1e-9))
    assert not np.any(((dist <= D) | (latched > 0)) & (v != 0))
    assert not np.any(np.abs(v) > limit * (1 + 1e-12))
    assert np.sum(np.abs(v) > 0) > n / 4  # the robot does move elsewhere
