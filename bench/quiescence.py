"""Forecast landable windows against the truth: precision, recall and the probability's reliability.

Run by hand; writes ``bench/quiescence.json``, ``bench/QUIESCENCE.md`` and ``bench/quiescence.png``. For each scenario and
seed, the stack's deck predictor (the default method) is fed the world's deck stream with the
stack's heave and acceleration scales beside it; from 90 s on, once a second, the landable
outlook of :mod:`specfuse.predict.quiescence` over the next ``horizon_s`` is compared with the
world's own deck (``World.pad``, ``Vessel.motions``) judged by the same limits:

* reliability: forecast probabilities in ten bins against how often the deck was landable then,
  and the Brier score, per horizon band;
* points: precision and recall of "probability >= p_min" against "landable", per horizon band;
* windows: the next forecast window is a hit when the true deck stays landable over its first
  ``min_length_s`` (precision); a true window opening within the outlook is found when a forecast
  window overlaps it (recall); both by how far ahead the window opens.

``--scales`` scores several ``sigma_scale`` values on the same forecasts (tune on seeds 101+, never on
the evaluation seeds).

    python bench/quiescence.py [--seeds 1-3] [--scenarios paper-sim,sea-state-5] [--scales 1] [--out bench]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from specfuse.estimate.heave import PadHeave  # noqa: E402
from specfuse.evaluation.benchmark import parse_seeds  # noqa: E402
from specfuse.predict.methods import DEFAULT_METHOD, make_predictor  # noqa: E402
from specfuse.predict.quiescence import DeckAcceleration, QuiescenceConfig, landable_outlook, runs_at_least  # noqa: E402
from specfuse.scenario import load_scenario  # noqa: E402
from specfuse.world.build import build_world  # noqa: E402

HERE = Path(__file__).parent
BANDS_S = ((0.0, 1.0), (1.0, 2.0), (2.0, 3.01))
DURATION_S, WARMUP_S, ISSUE_EVERY_S = 300.0, 90.0, 1.0


def truth_landable(world, times_s: np.ndarray, c: QuiescenceConfig) -> np.ndarray:
    """Whether the world's deck is within the limits at ``times_s``."""
    pad = world.pad(times_s)
    eta = world.vessel.motions(times_s)
    return ((np.abs(eta[:, 3]) <= c.roll_max_rad) & (np.abs(eta[:, 4]) <= c.pitch_max_rad)
            & (np.abs(pad.velocity[:, 2]) <= c.heave_rate_max_mps)
            & (np.linalg.norm(pad.acceleration, axis=1) <= c.accel_max_mps2))  # fmt: skip


def replay(scenario: str, seed: int, c: QuiescenceConfig) -> list[dict]:
    """Each issue's forecast inputs and the truth on its grid."""
    world = build_world(load_scenario(scenario), seed, DURATION_S)
    imu = world.deck_imu()
    predictor = make_predictor(DEFAULT_METHOD, world.deck_geometry, world.deck_sensor)
    heave, accel = PadHeave(world.deck_geometry), DeckAcceleration()
    grid = np.arange(0.0, c.horizon_s + 1e-9, c.step_s)
    issues, next_issue = [], WARMUP_S
    for i in range(len(imu)):
        sample = imu.sample(i)
        predictor.update(sample)
        heave.update(sample)
        accel.update(sample)
        t = sample.t_s
        if t >= next_issue and t + c.horizon_s < DURATION_S and predictor.ready:
            next_issue += ISSUE_EVERY_S
            times = t + grid
            issues.append({"forecast": predictor.forecast(times), "heave": heave.std_m, "accel": accel.std_mps2,
                           "truth": truth_landable(world, times, c)})  # fmt: skip
    return issues


def score(issues: list[dict], c: QuiescenceConfig) -> dict:
    """Reliability, point and window precision/recall of the outlooks of ``c`` against the truth."""
    probs, truths, leads = [], [], []
    hits = {b: [0, 0] for b in BANDS_S}
    found = {b: [0, 0] for b in BANDS_S}
    for issue in issues:
        out = landable_outlook(issue["forecast"], issue["heave"], issue["accel"], c)
        t, truth = out.times_s, issue["truth"]
        probs.append(out.probability)
        truths.append(truth)
        leads.append(t - t[0])
        n_len = int(round(c.min_length_s / c.step_s))
        forecast_windows = out.windows()
        if forecast_windows:
            start, _ = forecast_windows[0]
            k = int(round((start - t[0]) / c.step_s))
            band = _band(start - t[0])
            if band is not None:
                hits[band][0] += int(truth[k : k + n_len + 1].all())
                hits[band][1] += 1
        for start, length in runs_at_least(t, truth, c.min_length_s):
            band = _band(start - t[0])
            if band is None or start == t[0]:
                continue  # a window already open at issue is not a forecast
            overlap = any(fs < start + length and start < fs + fl for fs, fl in forecast_windows)
            found[band][0] += int(overlap)
            found[band][1] += 1
    p, y, lead = np.concatenate(probs), np.concatenate(truths), np.concatenate(leads)
    bands = {}
    for lo, hi in BANDS_S:
        m = (lead >= lo) & (lead < hi)
        pred = p[m] >= c.p_min
        bands[f"{lo:g}-{hi:g} s"] = {
            "brier": float(np.mean((p[m] - y[m]) ** 2)),
            "base_rate": float(y[m].mean()),
            "point_precision": _ratio(int((pred & y[m]).sum()), int(pred.sum())),
            "point_recall": _ratio(int((pred & y[m]).sum()), int(y[m].sum())),
            "window_precision": _ratio(*hits[(lo, hi)]),
            "windows_forecast": hits[(lo, hi)][1],
            "window_recall": _ratio(*found[(lo, hi)]),
            "windows_true": found[(lo, hi)][1],
        }
    edges = np.linspace(0.0, 1.0, 11)
    reliability = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (p >= lo) & ((p < hi) if hi < 1.0 else (p <= hi))
        if m.any():
            reliability.append({"bin": f"{lo:.1f}-{hi:.1f}", "n": int(m.sum()), "mean_p": float(p[m].mean()),
                                "observed": float(y[m].mean())})  # fmt: skip
    return {"sigma_scale": c.sigma_scale, "brier": float(np.mean((p - y) ** 2)), "bands": bands, "reliability": reliability}


def _band(lead_s: float):
    return next((b for b in BANDS_S if b[0] <= lead_s < b[1]), None)


def _ratio(a: int, b: int) -> float | None:
    return a / b if b else None


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def markdown(results: dict) -> str:
    c = results["config"]
    lines = ["# Quiescent-period windows against the truth", "",
             f"Written by `{results['command']}`. The stack's `{DEFAULT_METHOD}` deck predictor replayed on each "
             f"world's deck stream ({DURATION_S:g} s, issues every {ISSUE_EVERY_S:g} s from {WARMUP_S:g} s), the "
             f"landable outlook over {c['horizon_s']:g} s against the world's deck under the same limits (roll and "
             f"pitch {np.degrees(c['roll_max_rad']):.0f} deg, heave rate {c['heave_rate_max_mps']:g} m/s, pad "
             f"acceleration {c['accel_max_mps2']:g} m/s^2; p_min {c['p_min']:g}, windows of {c['min_length_s']:g} s).",
             ""]  # fmt: skip
    for name, per in results["scenarios"].items():
        for s in per["scores"]:
            lines += [f"## {name}, seeds {per['seeds']}, sigma_scale {s['sigma_scale']:g}: Brier {s['brier']:.3f}", "",
                      "| lead | base rate | Brier | point precision | point recall | window precision (n) | window recall (n) |",
                      "|---|---|---|---|---|---|---|"]  # fmt: skip
            for band, b in s["bands"].items():
                lines.append(f"| {band} | {b['base_rate']:.2f} | {b['brier']:.3f} | {_fmt(b['point_precision'])} | "
                             f"{_fmt(b['point_recall'])} | {_fmt(b['window_precision'])} ({b['windows_forecast']}) | "
                             f"{_fmt(b['window_recall'])} ({b['windows_true']}) |")  # fmt: skip
            lines += ["", "Reliability (all leads): " + ", ".join(
                f"{r['bin']}: {r['observed']:.2f} of {r['n']}" for r in s["reliability"]), ""]  # fmt: skip
    return "\n".join(lines) + "\n"


def figure(results: dict, path: Path) -> None:
    """Reliability diagrams and window precision/recall by lead, one column per scenario, to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results["scenarios"])
    fig, axes = plt.subplots(2, len(names), figsize=(5 * len(names), 8), squeeze=False)
    for col, name in enumerate(names):
        s = results["scenarios"][name]["scores"][0]
        ax = axes[0, col]
        ax.plot([0, 1], [0, 1], "k:", lw=1)
        ax.plot([r["mean_p"] for r in s["reliability"]], [r["observed"] for r in s["reliability"]], "o-")
        ax.set(title=f"{name}: reliability (Brier {s['brier']:.3f})", xlabel="forecast probability",
               ylabel="observed landable frequency", xlim=(0, 1), ylim=(0, 1))  # fmt: skip
        ax = axes[1, col]
        bands = list(s["bands"])
        for key, label in (("window_precision", "window precision"), ("window_recall", "window recall"),
                           ("point_precision", "point precision"), ("point_recall", "point recall")):  # fmt: skip
            ax.plot(bands, [np.nan if s["bands"][b][key] is None else s["bands"][b][key] for b in bands], "o-", label=label)
        ax.set(title=f"{name}: by lead", xlabel="lead", ylim=(0, 1.05))
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-3")
    ap.add_argument("--scenarios", default="paper-sim,sea-state-5")
    ap.add_argument("--scales", default=str(QuiescenceConfig().sigma_scale))
    ap.add_argument("--out", default=str(HERE))
    args = ap.parse_args()
    seeds = parse_seeds(args.seeds)
    base = QuiescenceConfig()
    configs = [replace(base, sigma_scale=float(s)) for s in args.scales.split(",")]
    command = "python bench/quiescence.py " + " ".join(f"--{k} {v}" for k, v in vars(args).items() if k != "out")
    results = {"command": command, "config": {k: getattr(base, k) for k in base.__dataclass_fields__}, "scenarios": {}}
    for name in args.scenarios.split(","):
        issues = [i for seed in seeds for i in replay(name, seed, base)]
        results["scenarios"][name] = {"seeds": args.seeds, "issues": len(issues),
                                      "scores": [score(issues, c) for c in configs]}  # fmt: skip
        print(name, [(s["sigma_scale"], round(s["brier"], 4)) for s in results["scenarios"][name]["scores"]], flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "quiescence.json").write_text(json.dumps(results, indent=1) + "\n")
    (out / "QUIESCENCE.md").write_text(markdown(results))
    figure(results, out / "quiescence.png")


if __name__ == "__main__":
    main()
