"""The planner's hold reaches the supervisor: with no verified path the UAV stops and waits, it does not fly blind."""

import numpy as np
import pytest

from specfuse.plan import Capsule, VesselGeometry
from specfuse.scenario import load_scenario
from specfuse.sim.trial import Outcome, TrialConfig, run_trial


@pytest.mark.slow
def test_with_the_hold_point_walled_off_the_uav_brakes_and_holds():
    pad = (-1.2, 0.0, 0.45)
    # A column 2.4 m across around the pad, to 6 m above the deck: the hold point above the pad is inside it.
    wall = Capsule("column", (pad[0], pad[1], pad[2]), (pad[0], pad[1], pad[2] + 6.0), 1.2)
    vessel = VesselGeometry(pad_offset_m=pad, fixtures=(wall,))
    config = TrialConfig(load_scenario("paper-sim"), 5, warmup_s=90.0, max_flight_s=6.0)
    result = run_trial(config, vessel=vessel)
    assert result.outcome is Outcome.HOLD
    first = result.events[0]
    assert (first["from"], first["to"]) == ("approach", "hold") and "no verified path" in first["reason"]
    log = result.log
    held = log.t_s >= first["t_s"] + 1.0  # a second to brake from the start's drift
    path = log.uav_m[held]
    assert np.ptp(path[:, 0]) < 0.3 and np.ptp(path[:, 1]) < 0.3 and np.ptp(path[:, 2]) < 0.3
    assert np.min(np.linalg.norm(log.uav_m[:, :2] - log.pad_m[:, :2], axis=1)) > 3.0  # it never went in
