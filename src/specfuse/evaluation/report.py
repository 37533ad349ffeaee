"""The paper's evaluation read from a campaign's dataset alone: Tables I-IV, the failure breakdown, figures.

:func:`write_report` reads ``DIR/trials`` (:mod:`specfuse.sim.dataset`), writes ``DIR/report.md``
and its PNG figures in ``DIR/figures``, and nothing else. Each table sets our measurement beside
the paper's published figure (:data:`PAPER`); where the trials do not record what a column needs
(forecast errors at other horizons, the causes of failures stored before failure forensics) the column says so and names what is missing, rather than showing a number from
elsewhere. When one scenario and system was flown under several configs or code versions, the
report uses the one with the most trials and says which it left out.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from specfuse.core.errors import InputError
from specfuse.sim.campaign import success_interval
from specfuse.sim.dataset import TRIALS_DIR, TrialScan, read_trials

__all__ = ["PAPER", "PAPER_LAKE", "Report", "build_report", "write_report"]

PAPER = {
    "specfuse": {"e_p_cm": 3.2, "deviation_cm": 4.8, "success": 0.988, "latency_ms": 82.0},
    "fft-kf": {"e_p_cm": 5.7, "deviation_cm": 9.3, "success": 0.891, "latency_ms": 105.0},
    "mpc-vio": {"e_p_cm": 6.4, "deviation_cm": 11.8, "success": 0.830, "latency_ms": 118.0},
    "nmpc": {"e_p_cm": 8.9, "deviation_cm": 14.1, "success": 0.778, "latency_ms": 142.0},
}
"""The paper's Table I (2,000 simulated trials each, Jetson Orin NX latency)."""
PAPER_JETSON = {"total_ms": 82.0, "planning_ms": 41.7, "peak_ram_mb": 268.0}
"""The paper's onboard figures on the Jetson Orin NX (the per-module split it gives for planning only)."""
PAPER_FAILURES = {"wind-shear gusts > 15 m/s": 0.63, "deck resonance > 3 Hz": 0.28}
"""The paper's failure modes, as shares of SpecFuse's failures."""
PAPER_LAKE = {
    f"lake-{i + 1}": {"mean_wind_mps": w, "max_wind_mps": m, "wave_height_m": h, "outcome": o}
    for i, (w, m, h, o) in enumerate([(7.2, 9.4, 1.5, "landed"), (8.1, 10.2, 1.7, "landed"), (6.8, 8.9, 1.4, "landed"),
                                      (9.3, 11.8, 1.9, "landed"), (7.5, 9.2, 1.6, "landed"), (10.5, 12.7, 2.0, "landed"),
                                      (8.7, 10.9, 1.8, "landed"), (13.2, 15.6, 2.3, "hover (deck over 35 deg)")])
}  # fmt: skip
"""The paper's eight lake trials: mean and peak wind, wave height and how each ended."""
_LAKE = re.compile(r"lake-\d+$")
SYSTEM_ORDER = ("specfuse", "fft-kf", "mpc-vio", "nmpc")


@dataclass(frozen=True)
class Group:
    """One scenario and system's trials under one config digest and code version."""

    scenario: str
    system: str
    rows: list[dict]


@dataclass(frozen=True)
class Report:
    """The report's text (Markdown) and the figures it refers to, to be written by :func:`write_report`."""

    markdown: str
    groups: list[Group]


def _pick_groups(rows: list[dict]) -> tuple[list[Group], list[str]]:
    """Rows by (scenario, system), each under its most-flown (config digest, code version); notes on the rest."""
    by: dict[tuple[str, str], dict[tuple[str, str], list[dict]]] = {}
    for r in rows:
        by.setdefault((r["scenario"], r["system"]), {}).setdefault((r["config_digest"], r["code_version"]), []).append(r)
    groups, notes = [], []
    rank = {s: i for i, s in enumerate(SYSTEM_ORDER)}
    for (scenario, system), variants in sorted(by.items(), key=lambda kv: (kv[0][0], rank.get(kv[0][1], 99), kv[0][1])):
        (digest, version), chosen = max(variants.items(), key=lambda kv: len(kv[1]))
        left = sum(len(v) for k, v in variants.items() if k != (digest, version))
        if left:
            notes.append(f"{scenario} / {system}: used the {len(chosen)} trials of config {digest}, code {version}; "
                         f"left out {left} under {len(variants) - 1} other config or code version(s)")  # fmt: skip
        groups.append(Group(scenario, system, sorted(chosen, key=lambda r: r["seed"])))
    return groups, notes


def _values(rows: list[dict], key: str) -> np.ndarray:
    return np.array([r[key] for r in rows if r[key] is not None], float)


def _mean_std(values: np.ndarray, digits: int = 2) -> str:
    if values.size == 0:
        return "-"
    if values.size == 1:
        return f"{values[0]:.{digits}f}"
    return f"{values.mean():.{digits}f} ± {values.std(ddof=1):.{digits}f}"


def _environment(rows: list[dict], side: str, key: str) -> str:
    """``key`` of each trial's ``environment_truth`` or ``environment_estimate``, as mean ± std ("-" where none)."""
    return _mean_std(np.array([r[side][key] for r in rows if r[side] and r[side][key] is not None], float))


def _rate(rows: list[dict]) -> str:
    wins = sum(bool(r["success"]) for r in rows)
    low, high = success_interval(wins, len(rows))
    return f"{wins / len(rows):.1%} ({low:.1%}-{high:.1%})"


def _table(header: list[str], body: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header), *("| " + " | ".join(r) + " |" for r in body)]


def _table_one(groups: list[Group]) -> list[str]:
    body = []
    for g in groups:
        paper = PAPER.get(g.system) if g.scenario == "paper-sim" else None
        cycle = np.array([r["cycle_ms"]["median"] for r in g.rows], float)
        ours = [g.scenario, g.system, str(len(g.rows)), _mean_std(_values(g.rows, "prediction_error_cm")),
                _mean_std(_values(g.rows, "landing_deviation_cm")), _rate(g.rows), _mean_std(cycle)]  # fmt: skip
        theirs = ([f"{paper['e_p_cm']:g}", f"{paper['deviation_cm']:g}", f"{paper['success']:.1%}", f"{paper['latency_ms']:g}"]
                  if paper else ["-"] * 4)  # fmt: skip
        body.append(ours + theirs)
    header = ["scenario", "system", "trials", "e_p cm", "deviation cm", "success (95 % interval)", "cycle ms",
              "paper e_p cm", "paper deviation cm", "paper success", "paper latency ms"]  # fmt: skip
    return [
        "## Table I: landing performance per system",
        "",
        "Mean ± standard deviation over trials. e_p: mean distance of the 1 s pad forecasts from the truth during the "
        "flight; deviation: over the trials that touched down; cycle: each trial's median onboard cycle, on the host "
        "below (the paper's latency is on a Jetson Orin NX). The paper's row stands beside paper-sim only; the lake "
        "scenarios are in Tables III and IV.",
        "",
        *_table(header, body),
    ]


def _module(row: dict, *names: str) -> float | None:
    parts = [row["module_ms"][n]["median"] for n in names if n in row["module_ms"]]
    return float(sum(parts)) if parts else None


def _table_two(groups: list[Group]) -> list[str]:
    hosts = sorted({r["cpu"] for g in groups for r in g.rows})
    body = []
    for g in groups:
        cols = []
        for names in (("predict",), ("plan",), ("svr", "mpc", "control")):
            values = np.array([v for r in g.rows if (v := _module(r, *names)) is not None], float)
            cols.append(_mean_std(values))
        cycle = np.array([r["cycle_ms"]["median"] for r in g.rows], float)
        full = np.array([r["module_ms"]["plan_full"]["median"] for r in g.rows if "plan_full" in r["module_ms"]], float)
        rss = _values(g.rows, "peak_rss_mb")
        body.append([g.scenario, g.system, *cols, _mean_std(full), _mean_std(cycle), f"{rss.max():.0f}" if rss.size else "-"])
    body.append(["paper (Jetson Orin NX)", "specfuse", "not published", "not published", "not published",
                 f"{PAPER_JETSON['planning_ms']:g}", f"{PAPER_JETSON['total_ms']:g}", f"{PAPER_JETSON['peak_ram_mb']:g}"])  # fmt: skip
    header = ["scenario", "system", "prediction ms", "planning ms (per cycle)", "velocity control ms (SVR + MPC + attitude)",
              "full plan ms", "total cycle ms", "peak memory MB"]  # fmt: skip
    return [
        "## Table II: onboard latency per module and peak memory",
        "",
        f"Host: {'; '.join(hosts)}. Each trial's median per module, then mean ± standard deviation over trials; the "
        "trials ran as fast as they could, several at a time (`specfuse bench` paces one to the wall clock). Peak "
        "memory is the largest peak RSS of a worker process, which holds the simulator as well as the stack.",
        "",
        *_table(header, body),
    ]


PAPER_CLASSES = {"wind-shear gusts > 15 m/s": "wind_shear", "deck resonance > 3 Hz": "deck_resonance"}
"""Which forensics class (:mod:`specfuse.sim.forensics`) each of the paper's failure modes is."""


def _failures(groups: list[Group]) -> list[str]:
    lines = ["## Failure breakdown", "",
             "Each failed trial's class from its own log (`specfuse.sim.forensics`, docs/failure-classes.md: the first "
             "of an ordered list of rules that holds, causes before the symptoms they produce); `envelope: ...` names "
             "the success limits a touchdown broke.", ""]  # fmt: skip
    body, share_rows, unexplained = [], [], 0
    for g in groups:
        failed = [r for r in g.rows if not r["success"]]
        unexplained += sum(r["failure_evidence"] is None for r in failed)
        counts: dict[str, int] = {}
        for r in failed:
            counts[r["failure_class"]] = counts.get(r["failure_class"], 0) + 1
        text = ", ".join(f"{c} {n} ({n / len(failed):.0%})" for c, n in sorted(counts.items(), key=lambda kv: -kv[1]))
        body.append([g.scenario, g.system, f"{len(failed)} of {len(g.rows)}", text or "-"])
        if g.system == "specfuse" and g.scenario == "paper-sim":
            share_rows = failed
    lines += _table(["scenario", "system", "failures", "classes (share of the failures)"], body)
    if unexplained:
        lines += ["", f"{unexplained} failure{'s' if unexplained != 1 else ''} stored before failure forensics carry the "
                  "class of their outcome alone, without evidence (fly them again to class them from their logs)."]  # fmt: skip
    paper = ", ".join(f"{k} {v:.0%}" for k, v in PAPER_FAILURES.items())
    if share_rows:
        ours = ", ".join(f"{k} {sum(r['failure_class'] == c for r in share_rows) / len(share_rows):.0%}"
                         for k, c in PAPER_CLASSES.items())  # fmt: skip
        lines += ["", f"SpecFuse on paper-sim, shares of its {len(share_rows)} failures: {ours}; the paper's: {paper}."]
    else:
        lines += ["", f"The paper's shares of SpecFuse's failures ({paper}) stand beside SpecFuse's own on paper-sim, "
                  "which has no failure in this dataset."]  # fmt: skip
    return lines


def _lake_tables(groups: list[Group]) -> list[str]:
    lake = [g for g in groups if _LAKE.match(g.scenario)]
    if not lake:
        return ["## Tables III and IV: the lake trials", "",
                "No lake scenario in this dataset: run `specfuse campaign --scenario lake-1,...,lake-8` into it."]
    cond, outcome = [], []
    for g in sorted(lake, key=lambda g: int(g.scenario.split("-")[1])):  # stable: systems stay in their order
        paper = PAPER_LAKE.get(g.scenario, {})
        env = [_environment(g.rows, side, key) for key in ("wind_mean_mps", "wind_max_mps", "wave_height_m")
               for side in ("environment_truth", "environment_estimate")]  # fmt: skip
        cond.append([g.scenario, g.system, *env, str(paper.get("mean_wind_mps", "-")), str(paper.get("max_wind_mps", "-")),
                     str(paper.get("wave_height_m", "-"))])  # fmt: skip
        times = _values(g.rows, "landing_time_s")
        ends = sorted({r["outcome"] for r in g.rows})
        outcome.append([g.scenario, g.system, str(len(g.rows)), _mean_std(_values(g.rows, "prediction_error_cm")),
                        _mean_std(_values(g.rows, "landing_deviation_cm")), _mean_std(times), _rate(g.rows),
                        ", ".join(ends), paper.get("outcome", "-")])  # fmt: skip
    return [
        "## Table III: lake trial conditions, online estimates beside the truth",
        "",
        "Mean ± standard deviation over the trials. The estimates are the stack's own, made in flight: the wind "
        "from the UAV's state estimate, thrust and drag model, the significant wave height (4 sqrt(m0)) from the "
        "deck IMU stream. The truth is the wind where the UAV flew (its mean speed, and the largest 3 s running "
        "mean as the peak) and the scenario's Hs. The paper's columns are its measured mean wind, peak wind and "
        "wave height.",
        "",
        *_table(["scenario", "system", "mean wind m/s, truth", "estimate", "peak wind m/s, truth", "estimate",
                 "Hs m, truth", "estimate", "paper mean wind m/s", "paper peak wind m/s", "paper wave height m"],
                cond),  # fmt: skip
        "",
        "## Table IV: lake trial outcomes",
        "",
        "Per scenario and system, over its seeds (one seed is one trial, as in the paper).",
        "",
        *_table(["scenario", "system", "trials", "e_p cm", "deviation cm", "landing time s", "success (95 % interval)",
                 "outcomes", "paper"], outcome),  # fmt: skip
    ]


def build_report(out: Path, scan: TrialScan, figures: list[str]) -> Report:
    """The report's Markdown from the rows ``scan`` read under ``out`` (``figures``: the file names written beside it)."""
    groups, notes = _pick_groups(scan.rows)
    if not groups:
        raise InputError(f"{out}: no trial results under {out / TRIALS_DIR} (run `specfuse campaign --out {out}` first)")
    versions = sorted({r["code_version"] for g in groups for r in g.rows})
    lines = [
        "# SpecFuse evaluation report",
        "",
        f"From {sum(len(g.rows) for g in groups)} trials in `{out / TRIALS_DIR}` (code {', '.join(versions)}); "
        "regenerate with `specfuse report` on the same folder.",
    ]
    distrust = scan.problems() + notes
    if distrust:
        lines += ["", "Not used: " + "; ".join(distrust) + "."]
    main = [g for g in groups if not _LAKE.match(g.scenario)]
    lines += ["", *_table_one(main), "", *_table_two(main), "", *_failures(groups), "", *_lake_tables(groups), ""]
    lines += ["## Figures", ""]
    lines += [f"![{name}](figures/{name})" for name in figures]
    lines += ["", "**Gap:** prediction error against horizon per predictor needs forecast errors at several horizons; "
              "trials score the 1 s forecast only (`specfuse predict --method all --horizon H` measures the others)."]  # fmt: skip
    return Report("\n".join(lines) + "\n", groups)


def write_report(out: Path) -> tuple[Path, list[Path]]:
    """Write ``out/report.md`` and ``out/figures/*.png`` from the dataset under ``out``; returns their paths."""
    from specfuse.plots import plot_campaign_figures

    scan = read_trials(out)
    groups, _ = _pick_groups(scan.rows)
    if not groups:
        found = f" ({'; '.join(scan.problems())})" if scan.problems() else ""
        raise InputError(f"{out}: no trial results under {out / TRIALS_DIR}{found}: run `specfuse campaign --out {out}` first")
    folder = out / "figures"
    folder.mkdir(exist_ok=True)
    paths = plot_campaign_figures([(g.scenario, g.system, g.rows) for g in groups], folder,
                                  [(g.scenario, g.system, g.rows) for g in groups if not _LAKE.match(g.scenario)])
    target = out / "report.md"
    target.write_text(build_report(out, scan, [p.name for p in paths]).markdown)
    return target, paths
