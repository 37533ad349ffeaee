"""Tests for specfuse.control.mpc: the QP against dense solutions, bounds, fallback, warm start, closed loop.

The last two tests fly the whole stack (MPC, geometric attitude controller, quadrotor plant) with
perfect state feedback at 50 Hz.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from specfuse.core.geometry import quat_to_matrix
from specfuse.control.attitude import GeometricController
from specfuse.control.mpc import MpcConfig, TrackingMpc, double_integrator, terminal_weight
from specfuse.core.errors import InputError
from specfuse.vehicle.quadrotor import BODY_RATE, MOTOR_THRUST, QUATERNION, X40, QuadrotorDynamics

CFG = MpcConfig(q_position=(20.0, 20.0, 40.0), r_increment=(2.0, 2.0, 1.5), accel_min_mps2=(-6.0, -6.0, -4.0),
                accel_max_mps2=(6.0, 6.0, 6.0), solve_period_s=None)  # fmt: skip
"""A moderate tuning (poles near 3-4 rad/s) whose smooth test references stay inside every bound."""
N = CFG.horizon


def dense_plan(
    cfg: MpcConfig,
    x0: np.ndarray,
    u_prev: np.ndarray,
    ref: np.ndarray,
    uref: np.ndarray,
    terminal: np.ndarray | None,
) -> tuple[np.ndarray, np.ndarray]:
    """Unconstrained minimiser ``(U (N, 3), X (N + 1, 6))`` of the MPC cost by condensed weighted least squares.

    States are eliminated (``X = Phi x0 + Gamma U``); every cost term becomes a weighted residual
    and the stacked system is solved with ``numpy.linalg.lstsq``. ``terminal`` (9, 9) weights
    ``[x_N - r_N, u_{N-1} - u_ref,N-1]``; None means no terminal term.
    """
    n = ref.shape[0] - 1
    a, b = double_integrator(cfg.dt_s)
    phi = np.zeros((6 * (n + 1), 6))
    gamma = np.zeros((6 * (n + 1), 3 * n))
    phi[:6] = np.eye(6)
    for k in range(n):
        phi[6 * (k + 1) : 6 * (k + 2)] = a @ phi[6 * k : 6 * (k + 1)]
        gamma[6 * (k + 1) : 6 * (k + 2)] = a @ gamma[6 * k : 6 * (k + 1)]
        gamma[6 * (k + 1) : 6 * (k + 2), 3 * k : 3 * (k + 1)] += b
    sq = np.sqrt(np.concatenate((cfg.q_position, cfg.q_velocity)))
    sr = np.sqrt(np.asarray(cfg.r_increment))
    rows, rhs = [], []
    for k in range(1, n):  # the k = 0 state term is a constant
        rows.append(sq[:, None] * gamma[6 * k : 6 * (k + 1)])
        rhs.append(sq * (ref[k] - phi[6 * k : 6 * (k + 1)] @ x0))
    for k in range(n):
        sel = np.zeros((3, 3 * n))
        sel[:, 3 * k : 3 * (k + 1)] = np.eye(3)
        rows.append(math.sqrt(cfg.r_input) * sel)
        rhs.append(math.sqrt(cfg.r_input) * uref[k])
        inc = sel.copy()
        if k > 0:
            inc[:, 3 * (k - 1) : 3 * k] = -np.eye(3)
        rows.append(sr[:, None] * inc)
        rhs.append(sr * (u_prev if k == 0 else np.zeros(3)))
    if terminal is not None:
        chol = np.linalg.cholesky(terminal).T  # terminal = chol' chol
        sel = np.zeros((9, 3 * n))
        sel[:6] = gamma[6 * n :]
        sel[6:, 3 * (n - 1) :] = np.eye(3)
        offset = np.concatenate((ref[n] - phi[6 * n :] @ x0, uref[n - 1]))
        rows.append(chol @ sel)
        rhs.append(chol @ offset)
    u = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
    x = (phi @ x0 + gamma @ u).reshape(n + 1, 6)
    return u.reshape(n, 3), x


def smooth_reference(n: int, dt: float, amplitude: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
    """A gentle [p, v] reference (n + 1, 6) and its acceleration (n, 3)."""
    t = dt * np.arange(n + 1)
    w = np.array([0.8, 1.1, 0.6])
    ph = np.array([0.3, 1.0, 2.0])
    p = amplitude * np.sin(np.outer(t, w) + ph)
    v = amplitude * w * np.cos(np.outer(t, w) + ph)
    acc = -amplitude * w**2 * np.sin(np.outer(t[:-1], w) + ph)
    return np.hstack((p, v)), acc


def test_unconstrained_solution_equals_dense_least_squares():
    ref, acc = smooth_reference(N, CFG.dt_s)
    x0 = np.array([0.1, 0.25, 0.05, -0.1, 0.05, 0.2])
    u_prev = np.array([0.2, -0.1, 0.3])
    u_dense, x_dense = dense_plan(CFG, x0, u_prev, ref, acc, terminal_weight(CFG))
    # No constraint is active at the dense optimum, so the constrained QP must find the same point.
    du = np.diff(np.vstack((u_prev, u_dense)), axis=0)
    assert np.all(np.abs(u_dense) < 0.9 * np.asarray(CFG.accel_max_mps2))
    assert np.all(np.abs(du) < 0.9 * np.asarray(CFG.accel_step_max_mps2))
    assert np.all(np.abs(x_dense[:, 3:]) < np.asarray(CFG.speed_max_mps))
    sol = TrackingMpc(CFG).solve(x0, u_prev, ref, accel_reference=acc)
    assert sol.status == "solved"
    assert sol.accel_plan_mps2.shape == (N, 3) and sol.state_plan.shape == (N + 1, 6)
    np.testing.assert_allclose(sol.accel_mps2, u_dense[0], atol=1e-3)
    np.testing.assert_allclose(sol.accel_plan_mps2, u_dense, atol=2e-3)
    np.testing.assert_allclose(sol.state_plan, x_dense, atol=2e-3)


def test_riccati_terminal_makes_a_short_horizon_equal_an_infinite_one():
    # With the Riccati terminal weight, 8 steps (0.4 s, about one closed-loop time constant) give
    # the plan of a 300-step (15 s) problem that has no terminal weight at all (an independent stand-in
    # for the infinite horizon).
    cfg = dataclasses.replace(CFG, horizon=8)
    ref = np.zeros((9, 6))
    x0 = np.array([0.3, -0.3, 0.2, 0.0, 0.1, -0.1])
    u_prev = np.array([0.1, 0.0, -0.2])
    long_n = 300
    u_long, _ = dense_plan(cfg, x0, u_prev, np.zeros((long_n + 1, 6)), np.zeros((long_n, 3)), None)
    sol = TrackingMpc(cfg).solve(x0, u_prev, ref)
    assert sol.status == "solved"
    np.testing.assert_allclose(sol.accel_mps2, u_long[0], atol=1e-3)
    np.testing.assert_allclose(sol.accel_plan_mps2, u_long[:8], atol=2e-3)
    # A stage-weight terminal (Q on x_N only) is visibly different: the check above can fail.
    plain = TrackingMpc(dataclasses.replace(cfg, terminal_from_riccati=False)).solve(x0, u_prev, ref)
    assert np.max(np.abs(plain.accel_plan_mps2 - u_long[:8])) > 0.05


def test_hard_input_and_increment_bounds_hold_when_the_reference_demands_more():
    mpc = TrackingMpc(CFG)
    u_max, u_min = np.asarray(CFG.accel_max_mps2), np.asarray(CFG.accel_min_mps2)
    d = np.asarray(CFG.accel_step_max_mps2)
    ref = np.zeros((N + 1, 6))
    ref[:, :3] = [40.0, -40.0, 30.0]  # far away: every axis wants its bound
    x0 = np.zeros(6)
    u_prev = np.array([5.5, -5.5, 0.0])
    sol = mpc.solve(x0, u_prev, ref)
    assert sol.status == "solved"
    plan = sol.accel_plan_mps2
    np.testing.assert_allclose(sol.accel_mps2, [6.0, -6.0, 1.5], atol=1e-4)  # box on x, y; du on z
    assert np.all(plan <= u_max) and np.all(plan >= u_min)
    assert np.all(np.abs(sol.accel_mps2 - u_prev) <= d)
    steps = np.abs(np.diff(np.vstack((u_prev, plan)), axis=0))
    assert np.all(steps <= d + 2e-3)
    assert np.max(steps[:, 2]) > 0.99 * d[2]  # the increment bound is active


def test_soft_speed_bound_is_honoured_when_feasible():
    cfg = dataclasses.replace(CFG, solve_period_s=0.02, speed_max_mps=(2.0, 2.0, 1.0))
    a, b = double_integrator(0.02)
    ref = np.zeros((N + 1, 6))
    ref[:, 0] = 6.0  # unbounded, the step would peak near 8 m/s

    def top_speed(config: MpcConfig) -> tuple[float, float]:
        mpc, x, u = TrackingMpc(config), np.zeros(6), np.zeros(3)
        fastest_planned = fastest = 0.0
        for _ in range(200):
            sol = mpc.solve(x, u, ref)
            assert sol.status in ("solved", "solved_inaccurate")
            u = sol.accel_mps2
            x = a @ x + b @ u
            fastest = max(fastest, abs(x[3]))
            fastest_planned = max(fastest_planned, np.max(np.abs(sol.state_plan[1:, 3])))
        return fastest, fastest_planned

    fastest, planned = top_speed(cfg)
    assert fastest <= 2.0 + 0.01 and planned <= 2.0 + 0.01
    assert fastest > 1.98  # the bound was reached, not merely respected
    unbounded, _ = top_speed(dataclasses.replace(cfg, speed_max_mps=(50.0, 50.0, 50.0)))
    assert unbounded > 4.0


def test_soft_altitude_floor_keeps_the_plan_above_it():
    mpc = TrackingMpc(CFG)
    ref = np.zeros((N + 1, 6))  # the reference dives to z = 0
    x0 = np.array([0.0, 0.0, 1.0, 0.0, 0.0, -0.5])
    free = mpc.solve(x0, np.zeros(3), ref)
    assert free.state_plan[:, 2].min() < 0.3
    mpc.reset()
    floored = mpc.solve(x0, np.zeros(3), ref, z_min=np.full(N + 1, 0.5))
    assert floored.status == "solved"
    assert floored.state_plan[1:, 2].min() >= 0.5 - 1e-3


@pytest.mark.parametrize("z_floor", [1e3, 1e9])
def test_an_unreachable_altitude_floor_never_gives_nan(z_floor):
    mpc = TrackingMpc(CFG)
    ref = np.zeros((N + 1, 6))
    u = np.zeros(3)
    for _ in range(3):
        sol = mpc.solve(np.zeros(6), u, ref, z_min=np.full(N + 1, z_floor))
        assert sol.status in ("solved", "solved_inaccurate", "fallback")
        for arr in (sol.accel_mps2, sol.accel_plan_mps2, sol.state_plan):
            assert np.isfinite(arr).all()
        assert np.all(np.abs(sol.accel_mps2 - u) <= np.asarray(CFG.accel_step_max_mps2) + 1e-9)
        if sol.status != "fallback":  # slacked: it climbs toward the floor as hard as the increments allow
            assert sol.accel_mps2[2] > u[2]
        u = sol.accel_mps2


def test_fallback_on_solver_failure_and_bad_input_is_finite_and_within_bounds():
    ref = np.zeros((N + 1, 6))
    ref[:, 0] = 5.0
    good = TrackingMpc(CFG)
    first = good.solve(np.zeros(6), np.zeros(3), ref)
    nan_state = good.solve(np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0]), first.accel_mps2, ref)
    assert nan_state.status == "fallback" and nan_state.osqp_status == "non-finite input"
    # The previous plan shifted by one step, inside the increment bound from accel_prev.
    np.testing.assert_allclose(nan_state.accel_mps2, first.accel_plan_mps2[1], atol=1e-3)
    assert np.all(np.abs(nan_state.accel_mps2 - first.accel_mps2) <= np.asarray(CFG.accel_step_max_mps2))
    for arr in (nan_state.accel_mps2, nan_state.accel_plan_mps2, nan_state.state_plan):
        assert np.isfinite(arr).all()

    starved = TrackingMpc(dataclasses.replace(CFG, max_iter=3))
    u_prev = np.array([9.0, -9.0, 1.0])  # outside the box: clipped to it first
    sol = starved.solve(np.zeros(6), u_prev, ref)
    assert sol.status == "fallback" and "maximum iterations" in sol.osqp_status
    np.testing.assert_allclose(sol.accel_mps2, [6.0, -6.0, 1.0])
    assert np.all(sol.accel_plan_mps2 <= np.asarray(CFG.accel_max_mps2))
    assert np.all(sol.accel_plan_mps2 >= np.asarray(CFG.accel_min_mps2))
    # The predicted states follow the fallback inputs through the model.
    a, b = double_integrator(CFG.dt_s)
    np.testing.assert_allclose(sol.state_plan[1], a @ sol.state_plan[0] + b @ sol.accel_plan_mps2[0])


def test_wrong_shapes_raise():
    mpc = TrackingMpc(CFG)
    with pytest.raises(ValueError, match="reference"):
        mpc.solve(np.zeros(6), np.zeros(3), np.zeros((N, 6)))
    with pytest.raises(ValueError, match="accel_reference"):
        mpc.solve(np.zeros(6), np.zeros(3), np.zeros((N + 1, 6)), accel_reference=np.zeros((N + 1, 3)))


def test_warm_start_cuts_the_iterations_of_a_repeated_solve():
    mpc = TrackingMpc(CFG)
    ref, acc = smooth_reference(N, CFG.dt_s, amplitude=1.0)
    x0 = np.array([0.5, -0.5, 0.3, 0.0, 0.0, 0.0])
    cold = mpc.solve(x0, np.zeros(3), ref, accel_reference=acc)
    warm = mpc.solve(x0, np.zeros(3), ref, accel_reference=acc)
    assert cold.status == warm.status == "solved"
    assert warm.iterations < cold.iterations
    np.testing.assert_allclose(warm.accel_mps2, cold.accel_mps2, atol=1e-3)
    mpc.reset()
    assert mpc.solve(x0, np.zeros(3), ref, accel_reference=acc).iterations == cold.iterations


def test_warm_start_never_hands_osqp_subnormal_numbers():
    # Held still (hover, constant reference), inactive duals decay from solve to solve; once they
    # went subnormal OSQP ran ten times slower. 1200 identical solves reach that regime.
    mpc = TrackingMpc(dataclasses.replace(CFG, solve_period_s=0.02))
    t = CFG.dt_s * np.arange(N + 1)
    z = np.zeros_like(t)
    ref = np.column_stack((0.5 * np.sin(t), z, 5.0 + 0.4 * np.sin(0.9 * t), 0.5 * np.cos(t), z, 0.36 * np.cos(0.9 * t)))
    x0 = np.array([0.0, 0.0, 5.0, 0.5, 0.0, 0.36])
    for _ in range(1200):
        sol = mpc.solve(x0, np.zeros(3), ref)
    assert sol.status == "solved"
    tiny = np.finfo(float).tiny  # smallest normal double
    for values in mpc._warm_start(x0):
        magnitudes = np.abs(values)
        assert not np.any((magnitudes > 0.0) & (magnitudes < tiny))


def test_closed_loop_step_on_the_double_integrator_has_no_steady_state_error():
    cfg = dataclasses.replace(CFG, solve_period_s=0.02)
    mpc = TrackingMpc(cfg)
    a, b = double_integrator(0.02)
    ref = np.zeros((N + 1, 6))
    ref[:, :3] = [2.0, -1.0, 1.0]
    x, u = np.zeros(6), np.zeros(3)
    for _ in range(300):  # 6 s
        sol = mpc.solve(x, u, ref)
        assert sol.status == "solved"
        u = sol.accel_mps2
        x = a @ x + b @ u
    np.testing.assert_allclose(x[:3], ref[0, :3], atol=1e-3)
    np.testing.assert_allclose(x[3:], 0.0, atol=1e-3)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("dt_s", 0.0),
        ("horizon", 1),
        ("horizon", 10.5),
        ("q_position", (1.0, 1.0)),
        ("q_position", (0.0, 1.0, 1.0)),
        ("q_velocity", (-1.0, 1.0, 1.0)),
        ("r_increment", (1.0, 0.0, 1.0)),
        ("r_input", -0.1),
        ("accel_min_mps2", (1.0, -6.0, -4.0)),
        ("accel_max_mps2", (6.0, -7.0, 6.0)),
        ("accel_step_max_mps2", (1.0, 1.0, float("nan"))),
        ("speed_max_mps", (8.0, 0.0, 3.0)),
        ("slack_penalty", 0.0),
        ("eps_abs", 0.0),
        ("max_iter", 0),
        ("solve_period_s", 0.1),
    ],
)
def test_bad_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        MpcConfig(**{field: value})


# --- the whole stack on the plant -------------------------------------------------------------

PLANT = QuadrotorDynamics(X40)
PERIOD = 0.02
WIND = np.array([8.0, 0.0, 0.0])


def steady_wind(t: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return np.tile(WIND, (len(t), 1))


def calm(t: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return np.zeros((1, 3))


def fly_stack(reference, seconds: float, wind_fn, wind_mps: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Times (m,), states (m, 18) after each 50 Hz period, and the MPC statuses; perfect state feedback.

    ``reference(times) -> (len, 6)`` gives ``[p, v]``; the MPC sees it at now + k dt. The
    disturbance handed to the attitude controller is the true drag acceleration,
    ``R (specific force - thrust / m e_z)``.
    """
    cfg = dataclasses.replace(CFG, solve_period_s=PERIOD)
    mpc, ctl = TrackingMpc(cfg), GeometricController(X40.vehicle)
    x = PLANT.hover_state(reference(np.zeros(1))[0, :3])
    u = np.zeros(3)
    times, states, statuses = [], [], []
    for k in range(round(seconds / PERIOD)):
        t = k * PERIOD
        sol = mpc.solve(x[:6], u, reference(t + cfg.dt_s * np.arange(N + 1)))
        u = sol.accel_mps2
        statuses.append(sol.status)
        drag = PLANT.specific_force_body(x, wind_mps)
        drag[2] -= x[MOTOR_THRUST].sum() / X40.vehicle.mass_kg
        ext = quat_to_matrix(x[QUATERNION]) @ drag
        cmd = ctl.command(u, 0.0, x[QUATERNION], x[BODY_RATE], external_accel_mps2=ext)
        x = PLANT.step(x, cmd.motor_thrusts_n, PERIOD, wind_fn, t)
        times.append(t + PERIOD)
        states.append(x)
    return np.array(times), np.array(states), statuses


def test_stack_flies_a_2_m_step_in_8_mps_wind():
    def step(t: np.ndarray) -> np.ndarray:
        r = np.zeros((len(t), 6))
        r[:, 0] = np.where(t > 0.0, 2.0, 0.0)
        r[:, 2] = 5.0
        return r

    times, states, statuses = fly_stack(step, 4.0, steady_wind, WIND)
    assert set(statuses) <= {"solved", "solved_inaccurate"}
    assert np.linalg.norm(states[-1, :3] - [2.0, 0.0, 5.0]) < 0.03
    assert np.abs(states[:, 2] - 5.0).max() < 0.1  # altitude held through the manoeuvre
    tilt = np.degrees(np.arccos(np.clip([quat_to_matrix(q)[2, 2] for q in states[:, QUATERNION]], -1, 1)))
    assert tilt.max() < math.degrees(0.61) + 3.0


@pytest.mark.parametrize("windy", [False, True])
def test_stack_tracks_a_moving_reference(windy):
    def moving(t: np.ndarray) -> np.ndarray:
        z = np.zeros_like(t)
        return np.column_stack(
            (0.5 * np.sin(t), z, 5.0 + 0.4 * np.sin(0.9 * t), 0.5 * np.cos(t), z, 0.36 * np.cos(0.9 * t))
        )

    wind_fn, wind = (steady_wind, WIND) if windy else (calm, np.zeros(3))
    times, states, statuses = fly_stack(moving, 10.0, wind_fn, wind)
    assert set(statuses) <= {"solved", "solved_inaccurate"}
    err = np.linalg.norm(states[:, :3] - moving(times)[:, :3], axis=1)[times > 1.0]
    assert math.sqrt(np.mean(err**2)) < 0.05
