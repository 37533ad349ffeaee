"""The planning cost ``C = alpha T + beta L + gamma M``: time, length and safety-margin deficit.

``T`` is the arrival time after the start (s), ``L`` the path length (m) and
``M = integral max(0, safe_margin_m - clearance) dt`` (m s) how long and how deep the path runs
inside the soft band beyond the hard margin (``clearance`` already includes the hard margin, see
:mod:`specfuse.plan.threats`). In static (time-free) problems ``M`` integrates over length (m^2).

Defaults, in "seconds of flight" units: a second costs 1, a metre 0.25 (four metres of detour
are worth one second), and a metre-second of deficit 4 (running 0.25 m inside the soft band for
one second costs as much as a second of flight).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from specfuse.core.config import NonNegative, config


@config
class CostWeights:
    """Weights of the planning cost (module docstring)."""

    alpha_per_s: NonNegative = 1.0
    beta_per_m: NonNegative = 0.25
    gamma_per_m_s: NonNegative = 4.0
    safe_margin_m: NonNegative = 0.5



@dataclass(frozen=True)
class PathCost:
    """A path's cost and its parts: ``duration_s``, ``length_m``, ``margin_deficit`` (m s, or m^2 static)."""

    total: float
    duration_s: float
    length_m: float
    margin_deficit: float

    def to_dict(self) -> dict:
        return dict(self.__dict__)


def polyline_cost(times_s: np.ndarray, points_m: np.ndarray, threats, weights: CostWeights,
                  space_time: bool = True, samples_per_segment: int = 8) -> PathCost:  # fmt: skip
    """Cost of the space-time polyline through ``points_m`` (m, 3) at ``times_s`` (m,), with the deficit
    integral sampled ``samples_per_segment`` times per segment (the planner's own edge rule)."""
    t = np.asarray(times_s, float)
    p = np.asarray(points_m, float).reshape(-1, 3)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    dur = np.diff(t)
    c = threats.sweep(p[:-1], t[:-1], p[1:], t[1:], samples_per_segment)
    deficit_rate = np.maximum(weights.safe_margin_m - c, 0.0).mean(axis=1)
    deficit = float(np.sum(deficit_rate * (dur if space_time else seg)))
    duration = float(t[-1] - t[0]) if space_time else 0.0
    length = float(seg.sum())
    total = weights.alpha_per_s * duration + weights.beta_per_m * length + weights.gamma_per_m_s * deficit
    return PathCost(total, duration, length, deficit)
