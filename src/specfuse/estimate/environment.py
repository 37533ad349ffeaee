"""The environment estimated online, as the paper's Table III did: the wind from the UAV, the waves from the deck.

Wind: the state estimator's external acceleration (what thrust and gravity do not explain) is the
airframe's drag, ``m a = -(c1 + c2 |u|) u`` per body axis with ``u`` the air-relative velocity in
body axes; solved for ``u`` (bisection on ``|u|``), the wind is the UAV's velocity
minus ``R u``. The mean is over every cycle flown, the max that of a 3 s running mean (the WMO's
gust). Waves: the significant height ``4 sqrt(m0)`` with ``m0`` the variance of the deck unit's
GNSS height over the last ``window_s`` (a small hull follows the heave of waves far longer than it).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from specfuse.core.config import Positive, config
from specfuse.core.geometry import quat_to_matrix
from specfuse.core.messages import DeckSample

__all__ = ["EnvironmentConfig", "EnvironmentEstimate", "EnvironmentEstimator"]

_GUST_S = 3.0
"""The running mean a gust is the maximum of, s (the WMO's definition)."""


@config
class EnvironmentConfig:
    """What the flight software is told of the airframe's drag, and the wave height's window.

    ``drag_linear_nspm`` (N/(m/s)) and ``drag_quadratic_kgpm`` (N/(m/s)^2) per body axis are the
    X40's (its plant's ``QuadrotorParams``; ``tests/test_environment.py`` checks they agree).
    """

    drag_linear_nspm: tuple[Positive, Positive, Positive] = (0.20, 0.20, 0.10)
    drag_quadratic_kgpm: tuple[Positive, Positive, Positive] = (0.025, 0.025, 0.05)
    window_s: Positive = 300.0


@dataclass(frozen=True)
class EnvironmentEstimate:
    """The estimates so far (None before there is anything to estimate from), m/s and m."""

    wind_mean_mps: float | None
    wind_max_mps: float | None
    wave_height_m: float | None

    def to_dict(self) -> dict:
        rnd = lambda v: None if v is None else round(v, 3)  # noqa: E731
        return {"wind_mean_mps": rnd(self.wind_mean_mps), "wind_max_mps": rnd(self.wind_max_mps),
                "wave_height_m": rnd(self.wave_height_m)}  # fmt: skip


class EnvironmentEstimator:
    """Online wind (from the UAV's estimate) and significant wave height (from the deck stream)."""

    def __init__(self, config: EnvironmentConfig, mass_kg: float) -> None:
        self.config = config
        self._mass = float(mass_kg)
        self._c1 = [float(c) for c in config.drag_linear_nspm]  # plain floats: the bisection runs every cycle
        self._c2 = [float(c) for c in config.drag_quadratic_kgpm]
        self._heave: deque[tuple[float, float]] = deque()
        self._wind_sum, self._wind_n = 0.0, 0
        self._recent: deque[tuple[float, float, float]] = deque()  # (t, wind east, wind north) of the last _GUST_S
        self._recent_sum = [0.0, 0.0]
        self._gust: float | None = None

    def observe_deck(self, sample: DeckSample) -> None:
        """One deck sample: its GNSS height joins the window (a NaN height is skipped)."""
        z = float(sample.gnss_position_m[2])
        if math.isfinite(z):
            self._heave.append((sample.t_s, z))
            while self._heave[0][0] < sample.t_s - self.config.window_s:
                self._heave.popleft()

    def observe_uav(self, t_s: float, velocity_mps: np.ndarray, quaternion: np.ndarray,
                    external_accel_mps2: np.ndarray) -> None:  # fmt: skip
        """One cycle's UAV estimate: the wind it implies joins the mean and the gust window."""
        rot = quat_to_matrix(quaternion)
        drag_body = (self._mass * (rot.T @ np.asarray(external_accel_mps2, float))).tolist()
        # |u| from the drag law, per axis u = -m a / (c1 + c2 |u|): |u(s)| - s falls monotonically in s,
        # so bisection between 0 and the linear law's speed (c2 = 0) finds it (plain floats: 40 steps a cycle).
        c1, c2 = self._c1, self._c2
        lo, hi = 0.0, math.hypot(*(d / a for d, a in zip(drag_body, c1)))
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            speed = math.hypot(*(d / (a + b * mid) for d, a, b in zip(drag_body, c1, c2)))
            lo, hi = (mid, hi) if speed > mid else (lo, mid)
        air = np.array([-d / (a + b * hi) for d, a, b in zip(drag_body, c1, c2)])
        wind = np.asarray(velocity_mps, float) - rot @ air
        wx, wy = float(wind[0]), float(wind[1])
        self._wind_sum += math.hypot(wx, wy)
        self._wind_n += 1
        self._recent.append((t_s, wx, wy))
        self._recent_sum[0] += wx
        self._recent_sum[1] += wy
        while self._recent[0][0] < t_s - _GUST_S:
            _, ox, oy = self._recent.popleft()
            self._recent_sum[0] -= ox
            self._recent_sum[1] -= oy
        if self._recent[-1][0] - self._recent[0][0] >= _GUST_S - 0.05:
            n = len(self._recent)
            gust = math.hypot(self._recent_sum[0] / n, self._recent_sum[1] / n)
            self._gust = gust if self._gust is None else max(self._gust, gust)

    def estimate(self) -> EnvironmentEstimate:
        """The wind's mean and gust over the flight so far, and the waves' significant height."""
        wave = None
        if len(self._heave) > 10:
            wave = 4.0 * float(np.std([z for _, z in self._heave]))
        mean = self._wind_sum / self._wind_n if self._wind_n else None
        return EnvironmentEstimate(mean, self._gust, wave)
