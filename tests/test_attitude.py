"""Tests for specfuse.control.attitude: gain design, levelling, hover, limits, mixer priorities, yaw.

Closed-loop tests fly the real :class:`~specfuse.vehicle.quadrotor.Quadrotor` plant with commands
held over 0.02 s (50 Hz) and perfect state feedback.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import linalg

from specfuse.core.geometry import quat_to_matrix
from specfuse.control.attitude import AttitudeGains, GeometricController
from specfuse.stack.config import StackConfig
from specfuse.stack.onboard import state_after_commands
from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.errors import InputError
from specfuse.vehicle.quadrotor import BODY_RATE, POSITION, QUATERNION, VELOCITY, X40, QuadrotorDynamics

PLANT = QuadrotorDynamics(X40)
DT = 0.02
GAINS = AttitudeGains()


def calm(t: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return np.zeros((1, 3))


def axis_angle(axis, angle: float, yaw: float = 0.0) -> np.ndarray:
    """Quaternion of a rotation by ``angle`` about ``axis`` after a heading ``yaw`` (world z)."""
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    q_tilt = np.concatenate(([math.cos(0.5 * angle)], math.sin(0.5 * angle) * axis))
    q_yaw = np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])
    w1, x1, y1, z1 = q_tilt
    w2, x2, y2, z2 = q_yaw
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def tilt_deg(q: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, quat_to_matrix(q)[2, 2])))


def yaw_of(q: np.ndarray) -> float:
    r = quat_to_matrix(q)
    return math.atan2(r[1, 0], r[0, 0])


def fly(state: np.ndarray, seconds: float, accel_des=np.zeros(3), yaw_des: float = 0.0, ctl=None):
    """States (steps + 1, 18) and commands under the controller, 50 Hz, one command throughout."""
    return fly_commands(state, np.tile(np.asarray(accel_des, float), (round(seconds / DT), 1)), yaw_des, ctl)


def fly_commands(state: np.ndarray, accel: np.ndarray, yaw_des: float = 0.0, ctl=None):
    """States (n + 1, 18) and commands under the controller for one command per period, ``accel`` (n, 3)."""
    ctl = ctl or GeometricController(X40.vehicle)
    states, cmds = [state], []
    for k, a in enumerate(accel):
        cmds.append(ctl.command(a, yaw_des, states[-1][QUATERNION], states[-1][BODY_RATE]))
        states.append(PLANT.step(states[-1], cmds[-1].motor_thrusts_n, DT, calm, k * DT))
    return np.array(states), cmds


def test_default_gains_give_fast_well_damped_axes():
    # Per-axis chain angle -> rate -> first-order moment, commands held over 0.02 s, in closed loop
    # with the default gains: discrete poles mapped back to s = log(z) / T.
    tau = X40.vehicle.motor_time_constant_s
    for axis, inertia in enumerate(X40.vehicle.inertia_kgm2):
        a_c = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0 / inertia], [0.0, 0.0, -1.0 / tau]])
        big = np.zeros((4, 4))
        big[:3, :3], big[2, 3] = a_c, 1.0 / tau
        e = linalg.expm(big * DT)
        k = np.array([GAINS.k_attitude[axis], GAINS.k_rate[axis], GAINS.k_moment[axis]])
        s = np.log(np.linalg.eigvals(e[:3, :3] - np.outer(e[:3, 3], k)).astype(complex)) / DT
        damping = -s.real / np.abs(s)
        oscillatory = np.abs(s.imag) > 1e-6
        assert np.all(s.real < 0.0)
        assert np.all(damping[oscillatory] >= 0.75)
        wn = np.abs(s[oscillatory]).max()
        assert (15.0 <= wn <= 25.0) if axis < 2 else (6.0 <= wn <= 12.0)


@pytest.mark.parametrize(("axis", "yaw"), [((1.0, 0.0, 0.0), 0.0), ((0.0, 1.0, 0.0), 0.7), ((1.0, -1.0, 0.0), -2.0)])
def test_levels_from_a_30_deg_tilt_at_rest_within_half_a_second(axis, yaw):
    start = PLANT.hover_state([0.0, 0.0, 10.0], yaw_rad=yaw)
    start[QUATERNION] = axis_angle(axis, math.radians(30.0), yaw)
    states, cmds = fly(start, 1.0, yaw_des=yaw)
    tilts = np.array([tilt_deg(q) for q in states[:, QUATERNION]])
    after = np.arange(len(states)) * DT >= 0.5
    assert tilts[after].max() < 1.0
    assert tilts.max() <= 30.0 + 1e-6  # moves toward level from the first period
    assert np.abs(states[:, BODY_RATE]).max() < 6.0
    thrusts = np.array([c.motor_thrusts_n for c in cmds])
    assert thrusts.min() >= 0.0 and thrusts.max() <= X40.vehicle.thrust_max_n
    assert abs(yaw_of(states[-1, QUATERNION]) - yaw) < 0.01


def test_hover_holds_altitude_and_position():
    start = PLANT.hover_state([1.0, -2.0, 10.0], yaw_rad=0.4)
    states, cmds = fly(start, 2.0, yaw_des=0.4)
    drift = np.abs(states[:, POSITION] - start[POSITION]).max(axis=0)
    assert drift.max() < 0.01
    assert not any(c.saturated for c in cmds)
    np.testing.assert_allclose(cmds[-1].collective_n, X40.vehicle.mass_kg * GRAVITY_MPS2, rtol=1e-6)


def _best_delay_s(commanded: np.ndarray, flown: np.ndarray, candidates: np.ndarray) -> float:
    """The pure delay that best aligns a flown acceleration (mean over each period) with the command."""
    t = np.arange(commanded.size) * DT
    late = t > 1.0
    err = [np.mean((flown[late] - np.interp(t[late] + 0.5 * DT - d, t, commanded)) ** 2) for d in candidates]
    return float(candidates[int(np.argmin(err))])


@pytest.fixture(scope="module")
def smooth_random_flight():
    """A smooth random acceleration command (white noise low-passed over 0.3 s, 1 m/s^2 RMS per
    axis) flown by the controller and the real plant from hover: the commands (n, 3) and the
    states (n + 1, 18) at the start of each period (flown once for the tests that use it)."""
    n = 1000
    rng = np.random.default_rng(3)
    noise, accel = rng.normal(size=(n, 3)), np.zeros((n, 3))
    for k in range(1, n):
        accel[k] = accel[k - 1] + (DT / 0.3) * (3.0 * noise[k] - accel[k - 1])
    accel /= accel.std(axis=0)
    states, _ = fly_commands(PLANT.hover_state([0.0, 0.0, 20.0]), accel)
    return accel, states


def test_the_stacks_actuation_delay_is_the_flown_lag_of_the_horizontal_acceleration(smooth_random_flight):
    # The horizontal acceleration follows the command about 0.12 s late (the attitude loop, then
    # the motors), the vertical about 0.04 s (the motors alone). The MPC plans from the state that
    # far ahead, so the two must agree.
    accel, states = smooth_random_flight
    flown = np.diff(states[:, VELOCITY], axis=0) / DT
    candidates = np.arange(0.0, 0.2001, 0.005)
    horizontal = [_best_delay_s(accel[:, ax], flown[:, ax], candidates) for ax in (0, 1)]
    vertical = _best_delay_s(accel[:, 2], flown[:, 2], candidates)
    assert all(0.10 <= d <= 0.14 for d in horizontal) and 0.02 <= vertical <= 0.06
    assert abs(StackConfig().actuation_delay_s - float(np.mean(horizontal))) <= 0.015


def test_the_commands_in_flight_predict_the_horizontal_state_one_delay_ahead(smooth_random_flight):
    # Where the UAV will be when this cycle's command starts to act: the commands sent over the
    # last delay are the ones acting until then, so they predict it better than the last command
    # held over the whole delay (what the stack did before: about half the error).
    accel, states = smooth_random_flight
    k = round(StackConfig().actuation_delay_s / DT)
    errors = {"in flight": [], "last held": []}
    for i in range(100, accel.shape[0] - k):
        p, v, truth = states[i, POSITION], states[i, VELOCITY], states[i + k, POSITION]
        errors["in flight"].append(state_after_commands(p, v, accel[i - k : i], DT)[:3] - truth)
        d, a = k * DT, accel[i - 1]
        errors["last held"].append(p + v * d + 0.5 * a * d * d - truth)
    rms = {name: np.sqrt(np.mean(np.square(np.array(e)[:, :2]))) for name, e in errors.items()}
    assert rms["in flight"] < 0.6 * rms["last held"]  # 2.0 against 3.9 mm
    np.testing.assert_allclose(  # held commands: constant-acceleration kinematics
        state_after_commands(np.ones(3), np.full(3, 2.0), np.tile([0.5, -1.0, 3.0], (k, 1)), DT),
        np.concatenate([1.0 + 2.0 * k * DT + 0.5 * np.array([0.5, -1.0, 3.0]) * (k * DT) ** 2,
                        2.0 + np.array([0.5, -1.0, 3.0]) * k * DT]),  # fmt: skip
        rtol=1e-12,
    )


def test_tilt_limit_bounds_the_desired_and_the_flown_attitude():
    ctl = GeometricController(X40.vehicle)
    level = np.array([1.0, 0.0, 0.0, 0.0])
    cmd = ctl.command(np.array([30.0, 10.0, 0.0]), 0.0, level, np.zeros(3))
    assert cmd.saturated
    np.testing.assert_allclose(tilt_deg(cmd.quaternion_des), math.degrees(GAINS.max_tilt_rad), atol=1e-9)
    b3 = quat_to_matrix(cmd.quaternion_des)[:, 2]
    np.testing.assert_allclose(b3[1] / b3[0], 10.0 / 30.0, rtol=1e-9)  # toward the request
    mild = ctl.command(np.array([2.0, 0.0, 0.0]), 0.0, level, np.zeros(3))
    assert not mild.saturated
    np.testing.assert_allclose(tilt_deg(mild.quaternion_des), math.degrees(math.atan(2.0 / GRAVITY_MPS2)), atol=1e-9)

    states, _ = fly(PLANT.hover_state([0.0, 0.0, 10.0]), 1.0, accel_des=np.array([30.0, 0.0, 0.0]))
    assert max(tilt_deg(q) for q in states[:, QUATERNION]) < math.degrees(GAINS.max_tilt_rad) + 1.0
    assert abs(states[-1, 5]) < 0.2  # vertical component kept: no big climb or sink


def test_thrust_axis_limit_keeps_the_thrust_within_the_cone():
    ctl = GeometricController(X40.vehicle)
    level = np.array([1.0, 0.0, 0.0, 0.0])
    normal = np.array([math.sin(math.radians(6.0)), 0.0, math.cos(math.radians(6.0))])  # deck pitched 6 deg
    cone = math.radians(3.0)
    for accel in ([0.0, 4.0, 0.0], [-5.0, 0.0, 0.0], [0.0, 0.0, 0.0]):
        cmd = ctl.command(np.array(accel), 0.3, level, np.zeros(3), thrust_axis_limit=(normal, cone))
        b3 = quat_to_matrix(cmd.quaternion_des)[:, 2]
        assert math.acos(min(1.0, b3 @ normal)) <= cone + 1e-9
    with pytest.raises(ValueError, match="thrust_axis_limit"):
        ctl.command(np.zeros(3), 0.0, level, np.zeros(3), thrust_axis_limit=(np.zeros(3), cone))
    inside = ctl.command(np.array([0.6, 0.0, 0.0]), 0.3, level, np.zeros(3), thrust_axis_limit=(normal, cone))
    free = ctl.command(np.array([0.6, 0.0, 0.0]), 0.3, level, np.zeros(3))
    np.testing.assert_allclose(inside.quaternion_des, free.quaternion_des, atol=1e-12)
    assert not inside.saturated


def test_saturated_flag_for_a_4_g_climb_but_not_in_hover():
    ctl = GeometricController(X40.vehicle)
    level, rest = np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3)
    assert not ctl.command(np.zeros(3), 0.0, level, rest).saturated
    climb = ctl.command(np.array([0.0, 0.0, 4.0 * GRAVITY_MPS2]), 0.0, level, rest)
    assert climb.saturated
    np.testing.assert_allclose(climb.motor_thrusts_n, X40.vehicle.thrust_max_n)  # all in, level
    sink = ctl.command(np.array([0.0, 0.0, -2.0 * GRAVITY_MPS2]), 0.0, level, rest)
    assert sink.saturated and sink.collective_n == 0.0  # no downward thrust


def test_mixer_keeps_roll_and_pitch_before_collective_and_yaw():
    ctl = GeometricController(X40.vehicle)
    alloc = PLANT.allocation_matrix()
    tilted = axis_angle((1.0, 1.0, 0.0), math.radians(25.0))
    hover = np.full(4, PLANT.hover_thrust_n)  # pass the thrusts: both calls see the same motor state
    easy = ctl.command(np.zeros(3), 0.0, tilted, np.zeros(3), motor_thrusts_n=hover)
    hard = ctl.command(np.array([0.0, 0.0, 3.0 * GRAVITY_MPS2]), 0.0, tilted, np.zeros(3), motor_thrusts_n=hover)
    assert not easy.saturated and hard.saturated
    # Same roll/pitch moments although the collective had to give way.
    np.testing.assert_allclose((alloc @ hard.motor_thrusts_n)[1:3], (alloc @ easy.motor_thrusts_n)[1:3], atol=1e-9)
    assert hard.collective_n < X40.vehicle.mass_kg * 4.0 * GRAVITY_MPS2 * math.cos(math.radians(25.0))
    assert hard.motor_thrusts_n.max() == pytest.approx(X40.vehicle.thrust_max_n)
    # A yaw rate on top changes only the yaw moment demand (-k_w r; level desired attitude, no
    # gyroscopic term without roll or pitch rate). A small one is met in full; a large one is cut,
    # leaving roll/pitch and collective untouched.
    for rate, cut in ((0.2, False), (1.0, True)):
        spin = np.array([0.0, 0.0, rate])
        both = ctl.command(np.array([0.0, 0.0, 3.0 * GRAVITY_MPS2]), 0.0, tilted, spin, motor_thrusts_n=hover)
        wrench = alloc @ both.motor_thrusts_n
        np.testing.assert_allclose(wrench[:3], (alloc @ hard.motor_thrusts_n)[:3], atol=1e-9)
        requested = -GAINS.k_rate[2] * rate
        if cut:
            assert requested < wrench[3] - 0.05 and wrench[3] < 0.0
        else:
            assert wrench[3] == pytest.approx(requested, abs=1e-9)


def test_commanded_yaw_is_reached():
    start = PLANT.hover_state([0.0, 0.0, 10.0])
    states, _ = fly(start, 2.0, yaw_des=1.2)
    yaws = np.array([yaw_of(q) for q in states[:, QUATERNION]])
    assert abs(yaws[-1] - 1.2) < 0.005
    assert yaws.max() < 1.2 + 0.05  # little overshoot
    assert max(tilt_deg(q) for q in states[:, QUATERNION]) < 1.0
    assert np.abs(states[:, POSITION] - start[POSITION]).max() < 0.02


def test_desired_quaternion_is_a_unit_quaternion_with_the_requested_heading():
    ctl = GeometricController(X40.vehicle)
    for yaw in (-3.0, -1.0, 0.0, 2.0, math.pi):
        cmd = ctl.command(np.array([1.0, -2.0, 0.5]), yaw, np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
        q = cmd.quaternion_des
        assert abs(np.linalg.norm(q) - 1.0) < 1e-12 and q[0] >= 0.0
        r = quat_to_matrix(q)
        heading = math.atan2(r[1, 0], r[0, 0])
        assert abs(math.remainder(heading - yaw, 2.0 * math.pi)) < 0.05  # b1 is b1c projected: close
        assert abs(r[:, 1] @ np.array([math.cos(yaw), math.sin(yaw), 0.0])) < 1e-12  # b2 _|_ b1c


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("k_attitude", (1.0, 1.0)),
        ("k_rate", (1.0, -1.0, 1.0)),
        ("k_moment", (1.0, float("nan"), 1.0)),
        ("max_tilt_rad", 0.0),
        ("max_tilt_rad", 2.0),
        ("period_s", 0.0),
    ],
)
def test_bad_gains_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        AttitudeGains(**{field: value})
