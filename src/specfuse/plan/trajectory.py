"""The planner's output: a piecewise-cubic (constant-jerk) trajectory and its flat outputs in SE(3).

Differential flatness of the quadrotor: the thrust axis is ``b3 = (a + g e_z) / |a + g e_z|``, the
body x axis is the heading direction ``(cos psi, sin psi, 0)`` made orthogonal to it (the construction
of :class:`specfuse.control.attitude.GeometricController`), and the collective thrust is
``m |a + g e_z|``. With the thrust split evenly over the motors plus ``thrust_margin_n`` for
attitude control, each motor needs ``m |a + g e_z| / n_motors + thrust_margin_n``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, NamedTuple

import numpy as np
from pydantic import Field

from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.config import NonNegative, Positive, PositiveInt, config
from specfuse.core.geometry import matrix_to_quat
from specfuse.core.params import VehicleModel


@config
class FlightLimits:
    """Kinematic and actuator limits the plan must respect (defaults: the X40 quadrotor).

    ``max_speed_mps`` 4 and ``max_accel_mps2`` 3 keep the reference inside the MPC's
    acceleration box (4 m/s^2 horizontally, -3..6 vertically) with room for disturbance
    rejection; ``max_tilt_rad`` 45 deg and ``motor_thrust_max_n`` 15 N are the paper's
    constraints; ``thrust_margin_n`` 2 N per motor is kept for attitude control.
    """

    max_speed_mps: Positive = 4.0
    max_accel_mps2: Positive = 3.0
    max_tilt_rad: Annotated[float, Field(gt=0, lt=0.5 * math.pi)] = math.radians(45.0)
    mass_kg: Positive = 1.8
    n_motors: PositiveInt = 4
    motor_thrust_max_n: Positive = 15.0
    thrust_margin_n: NonNegative = 2.0

    def __post_init__(self) -> None:
        if self.thrust_margin_n >= self.motor_thrust_max_n:
            raise ValueError(f"thrust_margin_n={self.thrust_margin_n!r} must be in [0, motor_thrust_max_n)")
        if self.mass_kg * GRAVITY_MPS2 / self.n_motors + self.thrust_margin_n >= self.motor_thrust_max_n:
            raise ValueError(f"mass_kg={self.mass_kg!r} cannot hover within motor_thrust_max_n")

    @classmethod
    def from_vehicle(cls, vehicle: VehicleModel, **kwargs) -> FlightLimits:
        """Mass and motor limit from the vehicle model."""
        return cls(mass_kg=vehicle.mass_kg, motor_thrust_max_n=vehicle.thrust_max_n, **kwargs)

    @property
    def max_specific_thrust_mps2(self) -> float:
        """Largest ``|a + g e_z|`` the motors allow, m/s^2."""
        return self.n_motors * (self.motor_thrust_max_n - self.thrust_margin_n) / self.mass_kg


def motor_thrust_n(accel_mps2: np.ndarray, limits: FlightLimits) -> np.ndarray:
    """Per-motor thrust (...) the acceleration (..., 3) needs, even split plus margin, N."""
    f = np.asarray(accel_mps2, float) + np.array([0.0, 0.0, GRAVITY_MPS2])
    return limits.mass_kg * np.linalg.norm(f, axis=-1) / limits.n_motors + limits.thrust_margin_n


def tilt_rad(accel_mps2: np.ndarray) -> np.ndarray:
    """Angle between the thrust axis the acceleration needs and the vertical (...), rad."""
    f = np.asarray(accel_mps2, float) + np.array([0.0, 0.0, GRAVITY_MPS2])
    return np.arctan2(np.hypot(f[..., 0], f[..., 1]), f[..., 2])


def flat_rotation(accel_mps2: np.ndarray, yaw_rad: float | np.ndarray) -> np.ndarray:
    """``R_WB`` (K, 3, 3) for accelerations (K, 3) and heading(s) by differential flatness."""
    a = np.atleast_2d(np.asarray(accel_mps2, float))
    f = a + np.array([0.0, 0.0, GRAVITY_MPS2])
    b3 = f / np.maximum(np.linalg.norm(f, axis=1, keepdims=True), 1e-9)
    psi = np.broadcast_to(np.asarray(yaw_rad, float), (a.shape[0],))
    xc = np.stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)], axis=1)
    b2 = np.cross(b3, xc)
    n2 = np.linalg.norm(b2, axis=1, keepdims=True)
    b2 = np.where(n2 > 1e-6, b2 / np.maximum(n2, 1e-12), np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)], 1))
    b1 = np.cross(b2, b3)
    return np.stack([b1, b2, b3], axis=2)


class TrajectorySample(NamedTuple):
    """Flat outputs at the sampled times: position, velocity, acceleration (…, 3), quaternion (…, 4)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    quaternion: np.ndarray


@dataclass(frozen=True)
class Trajectory:
    """Constant jerk between knots: ``times`` (n+1,) s, knot ``position``/``velocity``/``acceleration``
    (n+1, 3), ``jerk`` (n, 3) on each segment, and the heading ``yaw_rad`` the attitude is built with.

    Before the first knot the start state is held; after the last the trajectory coasts at the
    final velocity with zero acceleration (a plan ends moving with the pad, ``a = 0``). The arrays
    are read at construction into a per-segment table for sampling: do not modify them afterwards.
    """

    times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        n = self.times.size - 1
        if n < 1 or np.any(np.diff(self.times) <= 0):
            raise ValueError("trajectory: times must hold at least two strictly increasing knots")
        for name, rows in (("position", n + 1), ("velocity", n + 1), ("acceleration", n + 1), ("jerk", n)):
            if getattr(self, name).shape != (rows, 3):
                raise ValueError(f"trajectory: {name} must have shape ({rows}, 3)")
        # Each segment's start state and jerk side by side (n, 12), so sampling gathers once.
        segments = np.hstack([self.position[:-1], self.velocity[:-1], self.acceleration[:-1], self.jerk])
        segments.setflags(write=False)
        object.__setattr__(self, "_segments", segments)

    @property
    def t_start_s(self) -> float:
        return float(self.times[0])

    @property
    def t_end_s(self) -> float:
        return float(self.times[-1])

    def kinematics(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration at ``t``: (3,) each for a scalar, (K, 3) for (K,)."""
        ts = np.asarray(t, float)
        tt = np.atleast_1d(ts)
        times = self.times
        k = times.searchsorted(tt, side="right") - 1
        np.maximum(k, 0, out=k)
        np.minimum(k, times.size - 2, out=k)
        t0 = times[k]
        tau = np.minimum(np.maximum(tt - t0, 0.0), times[k + 1] - t0)[:, None]
        seg = self._segments[k]  # one gather for the segment's start state and jerk
        p0, v0, a0, j = seg[:, 0:3], seg[:, 3:6], seg[:, 6:9], seg[:, 9:12]
        tau2 = tau**2
        p = p0 + v0 * tau + a0 * tau2 / 2.0 + j * tau**3 / 6.0
        v = v0 + a0 * tau + j * tau2 / 2.0
        a = a0 + j * tau
        if tt.size and tt.max() > times[-1]:
            after = tt > times[-1]
            dt = (tt[after] - times[-1])[:, None]
            p[after] = self.position[-1] + self.velocity[-1] * dt
            v[after] = self.velocity[-1]
            a[after] = 0.0
        if ts.ndim == 0:
            return p[0], v[0], a[0]
        return p, v, a

    def sample(self, t: np.ndarray | float) -> TrajectorySample:
        """``(p, v, a, quaternion)`` at ``t`` (scalar or (K,)), the attitude by flatness with ``yaw_rad``."""
        p, v, a = self.kinematics(t)
        q = matrix_to_quat(flat_rotation(np.atleast_2d(a), self.yaw_rad))
        return TrajectorySample(p, v, a, q[0] if np.ndim(t) == 0 else q)

    def roll_pitch(self, t: np.ndarray) -> np.ndarray:
        """ZYX roll and pitch (K, 2) of the flat attitude at ``t`` (K,), rad."""
        _, _, a = self.kinematics(np.atleast_1d(np.asarray(t, float)))
        r = flat_rotation(a, self.yaw_rad)
        return np.stack([np.arctan2(r[:, 2, 1], r[:, 2, 2]), -np.arcsin(np.clip(r[:, 2, 0], -1.0, 1.0))], axis=1)

    def length_m(self, step_s: float = 0.02) -> float:
        """Arc length, m (sampled every ``step_s``)."""
        t = np.linspace(self.t_start_s, self.t_end_s, max(2, int(math.ceil((self.t_end_s - self.t_start_s) / step_s)) + 1))
        p, _, _ = self.kinematics(t)
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())

    @classmethod
    def brake(cls, t0: float, position: np.ndarray, velocity: np.ndarray, decel_mps2: float, yaw_rad: float = 0.0) -> Trajectory:
        """Stop from ``velocity`` at constant deceleration, then hold the stopping point (a hover)."""
        p0, v0 = np.asarray(position, float), np.asarray(velocity, float)
        speed = float(np.linalg.norm(v0))
        dur = max(speed / decel_mps2, 0.05)
        a = -v0 / dur
        p1 = p0 + v0 * dur + 0.5 * a * dur**2
        zero = np.zeros(3)
        # Constant deceleration, then a (tiny) segment that removes it so the hold has a = 0.
        times = np.array([t0, t0 + dur, t0 + dur + 1e-3])
        return cls(times, np.stack([p0, p1, p1]), np.stack([v0, zero, zero]), np.stack([a, a, zero]),
                   np.stack([zero, -a / 1e-3]), float(yaw_rad))  # fmt: skip
