"""The paper's lake trials (its Tables III and IV) flown over many seeds each, wakes included, run by hand.

Each of ``lake-1`` .. ``lake-8`` (the paper's eight trials: their wind, gust and sea, with the
wave-generating boat's loop around the USV) flies the given seeds; trials are stored in the
campaign dataset ``bench/lakes/`` (resumable, each trial under its whole key) and the tables go to
``bench/LAKES.md`` (the report's Tables III and IV, read from the dataset) and ``bench/lakes.json``
(per scenario: the campaign summary and the environment estimates' error against the truth).

    python bench/lakes.py --seeds 1-25 --workers 2
    python bench/lakes.py --seeds 1-25 --report-only    # the tables of the trials flown so far
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from specfuse.cli_checks import seed_list  # noqa: E402
from specfuse.evaluation.report import build_report  # noqa: E402
from specfuse.scenario import load_scenario  # noqa: E402
from specfuse.sim.campaign import run_campaign, summarise  # noqa: E402
from specfuse.sim.dataset import read_trials  # noqa: E402
from specfuse.sim.runners import make_runner  # noqa: E402
from specfuse.sim.trial import TrialConfig  # noqa: E402

HERE = Path(__file__).parent
LAKES = [f"lake-{i}" for i in range(1, 9)]
ENVIRONMENT = ("wind_mean_mps", "wind_max_mps", "wave_height_m")


def _estimate_error(rows: list[dict]) -> dict:
    """Per environment figure: the mean and std over trials of estimate minus truth, and how many had both."""
    out = {}
    for key in ENVIRONMENT:
        d = np.array([r["environment_estimate"][key] - r["environment_truth"][key] for r in rows
                      if r["environment_estimate"] and r["environment_truth"]
                      and r["environment_estimate"][key] is not None and r["environment_truth"][key] is not None])  # fmt: skip
        out[key] = {"mean": round(float(d.mean()), 3), "std": round(float(d.std()), 3), "trials": int(d.size)} if d.size else None
    return out


def _lake_section(report: str) -> str:
    """Tables III and IV of the report's text."""
    return report[report.index("## Table III") : report.index("## Figures")].rstrip() + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-25")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--system", default="specfuse")
    ap.add_argument("--report-only", action="store_true", help="Tabulate the trials already in the dataset.")
    args = ap.parse_args()
    seeds = seed_list(args.seeds)
    out_dir = HERE / "lakes"
    if not args.report_only:
        bases = [TrialConfig(scenario=load_scenario(name), seed=seeds[0], system=args.system) for name in LAKES]
        run_campaign(bases, seeds, make_runner(args.workers, None, len(seeds) * len(bases)), out=out_dir)
    scan = read_trials(out_dir)
    rows = [r for r in scan.rows if r["system"] == args.system and r["seed"] in seeds and r["scenario"] in LAKES]
    report = build_report(out_dir, scan, []).markdown
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=HERE).stdout.strip()
    per = {name: {**summarise(r := [x for x in rows if x["scenario"] == name]), "estimate_minus_truth": _estimate_error(r)}
           for name in LAKES if any(x["scenario"] == name for x in rows)}  # fmt: skip
    out = {"seeds": args.seeds, "system": args.system, "commit": commit,
           "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(), "scenarios": per}  # fmt: skip
    (HERE / "lakes.json").write_text(json.dumps(out, indent=2) + "\n")
    head = [f"# The paper's lake trials, seeds {args.seeds} each (`python bench/lakes.py`)", "",
            f"{args.system} on `lake-1` .. `lake-8` (the paper's wind, gusts and sea, and the wave-generating boat's "
            "loop around the USV: docs/scenarios.md); one seed is one trial. Success is the simulator's envelope "
            "(5 cm, 10 deg, 1 m/s).", ""]  # fmt: skip
    (HERE / "LAKES.md").write_text("\n".join(head) + "\n" + _lake_section(report) + f"\nMeasured on commit {commit}.\n")


if __name__ == "__main__":
    main()
