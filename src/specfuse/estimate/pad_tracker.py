"""Fuse the downward camera's tag fixes with the deck predictor's pad forecast.

The deck predictor knows where the pad is from the deck's own IMU/GNSS (in the deck GNSS's
world frame) and forecasts it well at seconds; the UAV knows where it is from its own GNSS.
Only their difference matters for a landing, and a tag fix measures it directly:
pad = UAV + R (camera offset + tag in camera), to a few millimetres near the deck.

The tracker estimates the forecast's error ``e = tag-derived pad - predicted pad`` and its
rate with a two-state Kalman filter per axis (``e`` integrates ``de``, ``de`` a random walk
of intensity ``rate_noise``). The stack adds ``e + de T (1 - exp(-tau / T))`` to the forecast
``tau`` ahead: the position error now, and a drift that stops growing after ``T``, because the
predictor's short-horizon errors are wave-frequency errors that do not persist. Fixes are
delayed (camera latency): each is compared with the predicted pad and the UAV estimate at its
capture time, from short histories; the filter is propagated to the capture time and the
correction then extrapolated to now.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from specfuse.core.config import Positive, PositiveInt, config
from specfuse.core.geometry import quat_to_matrix
from specfuse.core.messages import TagSample
from specfuse.estimate.estimator import UavEstimate

__all__ = ["PadTracker", "TrackerConfig"]


@config
class TrackerConfig:
    """Tuning of the tag/forecast fusion.

    Attributes
    ----------
    rate_noise : random-walk intensity of the error rate, m/s^2 / sqrt(Hz). 0.07 minimises the flown
        forecast's error at the forecast check's horizon, UAV-relative, on tuning seeds 301-302 of
        paper-sim and sea-state-5-following; a faster rate (0.6) follows each fix's noise and doubles that error
        (``docs/decisions/0015-tag-tracker-rate-noise.md``).
    fix_noise_m : standard deviation of one fix at zero range, m (tag noise plus the UAV estimate's).
    fix_noise_slope_1pm : growth of that standard deviation with the square of the range, 1/m
        (a fiducial's pose error grows with range squared).
    camera_noise_m : standard deviation of the camera's own fix at zero range, m (the tag detector alone,
        growing with range as above): what the forecast check takes out of a fix's squared error. The UAV
        estimate's part of ``fix_noise_m`` is left in, since the corrected forecast shares most of it.
    max_rejects : after this many fixes rejected in a row the filter restarts from the next one
        (it, not the camera, is then the one that is wrong).
    drift_time_s : ``T``, how long a rate error keeps growing into the forecast, s.
    gate_m : a fix whose innovation exceeds this (after the first few) is rejected, m.
    history_s : how long predicted pad positions are kept for delayed fixes, s.
    offset_memory_s : time constant of the slow part of the error (:meth:`PadTracker.offset`), s:
        long against a wave period, so what is left is the frames' offset, not the forecast's wave error.
    """

    rate_noise: Positive = 0.07
    fix_noise_m: Positive = 0.01
    fix_noise_slope_1pm: Positive = 0.002
    camera_noise_m: Positive = 0.002
    max_rejects: PositiveInt = 10
    drift_time_s: Positive = 0.5
    gate_m: Positive = 0.5
    history_s: Positive = 1.0
    offset_memory_s: Positive = 20.0

    def __post_init__(self) -> None:
        if self.camera_noise_m > self.fix_noise_m:
            raise ValueError(f"camera_noise_m={self.camera_noise_m!r} is invalid; it must be at most "
                             f"fix_noise_m={self.fix_noise_m!r} (the camera is one part of a fix's noise)")  # fmt: skip


_RATE_PRIOR_VAR = 0.04
"""Prior variance of the forecast's error rate at a (re)start, (m/s)^2: wave-frequency errors of
the forecast are a few cm at ~1 rad/s, so rates of ~0.2 m/s."""


class PadTracker:
    """Kalman estimate of the forecast's pad error from tag fixes (world ENU, m and m/s).

    ``camera_offset_body_m`` is the camera optical centre, body FLU from the CG, m.
    """

    def __init__(self, camera_offset_body_m: np.ndarray, config: TrackerConfig = TrackerConfig()) -> None:
        self.config = config
        self._camera = np.asarray(camera_offset_body_m, float).reshape(3)
        self._q, self._drift = config.rate_noise**2, config.drift_time_s
        self._gate = config.gate_m
        self._history: deque[tuple[float, np.ndarray]] = deque()
        self._history_s = config.history_s
        self._x = np.zeros((3, 2))  # per axis: error, error rate
        self._p = np.array([1.0, 0.0, 0.0, 0.25])  # shared covariance (all axes alike): p00, p01, p10, p11
        self.last_fix_s = -math.inf
        self.fixes = 0
        self.rejected = 0
        self._rejects_in_row = 0
        self._offset = np.zeros(3)
        self._offset_weight = 0.0
        self._offset_t_s = -math.inf

    def record(self, t_s: float, predicted_pad_m: np.ndarray) -> None:
        """This cycle's predicted pad position (without the correction), kept for delayed fixes."""
        self._history.append((t_s, np.asarray(predicted_pad_m, float)))
        while self._history and self._history[0][0] < t_s - self._history_s:
            self._history.popleft()

    def _predicted_at(self, t_s: float) -> np.ndarray | None:
        best = None
        for t, pad in self._history:
            if t <= t_s + 1e-9:
                best = pad
            else:
                break
        return best if best is not None else (self._history[0][1] if self._history else None)

    def _propagated(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """State and covariance ``dt`` after the last fix (nothing is changed)."""
        x = self._x.copy()
        x[:, 0] += dt * x[:, 1]
        p00, p01, _, p11 = self._p
        q = self._q
        p00 = p00 + 2.0 * dt * p01 + dt * dt * p11 + q * dt**3 / 3.0
        p01 = p01 + dt * p11 + q * dt * dt / 2.0
        p11 = p11 + q * dt
        return x, np.array([p00, p01, p01, p11])

    def pad_position(self, tag: TagSample, uav: UavEstimate) -> np.ndarray:
        """Where a fix puts the pad, world ENU (m), with the UAV estimate at its capture time."""
        return uav.position_m + quat_to_matrix(uav.quaternion) @ (self._camera + tag.tag_in_camera_m)

    def fix_noise_std_m(self, tag: TagSample) -> float:
        """The modelled standard deviation of one fix per axis at its range, m."""
        c = self.config
        return c.fix_noise_m + c.fix_noise_slope_1pm * tag.range_m**2

    def camera_noise_std_m(self, tag: TagSample) -> float:
        """The modelled standard deviation of the camera's own part of one fix per axis at its range, m."""
        c = self.config
        return c.camera_noise_m + c.fix_noise_slope_1pm * tag.range_m**2

    def update(self, tag: TagSample, uav: UavEstimate) -> bool:
        """Apply one fix, with the UAV estimate at its capture time; False if it was rejected."""
        predicted = self._predicted_at(tag.t_measured_s)
        if predicted is None:
            return False
        error = self.pad_position(tag, uav) - predicted
        c = self.config
        r = self.fix_noise_std_m(tag) ** 2
        if self.fixes == 0 or self._rejects_in_row >= c.max_rejects:
            self._x[:, 0], self._x[:, 1] = error, 0.0
            self._p = np.array([r, 0.0, 0.0, _RATE_PRIOR_VAR])
            self._rejects_in_row = 0
        else:
            dt = min(max(tag.t_measured_s - self.last_fix_s, 0.0), 2.0)
            x, p = self._propagated(dt)
            innovation = error - x[:, 0]
            if float(np.linalg.norm(innovation)) > self._gate + 3.0 * math.sqrt(p[0] + r):
                self.rejected += 1
                self._rejects_in_row += 1
                return False
            p00, p01, _, p11 = p
            s = p00 + r
            k0, k1 = p00 / s, p01 / s
            x[:, 0] += k0 * innovation
            x[:, 1] += k1 * innovation
            self._x = x
            self._p = np.array([(1 - k0) * p00, (1 - k0) * p01, (1 - k0) * p01, p11 - k1 * p01])
            self._rejects_in_row = 0
        self.fixes += 1
        self._add_to_offset(tag.t_measured_s, error)
        self.last_fix_s = tag.t_measured_s
        return True

    def correction(self, now_s: float, tau_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position (m, 3) and velocity (m/s, 3) corrections to add to the forecast ``tau_s`` (s) after ``now_s``.

        Zero before the first fix. The error rate fades out over ``drift_time_s`` after the
        last fix as well, so a lost tag does not extrapolate a stale rate for ever.
        """
        if self.fixes == 0:
            z = np.zeros((np.size(tau_s), 3))
            return z, z
        T = self._drift
        since = max(now_s - self.last_fix_s, 0.0)
        lead = np.asarray(tau_s, float)[:, None] + since  # time from the last fix
        e, de = self._x[:, 0], self._x[:, 1]
        pos = e + de * T * (1.0 - np.exp(-lead / T))
        vel = de * np.exp(-lead / T)
        return pos, vel

    def age_s(self, now_s: float) -> float:
        """Time since the last accepted fix was captured, s (inf before the first)."""
        return now_s - self.last_fix_s

    def _add_to_offset(self, t_s: float, error: np.ndarray) -> None:
        """Fold an accepted fix's error into its exponentially weighted mean (weights normalised from the first fix)."""
        if self._offset_weight > 0.0:
            self._offset_weight *= math.exp(-max(t_s - self._offset_t_s, 0.0) / self.config.offset_memory_s)
        self._offset_t_s = t_s
        self._offset_weight += 1.0
        self._offset += (error - self._offset) / self._offset_weight

    def offset(self) -> np.ndarray:
        """The slow part of the forecast's error (m, world ENU; zero before the first fix): where the mean track
        lies in the UAV's frame, without the wave-frequency errors that the full correction follows."""
        return self._offset.copy()

