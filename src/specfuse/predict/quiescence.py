"""Quiescent-period windows: the probability that the deck is landable at each moment of the next seconds.

A touchdown needs the deck within operating limits at contact, in the spirit of the deck-motion
limits of ship helicopter operations (STANAG 4154: roll, pitch, heave rate, deck acceleration):
``|roll|`` and ``|pitch|`` under the attitude the UAV can still meet square (the guidance's calm
mismatch, 10 deg), ``|heave rate|`` under what the landing gear's normal-speed rating leaves above
the committed descent's own speed (1.0 - 0.6 m/s), and the pad's acceleration under the guidance's
calm limit (2 m/s^2, beyond which the UAV cannot follow the pad's lean and stay on it).

From a deck forecast and its standard deviations, each quantity at each time is Gaussian about the
forecast's mean; the landable probability is the product of the four probabilities of being within
its limit (independent errors). The forecast gives standard deviations of the pad's position and of
the deck's attitude; those of its heave rate and acceleration follow from the position's as the
sea's own ratios (a forecast error is a piece of the same sea: ``s_v = s_z sigma_v / sigma_z``),
with ``sigma_z`` the pad's measured heave (``estimate.heave``), ``sigma_a`` the deck's measured
acceleration (:class:`DeckAcceleration`, from the deck unit's specific force) and
``sigma_v = sqrt(sigma_z sigma_a)`` (exact for a narrow-banded sea). ``sigma_scale`` widens them all
(calibrated on sea-state-5 and paper-sim seeds 101-103: ``bench/QUIESCENCE.md``).

A window is a run of times whose probability is at least ``p_min`` lasting ``min_length_s``: the
moment the deck can be trusted to stay landable for a touchdown.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from specfuse.core.config import Fraction, Positive, config
from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.geometry import rotate_by_euler
from specfuse.core.messages import DeckSample
from specfuse.predict.deck import DeckForecast

__all__ = ["DeckAcceleration", "LandableOutlook", "QuiescenceConfig", "landable_outlook", "runs_at_least"]


@config
class QuiescenceConfig:
    """The deck's landing limits (SI, rad), the outlook's grid and what counts as a window.

    ``roll_max_rad``/``pitch_max_rad`` 10 deg: the guidance's ``calm_mismatch_rad`` and the
    envelope's attitude error; ``heave_rate_max_mps`` 0.4 m/s: the envelope's 1.0 m/s normal speed
    less the guidance's 0.6 m/s ``touchdown_speed_mps``; ``accel_max_mps2`` 2 m/s^2: the guidance's
    ``calm_accel_mps2`` (``tests/test_quiescence.py`` holds them to those configs).
    """

    roll_max_rad: Positive = math.radians(10.0)
    pitch_max_rad: Positive = math.radians(10.0)
    heave_rate_max_mps: Positive = 0.4
    accel_max_mps2: Positive = 2.0
    horizon_s: Positive = 3.0
    step_s: Positive = 0.1
    p_min: Fraction = 0.8
    min_length_s: Positive = 0.4
    sigma_scale: Positive = 1.0

    def __post_init__(self) -> None:
        if self.step_s >= self.horizon_s:
            raise ValueError(f"step_s={self.step_s!r} is invalid; it must be below horizon_s={self.horizon_s!r}")


class DeckAcceleration:
    """Running standard deviation of the deck's acceleration (world, m/s^2) from the deck unit's specific force.

    The unit's specific force rotated to the world by its attitude, less gravity, is the deck's
    acceleration at the unit; its mean and variance per axis are exponentially weighted with time
    constant ``tau_s`` (plain means until the record spans it).
    """

    def __init__(self, tau_s: float = 120.0) -> None:
        self.tau_s = float(tau_s)
        self._count = 0
        self._t_last = math.nan
        self._mean = [0.0, 0.0, 0.0]
        self._var = [0.0, 0.0, 0.0]

    def update(self, sample: DeckSample) -> None:
        """One deck sample; one without a finite specific force, attitude or time (or out of order) is skipped."""
        t = sample.t_s
        a = rotate_by_euler(list(sample.attitude_rad), list(sample.specific_force_body_mps2))
        if not (all(map(math.isfinite, a)) and math.isfinite(t)) or t <= self._t_last:
            return
        a[2] -= GRAVITY_MPS2
        dt = t - self._t_last if self._count else 0.0
        self._t_last = t
        self._count += 1
        w = max(1.0 / self._count, 1.0 - math.exp(-dt / self.tau_s))
        for i in range(3):
            d = a[i] - self._mean[i]
            self._mean[i] += w * d
            self._var[i] = (1.0 - w) * (self._var[i] + w * d * d)

    @property
    def std_mps2(self) -> float:
        """Standard deviation of the acceleration's magnitude about its mean (all three axes), m/s^2; NaN before two samples."""
        return math.sqrt(sum(self._var)) if self._count >= 2 else math.nan


@dataclass(frozen=True)
class LandableOutlook:
    """The landable probability ``probability`` (K,) at ``times_s`` (K,) and the next window after ``times_s[0]``.

    ``window_start_s`` is the absolute time the next window opens (``times_s[0]`` if open now; NaN
    if none within the outlook), ``window_length_s`` how long it stays open within the outlook (0 if
    none). ``p_min`` and ``min_length_s`` are the thresholds the window was found with.
    """

    times_s: np.ndarray
    probability: np.ndarray
    window_start_s: float
    window_length_s: float
    p_min: float
    min_length_s: float

    def probability_at(self, t_s: float) -> float:
        """The landable probability at an absolute time (linear between grid times; 0 outside the outlook)."""
        if not self.times_s[0] - 1e-9 <= t_s <= self.times_s[-1] + 1e-9:
            return 0.0
        return float(np.interp(t_s, self.times_s, self.probability))

    def open_at(self, t_s: float) -> bool:
        """Whether ``t_s`` lies inside a window (a run at ``p_min`` or above lasting ``min_length_s`` from ``t_s`` on)."""
        dt = float(self.times_s[1] - self.times_s[0])
        span = (self.times_s >= t_s - 0.5 * dt) & (self.times_s <= t_s + self.min_length_s + 1e-9)
        if t_s + self.min_length_s > self.times_s[-1] + 1e-9 or not span.any():
            return False
        return bool((self.probability[span] >= self.p_min).all())

    def windows(self) -> list[tuple[float, float]]:
        """Every window within the outlook as ``(start s, length s)``, absolute times."""
        return runs_at_least(self.times_s, self.probability >= self.p_min, self.min_length_s)


def runs_at_least(times_s: np.ndarray, ok: np.ndarray, min_length_s: float) -> list[tuple[float, float]]:
    """Runs of ``ok`` at ``times_s`` lasting at least ``min_length_s``, as ``(start, length)``; a run's length
    counts to the grid time after its last (a run that reaches the end counts to the end)."""
    dt = float(times_s[1] - times_s[0])
    edges = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    out = []
    for s, e in zip(starts.tolist(), ends.tolist()):
        length = min((e - s) * dt, float(times_s[-1] - times_s[s]))
        if length >= min_length_s - 1e-9:
            out.append((float(times_s[s]), length))
    return out


def _within(mean: np.ndarray, std: np.ndarray, limit: float) -> np.ndarray:
    """P(|x| <= limit) for x ~ N(mean, std) elementwise (std 0: whether |mean| <= limit)."""
    s = np.maximum(std, 1e-12)
    return ndtr((limit - mean) / s) - ndtr((-limit - mean) / s)


def landable_outlook(forecast: DeckForecast, heave_std_m: float, accel_std_mps2: float,
                     config: QuiescenceConfig) -> LandableOutlook:  # fmt: skip
    """The landable probability over a forecast on a uniform grid (module docstring), and its next window.

    ``forecast`` must be at uniformly spaced times (at least three); ``heave_std_m`` and
    ``accel_std_mps2`` are the sea's measured standard deviations of the pad's height and the deck's
    acceleration (NaN: unknown, and then the forecast's own derivatives are taken as exact).
    """
    t = np.asarray(forecast.times_s, float)
    if t.size < 3:
        raise ValueError(f"landable_outlook: need at least three forecast times, got {t.size}")
    dt = float(t[1] - t[0])
    k = config.sigma_scale
    pos = forecast.pad_mean
    vel = np.gradient(pos, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    s_z = forecast.pad_std[:, 2]
    ratio = np.clip(s_z / heave_std_m, 0.0, 1.0) if heave_std_m > 0 else np.zeros_like(s_z)
    sigma_a = accel_std_mps2 if math.isfinite(accel_std_mps2) else 0.0
    sigma_v = math.sqrt(heave_std_m * sigma_a) if math.isfinite(heave_std_m) else 0.0
    ratio = np.nan_to_num(ratio)
    p = _within(forecast.attitude_mean[:, 0], k * forecast.dof_std[:, 3], config.roll_max_rad)
    p *= _within(forecast.attitude_mean[:, 1], k * forecast.dof_std[:, 4], config.pitch_max_rad)
    p *= _within(vel[:, 2], k * ratio * sigma_v, config.heave_rate_max_mps)
    a_norm = np.linalg.norm(acc, axis=1)
    p *= ndtr((config.accel_max_mps2 - a_norm) / np.maximum(k * ratio * sigma_a, 1e-12))
    p = np.nan_to_num(p)
    found = runs_at_least(t, p >= config.p_min, config.min_length_s)
    start, length = found[0] if found else (math.nan, 0.0)
    return LandableOutlook(t, p, start, length, config.p_min, config.min_length_s)
