"""The tag tracker's rate noise against the forecast the fail-safe judges, on tuning seeds (never the evaluation's).

Run by hand; writes ``bench/tracker-tuning.json`` and ``bench/TRACKER-TUNING.md``. Each ``rate_noise`` flies the
same tuning seeds of each scenario (up to ``--max-time`` s of flight); per phase, the median over the cycles of
the forecast check's realised errors at the touchdown's horizon (what the supervisor weighs against its 4 cm
limits, the tag fixes' modelled noise taken out), and how each trial ended.

    python bench/tracker_tuning.py [--seeds 301-302] [--scenarios paper-sim,sea-state-5-following] [--values 0.6,...]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
from concurrent.futures import ProcessPoolExecutor  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from entry import run, write  # noqa: E402
from specfuse.cli_checks import seed_list  # noqa: E402
from specfuse.estimate.pad_tracker import TrackerConfig  # noqa: E402
from specfuse.scenario import load_scenario  # noqa: E402
from specfuse.sim.trial import TrialConfig, run_trial  # noqa: E402
from specfuse.stack.config import StackConfig  # noqa: E402

HERE = Path(__file__).parent
PHASES = ("track", "descend", "touchdown")


def fly(job: tuple[str, int, float, float]) -> dict:
    """One trial with this rate noise: its outcome and the median realised errors per phase (cm)."""
    scenario, seed, rate_noise, max_time = job
    stack = StackConfig(tracker=TrackerConfig(rate_noise=rate_noise))
    result = run_trial(TrialConfig(scenario=load_scenario(scenario), seed=seed, stack=stack, max_flight_s=max_time))
    log = result.log
    phase = np.array(log.phase)
    row = {"scenario": scenario, "seed": seed, "rate_noise": rate_noise, **{
        k: result.to_dict()[k] for k in ("outcome", "landing_time_s", "landing_deviation_cm")}}  # fmt: skip
    for name in PHASES:
        errors = log.forecast_errors[(phase == name) & np.isfinite(log.forecast_errors[:, 0])]
        row[name] = None if len(errors) < 10 else [round(float(np.median(errors[:, i])) * 100, 2) for i in (0, 1)]
    return row


def markdown(results: dict) -> str:
    lines = [f"# The tag tracker's rate noise (`{results['command']}`)", "",
             "Median realised forecast errors at the touchdown's horizon, horizontal / vertical cm, per phase "
             "(what the fail-safe weighs against its 4 cm limits), and the trial's end.", "",
             "| scenario | seed | rate_noise | track | descend | touchdown | outcome | landing time, s |",
             "|---" * 8 + "|"]  # fmt: skip
    for r in results["trials"]:
        cells = ["-" if r[p] is None else f"{r[p][0]:g} / {r[p][1]:g}" for p in PHASES]
        time_s = "-" if r["landing_time_s"] is None else f"{r['landing_time_s']:g}"
        lines.append(f"| {r['scenario']} | {r['seed']} | {r['rate_noise']:g} | " + " | ".join(cells)
                     + f" | {r['outcome']} | {time_s} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="301-302")
    ap.add_argument("--scenarios", default="paper-sim,sea-state-5-following")
    ap.add_argument("--values", default="0.6,0.3,0.15,0.07,0.03")
    ap.add_argument("--max-time", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=str(HERE))
    args = ap.parse_args()
    seeds = seed_list(args.seeds)
    values = [float(v) for v in args.values.split(",")]
    jobs = [(s, seed, v, args.max_time) for s in args.scenarios.split(",") for seed in seeds for v in values]
    command = "python bench/tracker_tuning.py " + " ".join(
        f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items() if k not in ("out", "workers"))  # fmt: skip
    with ProcessPoolExecutor(max(1, args.workers)) as pool:
        trials = list(pool.map(fly, jobs))
    results = {"command": command, "trials": trials}
    write(args.out, "tracker-tuning", results, markdown(results))


if __name__ == "__main__":
    run(main)
