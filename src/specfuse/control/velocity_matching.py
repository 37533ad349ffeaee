"""Velocity matching in the loop: the SVR's pad velocity, weighted by its measured skill.

The guidance's velocity reference follows the deck predictor's forecast of the pad. The
:class:`~specfuse.control.svr.PadVelocitySvr` offers a second forecast of the pad's horizontal
velocity, learned from the same stream's recent history; :class:`VelocityMatcher` blends the two
by their measured errors and returns the change to the velocity reference
(:func:`~specfuse.control.svr.velocity_correction`, tangential to the deck only).

Skill, measured online and without the truth: every cycle both forecasts of the pad velocity
``skill_horizon_s`` ahead are stored; when that time comes, each is compared with the nowcast
then (the stack's best estimate of the pad velocity at that time). The SVR's weight is the
blend ``f + w (s - f)`` of forecast ``f`` and SVR ``s`` with the least mean squared error against
that nowcast ``y``: ``w = E[(y - f) . (s - f)] / E[|s - f|^2]`` clipped to [0, 1], the expectations
exponential averages over ``skill_memory_s`` (unlike an inverse-variance share, it accounts for
the two forecasts' errors being correlated: an SVR that only echoes the forecast's errors gets 0).
It is 0 until ``skill_min_s`` of comparisons exist. The nowcast comes from the same predictor as the forecast, so the comparison favours the
forecast a little: the weight errs toward not using the SVR.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from specfuse.control.svr import PadVelocitySvr, SvrConfig, velocity_correction
from specfuse.core.config import Positive, config


@config
class MatcherConfig:
    """The SVR's settings and how its skill is measured (s).

    ``svr.swap_delay_s`` 0.5 makes each retrained model take effect at a fixed time after its fit
    started, so simulated trials repeat exactly; 0.5 s is well beyond a fit's duration (tens of
    milliseconds, ~130 ms on a loaded core).
    """

    svr: SvrConfig = SvrConfig(swap_delay_s=0.5)
    skill_horizon_s: Positive = 0.5
    skill_memory_s: Positive = 20.0
    skill_min_s: Positive = 5.0


class VelocityMatcher:
    """Feeds the SVR each cycle, scores it against the forecast, and corrects the velocity reference.

    Parameters
    ----------
    config : SVR and skill settings.
    dt_s : the control period, s.
    """

    def __init__(self, config: MatcherConfig, dt_s: float) -> None:
        self.config = config
        self.dt_s = float(dt_s)
        self.svr = PadVelocitySvr(config.svr, dt_s)
        self._lag = max(1, int(round(config.skill_horizon_s / dt_s)))
        self._pending: deque[tuple[np.ndarray | None, np.ndarray]] = deque()
        self._moments = np.zeros(4)  # E[(y - f).(s - f)], E[|s - f|^2], E[|y - f|^2], E[|y - s|^2] (m/s)^2
        self._scored = 0

    @property
    def weight(self) -> float:
        """The SVR's share in [0, 1] of the pad's tangential velocity target."""
        if self._scored * self.dt_s < self.config.skill_min_s:
            return 0.0
        cross, spread = self._moments[:2]
        return float(np.clip(cross / spread, 0.0, 1.0)) if spread > 0 else 0.0

    @property
    def rmse_mps(self) -> tuple[float, float]:
        """The forecast's and the SVR's RMS error ``skill_horizon_s`` ahead against the nowcast, m/s."""
        return float(np.sqrt(self._moments[2])), float(np.sqrt(self._moments[3]))

    def observe(self, t_s: float, velocity_now_mps: np.ndarray, forecast_ahead_mps: np.ndarray) -> None:
        """This cycle's nowcast of the pad velocity (3,) and the forecast ``skill_horizon_s`` ahead (3,)."""
        svr = self.svr
        svr.observe(t_s, velocity_now_mps)
        svr.maybe_retrain(t_s)
        if len(self._pending) == self._lag:
            old_svr, old_forecast = self._pending.popleft()
            if old_svr is not None:
                miss, spread = np.asarray(velocity_now_mps, float)[:2] - old_forecast[:2], old_svr[:2] - old_forecast[:2]
                m = np.array([miss @ spread, spread @ spread, miss @ miss, (miss - spread) @ (miss - spread)])
                a = 1.0 - math.exp(-self.dt_s / self.config.skill_memory_s)
                self._moments = m if self._scored == 0 else self._moments + a * (m - self._moments)
                self._scored += 1
        ahead = svr.predict(np.array([self._lag * self.dt_s]))[0] if svr.ready else None
        self._pending.append((ahead, np.asarray(forecast_ahead_mps, float).copy()))

    def correction(self, tau_s: np.ndarray, forecast_velocity_mps: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """Change (K, 3) to the velocity reference at ``tau_s`` (K,) after the latest observation; 0 if unused."""
        w = self.weight
        if w <= 0.0 or not self.svr.ready:
            return np.zeros_like(np.asarray(forecast_velocity_mps, float))
        return velocity_correction(self.svr.predict(tau_s), forecast_velocity_mps, normal, w)

    def close(self) -> None:
        """Stop the SVR's background worker."""
        self.svr.close()
