"""Logs at any rate from 1 Hz up, regular or jittered: horizons follow the log's clock, every
mapped DoF gets every figure, a horizon the clock cannot resolve is one line and exit 2; and the
real records, when they are on this machine, go through every method."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from specfuse.core.errors import InputError
from specfuse.core.params import DeckGeometry
from specfuse.evaluation.benchmark import log_horizons
from specfuse.predict.methods import METHODS
from specfuse.evaluation.scoring import TIMED_FORECASTS, Run, Scores, score_run

REAL = Path(os.environ.get("SPECFUSE_REAL_DATA", Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "real"))


def _cli(*args, check=True):
    result = subprocess.run([sys.executable, "-m", "specfuse.cli", *args], capture_output=True, text=True, timeout=600)
    if check:
        assert result.returncode == 0, result.stderr
    return result


def _sea_csv(path: Path, rate_hz: float, duration_s: float, jitter: float, seed: int) -> Path:
    """Heave (m), roll and pitch (rad) of a random swell, sampled at ``rate_hz`` with clock jitter."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(duration_s * rate_hz)) / rate_hz
    t = t + rng.normal(0.0, jitter / rate_hz, t.size)
    w = 2 * np.pi / rng.uniform(8.0, 12.0, 30)
    ph = rng.uniform(0, 2 * np.pi, (3, 30))
    cols = [np.sin(np.outer(t, w) + ph[i]).sum(axis=1) * s / np.sqrt(30) for i, s in enumerate((0.5, 0.05, 0.03))]
    lines = ["t_s,h,r,p"] + [f"{a:.4f},{b:.5f},{c:.6f},{d:.6f}" for a, b, c, d in zip(t, *cols)]
    path.write_text("\n".join(lines))
    return path


def test_log_horizons_are_whole_steps_of_the_clock():
    assert log_horizons(0.1, 1.0) == (1.0, (0.5, 1.0, 2.0, 3.0))
    h, hs = log_horizons(1.0, 1.0)
    assert h == 1.0 and hs == (1.0, 2.0, 3.0, 5.0, 10.0)  # 0.5 s is under one step
    h, hs = log_horizons(0.78125, 1.0)
    assert h == 0.78125 and hs[0] == 0.78125 and all(abs(x / 0.78125 - round(x / 0.78125)) < 1e-12 for x in hs)
    with pytest.raises(InputError, match="shorter than the log's step"):
        log_horizons(1.0, 0.4)


@pytest.mark.parametrize("rate_hz, jitter", [(1.0, 0.0), (5.0, 0.05)])
def test_every_method_scores_every_mapped_dof_on_a_slow_or_jittered_log(tmp_path, rate_hz, jitter):
    csv = _sea_csv(tmp_path / "sea.csv", rate_hz, 400.0 if rate_hz < 2 else 300.0, jitter, 1)  # 1 Hz: 3 rows per feature take 3 min
    out = json.loads(_cli("predict", "--log", str(csv), "--time", "t_s", "--map", "heave=h,roll=r,pitch=p", "--method", "all",
                          "--warmup", "140", "--horizon", "2", "--json").stdout)  # fmt: skip
    for name, res in out["methods"].items():
        assert res["forecasts_scored"] > 60, name
        for h, skill in res["skill"].items():
            assert set(skill) == {"heave", "roll", "pitch"}, (name, h)
            assert set(res["rmse"][h]) == {"heave_m", "roll_deg", "pitch_deg"}, (name, h)
    assert "2s" in out["methods"]["ar"]["skill"]
    if rate_hz == 1.0:
        assert set(out["methods"]["ar"]["skill"]) == {"1s", "2s", "3s", "5s", "10s"}
    # a swell is forecastable: the Wiener predictor and AR beat persistence at 2 s on every DoF
    for name in ("wiener", "ar"):
        assert min(out["methods"][name]["skill"]["2s"].values()) > 0.3, (name, out["methods"][name]["skill"]["2s"])


def test_a_long_slow_log_times_a_bounded_number_of_forecasts_and_scores_every_instant():
    """On a clock slower than the 0.5 s scoring step every sample is a scoring instant; the 3 s
    forecast made only to be timed is made at the first TIMED_FORECASTS of them, not at all 110,000
    of a day-long 1.28 Hz buoy record (a third of its scoring time)."""
    dt = 0.78125
    t = np.arange(TIMED_FORECASTS + 300) * dt
    heave = np.sin(2 * np.pi * t / 11.0) + 0.3 * np.sin(2 * np.pi * t / 7.3 + 1.0)
    dof = np.full((t.size, 6), np.nan)
    dof[:, 2] = heave
    run = Run(t=t, truth=dof.copy(), geometry=DeckGeometry((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), dof=dof)
    scores = Scores(dt, (dt, 2 * dt))
    score_run(run, "persistence", dt, scores, warmup_s=30.0)
    scored = scores.summary()["forecasts_scored"]
    instants = int(np.sum((t >= 30.0) & (t <= t[-1] - 2 * dt)))
    assert instants - 20 < scored <= instants and scored > TIMED_FORECASTS  # every sample once ready
    assert len(scores.forecast_s[0]) == TIMED_FORECASTS


def test_a_horizon_shorter_than_the_logs_step_is_one_line_and_exit_2(tmp_path):
    csv = _sea_csv(tmp_path / "sea.csv", 1.0, 200.0, 0.0, 2)
    result = _cli("predict", "--log", str(csv), "--time", "t_s", "--map", "heave=h", "--horizon", "0.5", check=False)
    assert result.returncode == 2
    assert "shorter than the log's step" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_a_map_of_derivatives_alone_is_refused(tmp_path):
    csv = _sea_csv(tmp_path / "sea.csv", 1.0, 200.0, 0.0, 3)
    result = _cli("predict", "--log", str(csv), "--time", "t_s", "--map", "roll_rate=r", check=False)
    assert result.returncode == 2 and "names no DoF" in result.stderr


@pytest.mark.skipif(not (REAL / "hakusan-ship" / "hakusan_1Hz.csv").exists(),
                    reason=f"the real records are not at {REAL} (set SPECFUSE_REAL_DATA to their folder)")  # fmt: skip
def test_the_1_hz_ship_record_goes_through_every_method():
    path = REAL / "hakusan-ship" / "hakusan_1Hz.csv"
    out = json.loads(_cli("predict", "--log", str(path), "--time", "t_s", "--map", "roll=rolling,pitch=pitching",
                          "--method", "all", "--warmup", "200", "--horizon", "3", "--json").stdout)  # fmt: skip
    assert set(out["methods"]) == set(METHODS)  # every registered method, none dropped
    for res in out["methods"].values():
        assert set(res["skill"]["10s"]) == {"roll", "pitch"}
