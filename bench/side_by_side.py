"""Time the 30 s trial of this tree against another git revision, taking turns, on one core (by hand).

    python bench/side_by_side.py --against 227248f [--runs 4] [--seed 4]

The host's speed drifts by up to a factor of two within an hour, so a speed-up shows only when
both versions run side by side: each run is a fresh process pinned to one core, this working
tree and the other revision (cloned into a temporary directory, which leaves this repository as it was) in turn.
Prints every run (the 300 s of deck history, the flight, the whole trial, in s) and the medians.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TRIAL = """
import json, os, sys
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
from specfuse.scenario import load_scenario
from specfuse.sim.trial import TrialConfig, run_trial
r = run_trial(TrialConfig(load_scenario("paper-sim"), int(sys.argv[1]), max_flight_s=float(sys.argv[2])))
print(json.dumps({"history": r.warmup_wall_s, "flight": r.wall_s - r.warmup_wall_s, "whole": r.wall_s}))
"""


def _fail(message: str) -> None:
    """One line on stderr and exit status 2, as the CLI does for bad input."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def _time_once(src: Path, seed: int, flight_s: float) -> dict[str, float]:
    """One trial in a fresh single-threaded process that imports specfuse from ``src``."""
    env = dict(os.environ, PYTHONPATH=str(src), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "-c", TRIAL, str(seed), str(flight_s)], env=env, cwd=tempfile.gettempdir(),
                         capture_output=True, text=True, check=False)  # fmt: skip
    if out.returncode != 0:
        _fail(f"the trial failed under {src}: {(out.stderr.strip().splitlines() or ['no output'])[-1]}")
    try:
        return json.loads(out.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        _fail(f"the trial under {src} printed no timing line")


def _git(*args: str) -> subprocess.CompletedProcess:
    """``git args`` in this repository, its output captured; a missing git is bad input."""
    try:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, check=False)
    except FileNotFoundError:
        _fail("git is not installed: the comparison checks the other revision out with git")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit 2 (argparse's own adds the usage)
        _fail(message)


def main() -> None:
    parser = _Parser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", required=True, help="git revision to compare with (e.g. a commit or tag)")
    parser.add_argument("--runs", type=int, default=4, help="runs of each version (default 4)")
    parser.add_argument("--seed", type=int, default=4, help="paper-sim seed (default 4: still airborne after 30 s)")
    parser.add_argument("--flight-s", type=float, default=30.0, help="seconds of flight (default 30)")
    args = parser.parse_args()
    if args.runs < 1 or not (math.isfinite(args.flight_s) and args.flight_s > 0.0):
        _fail("--runs must be >= 1 and --flight-s > 0")
    rev = _git("rev-parse", "--verify", "--quiet", f"{args.against}^{{commit}}")
    if rev.returncode != 0:
        _fail(f"--against {args.against!r} is not a commit of this repository")
    with tempfile.TemporaryDirectory(prefix="specfuse-side-by-side-") as tmp:
        other = Path(tmp) / "other"
        cloned = _git("clone", "--quiet", "--shared", "--no-checkout", str(ROOT), str(other))
        checked = _git("-C", str(other), "checkout", "--quiet", "--detach", rev.stdout.strip()) if cloned.returncode == 0 else cloned
        if checked.returncode != 0:
            _fail(f"checking out {args.against!r} failed: {(checked.stderr.strip().splitlines() or ['no output'])[-1]}")
        trees = {"this tree": ROOT / "src", args.against: other / "src"}
        runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
        for i in range(args.runs):
            for name, src in trees.items():
                runs[name].append(_time_once(src, args.seed, args.flight_s))
                r = runs[name][-1]
                print(f"run {i + 1} {name:>12}: history {r['history']:6.2f}  flight {r['flight']:6.2f}  "
                      f"whole {r['whole']:6.2f} s")  # fmt: skip
    print(f"medians over {args.runs} runs (seed {args.seed}, {args.flight_s:g} s of flight, one core):")
    for name, rows in runs.items():
        med = {k: statistics.median(r[k] for r in rows) for k in ("history", "flight", "whole")}
        print(f"  {name:>12}: history {med['history']:6.2f}  flight {med['flight']:6.2f}  whole {med['whole']:6.2f} s")


if __name__ == "__main__":
    main()
