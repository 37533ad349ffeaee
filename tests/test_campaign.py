"""Campaigns: the Parquet trial dataset, resume by the whole trial key, honest interrupts, no orphaned
workers, the Dask runner's table equal to the process pool's, and the report from the dataset alone.

Trials here are tiny (30 s of deck history, 1-2 s of flight) so a real trial costs about a second.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import specfuse
from specfuse import cli
from specfuse.core.errors import InputWarning
from specfuse.sim.campaign import CampaignResult, _interrupts_held, fly, run_campaign
from specfuse.sim.dataset import KEY, SCHEMA, TRIALS_DIR, compact_trials, read_trials, write_trial
from specfuse.sim.identity import code_version, config_digest
from specfuse.sim.runners import LocalPool
from specfuse.sim.trial import run_trial
from specfuse.stack.systems import SYSTEMS

SRC = Path(__file__).resolve().parents[1] / "src"
OUTCOME = ("scenario", "system", "seed", "config_digest", "code_version", "success", "outcome", "failure_class",
           "failed_on", "landing_deviation_cm", "attitude_error_deg", "touchdown_rel_speed_mps", "landing_time_s",
           "prediction_error_cm", "failsafe_events")  # fmt: skip
"""What a trial's identity and outcome are (its timings and memory vary from run to run)."""
TINY = ["--warmup", "30", "--max-time", "1"]


def _base(system="specfuse", max_time=1.0, scenario="paper-sim"):
    return replace(cli._trial_config(scenario, None, 1, max_time, 0.0, 1.0, 0.0, 0.0, system=system), warmup_s=30.0)


def _table(rows):
    return [tuple(json.dumps(r[k]) for k in OUTCOME) for r in rows]


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> tuple[Path, CampaignResult]:
    """Two systems, two seeds, flown in this process into a dataset."""
    out = tmp_path_factory.mktemp("campaign")
    return out, run_campaign([_base("specfuse"), _base("fft-kf")], [1, 2], out=out)


def test_a_record_is_land_json_plus_its_key(flown):
    out, result = flown
    base = _base("fft-kf")
    row = next(r for r in result.rows if r["system"] == "fft-kf" and r["seed"] == 2)
    land = run_trial(replace(base, seed=2)).to_dict()
    for k in ("outcome", "failed_on", "prediction_error_cm", "failsafe_events", "landing_deviation_cm"):
        assert row[k] == land[k]  # the same trial flown again, bit for bit
    assert set(land) <= set(row)
    stored = next(r for r in read_trials(out).rows if r["system"] == "fft-kf" and r["seed"] == 2)
    assert set(stored) == set(row) and all(stored[k] == row[k] for k in land)  # every field, as flown
    with pytest.raises(ValueError, match="fields the dataset does not store: new_metric"):
        write_trial(out / "unused", {**row, "new_metric": 1.0})
    assert row["config_digest"] == config_digest(base) and row["code_version"] == code_version()
    assert row["failure_class"] == land["failure_class"] and (row["failure_class"] is None) == row["success"]
    assert row["failure_evidence"] == land["failure_evidence"]  # the same forensics, stored as flown
    assert row["scenario_hs_m"] == base.scenario.waves.hs_m and row["scenario_wind_mps"] == base.scenario.wind.mean_mps


def test_the_dataset_is_merged_into_one_file_at_the_end_and_readable_by_pandas(flown):
    out, result = flown
    files = sorted((out / TRIALS_DIR).iterdir())
    assert len(files) == 1 and files[0].suffix == ".parquet" and result.flown == 4 and result.kept == 0
    import pandas as pd

    frame = pd.read_parquet(out / TRIALS_DIR)
    assert sorted(zip(frame["system"], frame["seed"])) == [("fft-kf", 1), ("fft-kf", 2), ("specfuse", 1), ("specfuse", 2)]
    assert sorted(_table(read_trials(out).rows)) == sorted(_table(result.rows))


def test_compaction_merges_one_trial_files_and_drops_repeats(flown, tmp_path):
    out, result = flown
    rows = read_trials(out).rows
    for row in rows + rows[:1]:  # one file per trial, and one trial twice (a crash mid-merge leaves that)
        write_trial(tmp_path, row)
    assert read_trials(tmp_path).repeated == 1
    assert compact_trials(tmp_path) == 5
    (merged,) = (tmp_path / TRIALS_DIR).iterdir()
    assert pq.read_table(merged).num_rows == 4 and sorted(_table(read_trials(tmp_path).rows)) == sorted(_table(rows))


def test_resume_reads_back_without_flying(flown, tmp_path):
    out, result = flown
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    again = run_campaign([_base("specfuse"), _base("fft-kf")], [1, 2], out=copy)
    assert again.flown == 0 and again.kept == 4 and _table(again.rows) == _table(result.rows)
    assert [p.name for p in (copy / TRIALS_DIR).iterdir()] == [p.name for p in (out / TRIALS_DIR).iterdir()]  # nothing written


def test_torn_foreign_unfinished_and_repeated_files_are_reported_in_one_line(flown, tmp_path):
    out, result = flown
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    trials = copy / TRIALS_DIR
    first = sorted(trials.glob("part-*.parquet"))[0]
    (trials / "part-torn.parquet").write_bytes(first.read_bytes()[: first.stat().st_size // 2])  # a write cut short
    (trials / "part-binary.parquet").write_bytes(b"\x00\xff\xfe garbage \x89")
    pq.write_table(pa.table({"seed": [1], "success": [True]}), trials / "part-foreign.parquet")
    (trials / "notes.txt").write_text("not a trial")
    (trials / ".part-dead.tmp").write_bytes(b"PAR1")  # a campaign killed mid-write
    shutil.copy(first, trials / "part-zz-copy.parquet")  # the same four trials twice
    with pytest.warns(InputWarning) as caught:
        again = run_campaign([_base("specfuse"), _base("fft-kf")], [1, 2], out=copy)
    assert [str(w.message) for w in caught] == [
        f"{trials}: not trusted: 2 torn files (not readable Parquet); 2 foreign files (not this dataset's schema); "
        "1 unfinished write (a killed campaign's temporary file); 4 repeated rows of a trial already read (counted once)"]
    assert again.flown == 0 and _table(again.rows) == _table(result.rows)  # the duplicate counted once


def test_a_mismatched_file_is_never_trusted_and_its_trial_is_flown_again(flown, tmp_path):
    out, result = flown
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    rows = read_trials(copy).rows
    shutil.rmtree(copy / TRIALS_DIR)
    for row in rows:  # specfuse seed 1 as if flown by other code
        mismatched = (row["system"], row["seed"]) == ("specfuse", 1)
        write_trial(copy, {**row, "code_version": "0.0.9+0123456789ab", "landing_deviation_cm": 0.1} if mismatched else row)
    with pytest.warns(InputWarning, match="1 row of these scenarios and systems under another config or code version"):
        again = run_campaign([_base("specfuse"), _base("fft-kf")], [1, 2], out=copy)
    assert again.flown == 1 and again.kept == 3
    assert _table(again.rows) == _table(result.rows)  # flown again: the true result, not the stored one
    # Another config (a longer patience) under the same seeds: none of specfuse's three rows is trusted,
    # and fft-kf's two are another system's, left alone.
    with pytest.warns(InputWarning, match="3 rows of these scenarios and systems under another config"):
        longer = run_campaign([_base("specfuse", max_time=1.5)], [1], out=copy)
    assert longer.flown == 1 and longer.others == 2
    assert longer.rows[0]["config_digest"] != result.rows[0]["config_digest"]


def test_the_config_digest_covers_everything_but_the_seed():
    base = _base()
    assert config_digest(replace(base, seed=7)) == config_digest(base)
    others = [replace(base, max_flight_s=2.0), replace(base, system="fft-kf"), replace(base, warmup_s=31.0),
              replace(base, stack=replace(base.stack, velocity_matching=False)),
              _base(scenario="lake-1")]  # fmt: skip
    assert len({config_digest(c) for c in [base, *others]}) == 6
    version, _, digest = code_version().partition("+")
    assert version == specfuse.__version__ and len(digest) == 12 and int(digest, 16) >= 0


def test_key_and_schema_agree():
    assert set(KEY) <= set(SCHEMA.names) and SCHEMA.field("seed").type == pa.int64()


def test_report_from_the_dataset_alone(flown, tmp_path, capsys):
    out, result = flown
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    assert cli.main(["report", str(copy)]) == 0
    text = (copy / "report.md").read_text()
    for heading in ("## Table I:", "## Table II:", "## Failure breakdown", "## Tables III and IV"):
        assert heading in text
    # Table I's cycle column is the mean and std over trials of each trial's median cycle.
    spec = [r for r in result.rows if r["system"] == "specfuse"]
    cycle = np.array([r["cycle_ms"]["median"] for r in spec])
    line = next(ln for ln in text.splitlines() if ln.startswith("| paper-sim | specfuse |"))
    assert f"{cycle.mean():.2f} ± {cycle.std(ddof=1):.2f}" in line and "| 3.2 | 4.8 | 98.8% | 82 |" in line
    assert "No lake scenario in this dataset" in text and "**Gap:**" in text and "Not used" not in text
    # The failure breakdown counts each trial's forensic class and sets SpecFuse's shares beside the paper's.
    breakdown = text[text.index("## Failure breakdown"):text.index("## Tables III and IV")]
    failed = [r for r in spec if not r["success"]]
    assert failed and all(f"{r['failure_class']} " in breakdown for r in failed)
    assert f"SpecFuse on paper-sim, shares of its {len(failed)} failures: wind-shear gusts > 15 m/s " in breakdown
    # A trial of other code in the same folder is left out of the tables, and the report says so.
    write_trial(copy, {**spec[0], "code_version": "0.0.9+0123456789ab"})
    assert cli.main(["report", str(copy)]) == 0
    assert (f"Not used: paper-sim / specfuse: used the 2 trials of config {spec[0]['config_digest']}, code "
            f"{code_version()}; left out 1 under 1 other config or code version(s).") in (copy / "report.md").read_text()
    for name in ("deviation_cdf.png", "landing_time.png", "success_vs_conditions.png"):
        png = copy / "figures" / name
        assert png.read_bytes()[:4] == b"\x89PNG" and f"figures/{name}" in text


def test_the_lake_tables_set_the_online_estimates_beside_the_truth(tmp_path):
    """Table III reads each lake trial's recorded wind and wave estimates and their truth (mean ± std over seeds)."""
    result = run_campaign([_base(scenario="lake-1", max_time=4.0)], [1, 2], out=tmp_path)  # 3 s for a peak
    assert cli.main(["report", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("| lake-1 | specfuse |") and "paper" not in ln
                and ln.count("|") == 12)  # fmt: skip
    cells = [c.strip() for c in line.strip("|").split("|")]
    for i, (side, key) in enumerate((s, k) for k in ("wind_mean_mps", "wind_max_mps", "wave_height_m")
                                    for s in ("environment_truth", "environment_estimate")):  # fmt: skip
        values = np.array([r[side][key] for r in result.rows if r[side][key] is not None])
        assert values.size, (side, key)
        assert cells[2 + i] == f"{values.mean():.2f} ± {values.std(ddof=1):.2f}"
    assert cells[8:] == ["7.2", "9.4", "1.5"]  # the paper's lake trial 1
    assert "not recorded" not in text
    assert "| lake-1 | specfuse | 2 |" in text  # Table IV: both trials


def test_report_of_a_folder_without_trials_is_one_line(capsys, tmp_path):
    (tmp_path / TRIALS_DIR).mkdir()
    (tmp_path / TRIALS_DIR / "part-x.parquet").write_bytes(b"junk")
    assert cli.main(["report", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"error: {tmp_path}: no trial results under {tmp_path / TRIALS_DIR} (1 torn file (not readable "
                   f"Parquet)): run `specfuse campaign --out {tmp_path}` first")  # fmt: skip


@pytest.mark.parametrize(
    "args, message",
    [
        (("--systems", "specfuse,magic"), f"--system 'magic' is not one of {', '.join(SYSTEMS)}"),
        (("--trials", "5", "--seeds", "1-3"), "--trials and --seeds both name the seeds: give one"),
        (("--scenario", "lake-1,lake-2", "--name", "x"), "--name applies to one --scenario, not to several"),
        (("--scenario", "lake-1,,lake-2"), "--scenario 'lake-1,,lake-2' has an empty name"),
        (("--dask", "tcp://127.0.0.1:1", "--workers", "2"), "--workers applies to the local processes, not with --dask (the cluster has its workers)"),
        (("--warmup", "-1"), "--warmup -1 s must be within [0, 3600] s"),
    ],
)
def test_campaign_options_refused_in_one_line(capsys, args, message):
    assert cli.main(["campaign", *args]) == 2
    assert capsys.readouterr().err.strip() == f"error: {message}"


def _campaign_process(out: Path, seeds: str = "1-4", *extra: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    cmd = [sys.executable, "-m", "specfuse.cli", "campaign", "--seeds", seeds, "--workers", "2", *TINY, "--out", str(out),
           "--json", *extra]  # fmt: skip
    # As a campaign started at a terminal: Ctrl-C at its default (a shell's background job would inherit it ignored).
    return subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip


def _wait_for_trials(out: Path, n: int, process: subprocess.Popen, timeout_s: float = 120.0) -> None:
    t0 = time.monotonic()
    while len(list((out / TRIALS_DIR).glob("part-*.parquet"))) < n if (out / TRIALS_DIR).exists() else True:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() - t0 < timeout_s, "no trial finished"
        time.sleep(0.05)


def _group_gone(pgid: int, timeout_s: float = 10.0) -> float:
    """Seconds until no process of the group is left (the campaign, its workers and helpers)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return time.monotonic() - t0
        time.sleep(0.05)
    left = subprocess.run(["ps", "-o", "pid,stat,cmd", "-g", str(pgid)], capture_output=True, text=True).stdout
    raise AssertionError(f"processes outlived the campaign:\n{left}")


@pytest.mark.slow
def test_kill_9_leaves_no_worker_and_the_same_command_resumes_to_the_full_table(tmp_path):
    out = tmp_path / "run"
    process = _campaign_process(out)
    _wait_for_trials(out, 1, process)
    process.kill()  # SIGKILL: no handler runs
    process.wait()
    _group_gone(process.pid)
    kept = len(list((out / TRIALS_DIR).glob("part-*.parquet")))
    assert 1 <= kept < 4
    resumed = _campaign_process(out)
    stdout, stderr = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, stderr
    report = json.loads(stdout)
    assert report["kept"] == kept and report["flown"] == 4 - kept
    whole = run_campaign([_base()], range(1, 5))  # the same trials, uninterrupted, in this process
    assert _table(report["trials"]) == _table(whole.rows)


def test_an_interrupt_while_a_trial_is_stored_comes_after_it_is_stored_and_counted(flown, tmp_path):
    """Ctrl-C between a trial's file and its count would report a trial kept that is not on disk, or one on disk not kept."""
    stored = []
    worker_handler = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in the CLI (pytest-xdist ignores it)
    try:
        with pytest.raises(KeyboardInterrupt):
            with _interrupts_held():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.05)  # the signal has arrived: without the hold it would interrupt here
                stored.append(write_trial(tmp_path, flown[1].rows[0]))
        assert len(stored) == 1 and stored[0].exists()
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGINT, worker_handler)


@pytest.mark.slow
def test_ctrl_c_stops_at_once_says_what_was_kept_and_how_to_resume(tmp_path):
    out = tmp_path / "run"
    process = _campaign_process(out, "1-20")
    _wait_for_trials(out, 1, process)
    process.send_signal(signal.SIGINT)
    t0 = time.monotonic()
    _, stderr = process.communicate(timeout=30)
    stopped_s = time.monotonic() - t0
    assert process.returncode == 130
    kept = len(list((out / TRIALS_DIR).glob("part-*.parquet")))
    assert stderr.strip().splitlines() == [
        f"interrupted: {kept} of 20 trials stored in {out} ({kept} flown now)",
        f"resume with: specfuse campaign --seeds 1-20 --workers 2 {' '.join(TINY)} --out {out} --json"]
    assert stopped_s < 10.0  # the trials in flight are dropped, not waited for (each takes seconds)
    _group_gone(process.pid)


@pytest.mark.slow
def test_a_dask_cluster_gives_the_process_pools_table():
    distributed = pytest.importorskip("distributed", reason="dask.distributed is in the test extra")
    bases = [_base("specfuse"), _base("fft-kf")]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        from specfuse.sim.runners import DaskRunner

        on_dask = run_campaign(bases, [1], DaskRunner(cluster.scheduler_address))
    assert {r["worker"].split(":")[1] for r in on_dask.rows} != {str(os.getpid())}  # flown on the cluster's workers
    on_pool = run_campaign(bases, [1], LocalPool(2))
    assert _table(on_dask.rows) == _table(on_pool.rows)


def test_fly_runs_in_a_fresh_process_with_the_same_result(flown):
    """A spawned worker (a fresh interpreter, as a local pool or a Dask worker has) flies the same trial bit for bit."""
    _, result = flown
    pool = LocalPool(1)
    ((_, record),) = list(pool.run(fly, [(_base("specfuse"), 2)]))
    assert record["worker"].split(":")[1] != str(os.getpid())
    assert _table([record]) == _table([r for r in result.rows if r["system"] == "specfuse" and r["seed"] == 2])


@pytest.mark.slow
def test_a_local_worker_killed_mid_trial_loses_only_that_trial():
    import multiprocessing

    jobs = [(_base(), seed) for seed in (1, 2, 3, 4)]
    results = {}
    for i, record in LocalPool(2).run(fly, jobs):
        if not results:  # the others are in flight: kill one worker under them
            os.kill(multiprocessing.active_children()[0].pid, signal.SIGKILL)
        results[i] = record
    assert sorted(results) == [0, 1, 2, 3]
    assert len({r["worker"] for r in results.values()}) >= 3  # the broken pool was replaced by fresh workers
    assert _table([results[i] for i in range(4)]) == _table(run_campaign([_base()], [1, 2, 3, 4]).rows)
