"""Closed-loop simulation: one trial (:func:`simulate`, :func:`run_trial`), touchdown, faults, campaigns."""

from specfuse.sim.faults import Faults
from specfuse.sim.touchdown import Touchdown, TouchdownLimits
from specfuse.sim.trial import Outcome, TrialConfig, TrialLog, TrialOptions, TrialResult, run_trial, simulate

__all__ = [
    "Faults", "Outcome", "Touchdown", "TouchdownLimits", "TrialConfig", "TrialLog", "TrialOptions", "TrialResult",
    "run_trial", "simulate",
]  # fmt: skip
