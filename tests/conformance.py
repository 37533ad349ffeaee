"""Conformance checks for every implementation of a role (in the spirit of scikit-learn's ``check_estimator``).

Each ``check_*`` takes a way to build the part and asserts what every implementation owes its
callers: the interface, shapes, finite outputs, behaviour before it is ready, on NaN input, and
the same result from the same seed. ``tests/test_conformance.py`` runs them over each registry;
a new predictor, plant or planner passes them before it is flown.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.geometry import quat_to_matrix
from specfuse.core.interfaces import MotionPlanner, Plant, SignalPredictor
from specfuse.plan import FlightLimits, Goal, ThreatMap, check_trajectory
from specfuse.predict.base import NotReadyError

HORIZONS_S = np.array([0.0, 0.5, 1.0, 2.0, 3.0])


def _sea_like(n: int, dt: float, seed: int) -> np.ndarray:
    """Six channels of narrow-band, wave-like motion (n, 6) with a little noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    periods = np.array([[6.5, 4.9, 8.1]] * 6) * rng.uniform(0.9, 1.1, (6, 3))
    amps = rng.uniform(0.02, 0.4, (6, 3))
    phases = rng.uniform(0.0, 2.0 * np.pi, (6, 3))
    y = np.einsum("ck,nck->nc", amps, np.sin(2.0 * np.pi * t[:, None, None] / periods + phases))
    return y + rng.normal(0.0, 0.005, y.shape)


def check_predictor(make: Callable[[float], SignalPredictor], dt_s: float = 0.02, history_s: float = 150.0) -> None:
    """A :class:`~specfuse.core.interfaces.SignalPredictor` factory ``dt_s -> predictor`` behaves as the stack needs."""
    p = make(dt_s)
    assert isinstance(p, SignalPredictor) and p.dt_s == dt_s
    assert not p.ready
    try:
        p.forecast(HORIZONS_S)
    except NotReadyError:
        pass
    else:
        raise AssertionError("forecast before ready must raise NotReadyError")
    y = _sea_like(int(history_s / dt_s), dt_s, seed=11)
    twin = make(dt_s)
    nan6 = np.full(6, np.nan)
    for k, yk in enumerate(y):
        sample = nan6 if 3000 <= k < 3010 else yk  # a short dropout: propagate, never fail
        p.update(sample)
        twin.update(sample)
    assert p.ready, "150 s of clean wave-like input must be enough history"
    f = p.forecast(HORIZONS_S)
    assert f.mean.shape == (HORIZONS_S.size, 6) and f.std.shape == (HORIZONS_S.size, 6)
    assert np.isfinite(f.mean).all() and np.isfinite(f.std).all() and (f.std >= 0.0).all()
    assert (f.std[-1] > 0.0).all(), "a forecast 3 s ahead is never certain"
    assert np.array_equal(f.mean, twin.forecast(HORIZONS_S).mean), "the same input must give the same forecast"
    innovation = p.innovation()
    assert innovation.shape == (6,)
    assert np.all(np.isnan(innovation) | (innovation >= 0.0))
    for _ in range(20):  # a gap of NaN ticks after it is ready: still finite
        p.update(nan6)
    assert np.isfinite(p.forecast(HORIZONS_S).mean).all(), "the forecast must stay finite through a gap"
    try:
        p.forecast(np.array([-1.0]))
    except ValueError:
        pass
    else:
        raise AssertionError("a negative horizon must raise ValueError")


def check_plant(make: Callable[[], Plant], dt_s: float = 0.02) -> None:
    """A :class:`~specfuse.core.interfaces.Plant` places, hovers, climbs, reads its accelerometer and repeats itself."""
    calm = lambda t, pos: np.zeros((np.size(t), 3))  # noqa: E731
    plant = make()
    assert isinstance(plant, Plant)
    vehicle = plant.vehicle
    start, velocity, yaw = np.array([1.0, -2.0, 10.0]), np.array([0.5, 0.0, 0.0]), 0.7
    plant.reset(start, velocity, yaw)
    body = plant.body
    np.testing.assert_allclose(body.position_m, start)
    np.testing.assert_allclose(body.velocity_mps, velocity)
    nose = quat_to_matrix(body.quaternion) @ [1.0, 0.0, 0.0]
    np.testing.assert_allclose(nose, [math.cos(yaw), math.sin(yaw), 0.0], atol=1e-12)
    force = plant.specific_force_body(velocity)  # still air relative to the UAV: thrust alone
    np.testing.assert_allclose(force, [0.0, 0.0, GRAVITY_MPS2], rtol=0.02, atol=0.05)
    assert math.isfinite(plant.battery_voltage_v()) and plant.battery_voltage_v() > 0.0
    plant.reset(start, np.zeros(3), yaw)
    hover = np.full(4, vehicle.hover_thrust_n)
    for k in range(50):
        plant.step(hover, dt_s, calm, k * dt_s)
    drift = np.linalg.norm(plant.body.position_m - start)
    assert drift < 0.05, f"hover thrust must hold position for 1 s (drifted {drift:.3f} m)"
    assert quat_to_matrix(plant.body.quaternion)[2, 2] > 0.999
    twin = make()
    twin.reset(start, np.zeros(3), yaw)
    plant.reset(start, np.zeros(3), yaw)
    climb = np.full(4, 0.9 * vehicle.thrust_max_n)
    for k in range(25):
        plant.step(climb, dt_s, calm, k * dt_s)
        twin.step(climb, dt_s, calm, k * dt_s)
    assert plant.body.velocity_mps[2] > 1.0, "near-full thrust must climb"
    assert np.array_equal(plant.body.position_m, twin.body.position_m), "the same commands must give the same state"


def check_planner(make: Callable[[int], MotionPlanner], limits: FlightLimits) -> None:
    """A :class:`~specfuse.core.interfaces.MotionPlanner` ``seed -> planner`` plans a path around an obstacle that
    verifies within the vehicle's ``limits``, keeps it on the next call, and gives the same plan from the same seed."""
    threats = ThreatMap.static(spheres=[(np.array([4.0, 1.5, 4.0]), 1.0)], margin_m=0.5, floor_z_m=0.5)
    goal = Goal(lambda t: np.tile([8.0, 3.0, 4.0], (np.size(t), 1)), 0.3, 1.0, 20.0)
    start, still = np.array([0.0, 0.0, 4.0]), np.zeros(3)
    planner = make(0)
    assert isinstance(planner, MotionPlanner) and planner.replan_period_s > 0.0
    first = planner.plan(0.0, start, still, threats, goal, yaw_rad=0.0)
    assert first.status == "planned", first.reason
    traj = first.trajectory
    np.testing.assert_allclose(traj.kinematics(np.array([traj.t_start_s]))[0][0], start, atol=1e-6)
    end = traj.kinematics(np.array([traj.t_end_s]))[0][0]
    assert np.linalg.norm(end - [8.0, 3.0, 4.0]) <= 0.3 + 1e-6
    assert check_trajectory(traj, threats, limits).ok
    again = planner.replan(0.05, traj.kinematics(np.array([0.05]))[0][0], traj.kinematics(np.array([0.05]))[1][0],
                           threats, goal, yaw_rad=0.0)  # fmt: skip
    assert again.status in ("kept", "replanned")
    twin = make(0).plan(0.0, start, still, threats, goal, yaw_rad=0.0)
    assert np.array_equal(twin.trajectory.position, traj.position), "the same seed must give the same plan"
