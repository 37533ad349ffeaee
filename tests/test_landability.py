"""The landability bound: its force balance against the plant's own physics, the envelope's cone, windows, real worlds."""

import math

import numpy as np
import pytest

from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.geometry import quat_between, quat_to_matrix
from specfuse.evaluation.landability import LandabilityConfig, landability, needed_force, world_landability
from specfuse.scenario import load_scenario
from specfuse.sim.trial import WORLD_FLIGHT_S
from specfuse.vehicle.quadrotor import MOTOR_THRUST, QUATERNION, STATE_SIZE, VELOCITY, X40, QuadrotorDynamics
from specfuse.world.build import build_world
from specfuse.world.vessel import DeckState


def _deck(n: int, velocity=(0.0, 0.0, 0.0), accel=(0.0, 0.0, 0.0), tilt_rad: float = 0.0, dt: float = 0.02) -> DeckState:
    """A pad with constant kinematics, its normal tilted by ``tilt_rad`` about world y (toward +x)."""
    c, s = math.cos(tilt_rad), math.sin(tilt_rad)
    rotation = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return DeckState(t=np.arange(n) * dt, position=np.zeros((n, 3)), velocity=np.tile(velocity, (n, 1)),
                     acceleration=np.tile(accel, (n, 1)), rotation=np.tile(rotation, (n, 1, 1)),
                     angular_velocity=np.zeros((n, 3)))  # fmt: skip


def test_the_needed_force_is_what_the_plant_needs_to_move_with_the_pad():
    deck = _deck(1, velocity=(1.5, -0.5, 0.3), accel=(0.4, -0.2, 1.1))
    wind = np.array([[-11.0, 4.0, 0.5]])
    f = needed_force(deck, wind)[0]
    state = np.zeros(STATE_SIZE)
    state[VELOCITY] = deck.velocity[0]
    state[QUATERNION] = quat_between(np.array([0.0, 0.0, 1.0]), f / np.linalg.norm(f))
    state[MOTOR_THRUST] = np.linalg.norm(f) * X40.vehicle.mass_kg / 4.0
    sensed = QuadrotorDynamics(X40).specific_force_body(state, wind[0])
    accel = quat_to_matrix(state[QUATERNION]) @ sensed - np.array([0.0, 0.0, GRAVITY_MPS2])
    np.testing.assert_allclose(accel, deck.acceleration[0], atol=1e-4)  # the fixed point, to 1e-3 deg
    assert math.degrees(math.atan2(math.hypot(f[0], f[1]), f[2])) > 15.0  # 12 m/s of wind: a real lean


def test_calm_air_over_a_level_still_deck_is_landable_all_the_time():
    out = landability(_deck(50), np.zeros((50, 3)))
    assert out.landable.all() and np.allclose(out.lean_rad, 0.0) and np.allclose(out.excess_rad, 0.0)
    np.testing.assert_allclose(out.windows, [[0.0, 0.98]])  # a run to the end counts to the last time
    assert out.fraction == 1.0 and out.first_window_s(0.3) == 0.3


def test_a_deck_tilted_into_the_lean_lands_and_one_tilted_away_does_not():
    wind = np.tile([-12.0, 0.0, 0.0], (10, 1))  # from +x: the UAV leans toward +x
    lean = float(landability(_deck(10), wind).lean_rad[0])
    into = landability(_deck(10, tilt_rad=lean), wind)
    away = landability(_deck(10, tilt_rad=-0.1), wind)
    assert into.landable.all() and np.allclose(into.excess_rad, 0.0, atol=1e-9)
    np.testing.assert_allclose(away.excess_rad, lean + 0.1 - math.radians(10.0), atol=1e-9)
    assert not away.landable.any()


def test_the_drift_budget_sets_how_far_past_the_envelope_cone_a_touchdown_may_lean():
    wind = np.tile([-12.0, 0.0, 0.0], (2, 1))
    lean = float(landability(_deck(2), wind).lean_rad[0])
    tilts = lean - math.radians(10.0) - np.radians([-0.5, 0.5, 5.0, 7.0])  # excess -0.5, 0.5, 5, 7 deg
    strict, budget = LandabilityConfig(drift_budget_m=0.0), LandabilityConfig()
    assert [bool(landability(_deck(2, tilt_rad=a), wind, settings=strict).landable[0]) for a in tilts] == [
        True, False, False, False]  # fmt: skip
    assert budget.unbalanced_max_mps2 == pytest.approx(1.0)
    assert [bool(landability(_deck(2, tilt_rad=a), wind, settings=budget).landable[0]) for a in tilts] == [
        True, True, True, False]  # fmt: skip


def test_windows_are_the_runs_long_enough_to_hit():
    wind = np.zeros((20, 3))
    wind[[2, 8, 9, 11, 18, 19], 0] = -30.0  # gusts that no lean inside the envelope can hold
    out = landability(_deck(20), wind)
    assert out.landable.tolist() == [bool(v) for v in [1, 1, 0, 1, 1, 1, 1, 1, 0, 0, 1, 0, 1, 1, 1, 1, 1, 1, 0, 0]]
    np.testing.assert_allclose(out.windows, [[0.06, 0.10], [0.24, 0.12]])
    assert out.first_window_s(0.0) == 0.06 and out.first_window_s(0.2) == 0.24 and math.isnan(out.first_window_s(0.4))
    assert len(landability(_deck(20), wind, settings=LandabilityConfig(min_window_s=0.0)).windows) == 4


def test_sea_state_5_leans_harder_and_offers_fewer_landable_moments_than_paper_sim():
    t = 300.0 + np.arange(0.0, 60.0, 0.02)
    calm = world_landability(build_world(load_scenario("paper-sim"), 1, 300.0 + WORLD_FLIGHT_S), t)
    rough = world_landability(build_world(load_scenario("sea-state-5"), 1, 300.0 + WORLD_FLIGHT_S), t)
    assert np.median(rough.lean_rad) > np.median(calm.lean_rad) + math.radians(5.0)
    assert rough.fraction < calm.fraction / 2
    assert len(calm.windows) and np.all(calm.windows[:, 1] >= 0.1 - 1e-9)
