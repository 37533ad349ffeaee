"""Offline evaluation of deck predictors: scoring on simulated runs and recorded logs, and the predictability bound.

Not flight code: it may use the simulator to make runs and the bound to judge them.
"""

from specfuse.evaluation.benchmark import run_log, run_scenario
from specfuse.evaluation.bound import PredictabilityBound, predictability_bound
from specfuse.evaluation.logs import read_log
from specfuse.evaluation.scoring import Run, Scores, score_run, simulated_run

__all__ = [
    "PredictabilityBound", "Run", "Scores", "predictability_bound", "read_log", "run_log", "run_scenario", "score_run",
    "simulated_run",
]  # fmt: skip
