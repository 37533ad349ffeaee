"""A plant written from scratch here, against the Plant interface alone, flies the whole landing unchanged.

The rigid body below shares no code with :mod:`specfuse.vehicle.quadrotor`: its own mixer (each
rotor's force and torque summed), rotation by the exponential map, semi-implicit Euler at 1 kHz,
isotropic linear drag, and no battery. Neither the stack nor the trial is edited to fly it: that
is the contract ``docs/ARCHITECTURE.md`` offers a user with a simulator of their own.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conformance import check_plant
from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.messages import RigidBodyState
from specfuse.core.params import VehicleModel
from specfuse.scenario import load_scenario
from specfuse.sim.trial import Outcome, TrialOptions, TrialSeeds, simulate
from specfuse.stack.compose import build_stack
from specfuse.stack.config import StackConfig
from specfuse.vehicle.quadrotor import X40
from specfuse.vehicle.sensors import UavSensors, UavSensorSpec
from specfuse.world.build import build_world


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _quaternion(r: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a proper rotation by the trace formula (the body never turns half a turn here)."""
    w = 0.5 * math.sqrt(max(1.0 + np.trace(r), 1e-12))
    return np.array([w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w)])


class SimpleRigidBody:
    """A quadrotor in about sixty lines: four lagged rotors on an X frame, a rigid body, linear drag."""

    drag_nspm = 0.3
    substep_s = 0.001

    def __init__(self, vehicle: VehicleModel) -> None:
        self._vehicle = vehicle
        a = vehicle.arm_length_m / math.sqrt(2.0)
        self._rotors = np.array([[a, a, 0.0], [-a, a, 0.0], [-a, -a, 0.0], [a, -a, 0.0]])  # FL, RL, RR, FR
        self._spin = np.array([1.0, -1.0, 1.0, -1.0])  # FL and RR turn counter-clockwise seen from above
        self._inertia = np.diag(vehicle.inertia_kgm2)
        self.reset(np.zeros(3), np.zeros(3), 0.0)

    @property
    def vehicle(self) -> VehicleModel:
        return self._vehicle

    @property
    def body(self) -> RigidBodyState:
        return RigidBodyState(self._p.copy(), self._v.copy(), _quaternion(self._r), self._w.copy())

    def reset(self, position_m, velocity_mps, yaw_rad, battery_soc=1.0) -> None:
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        self._p, self._v = np.array(position_m, float), np.array(velocity_mps, float)
        self._r = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self._w = np.zeros(3)
        self._thrust = np.full(4, self._vehicle.hover_thrust_n)

    def _forces(self, wind: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body-frame force (thrust and drag) and moment."""
        force = np.array([0.0, 0.0, self._thrust.sum()]) - self.drag_nspm * (self._r.T @ (self._v - wind))
        moment = sum(np.cross(r, [0.0, 0.0, t]) for r, t in zip(self._rotors, self._thrust))
        moment = moment + np.array([0.0, 0.0, -self._vehicle.yaw_moment_coeff_m * float(self._spin @ self._thrust)])
        return force, moment

    def step(self, motor_thrusts_n, dt_s, wind, t_s) -> None:
        command = np.clip(np.asarray(motor_thrusts_n, float), 0.0, self._vehicle.thrust_max_n)
        n = max(1, round(dt_s / self.substep_s))
        h = dt_s / n
        decay = math.exp(-h / self._vehicle.motor_time_constant_s)
        for i in range(n):
            air = np.asarray(wind(np.array([t_s + i * h]), self._p), float)[0]
            self._thrust = command + (self._thrust - command) * decay
            force, moment = self._forces(air)
            accel = self._r @ force / self._vehicle.mass_kg - [0.0, 0.0, GRAVITY_MPS2]
            self._w = self._w + h * np.linalg.solve(self._inertia, moment - np.cross(self._w, self._inertia @ self._w))
            self._v = self._v + h * accel
            self._p = self._p + h * self._v
            angle = np.linalg.norm(self._w) * h
            k = _hat(self._w / max(np.linalg.norm(self._w), 1e-12))
            self._r = self._r @ (np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k)

    def specific_force_body(self, wind_mps) -> np.ndarray:
        return self._forces(np.asarray(wind_mps, float))[0] / self._vehicle.mass_kg

    def battery_voltage_v(self) -> float:
        return 25.0  # a tethered supply: the battery rule never fires


def test_the_simple_rigid_body_conforms():
    check_plant(lambda: SimpleRigidBody(X40.vehicle))


@pytest.mark.slow
def test_the_stack_lands_a_plant_written_elsewhere():
    scenario = load_scenario("paper-sim")
    options = TrialOptions(warmup_s=150.0, max_flight_s=60.0)
    world = build_world(scenario, 5, options.warmup_s + 605.0)
    plant = SimpleRigidBody(X40.vehicle)
    spec = UavSensorSpec()
    stack = build_stack(StackConfig(), plant.vehicle, world.deck_sensor, world.deck_geometry, spec.camera_offset_body_m)
    sensors = UavSensors(spec, np.random.default_rng(TrialSeeds.of(5).sensors), options.dt_s)
    try:
        result = simulate(world, plant, stack, sensors, seed=5, options=options, method="specfuse")
    finally:
        stack.close()
    assert result.outcome is Outcome.LANDED, (result.outcome, result.events)
    assert result.touchdown.deviation_m < 0.05
    assert [e["to"] for e in result.events][:3] == ["track", "descend", "touchdown"]
