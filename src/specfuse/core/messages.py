"""The messages that cross the onboard stack's boundary: sensor samples in, the vehicle's true state for plants.

All SI, world ENU and body FLU (:mod:`specfuse.core.conventions`); every sample carries the time
it was measured, so a delayed message is applied where it belongs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["DeckSample", "GnssSample", "ImuSample", "RigidBodyState", "SensorFrame", "TagSample"]


@dataclass(frozen=True)
class ImuSample:
    """IMU/AHRS sample at ``t_s`` (s): accelerometer (3,) m/s^2, gyro (3,) rad/s, body FLU; AHRS quaternion (4,)."""

    t_s: float
    accel_body_mps2: np.ndarray
    gyro_body_radps: np.ndarray
    attitude_quat: np.ndarray


@dataclass(frozen=True)
class GnssSample:
    """One GNSS fix captured at ``t_measured_s`` (s): position (3,) m and velocity (3,) m/s, world ENU."""

    t_measured_s: float
    position_m: np.ndarray
    velocity_mps: np.ndarray


@dataclass(frozen=True)
class TagSample:
    """One tag detection from the frame exposed at ``t_measured_s`` (s).

    ``tag_in_camera_m`` (3,) is the pad centre relative to the camera's optical centre in body FLU
    axes, m (noisy); ``range_m`` is its norm. World position of the pad:
    ``position + R (camera_offset + tag_in_camera)``.
    """

    t_measured_s: float
    tag_in_camera_m: np.ndarray
    range_m: float


@dataclass(frozen=True)
class SensorFrame:
    """What the onboard stack receives in one control cycle: this cycle's IMU sample and the delivered fixes."""

    imu: ImuSample
    gnss: tuple[GnssSample, ...]
    tags: tuple[TagSample, ...]


@dataclass(frozen=True, slots=True)
class DeckSample:
    """One sample of the deck's IMU/GNSS unit, measured at ``t_s`` (s); NaN marks a channel with no valid value.

    Attributes
    ----------
    attitude_rad : roll, pitch, heading (rad; ZYX Euler angles of the deck, heading from east).
    gyro_body_radps : body rates (rad/s, deck FLU).
    specific_force_body_mps2 : accelerometer (m/s^2, deck FLU; gravity is not sensed, so level and
        at rest it reads ``(0, 0, +g)``).
    gnss_position_m : the unit's antenna position (m, world ENU).
    """

    t_s: float
    attitude_rad: tuple[float, float, float]
    gyro_body_radps: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    specific_force_body_mps2: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    gnss_position_m: tuple[float, float, float] = (math.nan, math.nan, math.nan)

    @classmethod
    def from_channels(cls, t_s: float, channels: np.ndarray) -> DeckSample:
        """From the twelve channels in the order attitude, gyro, specific force, GNSS position."""
        v = np.asarray(channels, dtype=float).tolist()
        if len(v) != 12:
            raise ValueError(f"deck sample: need 12 channels (attitude, gyro, specific force, GNSS), got {len(v)}")
        return cls(float(t_s), tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:9]), tuple(v[9:12]))

    def channels(self) -> list[float]:
        """The twelve channels as plain floats, in the order of :meth:`from_channels`."""
        return [*self.attitude_rad, *self.gyro_body_radps, *self.specific_force_body_mps2, *self.gnss_position_m]


@dataclass(frozen=True)
class RigidBodyState:
    """A vehicle's true pose and twist, as a plant reports it: what its sensors measure and a touchdown is judged on.

    ``position_m`` and ``velocity_mps`` (3,) world ENU at the centre of gravity; ``quaternion`` (4,)
    ``R_WB``; ``body_rate_radps`` (3,) body FLU.
    """

    position_m: np.ndarray
    velocity_mps: np.ndarray
    quaternion: np.ndarray
    body_rate_radps: np.ndarray

    def toward(self, other: RigidBodyState, fraction: float) -> RigidBodyState:
        """The state ``fraction`` of the way to ``other`` (linear, the quaternion renormalised): a contact between steps."""
        q = self.quaternion + fraction * (other.quaternion - self.quaternion)
        return RigidBodyState(
            self.position_m + fraction * (other.position_m - self.position_m),
            self.velocity_mps + fraction * (other.velocity_mps - self.velocity_mps),
            q / np.linalg.norm(q),
            self.body_rate_radps + fraction * (other.body_rate_radps - self.body_rate_radps),
        )
