"""Every registered or shipped implementation of a role passes its conformance check (tests/conformance.py)."""

import math

import numpy as np
import pytest

from conformance import check_planner, check_plant, check_predictor
from specfuse.plan import FlightLimits, Planner, PlannerConfig, RrtConfig
from specfuse.predict.base import NotReadyError, SignalForecast, check_horizons
from specfuse.predict.methods import PREDICTORS
from specfuse.scenario import load_scenario
from specfuse.vehicle.quadrotor import X40, Quadrotor


@pytest.mark.parametrize("name", PREDICTORS.names())
def test_every_prediction_method_conforms(name):
    sensor = load_scenario("paper-sim").deck_imu.sensor_model()
    check_predictor(PREDICTORS.get(name)(sensor))


def test_the_quadrotor_plant_conforms():
    check_plant(lambda: Quadrotor(X40))


def test_the_hpo_rrt_planner_conforms():
    limits = FlightLimits.from_vehicle(X40.vehicle)
    config = PlannerConfig(rrt=RrtConfig(time_budget_s=math.inf, max_iterations=200), limits=limits,
                           time_budget_s=math.inf, replan_search_budget_s=math.inf)  # fmt: skip
    check_planner(lambda seed: Planner(config, np.random.default_rng(seed)), limits)


def test_a_broken_predictor_fails_its_check():
    """The check can fail: a predictor whose forecast goes NaN after a dropout is caught."""

    class NanAfterGaps:
        def __init__(self, dt_s):
            self.dt_s, self._n = dt_s, 0

        @property
        def ready(self):
            return self._n > 10

        def update(self, y, rate=None, accel=None):
            self._n += 1
            self._last = np.asarray(y, float)

        def forecast(self, horizons_s):
            if not self.ready:
                raise NotReadyError("too little history")
            h = check_horizons(horizons_s)
            return SignalForecast(h, np.tile(self._last, (h.size, 1)), np.ones((h.size, 6)))

        def innovation(self):
            return np.full(6, np.nan)

    with pytest.raises(AssertionError, match="finite"):
        check_predictor(NanAfterGaps)
