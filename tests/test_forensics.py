"""Failure forensics: the rules on logs built to show each failure (fast), and whole trials made to fail (slow).

The synthetic logs are real :class:`TrialLog` objects with a calm flight (5 m/s wind, a level deck
heaving at 0.15 Hz, the tag in view, full battery) into which one or several failures are written;
:func:`diagnose` reads them as it reads a flown trial's. The slow tests fly the fault options
(``test_landing.py`` checks the gust, battery, tag-loss and listing-deck trials' classes too).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from specfuse.core.errors import InputWarning
from specfuse.scenario import load_scenario
from specfuse.sim.campaign import run_campaign
from specfuse.sim.dataset import SCHEMA, TRIALS_DIR, read_trials
from specfuse.sim.forensics import RULES, FailureClass, diagnose, resonance_fraction
from specfuse.sim.identity import config_digest
from specfuse.sim.touchdown import Touchdown, TouchdownLimits
from specfuse.sim.trial import TrialConfig, TrialLog, run_trial

DT = 0.02
T0 = 300.0
SRC = Path(__file__).resolve().parents[1] / "src"
PAPER = load_scenario("paper-sim")


def _log(phases: list[tuple[str, float]], **write) -> TrialLog:
    """A calm flight through ``phases`` (name, seconds each) with the arrays in ``write`` changed by the callers."""
    phase = tuple(name for name, seconds in phases for _ in range(int(round(seconds / DT))))
    n = len(phase)
    t = T0 + DT * np.arange(n)
    w = 2.0 * math.pi * 0.15
    arrays = {
        "uav_m": np.zeros((n, 3)), "pad_m": np.zeros((n, 3)), "wind_mps": np.tile([5.0, 0.0], (n, 1)),
        "battery_v": np.full(n, 24.0), "tag_seen": np.ones(n, bool), "saturated": np.zeros(n, bool),
        "deck_normal": np.tile([0.0, 0.0, 1.0], (n, 1)), "p_conf": np.full(n, 0.95),
        "pad_accel_mps2": np.column_stack([np.zeros(n), np.zeros(n), -w * w * 0.9 * np.sin(w * t)]),
        "forecast_errors": np.zeros((n, 3)),
    }  # fmt: skip
    for name, change in write.items():
        change(t, arrays[name])
    zeros, nan = np.zeros((n, 3)), np.full((n, 3), np.nan)
    return TrialLog(t, arrays["uav_m"], arrays["uav_m"], arrays["pad_m"], zeros, phase, arrays["p_conf"], arrays["forecast_errors"],
                    arrays["wind_mps"], arrays["battery_v"], arrays["tag_seen"], arrays["saturated"],
                    arrays["pad_accel_mps2"], zeros, np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), zeros,
                    _rotations(arrays["deck_normal"]), nan, nan)  # fmt: skip


def _rotations(normals: np.ndarray) -> np.ndarray:
    """Deck attitudes (n, 3, 3) whose third columns are the unit ``normals`` (n, 3), x kept toward world x."""
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    x = np.array([1.0, 0.0, 0.0]) - n[:, :1] * n
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    return np.stack([x, np.cross(n, x), n], axis=2)


def _between(t0: float, t1: float, value):
    """A writer setting ``value`` from flight time ``t0`` to ``t1`` (s after take-off)."""
    def write(t, a):
        a[(t >= T0 + t0) & (t < T0 + t1)] = value
    return write


FLIGHT = [("approach", 4.0), ("track", 3.0), ("descend", 3.0), ("wave_off", 5.0), ("track", 5.0)]
"""A flight that reached the deck once, waved off and ran out of time over the pad (20 s)."""
GUST = _between(7.5, 9.0, [17.0, 3.0])
SATURATED = _between(7.6, 8.5, True)
NO_TAG = _between(7.4, 9.0, False)
TILTED = _between(8.0, 8.4, [math.sin(math.radians(38.0)), 0.0, math.cos(math.radians(38.0))])
EVENT = {"t_s": T0 + 4.0, "from": "approach", "to": "track", "reason": "at the hold point above the pad", "rule": "progress"}


def _vibration(amplitude_m: float, hz: float = 4.0):
    def write(t, a):
        w = 2.0 * math.pi * hz
        a[:, 2] += -w * w * amplitude_m * np.sin(w * t)
    return write


def _outside(failed_on=("deviation", "attitude")) -> Touchdown:
    return Touchdown(T0 + 19.9, 0.072, math.radians(11.5), 0.4, 0.1, True, False, tuple(failed_on))


def test_a_success_has_no_class_and_no_evidence_whatever_its_log_shows():
    landed = Touchdown(T0 + 19.9, 0.01, 0.05, 0.4, 0.05, True, True, ())
    d = diagnose(_log(FLIGHT, wind_mps=GUST, tag_seen=NO_TAG), [EVENT], landed, "landed")
    assert d.failure_class is None and d.evidence == {}


@pytest.mark.parametrize(("write", "events", "expected", "evidence"), [
    ({"wind_mps": GUST}, [], "wind_shear", {"peak_wind_mps": 17.26, "first_over_t_s": T0 + 7.5, "phase_at_peak": "descend"}),
    ({"saturated": SATURATED}, [], "thrust_saturation", {"longest_s": 0.9, "from_t_s": T0 + 7.6, "phase": "descend"}),
    ({"tag_seen": NO_TAG}, [], "tag_loss", {"longest_unseen_s": 1.6, "from_t_s": T0 + 7.4}),
    ({"deck_normal": TILTED}, [], "deck_inclination", {"max_inclination_deg": 38.0, "first_over_t_s": T0 + 8.0}),
    ({"pad_accel_mps2": _vibration(0.02)}, [], "deck_resonance", {"peak_hz": 4.0}),
    ({"battery_v": _between(12.0, 20.0, 20.3)},
     [{"t_s": T0 + 12.5, "from": "wave_off", "to": "ditch", "reason": "battery 20.30 V < 20.40 V: ditching clear of "
       "the vessel", "rule": "battery"}], "battery", {"min_battery_v": 20.3, "min_at_t_s": T0 + 12.0}),
    ({"uav_m": _between(10.0, 20.0, [45.0, 0.0, 4.0])},
     [{"t_s": T0 + 10.2, "from": "wave_off", "to": "ditch", "reason": "45 m from the pad, outside the 40 m geofence: "
       "ditching", "rule": "position"}], "position_loss", {"max_distance_from_pad_m": 45.0}),
    ({"p_conf": _between(10.0, 20.0, 0.5)},
     [{"t_s": T0 + 10.0, "from": "wave_off", "to": "hover", "reason": "p_conf 0.50 < 0.80", "rule": "confidence"}],
     "confidence_hold", {"confidence_hovers": 1, "min_p_conf": 0.5, "seconds_under_p_conf_min": 10.0}),
    ({}, [EVENT], "timeout", {"outcome": "timeout", "last_phase": "track", "flight_s": 20.0, "events_by_rule": {"progress": 1}}),
])  # fmt: skip
def test_each_class_from_the_log_alone_with_its_numbers_and_times(write, events, expected, evidence):
    outcome = "ditched" if any(e["to"] == "ditch" for e in events) else "timeout"
    d = diagnose(_log(FLIGHT, **write), events, None, outcome)
    assert d.failure_class == expected and d.evidence["class"] == expected and d.evidence["also"] == []
    for key, value in evidence.items():
        assert d.evidence[key] == pytest.approx(value, abs=1e-6) if isinstance(value, float) else d.evidence[key] == value
    assert d.evidence["final_approach_from_t_s"] == T0 + 4.0  # from the first cycle over the pad
    json.dumps(d.evidence, allow_nan=False)  # it goes into land --json and the dataset as it is


def test_causes_win_over_the_symptoms_they_produce():
    # A gust saturates the motors and carries the camera off the tag: the gust is named, the rest listed.
    d = diagnose(_log(FLIGHT, wind_mps=GUST, saturated=SATURATED, tag_seen=NO_TAG), [], None, "timeout")
    assert d.failure_class == "wind_shear" and d.evidence["also"] == ["thrust_saturation", "tag_loss"]
    # Saturation swings the camera off the tag, never the reverse.
    d = diagnose(_log(FLIGHT, saturated=SATURATED, tag_seen=NO_TAG), [], None, "timeout")
    assert d.failure_class == "thrust_saturation" and d.evidence["also"] == ["tag_loss"]
    # A deck over 35 deg forbids the touchdown whatever the camera saw.
    assert diagnose(_log(FLIGHT, deck_normal=TILTED, tag_seen=NO_TAG), [], None, "timeout").failure_class == "deck_inclination"
    # An empty battery ends the flight whatever the wind did.
    ditch = {"t_s": T0 + 12.0, "from": "track", "to": "ditch", "reason": "battery 20.30 V < 20.40 V", "rule": "battery"}
    d = diagnose(_log(FLIGHT, wind_mps=GUST), [ditch], None, "ditched")
    assert d.failure_class == "battery" and d.evidence["also"] == ["wind_shear"]
    # The order is the documented one.
    assert [c for c, _ in RULES] == list(FailureClass)


def test_a_touchdown_outside_the_envelope_names_its_criteria_unless_a_cause_shows_in_the_last_attempt():
    last = [("approach", 4.0), ("track", 2.0), ("descend", 2.0), ("touchdown", 0.6), ("descend", 1.0),
            ("track", 4.0), ("descend", 3.0), ("touchdown", 1.0)]  # two attempts, the hold-off inside the first
    d = diagnose(_log(last), [], _outside(), "landed outside the envelope")
    assert d.failure_class == "envelope: deviation+attitude" and d.evidence["class"] == "envelope"
    assert d.evidence["criteria"] == ["deviation", "attitude"] and d.evidence["deviation_cm"] == 7.2
    assert d.evidence["final_approach_from_t_s"] == pytest.approx(T0 + 13.6)  # the last entry into descend from track
    # A tag loss in the first attempt is history; the same in the last one is the cause.
    assert diagnose(_log(last, tag_seen=_between(6.0, 8.0, False)), [], _outside(), "").failure_class.startswith("envelope")
    assert diagnose(_log(last, tag_seen=_between(14.0, 15.5, False)), [], _outside(), "").failure_class == "tag_loss"
    # A vibrating deck under the last attempt explains the hard contact.
    hard = diagnose(_log(last, pad_accel_mps2=_vibration(0.02)), [], _outside(("hard impact",)), "")
    assert hard.failure_class == "deck_resonance"
    # A confidence hover earlier on does not explain a touchdown.
    hover = [{"t_s": T0 + 1.0, "from": "approach", "to": "hover", "reason": "p_conf 0.5 < 0.80", "rule": "confidence"}]
    assert diagnose(_log(last), hover, _outside(), "").failure_class.startswith("envelope")


def test_a_gust_before_the_final_approach_is_not_wind_shear():
    early = _between(1.0, 2.0, [20.0, 0.0])  # in the approach, before the pad was reached
    assert diagnose(_log(FLIGHT, wind_mps=early), [], None, "timeout").failure_class == "timeout"
    # A wind that never let the UAV reach the pad: no final approach, so the ditch it forced is named.
    ditch = {"t_s": T0 + 9.0, "from": "hold", "to": "ditch", "reason": "wind push 9.1 m/s^2 > 6.0 m/s^2 for 2 s: beyond "
             "the vehicle's authority, ditching", "rule": "position"}  # fmt: skip
    d = diagnose(_log([("approach", 5.0), ("hold", 5.0)], wind_mps=_between(0.0, 10.0, [30.0, 0.0])), [ditch], None, "ditched")
    assert d.failure_class == "position_loss" and d.evidence["final_approach_from_t_s"] is None and d.evidence["also"] == []


def test_a_stack_that_never_vouched_for_its_forecast_is_a_confidence_hold_not_a_gust_at_the_hold_height():
    """A baseline's flight: 20 s waiting over the pad, the forecast's realised errors over the check's limits
    the whole time, one gust while it waited. The stack never began a descent: the forecast stopped it."""
    waiting = [("approach", 4.0), ("track", 16.0)]
    unvouched = _between(4.0, 20.0, [0.30, 0.02, 0.01])  # 30 cm horizontal against the 4 cm limit
    gust_at_hold = _between(10.0, 10.5, [16.0, 0.0])
    d = diagnose(_log(waiting, forecast_errors=unvouched, wind_mps=gust_at_hold), [EVENT], None, "timeout")
    assert d.failure_class == "confidence_hold" and "wind_shear" not in d.evidence["also"]
    assert d.evidence["share_over_the_pad_unvouched"] == 1.0 and d.evidence["seconds_over_the_pad_unvouched"] == 16.0
    assert d.evidence["median_forecast_errors"]["horizontal_m"] == 0.3 and d.evidence["forecast_limits"]["horizontal_m"] == 0.04
    # vouched for most of the wait, the same flight is a plain timeout; the gust at the hold height never counts
    brief = _between(4.0, 9.0, [0.30, 0.02, 0.01])
    assert diagnose(_log(waiting, forecast_errors=brief, wind_mps=gust_at_hold), [EVENT], None, "timeout").failure_class == "timeout"
    # before any evidence (inf) the forecast is not vouched for either
    assert diagnose(_log(waiting, forecast_errors=_between(0.0, 20.0, math.inf)), [EVENT], None,
                    "timeout").failure_class == "confidence_hold"  # fmt: skip


def test_the_resonance_share_is_the_power_of_the_high_tone():
    t = DT * np.arange(3000)
    low, high = 1.0 * np.sin(2 * math.pi * 0.2 * t), 0.5 * np.sin(2 * math.pi * 4.5 * t)
    share, peak = resonance_fraction(low + high, DT, 3.0)
    assert share == pytest.approx(0.25 / 1.25, rel=0.02) and peak == pytest.approx(4.5, abs=0.2)
    assert resonance_fraction(low, DT, 3.0)[0] < 1e-3


def _format_one_folder(out: Path, **identity) -> None:
    """A dataset folder as format 1 wrote it: one failed trial, a class from its outcome alone, no evidence column."""
    tag = {b"specfuse": json.dumps({"dataset": "trials", "format": 1}).encode()}
    v1 = pa.schema([f for f in SCHEMA if f.name != "failure_evidence"], metadata=tag)
    row = {f.name: None for f in v1}
    row |= {"scenario": "paper-sim", "system": "specfuse", "seed": 1, "config_digest": "d", "code_version": "0+old",
            "method": "wiener", "success": False, "outcome": "timeout", "failure_class": "timeout", **identity}
    for name in ("failed_on", "failsafe_events", "cycle_ms", "module_ms", "velocity_matching", "ditch",
                 "environment_estimate", "environment_truth"):
        row[name] = "null"
    (out / TRIALS_DIR).mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist([row], schema=v1), out / TRIALS_DIR / "part-old.parquet")


def test_a_dataset_of_the_format_before_forensics_is_still_read(tmp_path):
    _format_one_folder(tmp_path)
    scan = read_trials(tmp_path)
    assert not scan.foreign and len(scan.rows) == 1
    assert scan.rows[0]["failure_class"] == "timeout" and scan.rows[0]["failure_evidence"] is None
    assert set(scan.rows[0]) == set(SCHEMA.names)


@pytest.mark.slow
def test_a_campaign_over_a_format_one_folder_reports_it_mismatched_and_flies_again(tmp_path):
    base = TrialConfig(PAPER, 1, max_flight_s=1.0, warmup_s=30.0)
    _format_one_folder(tmp_path, config_digest=config_digest(base))
    with pytest.warns(InputWarning, match="1 row of these scenarios and systems under another config or code version"):
        result = run_campaign([base], [1], out=tmp_path)
    assert result.flown == 1 and result.kept == 0
    assert result.rows[0]["failure_class"] == "confidence_hold" and result.rows[0]["failure_evidence"]["min_p_conf"] < 0.8


# --- whole trials made to fail --------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_vibrating_deck_is_classed_as_resonance_in_land_json():
    out = subprocess.run([sys.executable, "-m", "specfuse.cli", "land", "--seed", "2", "--max-time", "12",
                          "--deck-vibration", "4", "--json"], capture_output=True, text=True, timeout=600,
                         env={**os.environ, "PYTHONPATH": str(SRC)})  # fmt: skip
    assert out.returncode == 0, out.stderr
    row = json.loads(out.stdout)
    assert not row["success"] and row["failure_class"] == "deck_resonance"
    ev = row["failure_evidence"]
    assert ev["power_fraction_above_hz"] > 0.9 and ev["peak_hz"] == pytest.approx(4.0, abs=0.2)


@pytest.mark.slow
def test_a_predictor_without_history_holds_on_confidence():
    result = run_trial(TrialConfig(PAPER, 2, warmup_s=30.0, max_flight_s=8.0))
    d = result.diagnosis()
    assert d.failure_class == "confidence_hold" and d.evidence["confidence_hovers"] >= 1
    assert d.evidence["min_p_conf"] < 0.8 and d.evidence["seconds_under_p_conf_min"] > 0.0


@pytest.mark.slow
def test_a_flight_cut_short_is_a_timeout():
    result = run_trial(TrialConfig(PAPER, 2, max_flight_s=3.0))  # still on the way to the pad
    d = result.diagnosis()
    assert d.failure_class == "timeout" and d.evidence["outcome"] == "timeout" and d.evidence["flight_s"] == 3.0
    assert d.evidence["last_phase"] == "approach" and d.evidence["final_approach_from_t_s"] is None
    assert result.to_dict()["failure_class"] == "timeout"


@pytest.mark.slow
def test_a_touchdown_outside_a_tighter_envelope_names_the_criterion():
    # Seed 3 lands 1.19 cm from the pad centre: inside the 5 cm envelope, outside a 5 mm one.
    result = run_trial(TrialConfig(PAPER, 3, limits=TouchdownLimits(deviation_m=0.005), max_flight_s=25.0))
    d = result.diagnosis()
    assert result.touchdown is not None and d.failure_class == "envelope: deviation"
    assert d.evidence["criteria"] == ["deviation"] and d.evidence["deviation_cm"] > 0.5
    assert d.evidence["t_s"] == pytest.approx(result.touchdown.t_s, abs=1e-3)
    assert d.evidence["final_approach_from_t_s"] <= d.evidence["t_s"]


def test_the_vibration_fault_adds_a_consistent_heave_and_keeps_the_rest_of_the_motion():
    from specfuse.sim.faults import VibratingVessel
    from specfuse.world.build import build_world

    world = build_world(load_scenario("lake-1"), 1, 400.0)  # a sea with a boat's wake in it
    vibrating = VibratingVessel(world.vessel, 0.02, 4.0)
    t = 300.0 + 1e-3 * np.arange(2001)
    extra = [vibrating.motions(t, k) - world.vessel.motions(t, k) for k in range(3)]
    assert all(np.abs(e[:, [0, 1, 3, 4, 5]]).max() == 0.0 for e in extra)  # waves and wake untouched
    assert np.abs(extra[0][:, 2]).max() == pytest.approx(0.02, rel=1e-3)
    for k in (1, 2):  # the rate and acceleration are the heave's own derivatives
        np.testing.assert_allclose(np.gradient(extra[k - 1][:, 2], t)[5:-5], extra[k][5:-5, 2], atol=2e-3 * 0.02 * 25.1**k)
