"""What the flight software is told about its vehicle and its deck: parameter types, not the plant.

A real vehicle's flight computer is configured with these (its airframe's mass, inertia, mixer and
motor limits; where the deck sensor and the pad sit; how noisy the deck sensor is); the simulator
derives them from the plant and the scenario it simulates.
"""

from __future__ import annotations

import math

import numpy as np

from specfuse.core.config import NonNegative, Positive, config
from specfuse.core.conventions import GRAVITY_MPS2

__all__ = ["DeckGeometry", "DeckSensorModel", "VehicleModel"]

Vector3 = tuple[float, float, float]

_MOTOR_XY_SIGN = np.array([[1.0, -1.0, -1.0, 1.0], [1.0, 1.0, -1.0, -1.0]])
"""Signs of the motors' body ``x`` (row 0) and ``y`` (row 1) coordinates, each ``arm_length_m / sqrt(2)``."""
_YAW_SIGN = np.array([-1.0, 1.0, -1.0, 1.0])
"""Yaw moment per unit ``k_m T`` of each motor (reaction to its spin: 0, 2 counter-clockwise)."""


@config
class VehicleModel:
    """A quadrotor X frame as its controllers see it (SI, body FLU at the centre of gravity).

    Motor ``i`` sits at azimuth ``45 + 90 i`` deg counter-clockwise from the nose, ``arm_length_m``
    from the CG in the rotor plane: 0 front-left, 1 rear-left, 2 rear-right, 3 front-right; motors
    0 and 2 spin counter-clockwise seen from above, so the yaw moment is ``k_m (-T0 + T1 - T2 + T3)``.

    Attributes
    ----------
    mass_kg : take-off mass including the battery, kg.
    inertia_kgm2 : principal moments of inertia ``(Ixx, Iyy, Izz)``, kg m^2.
    arm_length_m : CG to each motor axis along the frame diagonals, m.
    thrust_max_n : largest thrust of one motor, N (the smallest is 0).
    motor_time_constant_s : first-order lag from commanded to produced thrust, s.
    yaw_moment_coeff_m : rotor drag torque per newton of thrust ``k_m``, N m/N.
    leg_tips_body_m : the four landing-gear contact points, m.
    """

    mass_kg: Positive
    inertia_kgm2: tuple[Positive, Positive, Positive]
    arm_length_m: Positive
    thrust_max_n: Positive
    motor_time_constant_s: Positive
    yaw_moment_coeff_m: Positive
    leg_tips_body_m: tuple[Vector3, Vector3, Vector3, Vector3]

    def __post_init__(self) -> None:
        small, middle, large = sorted(self.inertia_kgm2)
        if small + middle < large:
            raise ValueError(f"inertia_kgm2={self.inertia_kgm2!r} is invalid; no rigid body has it "
                             "(the two smaller moments must add up to at least the largest)")  # fmt: skip
        if 4.0 * self.thrust_max_n <= self.mass_kg * GRAVITY_MPS2:
            raise ValueError(f"thrust_max_n={self.thrust_max_n!r} is invalid; four motors cannot lift "
                             f"mass_kg={self.mass_kg!r}")  # fmt: skip

    @property
    def hover_thrust_n(self) -> float:
        """Thrust of each motor in hover, ``m g / 4``, N."""
        return self.mass_kg * GRAVITY_MPS2 / 4.0

    @property
    def gear_height_m(self) -> float:
        """Height of the CG above the lowest leg tip when level, m."""
        return -float(np.min(np.asarray(self.leg_tips_body_m)[:, 2]))

    def allocation_matrix(self) -> np.ndarray:
        """Mixer ``A`` (4, 4): ``A @ T`` maps motor thrusts (N) to (collective N, roll, pitch, yaw N m).

        Rows: ``sum T_i``; ``sum y_i T_i``; ``-sum x_i T_i``; ``k_m sum s_i T_i`` with ``(x_i, y_i)`` the
        motor positions and ``s = (-1, 1, -1, 1)``.
        """
        d = self.arm_length_m / math.sqrt(2.0) * _MOTOR_XY_SIGN
        return np.vstack([np.ones(4), d[1], -d[0], self.yaw_moment_coeff_m * _YAW_SIGN])

    def motor_positions_body_m(self) -> np.ndarray:
        """The four motor axes' ``(x, y)`` positions (4, 2), m, in motor order."""
        return (self.arm_length_m / math.sqrt(2.0) * _MOTOR_XY_SIGN).T


@config
class DeckSensorModel:
    """The deck IMU/GNSS unit as the deck predictor is told about it: its rate and white-noise levels (SI)."""

    rate_hz: Positive = 50.0
    attitude_noise_rad: NonNegative = 0.05 * math.pi / 180.0
    gyro_noise_radps: NonNegative = 0.1 * math.pi / 180.0
    accel_noise_mps2: NonNegative = 0.02
    gnss_noise_m: NonNegative = 0.02
    gnss_vertical_noise_m: NonNegative = 0.03


@config
class DeckGeometry:
    """Where the pad centre and the deck sensor sit on the vessel, body FLU from its CG (m)."""

    pad_offset_m: Vector3
    imu_offset_m: Vector3
