"""The interface every signal predictor implements, and its forecast type.

A :class:`SignalPredictor` sees ``c`` channels (the deck's six DoF, mean and trend
removed) on a uniform clock of period ``dt_s``: one :meth:`~SignalPredictor.update` per
tick, NaN for a channel that had no valid sample in that tick (the predictor must then
propagate without correcting). :meth:`~SignalPredictor.forecast` gives, for horizons in
seconds after the last tick, a mean and a standard deviation per channel. Cleaning the raw
stream (time order, gaps, outliers, units, trends) happens once, upstream, in
:mod:`specfuse.predict.deck`, so every method is judged on the same input.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


class NotReadyError(RuntimeError):
    """``forecast`` was called before the predictor had enough history."""


@dataclass(frozen=True)
class SignalForecast:
    """Forecast of ``c`` channels at ``m`` horizons: ``mean`` and ``std`` are ``(m, c)``."""

    horizons_s: np.ndarray
    mean: np.ndarray
    std: np.ndarray


@runtime_checkable
class SignalPredictor(Protocol):
    """Streaming multi-channel predictor on a uniform clock."""

    dt_s: float

    @property
    def ready(self) -> bool:
        """True once ``forecast`` can be trusted (enough history on every channel)."""
        ...

    def update(self, y: np.ndarray, rate: np.ndarray | None = None, accel: np.ndarray | None = None) -> None:
        """Ingest one tick: ``y`` is ``(c,)``, NaN where a channel has no valid sample.

        ``rate`` and ``accel`` optionally carry measured first and second time derivatives
        of the channels (the deck gyro's Euler rates for roll, pitch and yaw; the
        accelerometer's surge, sway and heave accelerations), NaN where none; predictors
        that do not use them ignore them.
        """
        ...

    def forecast(self, horizons_s: np.ndarray) -> SignalForecast:
        """Mean and std at ``horizons_s`` (s, >= 0) after the last tick; NotReadyError before ``ready``."""
        ...

    def innovation(self) -> np.ndarray:
        """``(c,)`` normalised squared innovation of the last tick (~1 when the model fits; NaN if none)."""
        ...


def check_horizons(horizons_s: np.ndarray) -> np.ndarray:
    """Horizons as a flat float array (s); ``ValueError`` unless all are finite and >= 0."""
    h = np.asarray(horizons_s, dtype=float).reshape(-1)
    if not np.all(np.isfinite(h) & (h >= 0.0)):
        raise ValueError("horizons_s must be finite and >= 0")
    return h
