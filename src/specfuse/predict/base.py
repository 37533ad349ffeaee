"""What every signal predictor shares: its forecast type, the not-ready error, the horizon check.

A :class:`~specfuse.core.interfaces.SignalPredictor` sees ``c`` channels (the deck's six DoF, mean and trend
removed) on a uniform clock of period ``dt_s``: one :meth:`~SignalPredictor.update` per
tick, NaN for a channel that had no valid sample in that tick (the predictor must then
propagate without correcting). :meth:`~SignalPredictor.forecast` gives, for horizons in
seconds after the last tick, a mean and a standard deviation per channel. Cleaning the raw
stream (time order, gaps, outliers, units, trends) happens once, upstream, in
:mod:`specfuse.predict.deck`, so every method is judged on the same input.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["NotReadyError", "SignalForecast", "check_horizons"]


class NotReadyError(RuntimeError):
    """``forecast`` was called before the predictor had enough history."""


@dataclass(frozen=True)
class SignalForecast:
    """Forecast of ``c`` channels at ``m`` horizons: ``mean`` and ``std`` are ``(m, c)``."""

    horizons_s: np.ndarray
    mean: np.ndarray
    std: np.ndarray


def check_horizons(horizons_s: np.ndarray) -> np.ndarray:
    """Horizons as a flat float array (s); ``ValueError`` unless all are finite and >= 0."""
    h = np.asarray(horizons_s, dtype=float).reshape(-1)
    if h.size and not (h.min() >= 0.0 and h.max() < np.inf):  # NaN fails the first
        raise ValueError("horizons_s must be finite and >= 0")
    return h
