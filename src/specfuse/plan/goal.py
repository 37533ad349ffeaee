"""The planner's goal: a ball that moves with the pad, to be reached within a rendezvous window."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


PositionFn = Callable[[np.ndarray], np.ndarray]
"""``position(times (K,) s) -> (K, 3)`` world ENU, m."""


@dataclass(frozen=True)
class Goal:
    """Reach within ``radius_m`` of ``position(t)`` at some ``t`` in ``[t_earliest_s, t_latest_s]``.

    The planner aims at the centre; ``velocity`` (the centre's, by central differences) is the
    velocity to arrive with, so the UAV ends the plan moving with the pad.
    """

    position: PositionFn
    radius_m: float = 0.3
    t_earliest_s: float = -math.inf
    t_latest_s: float = math.inf

    def __post_init__(self) -> None:
        if not callable(self.position):
            raise ValueError("goal: position must be callable times -> (K, 3)")
        if not (math.isfinite(self.radius_m) and self.radius_m > 0.0):
            raise ValueError(f"goal: radius_m={self.radius_m!r} must be finite and > 0")
        if not self.t_earliest_s <= self.t_latest_s:
            raise ValueError(f"goal: t_earliest_s={self.t_earliest_s!r} is after t_latest_s={self.t_latest_s!r}")

    def at(self, times_s: np.ndarray) -> np.ndarray:
        """Centre (K, 3) at ``times_s`` (K,)."""
        times = np.atleast_1d(np.asarray(times_s, float))
        return np.asarray(self.position(times), float).reshape(times.size, 3)

    def state(self, times_s: np.ndarray, dt_s: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
        """Centre and its velocity (K, 3) each at ``times_s`` (K,): one evaluation of ``position``
        at the times and both central-difference neighbours (a planning call needs both together)."""
        times = np.atleast_1d(np.asarray(times_s, float))
        k = times.size
        points = self.at(np.concatenate([times, times + dt_s, times - dt_s]))
        return points[:k], (points[k : 2 * k] - points[2 * k :]) / (2.0 * dt_s)

    def velocity(self, times_s: np.ndarray, dt_s: float = 0.02) -> np.ndarray:
        """Velocity of the centre (K, 3), m/s."""
        return self.state(times_s, dt_s)[1]

    @classmethod
    def fixed(cls, point_m: np.ndarray, radius_m: float = 0.3) -> Goal:
        """A fixed point, any time (static problems)."""
        p = np.asarray(point_m, float).reshape(3)
        return cls(lambda t: np.broadcast_to(p, (np.size(t), 3)), radius_m)

    @classmethod
    def above_pad(cls, threats, height_m: float = 1.5, radius_m: float = 0.3, t_earliest_s: float = -math.inf,
                  t_latest_s: float = math.inf, offset_m: np.ndarray | None = None) -> Goal:  # fmt: skip
        """``height_m`` above the pad of a forecast :class:`~specfuse.plan.threats.ThreatMap` (plus a
        world ``offset_m``, e.g. the tag tracker's correction)."""
        extra = np.array([0.0, 0.0, float(height_m)]) + (0.0 if offset_m is None else np.asarray(offset_m, float))
        return cls(lambda t: threats.pad_position(t) + extra, radius_m, t_earliest_s, t_latest_s)
