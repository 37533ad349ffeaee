"""The four landing systems side by side on the same seeds (the paper's Table I), run by hand.

Each system of ``specfuse.stack.systems.SYSTEMS`` flies the same paper-sim seeds; trials are
stored in the campaign dataset ``bench/baselines{tag}/`` (resumable, each trial under its whole key:
changed code flies again) and the comparison goes to ``bench/baselines{tag}.json`` and ``bench/BASELINES{tag}.md``:
e_p of the deck forecast each flies with, deviation mean and std, success with its 95 % interval,
landing time, cycle latency per module (mean and std over the trials' medians), the outcomes and failure classes,
the position controller's solve time per cycle (median, p99) and how much faster than real time
each closed loop ran.

    python bench/baselines.py --seeds 1-200 --workers 2
    python bench/baselines.py --seeds 1-10 --tag -10
    python bench/baselines.py --seeds 1-10 --tag -10 --report-only    # the table of the trials flown so far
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
from specfuse.scenario import load_scenario  # noqa: E402
from specfuse.sim.campaign import run_campaign, summarise  # noqa: E402
from specfuse.sim.dataset import read_trials  # noqa: E402
from specfuse.sim.runners import make_runner  # noqa: E402
from specfuse.sim.trial import TrialConfig  # noqa: E402
from specfuse.stack.onboard import MODULES  # noqa: E402
from specfuse.stack.systems import SYSTEMS  # noqa: E402

HERE = Path(__file__).parent
PAPER = {  # Table I of the paper: e_p cm, deviation cm, success %, latency ms
    "specfuse": (3.2, 4.8, 98.8, 82.0), "fft-kf": (5.7, 9.3, 89.1, 105.0),
    "mpc-vio": (6.4, 11.8, 83.0, 118.0), "nmpc": (8.9, 14.1, 77.8, 142.0),
}  # fmt: skip


def _stats(values: list[float]) -> dict | None:
    return {"mean": round(float(np.mean(values)), 4), "std": round(float(np.std(values)), 4)} if values else None


def compare(system: str, rows: list[dict]) -> dict:
    """One system's column: the campaign summary plus the spreads and timings the table needs."""
    landed = [r["landing_deviation_cm"] for r in rows if r["landing_deviation_cm"] is not None]
    modules = {m: _stats([r["module_ms"][m]["median"] for r in rows if m in r["module_ms"]]) for m in MODULES[:-1]}
    mpc = [r["module_ms"]["mpc"] for r in rows if "mpc" in r["module_ms"]]
    speed = [r["flight_s"] / r["flight_wall_s"] for r in rows if r["flight_wall_s"] > 0]
    return {
        **summarise(rows),
        "system": system,
        "deviation_cm": _stats(landed),
        "prediction_error_cm": _stats([r["prediction_error_cm"] for r in rows if r["prediction_error_cm"] is not None]),
        "cycle_ms": _stats([r["cycle_ms"]["median"] for r in rows]),
        "module_ms": modules,
        "controller_solve_ms": {"median": round(float(np.median([m["median"] for m in mpc])), 3),
                                "p99": round(float(np.median([m["p99"] for m in mpc])), 3)} if mpc else None,
        "faster_than_real_time": round(float(np.median(speed)), 2) if speed else None,
        "failure_classes": _count(r["failure_class"] for r in rows if r["failure_class"]),
    }  # fmt: skip


def _count(names) -> dict[str, int]:
    """How many of each name, most first (ties by name)."""
    counts: dict[str, int] = {}
    for name in names:
        counts[name] = counts.get(name, 0) + 1
    return dict(sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])))


def _fmt(v, unit: str = "") -> str:
    return "-" if v is None else f"{v:.3g}{unit}"


def table(columns: list[dict], seeds: str) -> str:
    """The markdown of the comparison (one column per system, the paper's figure beside each)."""
    head = "| figure | " + " | ".join(c["system"] for c in columns) + " |"
    lines = [f"# The landing systems on paper-sim, seeds {seeds} (`python bench/baselines.py`)", "",
             "Every system flies the same world, seed and success envelope (5 cm, 10 deg, 1 m/s); "
             "paper figures (its Table I) in brackets.", "", head, "|---" * (len(columns) + 1) + "|"]  # fmt: skip

    def row(name: str, cell) -> None:
        lines.append(f"| {name} | " + " | ".join(cell(c) for c in columns) + " |")

    paper = lambda c, i: PAPER.get(c["system"], (None,) * 4)[i]  # noqa: E731
    row("e_p at 1 s of the forecast flown, cm", lambda c: f"{_fmt((c['prediction_error_cm'] or {}).get('mean'))} "
                                                          f"[{_fmt(paper(c, 0))}]")  # fmt: skip
    row("landing deviation mean / std, cm", lambda c: f"{_fmt((c['deviation_cm'] or {}).get('mean'))} / "
                                                      f"{_fmt((c['deviation_cm'] or {}).get('std'))} [{_fmt(paper(c, 1))}]")  # fmt: skip
    row("success (95 % interval)", lambda c: f"{c['success_rate']:.1%} ({c['success_rate_ci95'][0]:.1%}-"
                                             f"{c['success_rate_ci95'][1]:.1%}) [{_fmt(paper(c, 2))} %]")  # fmt: skip
    row("landing time of the landed, s (mean)", lambda c: _fmt(c["mean_landing_time_s"]))
    row("cycle, ms: mean / std of the trials' medians", lambda c: f"{_fmt(c['cycle_ms']['mean'])} / "
                                                                  f"{_fmt(c['cycle_ms']['std'])} [{_fmt(paper(c, 3))} latency]")  # fmt: skip
    for m in MODULES[:-1]:
        row(f"  {m}, ms", lambda c, m=m: "-" if not c["module_ms"][m] else
            f"{_fmt(c['module_ms'][m]['mean'])} / {_fmt(c['module_ms'][m]['std'])}")  # fmt: skip
    row("position controller solve per cycle, ms: median / p99", lambda c: "-" if not c["controller_solve_ms"] else
        f"{_fmt(c['controller_solve_ms']['median'])} / {_fmt(c['controller_solve_ms']['p99'])}")  # fmt: skip
    row("closed loop, times faster than real time", lambda c: _fmt(c["faster_than_real_time"]))
    row("trials flown", lambda c: str(c["trials"]))
    row("outcomes", lambda c: ", ".join(f"{k} {v}" for k, v in sorted(c["outcomes"].items())))
    row("failure classes (`docs/failure-classes.md`)",
        lambda c: ", ".join(f"{k} {v}" for k, v in c.get("failure_classes", {}).items()) or "-")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-200")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--tag", default="")
    ap.add_argument("--systems", default=",".join(SYSTEMS))
    ap.add_argument("--report-only", action="store_true", help="Tabulate the trials already in the results files.")
    args = ap.parse_args()
    seeds = seed_list(args.seeds)
    columns = []
    out_dir = HERE / f"baselines{args.tag}"
    stored = read_trials(out_dir).rows if args.report_only else []
    for system in args.systems.split(","):
        if args.report_only:
            rows = [r for r in stored if r["system"] == system and r["seed"] in seeds]
        else:
            base = TrialConfig(scenario=load_scenario("paper-sim"), seed=seeds[0], system=system)
            rows = run_campaign([base], seeds, make_runner(args.workers, None, len(seeds)), out=out_dir).rows
        if rows:
            columns.append(compare(system, rows))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=HERE).stdout.strip()
    out = {"seeds": args.seeds, "commit": commit, "machine": platform.processor() or platform.machine(),
           "cpus": os.cpu_count(), "systems": columns}  # fmt: skip
    (HERE / f"baselines{args.tag}.json").write_text(json.dumps(out, indent=2) + "\n")
    (HERE / f"BASELINES{args.tag}.md").write_text(table(columns, args.seeds) + f"\nMeasured on commit {commit}.\n")
    print(table(columns, args.seeds))


if __name__ == "__main__":
    from entry import run

    run(main)
