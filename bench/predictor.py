"""The deck predictor against the bound, through changes of sea, on the real records, and timed.

Run by hand (``make bench-predictor``); writes ``bench/predictor.json`` and ``bench/PREDICTOR.md``:

* scenarios: pad RMS error over the optimal linear predictor's (the bound, ``predict/bound.py``)
  at 0.5, 1, 2 and 3 s, 1-sigma coverage and median ``p_conf``, for the Wiener predictor beside
  SpecFuse, FFT-KF and AR in the same run (seeds 1-6, 300 s, 90 s warm-up);
* adaptation: a sea that switches from sea-state-3 to sea-state-5 at 200 s, and one whose waves
  turn 60 deg over 300 s (successive worlds cross-faded with power-preserving weights), built by
  splicing the deck streams and truths of worlds built from unchanged scenarios; the pad error
  in 10 s windows over the bound of the sea of the moment;
* real records (``../shared/data/real`` or ``SPECFUSE_REAL_DATA``): skill over persistence per
  DoF at horizons from a quarter of the record's dominant period to 3 s (10 s on the 1 Hz
  record). No parameter was tuned on them: every default of the Wiener predictor was chosen
  on simulated seas (paper-sim, sea-state-5, lake-4, seeds 101-102), so the records are test data;
* timing: one update plus one 3 s forecast at 50 Hz, on one pinned core with single-threaded
  BLAS, for the method alone and through the deck predictor (cleaning included).

    python bench/predictor.py [--seeds 1-6] [--parts scenarios,adaptation,real,timing]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402

from specfuse.core.conventions import GRAVITY_MPS2  # noqa: E402
from specfuse.core.messages import DeckSample  # noqa: E402
from specfuse.cli_checks import seed_list  # noqa: E402
from specfuse.evaluation.benchmark import run_log, run_scenario  # noqa: E402
from specfuse.evaluation.bound import predictability_bound  # noqa: E402
from specfuse.predict.deck import DeckPredictor  # noqa: E402
from specfuse.evaluation.scoring import TIMING_HORIZONS_S, Run, simulated_run  # noqa: E402
from specfuse.evaluation.logs import parse_map, read_log  # noqa: E402
from specfuse.predict.methods import method_factory  # noqa: E402
from specfuse.scenario import load_scenario  # noqa: E402
from specfuse.world.build import build_world  # noqa: E402

HERE = Path(__file__).parent
REAL = Path(os.environ.get("SPECFUSE_REAL_DATA", HERE.parent / ".." / "shared" / "data" / "real"))
SCENARIOS = ("paper-sim", "sea-state-3", "sea-state-5", "lake-4")
METHODS = ("wiener", "specfuse", "fft-kf", "ar")
HORIZONS = (0.5, 1.0, 2.0, 3.0)
WINDOW_S = 10.0  # the adaptation's error windows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1-6")
    parser.add_argument("--duration", type=float, default=300.0)
    parser.add_argument("--parts", default="scenarios,adaptation,real,timing")
    parser.add_argument("--adaptation-methods", default="wiener,specfuse,ar", help="methods the adaptation part runs")
    parser.add_argument("--real-methods", default="wiener,wiener-ridges,ar,specfuse,fft-kf", help="methods the real part runs")
    parser.add_argument("--records", default="", help="real part: only records whose label contains one of these")
    parser.add_argument("--max-span-s", type=float, default=np.inf, help="real part: score each record's first this many seconds")
    args = parser.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    seeds = seed_list(args.seeds)
    path = HERE / "predictor.json"
    header = {"machine": platform.processor() or platform.machine(), "seeds": args.seeds, "duration_s": args.duration}
    for part in args.parts.split(","):
        t0 = time.perf_counter()
        if part == "scenarios":
            res = {name: scenario_part(name, seeds, args.duration) for name in SCENARIOS}
        elif part == "adaptation":
            res = adaptation_part(seeds, tuple(args.adaptation_methods.split(",")))
        elif part == "real":
            res = real_part(tuple(args.real_methods.split(",")), args.records, args.max_span_s)
        elif part == "timing":
            res = timing_part()
        else:
            raise SystemExit(f"unknown part {part!r}")
        elapsed = time.perf_counter() - t0
        print(f"{part}: {elapsed:.0f} s", flush=True)
        # read again just before writing: parts run in separate processes each keep the others'
        out = (json.loads(path.read_text()) if path.exists() else {}) | header
        out[part] = {**out.get(part, {}), **res} if part == "real" else res  # records run apart are kept
        out.setdefault("part_runs", {})[part] = {"wall_s": round(elapsed), "load_average": list(os.getloadavg())}
        path.write_text(json.dumps(out, indent=2))
    out = json.loads(path.read_text())
    (HERE / "PREDICTOR.md").write_text(markdown(out))
    print((HERE / "PREDICTOR.md").read_text())


# -- scenarios ------------------------------------------------------------------------------
def scenario_part(name: str, seeds: list[int], duration_s: float) -> dict:
    res, _, _ = run_scenario(load_scenario(name), list(METHODS), 1.0, duration_s, seeds, warmup_s=90.0)
    rows = {}
    for m, r in res["methods"].items():
        rows[m] = {
            "pad_rms_cm": r["pad_rms_cm"],
            "pad_over_bound": r["ratio_to_bound"]["pad_rms"],
            "coverage_1sigma": r["coverage_1sigma"],
            "p_conf_median": r["p_conf_median"],
            "rmse": r["rmse"],
            "forecasts_scored": r["forecasts_scored"],
        }
    return {"methods": rows, "bound_pad_rms_cm": res["bound"]["pad_rms_cm"], "bound_rmse": res["bound"]["rmse"]}


# -- adaptation -----------------------------------------------------------------------------
def _with_waves(name: str, **waves) -> object:
    sc = load_scenario(name)
    return sc.model_copy(update={"name": f"{name}-{'-'.join(f'{k}{v:g}' for k, v in waves.items())}",
                                 "waves": sc.waves.model_copy(update=waves)})  # fmt: skip


def _deviations(world) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A world's deck stream and truths as deviations from what every world of one vessel shares:
    the IMU channels less gravity in the specific force, GNSS and the truths less the mean track."""
    run = simulated_run(world)
    t, v = run.t, world.vessel
    track = v.track(t)
    c, s = np.cos(v.heading_rad), np.sin(v.heading_rad)
    track_frame = track @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]).T
    imu = run.imu.copy()
    imu[:, 2] = np.angle(np.exp(1j * (imu[:, 2] - v.heading_rad)))
    imu[:, 8] -= GRAVITY_MPS2
    r_heading = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    imu_mean = track + r_heading @ world.imu_offset_m  # where the sensor sits on the mean track
    imu[:, 9:12] -= imu_mean
    truth = run.truth.copy()
    truth[:, :3] -= track_frame
    truth[:, 5] -= v.heading_rad
    pad_mean = track + r_heading @ world.pad_offset_m
    return imu, truth, run.truth_pad - pad_mean, np.column_stack([imu_mean, track_frame, pad_mean])


def spliced_run(worlds: list, weights: np.ndarray) -> Run:
    """One run from worlds of the same vessel: deviations mixed with weights ``(n, k)`` whose
    squares sum to one (so each mix has the variance and spectrum of the weighted mean)."""
    parts = [_deviations(w) for w in worlds]
    imu = sum(wt[:, None] * p[0] for wt, p in zip(weights.T, parts))
    truth = sum(wt[:, None] * p[1] for wt, p in zip(weights.T, parts))
    pad = sum(wt[:, None] * p[2] for wt, p in zip(weights.T, parts))
    w0 = worlds[0]
    shared = parts[0][3]
    imu[:, 2] = np.angle(np.exp(1j * (imu[:, 2] + w0.vessel.heading_rad)))
    imu[:, 8] += GRAVITY_MPS2
    imu[:, 9:12] += shared[:, 0:3]
    truth[:, :3] += shared[:, 3:6]
    truth[:, 5] += w0.vessel.heading_rad
    base = simulated_run(w0)
    return replace(base, imu=imu, truth=truth, truth_pad=pad + shared[:, 6:9])


def _pad_errors(run: Run, method: str, horizon_s: float, every_s: float = 0.5) -> np.ndarray:
    """``(k, 2)``: forecast time and pad error norm ``horizon_s`` ahead, every ``every_s`` once ready."""
    deck = DeckPredictor(method_factory(method, run.imu_spec.sensor_model()), run.geometry, rate_hz=round(1.0 / np.median(np.diff(run.t))))
    k = int(round(horizon_s / deck.dt_s))
    step = int(round(every_s / deck.dt_s))
    out = []
    for i in range(run.t.size - k):
        deck.update(DeckSample.from_channels(run.t[i], run.imu[i]))
        if i % step == 0 and deck.ready:
            f = deck.forecast(np.array([run.t[i + k]]))
            out.append((run.t[i], np.linalg.norm(f.pad_mean[0] - run.truth_pad[i + k])))
    return np.array(out)


def _windows(errs: list[np.ndarray], edges: np.ndarray) -> np.ndarray:
    """RMS over seeds and over each window ``[edges[i], edges[i + 1])`` of forecast times."""
    allerr = np.concatenate(errs)
    return np.array([np.sqrt(np.mean(allerr[(allerr[:, 0] >= a) & (allerr[:, 0] < b), 1] ** 2)) for a, b in zip(edges[:-1], edges[1:])])


def adaptation_part(seeds: list[int], methods=("wiener", "specfuse", "ar"), horizon_s: float = 1.0) -> dict:
    out = {}
    # 1. Hs and Tp switch: sea-state-3 until 200 s, sea-state-5 after (a step: the hardest case)
    switch_s, duration_s = 200.0, 500.0
    before, after = load_scenario("sea-state-3"), load_scenario("sea-state-5")
    new_bound = 100.0 * predictability_bound(after, (horizon_s,)).pad_rmse_norm[0]
    edges = np.arange(switch_s - 50.0, duration_s - horizon_s, WINDOW_S)
    res = {"switch_s": switch_s, "new_bound_cm": new_bound, "window_start_s": edges[:-1].tolist(), "methods": {}}
    spliced, steady = {m: [] for m in methods}, {m: [] for m in methods}
    for seed in seeds:  # each seed's runs built once, every method on them
        wa, wb = build_world(before, seed, duration_s), build_world(after, seed + 1000, duration_s)
        w = (wa.deck_imu().t >= switch_s).astype(float)
        runs = spliced_run([wa, wb], np.column_stack([np.sqrt(1 - w), np.sqrt(w)])), simulated_run(wb)
        for m in methods:
            spliced[m].append(_pad_errors(runs[0], m, horizon_s))
            steady[m].append(_pad_errors(runs[1], m, horizon_s))
        print(f"  switch: seed {seed} done", flush=True)
    for m in methods:
        e_spliced, e_steady = _windows(spliced[m], edges), _windows(steady[m], edges)
        level = float(np.sqrt(np.mean(np.concatenate([e[e[:, 0] >= switch_s + 150.0, 1] for e in steady[m]]) ** 2)))
        res["methods"][m] = {"rms_cm": (100 * e_spliced).tolist(), "steady_rms_cm": (100 * e_steady).tolist(),
                             "steady_level_cm": 100 * level, **_recovery(edges, e_spliced, switch_s, 1.2 * level, 1.2 * new_bound / 100)}  # fmt: skip
    out["switch"] = res
    # 2. the waves turn from 150 to 90 deg over 300 s (worlds every 10 deg, cross-faded 60 s each)
    headings = np.arange(150.0, 89.0, -10.0)
    start_s, duration_s = 100.0, 500.0
    base = load_scenario("paper-sim")
    scen = [_with_waves("paper-sim", heading_deg=float(h)) for h in headings]
    bounds = np.array([100.0 * predictability_bound(s, (horizon_s,)).pad_rmse_norm[0] for s in scen])
    edges = np.arange(start_s - 50.0, duration_s - horizon_s, WINDOW_S)
    res = {"headings_deg": headings.tolist(), "bound_cm": bounds.tolist(), "turn_s": [start_s, start_s + 300.0],
           "window_start_s": edges[:-1].tolist(), "methods": {}}  # fmt: skip
    drift, steady = {m: [] for m in methods}, {m: [] for m in methods}
    for seed in seeds:
        worlds = [build_world(s, seed + 100 * i, duration_s) for i, s in enumerate(scen)]
        t = worlds[0].deck_imu().t
        pos = np.clip((t - start_s) / 300.0 * (headings.size - 1), 0.0, headings.size - 1)  # fractional world index
        wts = np.clip(1.0 - np.abs(pos[:, None] - np.arange(headings.size)[None, :]), 0.0, 1.0)
        runs = spliced_run(worlds, np.sqrt(wts)), simulated_run(build_world(base, seed, duration_s))
        for m in methods:
            drift[m].append(_pad_errors(runs[0], m, horizon_s))
            steady[m].append(_pad_errors(runs[1], m, horizon_s))
        print(f"  turning waves: seed {seed} done", flush=True)
    for m in methods:
        e_drift, e_steady = _windows(drift[m], edges), _windows(steady[m], edges)
        mid = edges[:-1] + WINDOW_S / 2
        heading_now = np.interp(mid, [start_s, start_s + 300.0], [150.0, 90.0])
        bound_now = np.interp(-heading_now, -headings, bounds)
        res["methods"][m] = {"rms_cm": (100 * e_drift).tolist(), "steady_rms_cm": (100 * e_steady).tolist(),
                             "ratio_to_bound_now": (100 * e_drift / bound_now).tolist(),
                             "steady_ratio_to_bound": float(np.nanmean(100 * e_steady / bounds[0]))}  # (NaN before ready)  # fmt: skip
    out["turning_waves"] = res
    return out


def _recovery(edges: np.ndarray, rms: np.ndarray, switch_s: float, level: float, bound: float) -> dict:
    """Seconds after the switch until every later window is within ``level`` (1.2 x the method's own
    steady error on the new sea) and within ``bound`` (1.2 x the new bound), None if never."""
    starts = edges[:-1]
    after = starts >= switch_s

    def first_for_good(limit: float):
        ok = (rms <= limit) | ~after
        bad = np.flatnonzero(~ok)
        if bad.size == 0:
            return 0.0
        if bad[-1] + 1 >= starts.size:
            return None
        return float(starts[bad[-1] + 1] + WINDOW_S - switch_s)

    return {"recovery_to_1p2_steady_s": first_for_good(level), "recovery_to_1p2_bound_s": first_for_good(bound),
            "peak_over_steady": float(rms[after].max() / level)}  # fmt: skip


# -- real records ---------------------------------------------------------------------------
RECORDS = {
    "humboldt (A2e buoy, 10 Hz)": ("a2e-lidar-buoy-imu/humboldt_buoy_z05_20201201_imu_10Hz.csv", "t_s",
                                   "roll=roll_rad,pitch=pitch_rad,yaw=yaw_rad,roll_rate=gyro_x_rad_s,pitch_rate=gyro_y_rad_s,yaw_rate=gyro_z_rad_s", 1.0),
    "morro (A2e buoy, 10 Hz)": ("a2e-lidar-buoy-imu/morro_buoy_z06_20201201_imu_10Hz.csv", "t_s",
                                "roll=roll_rad,pitch=pitch_rad,yaw=yaw_rad,roll_rate=gyro_x_rad_s,pitch_rate=gyro_y_rad_s,yaw_rate=gyro_z_rad_s", 1.0),
    "hakusan (ship, 1 Hz)": ("hakusan-ship/hakusan_1Hz.csv", "t_s", "roll=rolling,pitch=pitching,yaw=yaw_rate", 1e-3),
    "waverider (buoy, 1.28 Hz)": ("hebtools-waverider/waverider_20050701_1p28Hz.csv", "t_s", "heave=heave_m,surge=north_m,sway=west_m", 1.0),
}  # fmt: skip
"""Per record: file, time column, map, and a scale for its values (Hakusan's are unitless counts in
the hundreds, read here in thousands so that its yaw-rate column, scored in the yaw slot, is never
taken for a heading that wraps). The A2e buoys' gyro rates feed the predictors that fuse rates."""


def dominant_period_s(run: Run) -> float:
    """The period of the spectral peak of the record's mapped DoFs but heading (summed normalised
    Welch spectra): a moored buoy's or a ship's heading wanders at periods of minutes, and its
    peak would push every horizon past the waves' (51 s on the Humboldt buoy)."""
    dt = float(np.median(np.diff(run.t)))
    total = 0.0
    for j in range(5):
        x = run.dof[:, j]
        if np.isfinite(x).mean() < 0.5:
            continue
        x = np.interp(run.t, run.t[np.isfinite(x)], x[np.isfinite(x)])
        f, p = signal.welch(x - x.mean(), fs=1.0 / dt, nperseg=min(x.size, int(256 / dt)))
        total = total + p / p.sum()
    keep = f > 1.0 / 60.0
    return float(1.0 / f[keep][np.argmax(total[keep])])


def _first(run: Run, span_s: float) -> Run:
    """The run's first ``span_s`` seconds."""
    keep = run.t < np.nanmin(run.t) + span_s
    cut = lambda a: None if a is None else a[keep]  # noqa: E731
    return replace(run, t=run.t[keep], truth=run.truth[keep], dof=cut(run.dof), truth_pad=cut(run.truth_pad), rate=cut(run.rate), accel=cut(run.accel))


def real_part(methods=("wiener", "ar", "specfuse", "fft-kf"), records: str = "", max_span_s: float = np.inf) -> dict:
    """Per record (all, or those whose label contains one of the comma-separated ``records``),
    each cut to its first ``max_span_s`` (the Waverider's day is 110,557 samples)."""
    out = {}
    for label, (rel, tcol, mapping, scale) in RECORDS.items():
        if records and not any(r in label for r in records.split(",")):
            continue
        path = REAL / rel
        if not path.exists():
            out[label] = {"skipped": f"{path} is not on this machine"}
            continue
        run, info = read_log(str(path), tcol, parse_map(mapping), "rad")
        if scale != 1.0:
            run = replace(run, dof=run.dof * scale, truth=run.truth * scale)
        full_span = float(np.nanmax(run.t) - np.nanmin(run.t))
        if full_span > max_span_s:
            run = _first(run, max_span_s)
        step = info.median_dt_s
        period = dominant_period_s(run)
        top = max(10.0 if step >= 0.9 else 3.0, period / 4.0)  # a swell whose quarter period is past 3 s: that one
        grid = np.array([period / 4.0, 1.0, 1.5, 2.0, 3.0, 5.0, 10.0])
        wanted = tuple(float(h) for h in grid if period / 4.0 - 1e-9 <= h <= top)
        warmup = 300.0
        res, _ = run_log(run, list(methods), min(wanted[0], top), warmup, label, horizons_s=wanted)
        out[label] = {"file": rel, "map": mapping, "dominant_period_s": period, "step_s": step, "warmup_s": warmup,
                      "scored_span_s": min(full_span, max_span_s), "record_span_s": full_span,
                      "skill": {m: r["skill"] for m, r in res["methods"].items()},
                      "coverage_1sigma": {m: r["coverage_1sigma"] for m, r in res["methods"].items()},
                      "forecasts_scored": res["methods"]["ar"]["forecasts_scored"]}  # fmt: skip
        print(f"  {label}: {out[label]['forecasts_scored']} forecasts, period {period:.1f} s", flush=True)
    return out


# -- timing ---------------------------------------------------------------------------------
def timing_part(methods=("wiener", "specfuse", "ar"), seed: int = 1, warm_s: float = 200.0, timed_s: float = 60.0) -> dict:
    """Per 50 Hz tick: one update, then one 3 s forecast (150 horizons); method alone and in the deck."""
    world = build_world(load_scenario("paper-sim"), seed, warm_s + timed_s)
    run = simulated_run(world)
    out = {}
    for m in methods:
        recorder: list = []
        deck = DeckPredictor(lambda dt: _Recorder(method_factory(m, run.imu_spec.sensor_model())(dt), recorder), run.geometry)
        whole = []
        for i in range(run.t.size):
            t0 = time.perf_counter()
            deck.update(DeckSample.from_channels(run.t[i], run.imu[i]))
            t1 = time.perf_counter()
            if run.t[i] >= warm_s and deck.ready:
                deck.forecast(run.t[i] + TIMING_HORIZONS_S)
                whole.append((t1 - t0, time.perf_counter() - t1))
        twin, alone = method_factory(m, run.imu_spec.sensor_model())(deck.dt_s), []  # the method alone, fed what the deck fed it
        for i, (y, r, a) in enumerate(recorder):
            t0 = time.perf_counter()
            twin.update(y, r, a)
            t1 = time.perf_counter()
            if i * deck.dt_s >= warm_s and twin.ready:
                twin.forecast(TIMING_HORIZONS_S)
                alone.append((t1 - t0, time.perf_counter() - t1))
        out[m] = {"method": _stats(alone), "deck": _stats(whole)}
    return out


class _Recorder:
    """Passes ticks to a predictor and keeps them in ``rows`` (to replay the deck's output to a twin)."""

    def __init__(self, inner, rows: list) -> None:
        self.inner, self.rows, self.dt_s = inner, rows, inner.dt_s

    @property
    def ready(self) -> bool:
        return self.inner.ready

    def forecast(self, horizons_s):
        return self.inner.forecast(horizons_s)

    def innovation(self):
        return self.inner.innovation()

    def update(self, y, rate=None, accel=None) -> None:
        self.rows.append((np.array(y), None if rate is None else np.array(rate), None if accel is None else np.array(accel)))
        self.inner.update(y, rate, accel)


def _stats(pairs: list) -> dict:
    a = np.array(pairs) * 1e3
    total = a.sum(axis=1)
    f = lambda x: {"median": float(np.median(x)), "p99": float(np.percentile(x, 99))}  # noqa: E731
    return {"update_ms": f(a[:, 0]), "forecast_ms": f(a[:, 1]), "update_plus_forecast_ms": f(total), "ticks": int(a.shape[0])}


# -- report ---------------------------------------------------------------------------------
def markdown(res: dict) -> str:
    lines = ["# Deck predictor benchmark", "",
             f"Written by `python bench/predictor.py --seeds {res.get('seeds')}` (one pinned core, single-threaded BLAS; "
             "the machine was shared, so timings are upper bounds).", ""]  # fmt: skip
    for part, run in res.get("part_runs", {}).items():
        lines.append(f"- {part}: {run['wall_s']} s wall, host load average {' / '.join(f'{x:.1f}' for x in run['load_average'])} (1 / 5 / 15 min) at its end")
    lines.append("")
    if "scenarios" in res:
        lines += ["## Pad RMS error over the bound", "",
                  f"Seeds {res['seeds']}, {res['duration_s']:g} s, 90 s warm-up, forecasts every 0.5 s. The bound is the optimal "
                  "linear predictor's pad RMS error from all twelve deck channels (values, gyro rates, accelerations; 30 s memory).", "",
                  "| scenario | method | 0.5 s | 1 s | 2 s | 3 s | pad RMS cm at 0.5 / 1 / 2 / 3 s | 1-sigma coverage | median p_conf |",
                  "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
        for name, sc in res["scenarios"].items():
            b = sc["bound_pad_rms_cm"]
            lines.append(f"| {name} | bound | 1 | 1 | 1 | 1 | {' / '.join(f'{b[k]:.2f}' for k in ('0.5s', '1s', '2s', '3s'))} | - | - |")
            for m, r in sc["methods"].items():
                ratio, cm = r["pad_over_bound"], r["pad_rms_cm"]
                lines.append(f"| {name} | {m} | " + " | ".join(f"{ratio[k]:.2f}" for k in ("0.5s", "1s", "2s", "3s"))
                             + f" | {' / '.join(f'{cm[k]:.2f}' for k in ('0.5s', '1s', '2s', '3s'))} | {r['coverage_1sigma']:.3f} | {r['p_conf_median']:.2f} |")  # fmt: skip
        lines.append("")
    if "adaptation" in res:
        sw = res["adaptation"]["switch"]
        lines += ["## Adaptation", "",
                  f"Sea-state-3 until {sw['switch_s']:g} s, sea-state-5 after (a step), seeds {res['seeds']}; pad error 1 s ahead, "
                  f"RMS over seeds in {WINDOW_S:g} s windows. New bound {sw['new_bound_cm']:.2f} cm.", "",
                  "| method | steady error on sea-state-5, cm (x bound) | peak window / steady | back within 1.2 x steady after, s | within 1.2 x bound after, s |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for m, r in sw["methods"].items():
            fmt = lambda v: "never" if v is None else f"{v:.0f}"  # noqa: E731
            lines.append(f"| {m} | {r['steady_level_cm']:.2f} ({r['steady_level_cm'] / sw['new_bound_cm']:.2f}) | {r['peak_over_steady']:.1f} "
                         f"| {fmt(r['recovery_to_1p2_steady_s'])} | {fmt(r['recovery_to_1p2_bound_s'])} |")  # fmt: skip
        tw = res["adaptation"]["turning_waves"]
        lines += ["", f"Waves turning from {tw['headings_deg'][0]:g} to {tw['headings_deg'][-1]:g} deg between {tw['turn_s'][0]:g} and "
                  f"{tw['turn_s'][1]:g} s (paper-sim otherwise): pad error 1 s ahead over the bound of the heading of the moment.", "",
                  "| method | mean ratio during the turn | max window ratio | steady ratio (no turn) |", "|---|---|---|---|"]  # fmt: skip
        starts = np.array(tw["window_start_s"])
        during = (starts >= tw["turn_s"][0]) & (starts < tw["turn_s"][1])
        for m, r in tw["methods"].items():
            ratio = np.array(r["ratio_to_bound_now"])
            lines.append(f"| {m} | {ratio[during].mean():.2f} | {ratio[during].max():.2f} | {r['steady_ratio_to_bound']:.2f} |")
        lines.append("")
    if "real" in res:
        lines += ["## Real records: skill over persistence", "",
                  "Skill = 1 - RMSE / persistence RMSE, per DoF and horizon (horizons as whole steps of each record's clock, from a "
                  "quarter of its dominant period, heading left out of it, to 3 s, or 10 s on the 1 Hz record). 300 s warm-up, forecasts "
                  "every 0.5 s (every sample on a slower clock). No parameter was tuned on these records.", ""]  # fmt: skip
        for label, r in res["real"].items():
            if "skipped" in r:
                lines += [f"### {label}", "", r["skipped"], ""]
                continue
            skills = r["skill"]
            hs = list(skills["ar"])
            dofs = list(skills["ar"][hs[0]])
            span = "" if r.get("scored_span_s", 0) >= r.get("record_span_s", 0) else f"the first {r['scored_span_s'] / 3600:g} h of its {r['record_span_s'] / 3600:.0f} h, "
            lines += [f"### {label}", "", f"`{r['file']}`, `--map {r['map']}`, {span}dominant period {r['dominant_period_s']:.1f} s, "
                      f"{r['forecasts_scored']} forecasts; 1-sigma coverage " + ", ".join(f"{m} {c:.2f}" for m, c in r["coverage_1sigma"].items()), "",
                      "| DoF | method | " + " | ".join(hs) + " |", "|---|---|" + "---|" * len(hs)]  # fmt: skip
            for d in dofs:
                for m in skills:
                    lines.append(f"| {d} | {m} | " + " | ".join(f"{skills[m][h].get(d, float('nan')):.3f}" for h in hs) + " |")
            lines.append("")
    if "timing" in res:
        lines += ["## Timing (ms, median / p99 over the ticks after 200 s of paper-sim seed 1)", "",
                  "| method | update (alone) | 3 s forecast (alone) | update + forecast (alone) | update + forecast (deck, cleaning included) |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for m, r in res["timing"].items():
            a, d = r["method"], r["deck"]
            f = lambda x: f"{x['median']:.3f} / {x['p99']:.3f}"  # noqa: E731
            lines.append(f"| {m} | {f(a['update_ms'])} | {f(a['forecast_ms'])} | {f(a['update_plus_forecast_ms'])} | {f(d['update_plus_forecast_ms'])} |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    from entry import run

    run(main)
