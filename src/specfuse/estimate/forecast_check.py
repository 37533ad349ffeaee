"""The forecast judged by what the vehicle itself sees: its realised errors at the touchdown's horizon.

Every cycle the stack records the pad position and the deck normal it forecasts for one horizon
ahead (the time a committed descent takes to reach the deck), as it would fly to them: the deck
predictor's forecast with the tag tracker's correction applied. When that time comes, the tag
fixes say where the pad really was (in the UAV's own frame, as the forecast), and the deck IMU's
samples say how the deck was tilted. The differences are the errors a touchdown committed then
would have suffered from the forecast, whatever method made it; their exponentially weighted
root mean squares (over ``memory_s``) are what the supervisor weighs against the envelope before
it lets a descent commit, and while the committed descent can still hold off.

Each evidence counts only once it rests on enough comparisons (``min_weight``, in weighted
samples); before that it reads ``inf`` (no evidence is not good evidence). A tag fix's own noise
(the camera's modelled variance, which grows with range) is taken out of its squared error, so what
is judged is the forecast's error, not the camera's at the height the UAV holds.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from specfuse.core.config import Positive, config
from specfuse.core.geometry import euler_to_matrix

__all__ = ["ForecastCheck", "ForecastCheckConfig", "ForecastErrors"]

_KEPT = 512
"""Forecasts kept for their target times: ten seconds of 50 Hz cycles, far beyond any touchdown horizon."""


@config
class ForecastCheckConfig:
    """How the realised forecast errors are kept: the horizon they are judged at (s; None: the committed descent's
    duration), their memory (s), the evidence they need, and the widest spacing of two recorded forecasts a
    measurement between them is compared across (s, by linear interpolation)."""

    horizon_s: Positive | None = 0.3
    memory_s: Positive = 10.0
    min_weight: Positive = 20.0
    max_spacing_s: Positive = 0.05


@dataclass(frozen=True)
class ForecastErrors:
    """Realised RMS errors of the forecast at the touchdown's horizon: pad horizontal and vertical (m), deck tilt (rad)."""

    horizontal_m: float
    vertical_m: float
    tilt_rad: float


class _Rms:
    """An exponentially weighted mean square with its total weight, over a time constant."""

    def __init__(self, memory_s: float) -> None:
        self.memory_s = memory_s
        self.mean_square = 0.0
        self.weight = 0.0
        self.t_last: float | None = None

    def add(self, t_s: float, square: float) -> None:
        if self.t_last is not None and t_s > self.t_last:
            decay = math.exp(-(t_s - self.t_last) / self.memory_s)
            self.weight *= decay
        self.t_last = t_s if self.t_last is None else max(self.t_last, t_s)
        self.weight += 1.0
        self.mean_square += (square - self.mean_square) / self.weight

    def rms(self, min_weight: float) -> float:
        return math.sqrt(max(self.mean_square, 0.0)) if self.weight >= min_weight else math.inf


class ForecastCheck:
    """Forecasts recorded for their target times, scored against the tag fixes and the deck IMU when those arrive."""

    def __init__(self, config: ForecastCheckConfig = ForecastCheckConfig()) -> None:
        self.config = config
        self._forecasts: deque[tuple[float, np.ndarray, np.ndarray]] = deque(maxlen=_KEPT)  # target time, pad, normal
        self._horizontal = _Rms(config.memory_s)
        self._vertical = _Rms(config.memory_s)
        self._tilt = _Rms(config.memory_s)

    def record(self, t_target_s: float, pad_m: np.ndarray, normal: np.ndarray) -> None:
        """The pad position (3,) and deck normal (3,) forecast for ``t_target_s``, as the UAV would fly to them."""
        self._forecasts.append((float(t_target_s), np.asarray(pad_m, float).copy(), np.asarray(normal, float).copy()))

    def _forecast_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The forecast for ``t_s``, interpolated between the two recorded target times around it (None if
        there are not two, or they lie more than ``max_spacing_s`` apart). A measurement is recent, so the
        search runs back from the newest forecast."""
        upper = None
        for entry in reversed(self._forecasts):
            if entry[0] <= t_s:
                if entry[0] == t_s:
                    return entry[1], entry[2]
                if upper is None:
                    return None
                (t0, pad0, n0), (t1, pad1, n1) = entry, upper
                span = t1 - t0
                if span > self.config.max_spacing_s:
                    return None
                w = (t_s - t0) / span if span > 0.0 else 0.0
                return pad0 + w * (pad1 - pad0), n0 + w * (n1 - n0)
            upper = entry
        return None

    def check_pad(self, t_measured_s: float, pad_measured_m: np.ndarray, noise_std_m: float = 0.0) -> None:
        """A tag fix's pad position (3,), world ENU in the UAV's frame, captured at ``t_measured_s``, with the
        fix's noise standard deviation per axis (m): its variance is taken out of the squared errors."""
        match = self._forecast_at(t_measured_s)
        if match is None:
            return
        error = np.asarray(pad_measured_m, float) - match[0]
        noise_var = float(noise_std_m) ** 2
        self._horizontal.add(t_measured_s, float(error[0] ** 2 + error[1] ** 2) - 2.0 * noise_var)
        self._vertical.add(t_measured_s, float(error[2] ** 2) - noise_var)

    def check_attitude(self, t_measured_s: float, attitude_rad: tuple[float, float, float]) -> None:
        """A deck IMU attitude (roll, pitch, heading, rad) measured at ``t_measured_s``; NaN is skipped."""
        if not all(map(math.isfinite, attitude_rad)):
            return
        match = self._forecast_at(t_measured_s)
        if match is None:
            return
        normal = euler_to_matrix(*attitude_rad)[:, 2]
        cos = float(np.clip(normal @ match[1] / max(np.linalg.norm(match[1]), 1e-12), -1.0, 1.0))
        self._tilt.add(t_measured_s, math.acos(cos) ** 2)

    def errors(self) -> ForecastErrors:
        """The realised RMS errors so far (``inf`` where there is too little evidence yet)."""
        w = self.config.min_weight
        return ForecastErrors(self._horizontal.rms(w), self._vertical.rms(w), self._tilt.rms(w))
