"""Tests for specfuse.vehicle: rigid-body physics, mixer, drag, RK4 order, battery and power."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import optimize

from specfuse.core.geometry import quat_to_matrix
from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.errors import InputError
from specfuse.vehicle.battery import LIPO_6S_5000MAH, rotor_power_w
from specfuse.vehicle.quadrotor import (
    BODY_RATE,
    MOTOR_THRUST,
    POSITION,
    QUATERNION,
    SOC,
    VELOCITY,
    X40,
    QuadrotorDynamics,
)
from specfuse.world.wind import WindField, WindParams

DT = 0.02  # the 50 Hz control period
PLANT = QuadrotorDynamics(X40)
NO_DRAG = QuadrotorDynamics(dataclasses.replace(X40, drag_linear_nspm=(0.0, 0.0, 0.0), drag_quadratic_kgpm=(0.0, 0.0, 0.0)))


def calm(t: np.ndarray, pos: np.ndarray) -> np.ndarray:
    return np.zeros((1, 3))


def steady(wind_mps: tuple[float, float, float]):
    return lambda t, pos: np.array([wind_mps], dtype=float)


def fly(plant: Quadrotor, state: np.ndarray, commands, seconds: float, wind=calm, dt: float = DT) -> np.ndarray:
    """States (steps + 1, 18) from ``state``; ``commands`` is a (4,) array or a function of time."""
    steps = round(seconds / dt)
    states = [state]
    for k in range(steps):
        cmd = commands(k * dt) if callable(commands) else commands
        states.append(plant.step(states[-1], cmd, dt, wind, k * dt))
    return np.array(states)


def manoeuvre(t: float) -> np.ndarray:
    """Differential thrust that rolls, pitches and yaws the vehicle (N per motor)."""
    phases = np.array([0.0, 1.3, 2.1, 4.0])
    return PLANT.hover_thrust_n + 0.4 * np.sin(2.0 * np.pi * 1.5 * t + phases)


def test_hover_equilibrium_stays_put_and_level():
    for yaw in (0.0, 0.7):
        start = PLANT.hover_state([1.0, -2.0, 10.0], yaw_rad=yaw)
        states = fly(PLANT, start, np.full(4, PLANT.hover_thrust_n), 5.0)
        drift = np.linalg.norm(states[:, POSITION] - start[POSITION], axis=1)
        assert drift.max() < 1e-3
        np.testing.assert_allclose(states[:, QUATERNION] - start[QUATERNION], 0.0, atol=1e-9)
        assert np.abs(states[:, BODY_RATE]).max() < 1e-9


def test_quaternion_convention_and_leg_tips():
    """Yaw +90 deg turns body +x (the nose) to world +y (North); the gear hangs 0.12 m below the CG."""
    state = PLANT.hover_state([0.0, 0.0, 5.0], yaw_rad=math.pi / 2)
    nose = quat_to_matrix(state[QUATERNION]) @ [1.0, 0.0, 0.0]
    np.testing.assert_allclose(nose, [0.0, 1.0, 0.0], rtol=0.0, atol=1e-15)
    tips = PLANT.leg_tips_world(state)
    np.testing.assert_allclose(tips[:, 2], 4.88)
    np.testing.assert_allclose(np.hypot(tips[:, 0], tips[:, 1]), 0.15)
    np.testing.assert_allclose(tips[0, :2], [-0.15 / math.sqrt(2), 0.15 / math.sqrt(2)])  # front-left, nose north


def test_mixer_inverts_allocation_inside_limits():
    rng = np.random.default_rng(3)
    alloc = PLANT.allocation_matrix()
    for _ in range(50):
        thrust = rng.uniform(10.0, 40.0)
        moments = rng.uniform(-1.0, 1.0, 3) * [0.4, 0.4, 0.04]
        motors = PLANT.motor_thrusts(thrust, moments)
        assert np.all((motors > 0.0) & (motors < X40.vehicle.thrust_max_n))
        np.testing.assert_allclose(alloc @ motors, np.r_[thrust, moments], rtol=1e-12, atol=1e-12)


def test_mixer_signs_and_clipping():
    hover = 4.0 * PLANT.hover_thrust_n
    roll, pitch, yaw = (PLANT.motor_thrusts(hover, m) - PLANT.hover_thrust_n for m in np.eye(3) * 0.05)
    assert np.all(roll[[0, 1]] > 0) and np.all(roll[[2, 3]] < 0)  # +roll lifts the left side
    assert np.all(pitch[[1, 2]] > 0) and np.all(pitch[[0, 3]] < 0)  # +pitch (nose down) lifts the rear
    assert np.all(yaw[[1, 3]] > 0) and np.all(yaw[[0, 2]] < 0)  # +yaw: more from the clockwise rotors
    for thrust, moments in [(100.0, [0, 0, 0]), (-5.0, [0, 0, 0]), (20.0, [5.0, -3.0, 1.0])]:
        motors = PLANT.motor_thrusts(thrust, moments)
        assert np.all((motors >= 0.0) & (motors <= X40.vehicle.thrust_max_n))
    np.testing.assert_array_equal(PLANT.motor_thrusts(100.0, [0, 0, 0]), 15.0)
    np.testing.assert_array_equal(PLANT.motor_thrusts(-5.0, [0, 0, 0]), 0.0)


def test_step_clips_commands_to_motor_limits():
    start = PLANT.hover_state([0.0, 0.0, 10.0])
    end = fly(PLANT, start, np.array([40.0, -3.0, 40.0, -3.0]), 1.0)[-1]
    np.testing.assert_allclose(end[MOTOR_THRUST], [15.0, 0.0, 15.0, 0.0], rtol=0.0, atol=1e-9)


def test_motor_first_order_lag():
    start = PLANT.hover_state([0.0, 0.0, 10.0])
    cmd = np.full(4, 8.0)
    states = fly(PLANT, start, cmd, 0.2)
    t = np.arange(len(states)) * DT
    expected = 8.0 + (PLANT.hover_thrust_n - 8.0) * np.exp(-t / X40.vehicle.motor_time_constant_s)
    np.testing.assert_allclose(states[:, MOTOR_THRUST], np.repeat(expected[:, None], 4, axis=1), rtol=1e-12)


def test_free_fall_with_motors_off():
    start = NO_DRAG.hover_state([0.0, 0.0, 50.0])
    start[MOTOR_THRUST] = 0.0
    states = fly(NO_DRAG, start, np.zeros(4), 3.0)
    t = np.arange(len(states)) * DT
    np.testing.assert_allclose(states[:, 2], 50.0 - 0.5 * GRAVITY_MPS2 * t**2, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(states[:, 5], -GRAVITY_MPS2 * t, rtol=0.0, atol=1e-9)
    np.testing.assert_allclose(states[:, :2], 0.0, rtol=0.0, atol=1e-12)


def test_free_fall_with_drag_reaches_terminal_speed():
    """Flat fall: m g = c1 v + c2 v^2 along body z."""
    start = PLANT.hover_state([0.0, 0.0, 1000.0])
    start[MOTOR_THRUST] = 0.0
    end = fly(PLANT, start, np.zeros(4), 15.0)[-1]
    c1, c2 = X40.drag_linear_nspm[2], X40.drag_quadratic_kgpm[2]
    terminal = (-c1 + math.sqrt(c1 * c1 + 4.0 * c2 * X40.vehicle.mass_kg * GRAVITY_MPS2)) / (2.0 * c2)
    assert end[5] == pytest.approx(-terminal, rel=1e-4)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_pure_moment_gives_angular_acceleration_m_over_i(axis):
    moments = np.zeros(3)
    moments[axis] = [0.05, 0.05, 0.02][axis]
    start = NO_DRAG.hover_state([0.0, 0.0, 10.0])
    cmd = NO_DRAG.motor_thrusts(4.0 * NO_DRAG.hover_thrust_n, moments)
    start[MOTOR_THRUST] = cmd
    seconds = 1.0 if axis == 2 else 0.2
    states = fly(NO_DRAG, start, cmd, seconds)
    t = np.arange(len(states)) * DT
    alpha = moments[axis] / X40.vehicle.inertia_kgm2[axis]
    expected_rate = np.zeros((len(states), 3))
    expected_rate[:, axis] = alpha * t
    np.testing.assert_allclose(states[:, BODY_RATE], expected_rate, rtol=0.0, atol=1e-10)
    if axis == 2:  # a pure yaw keeps the vehicle in place and level, turning about +z
        yaw = 2.0 * np.arctan2(states[:, 9], states[:, 6])
        np.testing.assert_allclose(yaw, 0.5 * alpha * t**2, rtol=0.0, atol=1e-10)
        np.testing.assert_allclose(states[:, [7, 8]], 0.0, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(states[:, POSITION] - start[POSITION], 0.0, atol=1e-9)


def test_drag_acts_along_the_wind_and_the_vehicle_drifts_with_it():
    wind = np.array([6.0, 3.0, 0.0])
    start = PLANT.hover_state([0.0, 0.0, 10.0])
    hover = np.full(4, PLANT.hover_thrust_n)
    first = PLANT.step(start, hover, 0.0025, steady(tuple(wind)), 0.0)  # one substep from rest
    speed = np.linalg.norm(wind)
    c1, c2 = X40.drag_linear_nspm[0], X40.drag_quadratic_kgpm[0]
    expected = (c1 + c2 * speed) * wind / X40.vehicle.mass_kg
    np.testing.assert_allclose(first[VELOCITY] / 0.0025, expected, rtol=1e-3, atol=1e-12)
    states = fly(PLANT, start, hover, 60.0, steady(tuple(wind)))
    v = states[:, VELOCITY]
    cross = (v[1:, 0] * wind[1] - v[1:, 1] * wind[0]) / (np.linalg.norm(v[1:], axis=1) * speed)
    np.testing.assert_allclose(cross, 0.0, rtol=0.0, atol=1e-9)  # sine of the angle to the wind
    np.testing.assert_allclose(v[:, 2], 0.0, rtol=0.0, atol=1e-9)
    slip = np.linalg.norm(wind - v, axis=1)  # air-relative speed, decaying to zero
    assert np.all(np.diff(slip) < 0.0) and slip[-1] < 0.01
    late = slip[-1] / slip[-501]  # last 10 s, where the linear term dominates: exp(-c1 t / m)
    assert late == pytest.approx(math.exp(-10.0 * c1 / X40.vehicle.mass_kg), rel=0.01)


def test_held_against_wind_thrust_tilt_balances_drag():
    w = 8.0
    m, g = X40.vehicle.mass_kg, GRAVITY_MPS2
    c1, c2 = np.array(X40.drag_linear_nspm), np.array(X40.drag_quadratic_kgpm)

    def residual(z):
        pitch, thrust = z
        rot = quat_to_matrix([math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0])
        air_body = rot.T @ [-w, 0.0, 0.0]
        force = rot @ (np.array([0.0, 0.0, thrust]) - (c1 + c2 * w) * air_body) - [0.0, 0.0, m * g]
        return force[[0, 2]]

    pitch, thrust = optimize.fsolve(residual, [0.0, m * g], xtol=1e-13)
    drag = c1[0] * w + c2[0] * w * w
    assert pitch < 0.0  # nose up: the thrust leans into the wind
    assert math.tan(-pitch) == pytest.approx(drag / (m * g), rel=0.03)
    start = PLANT.hover_state([0.0, 0.0, 10.0])
    start[QUATERNION] = [math.cos(pitch / 2), 0.0, math.sin(pitch / 2), 0.0]
    start[MOTOR_THRUST] = thrust / 4.0
    states = fly(PLANT, start, np.full(4, thrust / 4.0), 5.0, steady((w, 0.0, 0.0)))
    assert np.linalg.norm(states[:, POSITION] - start[POSITION], axis=1).max() < 1e-3
    np.testing.assert_allclose(states[-1, QUATERNION], start[QUATERNION], rtol=0.0, atol=1e-9)


def test_rk4_is_fourth_order():
    wind = steady((4.0, -2.0, 1.0))
    finals = []
    for rate in (200.0, 400.0, 800.0):
        plant = QuadrotorDynamics(X40, rate_hz=rate)
        finals.append(fly(plant, plant.hover_state([0.0, 0.0, 10.0]), manoeuvre, 2.0, wind)[-1, :13])
    coarse, fine = np.abs(finals[0] - finals[1]).max(), np.abs(finals[1] - finals[2]).max()
    assert 1e-11 < fine < 1e-6  # well above round-off, well below the motion
    assert 12.0 < coarse / fine < 20.0


def test_unit_quaternion_and_determinism():
    params = WindParams(mean_mps=8.0, direction_rad=0.4, altitude_m=10.0, sigma_mps=(2.5, 2.5, 1.0))
    runs = []
    for _ in range(2):
        wind = WindField(params, 5.0, np.random.default_rng(7))
        runs.append(fly(PLANT, PLANT.hover_state([0.0, 0.0, 10.0]), manoeuvre, 5.0, wind))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.abs(runs[0][:, BODY_RATE]).max() > 1.0  # the manoeuvre really rotates the vehicle
    np.testing.assert_allclose(np.linalg.norm(runs[0][:, QUATERNION], axis=1), 1.0, rtol=0.0, atol=1e-14)


def test_torque_free_tumble_conserves_momentum_energy_and_unit_norm():
    """Motors off, no drag, three unequal inertias: ``R I w`` and ``w . I w`` are invariants."""
    vehicle = dataclasses.replace(NO_DRAG.params.vehicle, inertia_kgm2=(0.010, 0.013, 0.020))
    params = dataclasses.replace(NO_DRAG.params, vehicle=vehicle)
    plant = QuadrotorDynamics(params, rate_hz=200.0)
    start = plant.hover_state([0.0, 0.0, 100.0])
    start[MOTOR_THRUST] = 0.0
    start[BODY_RATE] = [3.0, -2.0, 8.0]
    states = fly(plant, start, np.zeros(4), 10.0)
    inertia = np.array(vehicle.inertia_kgm2)
    momentum = np.array([quat_to_matrix(s[QUATERNION]) @ (inertia * s[BODY_RATE]) for s in states])
    energy = np.einsum("ni,i,ni->n", states[:, BODY_RATE], inertia, states[:, BODY_RATE])
    np.testing.assert_allclose(momentum, np.tile(momentum[0], (len(states), 1)), rtol=0.0, atol=1e-8)
    np.testing.assert_allclose(energy, energy[0], rtol=1e-8)
    np.testing.assert_allclose(np.linalg.norm(states[:, QUATERNION], axis=1), 1.0, rtol=0.0, atol=1e-14)


def test_ocv_curve_is_monotone_with_the_6s_landmarks():
    soc = np.linspace(0.0, 1.0, 1001)
    ocv = LIPO_6S_5000MAH.open_circuit_voltage(soc)
    assert np.all(np.diff(ocv) > 0.0)
    assert ocv[-1] == pytest.approx(25.2) and ocv[0] == pytest.approx(19.8)
    nominal_soc = np.interp(22.2, ocv, soc)
    assert 0.05 < nominal_soc < 0.25
    knee = (ocv[50] - ocv[0]) / 0.05  # V per unit SOC over the last 5 %
    plateau = (ocv[800] - ocv[200]) / 0.6
    assert knee > 5.0 * plateau


def test_battery_sag_and_coulomb_counting():
    bat = LIPO_6S_5000MAH
    currents = np.array([0.0, 10.0, 30.0, 60.0])
    volts = bat.terminal_voltage(0.6, currents)
    assert np.all(np.diff(volts) < 0.0)
    np.testing.assert_allclose(volts, bat.open_circuit_voltage(0.6) - 0.015 * currents)
    assert bat.step(0.8, 12.0, 30.0) == pytest.approx(0.8 - 12.0 * 30.0 / (3600.0 * 5.0), rel=1e-14)
    assert bat.step(0.001, 50.0, 60.0) == 0.0
    power = np.array([100.0, 500.0, 1500.0])
    current = bat.current_for_power(0.5, power)
    np.testing.assert_allclose(bat.terminal_voltage(0.5, current) * current, power, rtol=1e-12)


def test_rotor_power_is_momentum_theory():
    area = math.pi * X40.rotor_radius_m**2
    thrust = np.array([1.0, 4.4, 15.0])
    power = rotor_power_w(thrust, area, X40.figure_of_merit, X40.air_density_kgpm3)
    ideal = np.sqrt(thrust**3 / (2.0 * X40.air_density_kgpm3 * area))
    np.testing.assert_allclose(power * X40.figure_of_merit, ideal)


def test_voltage_sags_with_thrust_and_drains_in_flight():
    low, high = PLANT.hover_state([0.0, 0.0, 10.0]), PLANT.hover_state([0.0, 0.0, 10.0])
    high[MOTOR_THRUST] = 12.0
    assert PLANT.battery_current_a(high) > 3.0 * PLANT.battery_current_a(low)
    assert PLANT.battery_voltage_v(high) < PLANT.battery_voltage_v(low) - 0.4
    start = PLANT.hover_state([0.0, 0.0, 10.0], soc=0.7)
    end = fly(PLANT, start, np.full(4, PLANT.hover_thrust_n), 60.0)[-1]
    mean_current = 0.5 * (PLANT.battery_current_a(start) + PLANT.battery_current_a(end))
    assert end[SOC] == pytest.approx(0.7 - mean_current * 60.0 / (3600.0 * 5.0), abs=1e-6)
    assert PLANT.battery_voltage_v(end) < PLANT.battery_voltage_v(start)


def test_hover_endurance_is_plausible():
    """Hover until the fail-safe's 21.0 V: a 1.8 kg quadrotor on a 5 Ah 6S pack lasts about 20-25 min."""
    bat, state = LIPO_6S_5000MAH, PLANT.hover_state([0.0, 0.0, 10.0])
    power = float(PLANT.electrical_power_w(state[MOTOR_THRUST]))
    soc, seconds = 1.0, 0
    while bat.terminal_voltage(soc, bat.current_for_power(soc, power)) > 21.0:
        soc = bat.step(soc, float(bat.current_for_power(soc, power)), 1.0)
        seconds += 1
    assert 15.0 < seconds / 60.0 < 30.0
    assert 200.0 < power < 350.0


def test_invalid_parameters_are_rejected():
    with pytest.raises(ValueError, match="mass_kg"):
        dataclasses.replace(X40.vehicle, mass_kg=0.0)
    with pytest.raises(ValueError, match="overlap"):
        dataclasses.replace(X40, rotor_radius_m=0.2)
    with pytest.raises(ValueError, match="inertia"):
        dataclasses.replace(X40.vehicle, inertia_kgm2=(0.01, 0.01, 0.05))
    with pytest.raises(ValueError, match="rate_hz"):
        QuadrotorDynamics(X40, rate_hz=100.0)
    with pytest.raises(ValueError, match="soc_points"):
        dataclasses.replace(LIPO_6S_5000MAH, soc_points=(0.0, 0.5, 0.4) + LIPO_6S_5000MAH.soc_points[3:])
