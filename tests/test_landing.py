"""Closed-loop landing trials: the real stack, plant, sensors and world, with injected faults.

Each trial runs the whole onboard stack (predictor, estimator, tag fusion, supervisor, OSQP MPC,
geometric controller) against the simulated plant; nothing is mocked. The fault trials check
the fail-safe's promise: each fault ends in hover or wave-off, never in a touchdown outside the
success envelope.
"""

import json
import math

import numpy as np
import pytest

from specfuse.cli import main
from specfuse.core.errors import InputError, InputWarning
from specfuse.scenario import load_scenario
from specfuse.sim.campaign import run_campaign, success_interval, summarise
from specfuse.sim.faults import Faults
from specfuse.sim.touchdown import evaluate_touchdown
from specfuse.sim.trial import Outcome, TrialConfig, run_trial
from specfuse.stack.config import StackConfig
from specfuse.core.geometry import matrix_to_quat
from specfuse.vehicle.quadrotor import POSITION, QUATERNION, VELOCITY, X40, QuadrotorDynamics, rigid_body_state
from specfuse.world.build import build_world

pytestmark = pytest.mark.slow  # flies whole trials

PAPER = load_scenario("paper-sim")
# The default 300 s of deck history before take-off (a ship's predictor runs long before a landing).
FAST = dict(max_flight_s=25.0)


def _never_bad_touchdown(result) -> None:
    td = result.touchdown
    assert td is None or td.success, f"touched down outside the envelope: {td}"


def _ended_in(result, phases: set[str]) -> set[str]:
    visited = {e["to"] for e in result.events}
    assert visited & phases, f"no {phases} in {[(e['to'], e['reason']) for e in result.events]}"
    return visited


@pytest.fixture(scope="module")
def nominal():
    return run_trial(TrialConfig(PAPER, 2, **FAST))


def test_nominal_trial_flies_the_phases_in_order_and_is_deterministic(nominal):
    phases = [e["to"] for e in nominal.events]
    assert phases[:2] == ["track", "descend"], phases
    assert all(e["reason"] for e in nominal.events)
    _never_bad_touchdown(nominal)
    assert (nominal.diagnosis().failure_class is None) == nominal.success  # forensics class failures only
    # The stack tracked the pad: in the final phases the UAV stays within a few cm of it horizontally.
    log = nominal.log
    close = np.isin(np.array(log.phase), ["descend", "touchdown"])
    assert close.any()
    err = np.linalg.norm((log.uav_m - log.pad_m)[close, :2], axis=1)
    assert np.sqrt(np.mean(err**2)) < 0.08
    # It never saw the truth, yet its own position estimate stayed within a few cm of it.
    assert np.sqrt(np.mean(np.sum((log.uav_est_m - log.uav_m) ** 2, axis=1))) < 0.05
    # The SVR learned in the loop and was scored against the forecast (its weight is earned, not set).
    vm = nominal.velocity_matching
    assert vm is not None and 0.0 <= vm["svr_weight"] <= 1.0 and vm["svr_rmse_mps"] > 0 and vm["forecast_rmse_mps"] > 0
    # Its effect on the final approach's reference is scored against the truth, on every final-phase cycle.
    paired = vm["reference_tangential_rmse_mps"]
    assert paired["cycles"] == int(close.sum()) and 0.0 < paired["svr"] < 0.5 and 0.0 < paired["forecast"] < 0.5
    again = run_trial(TrialConfig(PAPER, 2, **FAST))
    np.testing.assert_array_equal(again.log.uav_m, log.uav_m)
    assert again.events == nominal.events


def test_gust_of_18_mps_ends_in_wave_off_not_a_bad_touchdown():
    result = run_trial(TrialConfig(PAPER, 2, faults=Faults(gust_peak_mps=18.0), **FAST))
    _never_bad_touchdown(result)
    _ended_in(result, {"wave_off", "hover"})
    why = result.diagnosis()  # forensics read the wind the UAV met in the final approach
    assert why.failure_class == "wind_shear" and why.evidence["peak_wind_mps"] > 15.0


def test_an_empty_battery_ditches_clear_of_the_vessel_under_control():
    result = run_trial(TrialConfig(PAPER, 2, faults=Faults(battery_soc=0.01), **FAST))
    assert result.touchdown is None and result.outcome is Outcome.DITCHED
    assert result.events[-1]["to"] == "ditch" and "battery" in result.events[-1]["reason"]
    assert result.ditch["distance_from_pad_m"] > 8.0 and 0.0 < result.ditch["vertical_speed_mps"] < 1.0
    why = result.diagnosis()
    assert why.failure_class == "battery" and why.evidence["min_battery_v"] < 20.4


def test_wind_beyond_the_vehicles_authority_ditches_instead_of_drifting_away():
    scenario = PAPER.model_copy(update={"wind": PAPER.wind.model_copy(update={"mean_mps": 80.0})})
    result = run_trial(TrialConfig(scenario, 1, max_flight_s=20.0))
    assert result.outcome is Outcome.DITCHED
    assert result.events[-1]["to"] == "ditch" and ("geofence" in result.events[-1]["reason"]
                                                  or "authority" in result.events[-1]["reason"])  # fmt: skip
    assert result.log.t_s[-1] - result.log.t_s[0] < 15.0  # in the water within seconds, not kilometres later
    assert result.diagnosis().failure_class == "position_loss"


def test_a_gust_that_carries_the_uav_away_is_answered_not_timed_out():
    result = run_trial(TrialConfig(PAPER, 2, faults=Faults(gust_peak_mps=40.0), max_flight_s=60.0))
    _never_bad_touchdown(result)
    assert result.outcome is Outcome.LANDED or result.log.phase[-1] != "touchdown"  # never stuck in a lost committed descent
    assert any(e["to"] in ("wave_off", "hold", "ditch") for e in result.events)


def test_three_second_tag_loss_waves_off():
    result = run_trial(TrialConfig(PAPER, 2, faults=Faults(tag_loss_s=3.0), **FAST))
    _never_bad_touchdown(result)
    assert any("tag lost" in e["reason"] for e in result.events)
    why = result.diagnosis()
    assert why.failure_class == "tag_loss" and why.evidence["longest_unseen_s"] >= 1.0


def test_deck_inclination_over_35_deg_never_lands():
    result = run_trial(TrialConfig(PAPER, 2, faults=Faults(deck_list_rad=math.radians(40.0)), **FAST))
    assert result.touchdown is None
    _ended_in(result, {"wave_off", "hover"})
    why = result.diagnosis()
    assert why.failure_class == "deck_inclination" and why.evidence["max_inclination_deg"] > 35.0


def test_touchdown_metrics_in_the_deck_frame():
    world = build_world(PAPER, 3, 30.0)
    quad = QuadrotorDynamics(X40)
    t = 12.0
    pad = world.pad(np.array([t]))
    rot = pad.rotation[0]
    state = quad.hover_state(pad.position[0] + rot @ np.array([0.036, -0.048, 0.12]))
    # Square to the deck, moving with it plus 0.5 m/s into it and 0.2 m/s along its x axis.
    state[QUATERNION] = matrix_to_quat(rot)
    deck_v = world.vessel.point(np.array([t]), world.pad_offset_m + np.array([0.036, -0.048, 0.0])).velocity[0]
    state[VELOCITY] = deck_v - 0.5 * rot[:, 2] + 0.2 * rot[:, 0]
    td = evaluate_touchdown(world.vessel, world.pad_offset_m, t, rigid_body_state(state))
    assert td.deviation_m == pytest.approx(0.06, abs=1e-9)
    assert td.attitude_error_rad == pytest.approx(0.0, abs=1e-6)
    assert td.normal_speed_mps == pytest.approx(0.5, abs=1e-6)
    assert td.tangential_speed_mps == pytest.approx(0.2, abs=1e-6)
    assert not td.success and td.failed_on == ("deviation",)  # 6 cm is outside the 5 cm envelope
    state[POSITION] = pad.position[0] + rot @ np.array([0.01, 0.0, 0.12])
    assert evaluate_touchdown(world.vessel, world.pad_offset_m, t, rigid_body_state(state)).success


def test_campaign_summary_of_two_trials():
    # The paper's predictor: confident after 60 s of history, so both trials fly their planned approach.
    base = TrialConfig(PAPER, 0, stack=StackConfig(method="specfuse"), warmup_s=60.0, max_flight_s=3.0)
    rows = run_campaign([base], [4, 5]).rows
    assert [r["seed"] for r in rows] == [4, 5]
    summary = summarise(rows)
    assert summary["trials"] == 2 and summary["outcomes"] == {"timeout": 2}
    assert summary["success_rate"] == 0.0 and summary["success_rate_ci95"] == success_interval(0, 2)
    # Both trials planned their approach: the summary carries the planner's own call times.
    full = [r["module_ms"]["plan_full"]["median"] for r in rows]
    assert summary["plan_full_ms_median"] == pytest.approx(sum(full) / 2, abs=1e-4)
    assert summary["replan_ms_median"] > 0
    # and of the replans that had to search (None when every replan kept the current plan)
    searched = [r["module_ms"]["replan_search"]["median"] for r in rows if "replan_search" in r["module_ms"]]
    assert summary["replan_search_ms_median"] == (pytest.approx(float(np.median(searched)), abs=1e-4) if searched else None)


def test_land_cli_prints_one_json_object(capsys, tmp_path):
    png = tmp_path / "landing.png"
    code = main(["land", "--seed", "1", "--max-time", "4", "--no-svr", "--json", "--plot", str(png)])
    assert code == 0
    row = json.loads(capsys.readouterr().out)
    for key in ("success", "landing_deviation_cm", "attitude_error_deg", "touchdown_rel_speed_mps", "landing_time_s",
                "prediction_error_cm", "failsafe_events", "cycle_ms", "peak_rss_mb", "touchdown_tangential_speed_mps"):  # fmt: skip
        assert key in row
    assert row["cycle_ms"]["median"] > 0 and row["cycle_ms"]["p99"] >= row["cycle_ms"]["median"]
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize(
    "argv, word",
    [
        (["land", "--method", "magic"], "--method"),
        (["land", "--max-time", "-1"], "--max-time"),
        (["land", "--battery-soc", "1.5"], "--battery-soc 1.5 must be within (0, 1]"),
        (["campaign", "--seeds", "x"], "seed"),
    ],
)
def test_land_cli_bad_input_is_one_line(capsys, argv, word):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert word in err and "\n" not in err and "Traceback" not in err


def test_trial_config_is_validated():
    with pytest.raises(ValueError, match="max_flight_s"):
        TrialConfig(PAPER, 1, max_flight_s=5000.0)


def test_bench_cli_times_every_module_in_a_fresh_process(capsys):
    assert main(["bench", "--flight", "2", "--json"]) == 0
    row = json.loads(capsys.readouterr().out)
    for name in ("predict", "estimate", "plan", "svr", "mpc", "control", "cycle", "plan_full"):
        assert 0.0 < row[name]["median"] <= row[name]["p99"]
    # Each cycle is the sum of its parts, so its median is at least each part's (and, but for the
    # slowest percent of cycles, at most the sum of their p99s), however loaded the machine is.
    parts = ("predict", "estimate", "plan", "svr", "mpc", "control")
    assert max(row[name]["median"] for name in parts) <= row["cycle"]["median"] <= sum(row[name]["p99"] for name in parts)
    assert row["peak_rss_mb"] > 50.0  # the child's own memory, not zero


@pytest.mark.parametrize(("successes", "trials"), [(196, 200), (198, 200), (0, 2), (50, 50), (296, 300)])
def test_success_interval_is_the_wilson_score_interval(successes, trials):
    """Against the closed form (Wilson 1927), z the two-sided 95 % normal quantile."""
    z, p = 1.959963984540054, successes / trials
    centre = (p + z * z / (2 * trials)) / (1 + z * z / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / (1 + z * z / trials)
    low, high = success_interval(successes, trials)
    assert low == pytest.approx(max(centre - half, 0.0), abs=1e-4) and high == pytest.approx(min(centre + half, 1.0), abs=1e-4)
    assert low <= p <= high
