"""The UAV's onboard sensors, simulated from the true plant state: IMU with AHRS, RTK-GNSS, deck tag camera.

Frames and units follow :mod:`specfuse.conventions` (world ENU, body FLU, quaternion ``(w, x, y, z)``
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
import numbers
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from specfuse.errors import InputError
from specfuse.vehicle.quadrotor import BODY_RATE, POSITION, QUATERNION, VELOCITY

_EPS_S = 1e-9
"""Tolerance on the control clock, s (cycle times are sums of floats)."""


def _real(value: object, ok: Callable[[float], bool]) -> bool:
    """Whether ``value`` is a finite real number (not a bool) that satisfies ``ok``."""
    return (
        isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value) and ok(float(value))
    )


@dataclass(frozen=True)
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

    imu_accel_noise_mps2: float = 0.05
    imu_gyro_noise_radps: float = 0.005
    imu_accel_bias_mps2: float = 0.02
    imu_gyro_bias_radps: float = 0.002
    ahrs_attitude_noise_rad: float = 0.003
    gnss_rate_hz: float = 10.0
    gnss_latency_s: float = 0.1
    gnss_noise_m: float = 0.02
    gnss_vertical_noise_m: float = 0.03
    gnss_velocity_noise_mps: float = 0.05
    tag_rate_hz: float = 30.0
    tag_latency_s: float = 0.03
    tag_fov_half_angle_rad: float = 0.70
    tag_min_range_m: float = 0.08
    tag_max_range_m: float = 12.0
    tag_noise_base_m: float = 0.002
    tag_noise_slope_1pm: float = 0.002
    tag_dropout_probability: float = 0.05
    tag_outages_s: tuple[tuple[float, float], ...] = ()
    camera_offset_body_m: tuple[float, float, float] = (0.0, 0.0, -0.05)

    def __post_init__(self) -> None:
        def bad(name: str, rule: str) -> InputError:
            return InputError(f"uav sensors: {name}={getattr(self, name)!r} is invalid; it must be {rule}")

        special = {"gnss_rate_hz", "tag_rate_hz", "tag_fov_half_angle_rad", "tag_max_range_m",
                   "tag_dropout_probability", "tag_outages_s", "camera_offset_body_m"}  # fmt: skip
        for f in fields(self):
            if f.name not in special and not _real(getattr(self, f.name), lambda v: v >= 0.0):
                raise bad(f.name, "finite and >= 0")
        for name in ("gnss_rate_hz", "tag_rate_hz"):
            if not _real(getattr(self, name), lambda v: v > 0.0):
                raise bad(name, "finite and > 0")
        if not _real(self.tag_fov_half_angle_rad, lambda v: 0.0 < v <= math.pi):
            raise bad("tag_fov_half_angle_rad", "in (0, pi]")
        if not _real(self.tag_max_range_m, lambda v: v > self.tag_min_range_m):
            raise bad("tag_max_range_m", f"finite and > tag_min_range_m={self.tag_min_range_m!r}")
        if not _real(self.tag_dropout_probability, lambda v: 0.0 <= v < 1.0):
            raise bad("tag_dropout_probability", "in [0, 1)")
        try:
            windows = np.asarray(self.tag_outages_s, dtype=float).reshape(-1, 2)
        except (TypeError, ValueError):
            raise bad("tag_outages_s", "a sequence of (start, end) pairs in s") from None
        if len(self.tag_outages_s) != windows.shape[0] or not (
            np.isfinite(windows).all() and (windows[:, 0] < windows[:, 1]).all()
        ):
            raise bad("tag_outages_s", "a sequence of finite (start, end) pairs with start < end")
        try:
            offset = np.asarray(self.camera_offset_body_m, dtype=float)
        except (TypeError, ValueError):
            raise bad("camera_offset_body_m", "three finite values (x, y, z) in m") from None
        if offset.shape != (3,) or not np.isfinite(offset).all():
            raise bad("camera_offset_body_m", "three finite values (x, y, z) in m")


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
        if not _real(dt_control_s, lambda v: v > 0.0):
            raise InputError(f"uav sensors: dt_control_s={dt_control_s!r} is invalid; it must be finite and > 0")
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
        state: np.ndarray,
        specific_force_body: np.ndarray,
        pad_position_m: np.ndarray,
        pad_normal: np.ndarray,
    ) -> SensorFrame:
        """Measure the true state at ``t_s`` and deliver what has become available by then.

        Parameters
        ----------
        t_s : float
            Time of this control cycle, s.
        state : ndarray, shape (18,)
            True plant state (layout in :mod:`specfuse.vehicle.quadrotor`).
        specific_force_body : ndarray, shape (3,)
            True specific force at the centre of gravity, m/s^2, body FLU
            (:meth:`~specfuse.vehicle.quadrotor.Quadrotor.specific_force_body`).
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
        gyro = state[BODY_RATE] + self._gyro_bias + noise[3:6]
        qw, qx, qy, qz = state[QUATERNION].tolist()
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
            fix = GnssSample(t, state[POSITION] + g[0:3], state[VELOCITY] + g[3:6])
            self._gnss_queue.append((t + spec.gnss_latency_s, fix))
        if self._next_tag <= t + _EPS_S:
            while self._next_tag <= t + _EPS_S:
                self._next_tag += 1.0 / spec.tag_rate_hz
            tag = self._detect(t, state, qw, qx, qy, qz, pad_position_m, pad_normal)
            if tag is not None:
                self._tag_queue.append((t + spec.tag_latency_s, tag))

        return SensorFrame(imu, self._release(self._gnss_queue, t), self._release(self._tag_queue, t))

    def _detect(
        self, t: float, state: np.ndarray, qw: float, qx: float, qy: float, qz: float,
        pad_position_m: np.ndarray, pad_normal: np.ndarray,
    ) -> TagSample | None:  # fmt: skip
        """The tag detection of a frame exposed at ``t``, or ``None``; always draws 3 normals and 1 uniform."""
        spec = self._spec
        noise = self._rng.standard_normal(3)
        dropped = self._rng.random() < spec.tag_dropout_probability
        r00, r01, r02 = 1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy)
        r10, r11, r12 = 2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx)
        r20, r21, r22 = 2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)
        px, py, pz = state[POSITION].tolist()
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
