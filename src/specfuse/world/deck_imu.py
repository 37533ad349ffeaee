"""The deck's IMU/GNSS stream: what the predictor sees instead of the true motion.

Attitude (roll, pitch, heading), body angular rate, body specific force and GNSS position of
the sensor point, sampled on a uniform clock, with white noise, a constant per-run bias on
the inertial channels, and optional per-sample dropouts (every channel NaN) and outliers
(one channel off by ``outlier_sigma`` times its noise).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.messages import DeckSample
from specfuse.scenario import DeckImuSpec
from specfuse.world.vessel import Vessel

__all__ = ["CHANNELS", "DeckImuSamples", "sample_deck_imu"]

CHANNELS = (
    "imu_roll_rad", "imu_pitch_rad", "imu_yaw_rad",
    "gyro_x_radps", "gyro_y_radps", "gyro_z_radps",
    "acc_x_mps2", "acc_y_mps2", "acc_z_mps2",
    "gnss_x_m", "gnss_y_m", "gnss_z_m",
)  # fmt: skip
"""Column names of the twelve measured channels, in :attr:`DeckImuSamples.values` order."""


@dataclass(frozen=True)
class DeckImuSamples:
    """Measured deck samples: ``t`` (n,) s and ``values`` (n, 12) in :data:`CHANNELS` order.

    A dropped sample is a row of NaN. Heading is absolute (ENU azimuth of the bow),
    wrapped to (-pi, pi].
    """

    t: np.ndarray
    values: np.ndarray

    def sample(self, i: int) -> DeckSample:
        """Sample ``i`` as the deck unit sends it."""
        return DeckSample.from_channels(float(self.t[i]), self.values[i])

    def __len__(self) -> int:
        return int(self.t.size)

    def __iter__(self) -> Iterator[DeckSample]:
        """The samples in time order, as the deck unit sends them."""
        return (self.sample(i) for i in range(self.t.size))

    @property
    def attitude_rad(self) -> np.ndarray:
        return self.values[:, 0:3]

    @property
    def gyro_radps(self) -> np.ndarray:
        return self.values[:, 3:6]

    @property
    def specific_force_mps2(self) -> np.ndarray:
        return self.values[:, 6:9]

    @property
    def gnss_position_m(self) -> np.ndarray:
        return self.values[:, 9:12]


def sample_deck_imu(
    vessel: Vessel,
    offset_body_m: np.ndarray,
    spec: DeckImuSpec,
    duration_s: float,
    rng: np.random.Generator,
) -> DeckImuSamples:
    """Simulate the deck sensor at ``offset_body_m`` (FLU from the CG) over ``[0, duration_s)``."""
    t = np.arange(0.0, duration_s, 1.0 / spec.rate_hz)
    state = vessel.point(t, offset_body_m)
    eta = vessel.motions(t)
    gravity_up = np.array([0.0, 0.0, GRAVITY_MPS2])
    specific_force = np.einsum("nji,nj->ni", state.rotation, state.acceleration + gravity_up)
    heading = vessel.heading_rad + eta[:, 5]
    truth = np.column_stack(
        [eta[:, 3], eta[:, 4], heading, state.angular_velocity, specific_force, state.position]
    )
    deg = np.pi / 180.0
    noise = np.array(
        [spec.attitude_noise_deg * deg] * 3
        + [spec.gyro_noise_dps * deg] * 3
        + [spec.accel_noise_mps2] * 3
        + [spec.gnss_noise_m] * 2
        + [spec.gnss_vertical_noise_m]
    )
    bias_sigma = np.zeros(12)
    bias_sigma[3:6] = spec.gyro_bias_dps * deg
    bias_sigma[6:9] = spec.accel_bias_mps2
    values = truth + rng.normal(size=12) * bias_sigma + rng.normal(size=truth.shape) * noise
    n = t.size
    outlier = rng.uniform(size=n) < spec.outlier_prob
    channel = rng.integers(0, 12, size=n)
    sign = rng.choice([-1.0, 1.0], size=n)
    rows = np.flatnonzero(outlier)
    values[rows, channel[rows]] += sign[rows] * spec.outlier_sigma * np.maximum(noise[channel[rows]], 1e-3)
    values[:, 2] = np.angle(np.exp(1j * values[:, 2]))
    values[rng.uniform(size=n) < spec.dropout_prob] = np.nan
    return DeckImuSamples(t, values)
