"""Deck kinematics: derivatives, rotations, encounter frequency, RAO limits."""

import numpy as np
import pytest

from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.world.rao import ParametricRao
from specfuse.world.vessel import Vessel, euler_rates_to_body
from specfuse.world.waves import WaveComponents, realise

RAO = ParametricRao(5.5, 2.0, 1.6, 2.6, 1.7, 0.25, 0.08, 0.25)
PAD = np.array([-1.2, 0.4, 0.45])


def _vessel(speed=1.0, heading=0.3, seed=2):
    sea = realise(1.8, 6.5, 3.3, 2.9, 10.0, 400, np.random.default_rng(seed))
    return Vessel(sea, RAO, heading, speed, 0.1)


def test_point_velocity_and_acceleration_are_derivatives_of_position():
    vessel = _vessel()
    t = np.arange(10.0, 40.0, 0.01)
    s = vessel.point(t, PAD)
    h = 1e-4
    p_plus, p_minus = vessel.point(t + h, PAD), vessel.point(t - h, PAD)
    v_num = (p_plus.position - p_minus.position) / (2 * h)
    a_num = (p_plus.velocity - p_minus.velocity) / (2 * h)
    np.testing.assert_allclose(s.velocity, v_num, atol=1e-6)
    np.testing.assert_allclose(s.acceleration, a_num, atol=1e-5)


def test_body_rates_match_rotation_derivative():
    vessel = _vessel()
    t = np.arange(5.0, 15.0, 0.05)
    h = 1e-5
    s = vessel.point(t, PAD)
    r_dot = (vessel.point(t + h, PAD).rotation - vessel.point(t - h, PAD).rotation) / (2 * h)
    skew = np.einsum("nji,njk->nik", s.rotation, r_dot)  # R^T R' = [omega]_x
    omega_num = np.stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]], -1)
    np.testing.assert_allclose(s.angular_velocity, omega_num, atol=1e-7)
    # and the angular acceleration by differentiating the body rates
    angles = np.random.default_rng(0).normal(scale=0.3, size=(50, 3))
    rates = np.random.default_rng(1).normal(size=(50, 3))
    accels = np.random.default_rng(2).normal(size=(50, 3))
    w0, alpha = euler_rates_to_body(angles, rates, accels)
    w1, _ = euler_rates_to_body(angles + h * rates, rates + h * accels, accels)
    np.testing.assert_allclose(alpha, (w1 - w0) / h, atol=1e-4)


def test_heave_rao_tends_to_one_for_long_waves_and_pitch_to_slope():
    omega = np.array([0.02, 0.05])
    for beta in (0.0, np.pi / 3, np.pi):
        rao = RAO(omega, np.full(2, beta))
        np.testing.assert_allclose(rao[2], 1.0, atol=1e-2)
        k = omega**2 / GRAVITY_MPS2
        np.testing.assert_allclose(np.abs(rao[4]), k * abs(np.cos(beta)), rtol=1e-2, atol=1e-8)


def test_single_component_moves_at_the_encounter_frequency():
    w, beta, speed = 1.0, np.pi, 2.0  # head seas
    sea = WaveComponents(np.array([w]), np.array([0.5]), np.array([0.3]), np.array([0.0]))
    vessel = Vessel(sea, RAO, np.pi, speed, 0.0)  # bow toward -x: waves meet it head on
    t = np.linspace(0.0, 30.0, 601)
    k = w**2 / GRAVITY_MPS2
    omega_e = w + k * speed
    expected = (RAO(np.array([w]), np.array([beta]))[2, 0] * 0.5 * np.exp(1j * (0.3 + omega_e * t))).real
    np.testing.assert_allclose(vessel.motions(t)[:, 2], expected, atol=1e-12)


def test_forward_speed_moves_the_track_and_deck_normal_is_unit():
    vessel = _vessel(speed=2.0, heading=0.0)
    s = vessel.point(np.array([0.0, 10.0]), np.zeros(3))
    assert s.position[1, 0] - s.position[0, 0] == pytest.approx(20.0, abs=2.0)
    np.testing.assert_allclose(np.linalg.norm(s.normal, axis=1), 1.0)
    assert np.all(s.inclination_rad < np.radians(45))
