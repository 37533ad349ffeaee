"""The UAV's onboard sensors, simulated from the true plant state: IMU with AHRS, RTK-GNSS, deck tag camera.

Frames and units follow :mod:`specfuse.core.conventions` (world ENU, body FLU, quaternion ``(w, x, y, z)``
rotating body vectors into the world, SI units).

IMU and AHRS
    Sampled once per control cycle at the centre of gravity: accelerometer = specific force (body)
    + bias + white noise, gyro = body rate + bias + white noise; the biases are constant over a
    trial, drawn once per axis from ``N(0, sigma)``. The autopilot's attitude output is the true
    attitude followed by a small random body-frame rotation ``exp(delta)``, ``delta ~ N(0, sigma^2 I)``,
    independent per sample.
GNSS
    Position and velocity of the centre of gravity (the antenna lever arm is not modelled), white
    noise per axis (vertical position noisier), captured at ``gnss_rate_hz`` and delivered
    ``gnss_latency_s`` later.
Tag camera
    A downward camera (optical axis along body ``-z``) at ``camera_offset_body_m`` detects the
    nested fiducial at the pad centre. A measurement is the pad centre relative to the camera's
    optical centre expressed in body FLU axes (the camera frame here is the body frame translated
    to the camera): ``R^T (pad - position) - camera_offset``, plus white noise per axis of
    standard deviation ``base + slope * range**2`` (position only: the tag's orientation is not
    reported). A detection needs the pad centre inside the view cone, the range within
    ``[min, max]``, the camera on the upper side of the deck plane (the tag faces up), no random
    dropout and no forced outage.

Delivery
    Captures happen on the control clock: at the first cycle whose time has reached the next
    scheduled capture instant, after which the schedule advances by one period (so a sensor
    faster than the control loop is capped at the control rate). A capture is released in the
    first frame whose time has reached capture time + latency; each sample carries its capture
    time. A capture draws its random numbers whether or not the tag is seen, so which numbers feed
    which measurement depends only on the seed and the cycle count, not on the geometry.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from typing import Annotated

from pydantic import Field

from specfuse.core.config import NonNegative, Positive, config
from specfuse.core.geometry import quat_elements
from specfuse.core.messages import GnssSample, ImuSample, RigidBodyState, SensorFrame, TagSample

__all__ = ["UavSensorSpec", "UavSensors"]

_EPS_S = 1e-9
"""Tolerance on the control clock, s (cycle times are sums of floats)."""


@config
class UavSensorSpec:
    """Noise, rates, latencies and geometry of the UAV's sensors; defaults a small RTK-GNSS quadrotor.

    Attributes
    ----------
    imu_accel_noise_mps2, imu_gyro_noise_radps : float
        White noise per axis and per sample (the IMU is sampled once per control cycle), m/s^2 and rad/s.
    imu_accel_bias_mps2, imu_gyro_bias_radps : float
        Standard deviation of the constant per-trial bias, drawn once per axis, m/s^2 and rad/s.
    ahrs_attitude_noise_rad : float
        Standard deviation per body axis of the small random rotation applied to the true attitude, rad.
    gnss_rate_hz, gnss_latency_s : float
        GNSS capture rate, Hz, and the delay from capture to delivery, s.
    gnss_noise_m, gnss_vertical_noise_m, gnss_velocity_noise_mps : float
        GNSS white noise per axis: horizontal and vertical position, m, and velocity, m/s.
    tag_rate_hz, tag_latency_s : float
        Camera frame rate, Hz, and the delay from exposure to delivery of a detection, s.
    tag_fov_half_angle_rad : float
        Half angle of the view cone around the optical axis (body ``-z``), rad, in ``(0, pi]``.
    tag_min_range_m, tag_max_range_m : float
        Detection range limits, m (the nested fiducial's small inner tag is still seen at the minimum).
    tag_noise_base_m, tag_noise_slope_1pm : float
        Position noise per axis ``base + slope * range**2``, m and 1/m.
    tag_dropout_probability : float
        Probability that a frame with the tag in view yields no detection, independent per frame, ``[0, 1)``.
    tag_outages_s : tuple of (float, float)
        Forced no-detection windows ``[start, end)`` of capture time, s, for fault tests.
    camera_offset_body_m : tuple of float
        Camera optical centre relative to the centre of gravity, body FLU, m.
    """

    imu_accel_noise_mps2: NonNegative = 0.05
    imu_gyro_noise_radps: NonNegative = 0.005
    imu_accel_bias_mps2: NonNegative = 0.02
    imu_gyro_bias_radps: NonNegative = 0.002
    ahrs_attitude_noise_rad: NonNegative = 0.003
    gnss_rate_hz: Positive = 10.0
    gnss_latency_s: NonNegative = 0.1
    gnss_noise_m: NonNegative = 0.02
    gnss_vertical_noise_m: NonNegative = 0.03
    gnss_velocity_noise_mps: NonNegative = 0.05
    tag_rate_hz: Positive = 30.0
    tag_latency_s: NonNegative = 0.03
    tag_fov_half_angle_rad: Annotated[float, Field(gt=0, le=math.pi)] = 0.70
    tag_min_range_m: NonNegative = 0.08
    tag_max_range_m: Positive = 12.0
    tag_noise_base_m: NonNegative = 0.002
    tag_noise_slope_1pm: NonNegative = 0.002
    tag_dropout_probability: Annotated[float, Field(ge=0, lt=1)] = 0.05
    tag_outages_s: tuple[tuple[float, float], ...] = ()
    camera_offset_body_m: tuple[float, float, float] = (0.0, 0.0, -0.05)

    def __post_init__(self) -> None:
        if self.tag_max_range_m <= self.tag_min_range_m:
            raise ValueError(f"tag_max_range_m={self.tag_max_range_m!r} is invalid; it must be > "
                             f"tag_min_range_m={self.tag_min_range_m!r}")  # fmt: skip
        if any(start >= end for start, end in self.tag_outages_s):
            raise ValueError(f"tag_outages_s={self.tag_outages_s!r} is invalid; each window needs start < end")


class UavSensors:
    """The UAV's sensors for one trial: draws the biases, schedules captures, queues delayed measurements.

    Parameters
    ----------
    spec : UavSensorSpec
        Sensor description.
    rng : numpy.random.Generator
        The only source of randomness (biases, noise, dropouts).
    dt_control_s : float
        Control period, s: :meth:`sample` is expected once per period.
    """

    def __init__(self, spec: UavSensorSpec, rng: np.random.Generator, dt_control_s: float) -> None:
        if not (math.isfinite(dt_control_s) and dt_control_s > 0.0):
            raise ValueError(f"uav sensors: dt_control_s={dt_control_s!r} is invalid; it must be finite and > 0")
        self._spec = spec
        self._rng = rng
        self._dt = float(dt_control_s)
        self._accel_bias = rng.normal(0.0, 1.0, 3) * spec.imu_accel_bias_mps2
        self._gyro_bias = rng.normal(0.0, 1.0, 3) * spec.imu_gyro_bias_radps
        self._imu_sigma = np.array([spec.imu_accel_noise_mps2] * 3 + [spec.imu_gyro_noise_radps] * 3
                                   + [spec.ahrs_attitude_noise_rad] * 3)  # fmt: skip
        self._gnss_sigma = np.array([spec.gnss_noise_m] * 2 + [spec.gnss_vertical_noise_m]
                                    + [spec.gnss_velocity_noise_mps] * 3)  # fmt: skip
        self._camera = tuple(float(c) for c in spec.camera_offset_body_m)
        self._cos_fov = math.cos(spec.tag_fov_half_angle_rad)
        self._outages = tuple((float(a), float(b)) for a, b in spec.tag_outages_s)
        self._next_gnss: float | None = None
        self._next_tag: float | None = None
        self._gnss_queue: deque[tuple[float, GnssSample]] = deque()
        self._tag_queue: deque[tuple[float, TagSample]] = deque()

    @property
    def spec(self) -> UavSensorSpec:
        """The sensor description."""
        return self._spec

    @property
    def accel_bias_mps2(self) -> np.ndarray:
        """This trial's true accelerometer bias (3,), m/s^2, body FLU (for logs and tests)."""
        return self._accel_bias.copy()

    @property
    def gyro_bias_radps(self) -> np.ndarray:
        """This trial's true gyro bias (3,), rad/s, body FLU (for logs and tests)."""
        return self._gyro_bias.copy()

    def sample(
        self,
        t_s: float,
        body: RigidBodyState,
        specific_force_body: np.ndarray,
        pad_position_m: np.ndarray,
        pad_normal: np.ndarray,
    ) -> SensorFrame:
        """Measure the true state at ``t_s`` and deliver what has become available by then.

        Parameters
        ----------
        t_s : float
            Time of this control cycle, s.
        body : RigidBodyState
            The vehicle's true pose and twist.
        specific_force_body : ndarray, shape (3,)
            True specific force at the centre of gravity, m/s^2, body FLU.
        pad_position_m, pad_normal : ndarray, shape (3,)
            True pad centre (tag centre), m, and deck normal (pointing up out of the deck), world ENU.

        Returns
        -------
        SensorFrame
            This cycle's IMU sample and every GNSS fix and tag detection whose capture time plus
            latency is at most ``t_s``, oldest first.
        """
        t = float(t_s)
        spec, rng = self._spec, self._rng
        noise = rng.standard_normal(9) * self._imu_sigma
        accel = np.asarray(specific_force_body, dtype=float) + self._accel_bias + noise[0:3]
        gyro = body.body_rate_radps + self._gyro_bias + noise[3:6]
        qw, qx, qy, qz = body.quaternion.tolist()
        dx, dy, dz = noise[6:9].tolist()
        angle = math.sqrt(dx * dx + dy * dy + dz * dz)
        half = 0.5 * angle
        s = math.sin(half) / angle if angle > 0.0 else 0.5
        ew, ex, ey, ez = math.cos(half), s * dx, s * dy, s * dz  # exp(delta / 2), body-frame perturbation
        attitude = np.array([
            qw * ew - qx * ex - qy * ey - qz * ez,
            qw * ex + qx * ew + qy * ez - qz * ey,
            qw * ey - qx * ez + qy * ew + qz * ex,
            qw * ez + qx * ey - qy * ex + qz * ew,
        ])  # fmt: skip
        imu = ImuSample(t, accel, gyro, attitude)

        if self._next_gnss is None:
            self._next_gnss = t
            self._next_tag = t
        if self._next_gnss <= t + _EPS_S:
            while self._next_gnss <= t + _EPS_S:
                self._next_gnss += 1.0 / spec.gnss_rate_hz
            g = rng.standard_normal(6) * self._gnss_sigma
            fix = GnssSample(t, body.position_m + g[0:3], body.velocity_mps + g[3:6])
            self._gnss_queue.append((t + spec.gnss_latency_s, fix))
        if self._next_tag <= t + _EPS_S:
            while self._next_tag <= t + _EPS_S:
                self._next_tag += 1.0 / spec.tag_rate_hz
            tag = self._detect(t, body, qw, qx, qy, qz, pad_position_m, pad_normal)
            if tag is not None:
                self._tag_queue.append((t + spec.tag_latency_s, tag))

        return SensorFrame(imu, self._release(self._gnss_queue, t), self._release(self._tag_queue, t))

    def _detect(
        self, t: float, body: RigidBodyState, qw: float, qx: float, qy: float, qz: float,
        pad_position_m: np.ndarray, pad_normal: np.ndarray,
    ) -> TagSample | None:  # fmt: skip
        """The tag detection of a frame exposed at ``t``, or ``None``; always draws 3 normals and 1 uniform."""
        spec = self._spec
        noise = self._rng.standard_normal(3)
        dropped = self._rng.random() < spec.tag_dropout_probability
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_elements(qw, qx, qy, qz)
        px, py, pz = body.position_m.tolist()
        tx, ty, tz = np.asarray(pad_position_m, dtype=float).tolist()
        nx, ny, nz = np.asarray(pad_normal, dtype=float).tolist()
        cx, cy, cz = self._camera
        wx, wy, wz = tx - px, ty - py, tz - pz  # pad relative to the CG, world
        bx = r00 * wx + r10 * wy + r20 * wz - cx  # pad relative to the camera, body axes
        by = r01 * wx + r11 * wy + r21 * wz - cy
        bz = r02 * wx + r12 * wy + r22 * wz - cz
        distance = math.sqrt(bx * bx + by * by + bz * bz)
        # camera minus pad, world: (R c) - (pad - CG); the tag is seen only from the normal's side
        height = (r00 * cx + r01 * cy + r02 * cz - wx) * nx + (r10 * cx + r11 * cy + r12 * cz - wy) * ny \
            + (r20 * cx + r21 * cy + r22 * cz - wz) * nz
        visible = (
            spec.tag_min_range_m <= distance <= spec.tag_max_range_m
            and -bz >= self._cos_fov * distance
            and height > 0.0
            and not dropped
            and not any(a <= t < b for a, b in self._outages)
        )
        if not visible:
            return None
        sigma = spec.tag_noise_base_m + spec.tag_noise_slope_1pm * distance * distance
        measured = np.array([bx, by, bz]) + sigma * noise
        return TagSample(t, measured, float(math.sqrt(float(measured @ measured))))

    @staticmethod
    def _release(queue: deque, t: float) -> tuple:
        """Pop and return, oldest first, the queued samples whose release time has been reached by ``t``."""
        if not queue or queue[0][0] > t + _EPS_S:
            return ()
        out = []
        while queue and queue[0][0] <= t + _EPS_S:
            out.append(queue.popleft()[1])
        return tuple(out)
