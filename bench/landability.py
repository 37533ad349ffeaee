"""How often each world lets the X40 touch down inside the envelope at all: the ceiling on any landing system's success.

Run by hand; writes ``bench/landability.json`` and ``bench/LANDABILITY.md``. For each scenario and seed,
the trial's own world (the same realisation a trial of that seed flies) is judged by
:mod:`specfuse.evaluation.landability` over the flight, ``--after`` seconds on (the approach and the
settling no stack skips) to ``--flight`` seconds, under three drift budgets: none (the force balance
itself), the default 2 cm and a generous 5 cm over the last 0.2 s. A seed whose flight holds no landable
window cannot be landed by any stack on this vehicle; the share of seeds that hold one bounds the
success rate. ``--headings`` judges the ``--sweep`` scenario again with the vessel on other courses
(the operating chart a flight-test engineer draws: which course makes the deck landable in this wind).

    python bench/landability.py [--seeds 1-50] [--scenarios paper-sim,sea-state-5,...] [--sweep sea-state-5]
                                [--headings 30,60,...]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import math  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from entry import run, write  # noqa: E402
from specfuse.cli_checks import seed_list  # noqa: E402
from specfuse.evaluation.landability import LandabilityConfig, landability, pad_in_wind  # noqa: E402
from specfuse.scenario import Scenario, load_scenario, parse_scenario  # noqa: E402
from specfuse.sim.trial import WORLD_FLIGHT_S, TrialOptions  # noqa: E402
from specfuse.world.build import build_world  # noqa: E402

HERE = Path(__file__).parent
BUDGETS_M = {"balance": 0.0, "2 cm": 0.02, "5 cm": 0.05}
GRID_S = 0.02


def _course(scenario: Scenario, heading_deg: float) -> Scenario:
    """``scenario`` with the vessel on another course (the sea and the wind unchanged)."""
    raw = scenario.model_dump(mode="json")
    raw["vessel"]["heading_deg"] = heading_deg
    raw["description"] = f"{scenario.name} with the vessel heading {heading_deg:g} deg"
    return parse_scenario(raw, name=f"{scenario.name}-h{heading_deg:03.0f}")


def judge(scenario: Scenario, seeds: list[int], after_s: float, flight_s: float) -> dict:
    """Per drift budget: the landable share, the seeds with a window in the flight, how many, how long, the first."""
    warmup = TrialOptions().warmup_s
    t = warmup + np.arange(0.0, flight_s + GRID_S / 2, GRID_S)
    worlds = [pad_in_wind(build_world(scenario, seed, warmup + WORLD_FLIGHT_S), t) for seed in seeds]
    out: dict = {"scenario": scenario.name, "description": scenario.description, "seeds": len(seeds), "budgets": {}}
    for name, budget in BUDGETS_M.items():
        judged = [landability(deck, wind, settings=LandabilityConfig(drift_budget_m=budget)) for deck, wind in worlds]
        firsts = [j.first_window_s(warmup + after_s) - warmup for j in judged]
        found = [f for f in firsts if not math.isnan(f)]
        later = [j.windows[j.windows[:, 0] >= warmup + after_s] for j in judged]
        lengths = np.concatenate([w[:, 1] for w in later])
        out["budgets"][name] = {
            "drift_budget_m": budget,
            "landable_fraction": round(float(np.mean([j.fraction for j in judged])), 4),
            "seeds_with_a_window": len(found),
            "first_window_s_median": round(float(np.median(found)), 2) if found else None,
            "windows_per_flight_median": float(np.median([len(w) for w in later])),
            "window_s_median": round(float(np.median(lengths)), 3) if lengths.size else None,
        }
    out["lean_deg_median"] = round(math.degrees(float(np.median([np.median(j.lean_rad) for j in judged]))), 2)
    return out


def markdown(results: dict) -> str:
    """The table: one row per scenario and drift budget."""
    lines = [f"# Landable moments of each world (`{results['command']}`)", "",
             f"The X40 in the trial's own world of each seed, judged from {results['after_s']:g} s to "
             f"{results['flight_s']:g} s of flight by `specfuse.evaluation.landability`: the thrust axis inside the "
             "envelope's 10 deg cone about the deck normal, the force it leaves unbalanced for the last 0.2 s "
             "drifting the UAV at most the budget (none: the force balance itself). A seed without a window "
             "cannot be landed by any stack on this vehicle; windows are runs of at least 0.1 s.", "",
             "| scenario | lean, deg (median) | drift budget | landable share | seeds with a window | windows per flight "
             "(median) | window length, s (median) | first window, s (median) |", "|---" * 8 + "|"]  # fmt: skip
    for row in results["scenarios"]:
        for b, x in row["budgets"].items():
            cells = [f"{x['landable_fraction']:.3f}", f"{x['seeds_with_a_window']} of {row['seeds']}",
                     f"{x['windows_per_flight_median']:g}", _cell(x["window_s_median"]), _cell(x["first_window_s_median"])]
            lines.append(f"| {row['scenario']} | {row['lean_deg_median']:g} | {b} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _cell(value: float | None) -> str:
    return "-" if value is None else f"{value:g}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-50")
    ap.add_argument("--scenarios", default="paper-sim,sea-state-5,sea-state-5-following")
    ap.add_argument("--sweep", default="sea-state-5", help="The scenario judged again on other courses.")
    ap.add_argument("--headings", default="30,60,90,120,180,210,240,270,300,330",
                    help="Vessel courses, deg, to judge the --sweep scenario on ('' for none).")
    ap.add_argument("--after", type=float, default=10.0, help="Seconds of flight before a window counts.")
    ap.add_argument("--flight", type=float, default=180.0, help="Seconds of flight judged.")
    ap.add_argument("--out", default=str(HERE))
    args = ap.parse_args()
    seeds = seed_list(args.seeds)
    scenarios = [load_scenario(name) for name in args.scenarios.split(",")]
    headings = [float(h) for h in args.headings.split(",") if h.strip()]
    swept = load_scenario(args.sweep)
    scenarios += [_course(swept, h) for h in headings if h != swept.vessel.heading_deg]
    command = "python bench/landability.py " + " ".join(f"--{k} {v!r}" if k == "headings" else f"--{k} {v}"
                                                        for k, v in vars(args).items() if k != "out")  # fmt: skip
    results = {"command": command, "after_s": args.after, "flight_s": args.flight, "scenarios": []}
    for scenario in scenarios:
        results["scenarios"].append(judge(scenario, seeds, args.after, args.flight))
        row = results["scenarios"][-1]
        print(row["scenario"], row["lean_deg_median"], {b: v["seeds_with_a_window"] for b, v in row["budgets"].items()},
              flush=True)
    write(args.out, "landability", results, markdown(results))


if __name__ == "__main__":
    run(main)
