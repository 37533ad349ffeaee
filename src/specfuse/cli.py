"""The ``specfuse`` command line (Typer). Degrees and Hz live here; SI inside.

Every error a user can cause ends as one line on stderr and exit code 2, found before any work
starts where it can be (options, paths, the scenario); every doubt is one ``warning:`` line.
"""

from __future__ import annotations

import json
import os
import shlex
import signal
import sys
import warnings
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Optional

# One BLAS thread unless the user says otherwise, set before numpy loads: the matrices are small, so
# threads only contend (record 0012), and a forecast's last digits then do not depend on the host's cores.
for _blas_threads in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_blas_threads, "1")

import numpy as np
import typer
from typer.exceptions import TyperException
from rich.console import Console
from rich.table import Table

from specfuse.cli_checks import (check_input_file, check_output_dir, check_output_file, plot_suffixes, seed_list, vector3,
                                 within)
from specfuse.core.errors import InputError, InputWarning
from specfuse.scenario import load_scenario, preset_names

app = typer.Typer(
    add_completion=False,
    pretty_exceptions_enable=False,
    help="SpecFuse: forecast a deck's motion and land a quadrotor on it.",
)
scenario_app = typer.Typer(help="List and print scenario presets.")
app.add_typer(scenario_app, name="scenario")
stack_app = typer.Typer(help="Print the onboard stack's tuning.")
app.add_typer(stack_app, name="stack")


def _help_without_command(ctx: typer.Context) -> None:
    """Print the group's help when no sub-command is given (exit 0, not a usage error)."""
    if ctx.invoked_subcommand is None:
        typer.echo(ctx.get_help())
        raise typer.Exit(0)


app.callback(invoke_without_command=True)(_help_without_command)
scenario_app.callback(invoke_without_command=True)(_help_without_command)
stack_app.callback(invoke_without_command=True)(_help_without_command)

ScenarioOpt = Annotated[str, typer.Option("--scenario", "-s", help="Preset name or path to a scenario YAML file.")]
NameOpt = Annotated[Optional[str], typer.Option(
    "--name", help="The scenario's name in tables, titles and results (default: the preset's, or the file's stem).")]
SeedOpt = Annotated[int, typer.Option(min=0, help="Random seed (same seed, same result).")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print one JSON object instead of a table.")]
PlotOpt = Annotated[Optional[Path], typer.Option("--plot", help="Write a figure to this file (.png, .pdf, .svg, ...).")]
DurationOpt = Annotated[float, typer.Option(help="Simulated time, s.")]
EXPORT_SUFFIXES = (".parquet", ".csv")
MAX_WORKERS_PER_CORE = 4
"""More local campaign processes than this per core only slow every trial down (and can exhaust memory)."""


def _plot_path(plot: Path | None) -> None:
    """Refuse a figure path that cannot be written, before the work that makes the figure."""
    if plot is not None:
        check_output_file("--plot", plot, plot_suffixes(), "figure")


def _world_duration(spec, duration: float) -> float:
    """``--duration`` if it is positive, finite and fits the memory budget (checked before allocating)."""
    from specfuse.world.build import check_memory

    within("--duration", duration, "s", 0.0, lo_open=True)
    check_memory(spec, duration, what="--duration")
    return duration


def _emit(result: dict, as_json: bool, title: str) -> None:
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    table = Table(title=title, show_header=True)
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for key, value in result.items():
        if isinstance(value, dict):
            for sub, v in value.items():
                table.add_row(f"{key}.{sub}", _fmt(v))
        else:
            table.add_row(key, _fmt(value))
    Console().print(table)


def _fmt(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


@app.command()
def sea(
    scenario: ScenarioOpt = "paper-sim",
    duration: DurationOpt = 600.0,
    seed: SeedOpt = 1,
    as_json: JsonOpt = False,
    plot: PlotOpt = None,
    export: Annotated[Optional[Path], typer.Option(help="Write the run as a .parquet or .csv table.")] = None,
    name: NameOpt = None,
) -> None:
    """Simulate the sea and the deck's motion; report Hs, Tp and the deck's standard deviations."""
    from specfuse.io.tables import write_table
    from specfuse.world.build import build_world, check_record_length
    from specfuse.world.records import record_sea

    _plot_path(plot)
    if export is not None:
        check_output_file("--export", export, EXPORT_SUFFIXES, "table")
    spec = load_scenario(scenario, name)
    _world_duration(spec, duration)
    if duration < 2.0 * spec.waves.tp_s:
        raise InputError(f"--duration {duration:g} s is shorter than two peak periods of {spec.name} "
                         f"({2.0 * spec.waves.tp_s:g} s): Hs and Tp cannot be measured from it")  # fmt: skip
    check_record_length(spec, duration)
    record = record_sea(build_world(spec, seed, duration))
    if export is not None:
        write_table(export, record.columns(), _export_metadata(record))
    if plot is not None:
        from specfuse.plots import plot_sea

        plot_sea(record, plot)
    summary = record.summary()
    summary["predictability"] = _predictability(spec)
    _emit(summary, as_json, f"sea: {spec.name}, seed {seed}, {duration:g} s")


BOUND_BLOCK_S = 0.1
"""The predictability bound takes the deck stream in blocks of this many seconds (a whole number of samples)."""


def _bound_blocks_fit(spec) -> str | None:
    """Why the predictability bound cannot be computed for this deck sensor's rate, or None if it can."""
    samples = BOUND_BLOCK_S * spec.deck_imu.rate_hz
    if samples >= 1 and abs(samples - round(samples)) <= 1e-6:
        return None
    return (f"deck_imu.rate_hz {spec.deck_imu.rate_hz:g} Hz is not a whole number of samples per "
            f"{BOUND_BLOCK_S:g} s, which the predictability bound needs (a multiple of {1 / BOUND_BLOCK_S:g} Hz)")  # fmt: skip


def _predictability(spec) -> dict | None:
    """The optimal linear predictor's pad error at 1 s and 2 s (the floor under every method); None, with a
    warning, for a deck rate the bound cannot take."""
    from specfuse.evaluation.bound import predictability_bound

    if (why := _bound_blocks_fit(spec)) is not None:
        warnings.warn(f"{spec.name}: no predictability bound: {why}", InputWarning, stacklevel=2)
        return None
    bound = predictability_bound(spec, horizons_s=(1.0, 2.0))
    return {f"pad_bound_{h:g}s_cm": float(100.0 * e) for h, e in zip(bound.horizons_s, bound.pad_rmse_norm)}


def _export_metadata(record) -> dict:
    world = record.world
    return {
        "scenario": world.scenario.model_dump(mode="json"),
        "seed": world.seed,
        "rate_hz": world.scenario.deck_imu.rate_hz,
        "pad_offset_m": world.pad_offset_m.tolist(),
        "imu_offset_m": world.imu_offset_m.tolist(),
        "heading_rad": world.vessel.heading_rad,
        "speed_mps": world.vessel.speed_mps,
    }


@app.command()
def wind(
    scenario: ScenarioOpt = "paper-sim",
    duration: DurationOpt = 600.0,
    seed: SeedOpt = 1,
    as_json: JsonOpt = False,
    plot: PlotOpt = None,
    name: NameOpt = None,
) -> None:
    """Simulate the wind (mean, Dryden turbulence, gusts); report its mean and per-axis std."""
    from specfuse.world.build import build_world
    from specfuse.world.records import record_wind

    _plot_path(plot)
    spec = load_scenario(scenario, name)
    _world_duration(spec, duration)
    if duration < 1.0:
        raise InputError(f"--duration {duration:g} s is under the 1 s a wind record needs for a mean and a spread")
    record = record_wind(build_world(spec, seed, duration))
    if plot is not None:
        from specfuse.plots import plot_wind

        plot_wind(record, plot)
    _emit(record.summary(), as_json, f"wind: {spec.name}, seed {seed}, {duration:g} s")


_LOG_ONLY = {"time_col": "--time", "map_": "--map", "angle_unit": "--angle-unit"}
_BAG_ONLY = {"topic": "--topic", "pad_offset": "--pad-offset", "imu_offset": "--imu-offset", "rate": "--rate"}
_SCENARIO_ONLY = {"scenario": "--scenario", "name": "--name", "seeds": "--seeds", "duration": "--duration"}


def _given(ctx: typer.Context, params: dict[str, str]) -> list[str]:
    """The options of ``params`` the user gave on the command line (not their defaults)."""
    sources = {key: ctx.get_parameter_source(key) for key in params}
    return [opt for key, opt in params.items() if sources[key] is not None and sources[key].name != "DEFAULT"]


@app.command()
def predict(
    ctx: typer.Context,
    scenario: ScenarioOpt = "paper-sim",
    method: Annotated[str, typer.Option(help="specfuse, wiener, wiener-ridges, fft-kf, ar, persistence, or all.")] = "wiener",
    horizon: Annotated[float, typer.Option(help="Horizon of the pad error e_p, s (0 < h <= 3).")] = 1.0,
    duration: DurationOpt = 300.0,
    seeds: Annotated[str, typer.Option(help="Seeds, e.g. 1-10 or 1,4,7.")] = "1",
    warmup: Annotated[float, typer.Option(help="History every method gets before it is scored, s.")] = 90.0,
    as_json: JsonOpt = False,
    plot: PlotOpt = None,
    log: Annotated[Optional[Path], typer.Option(
        help="Score on a recorded deck log instead: CSV/Parquet, a ROS 1 .bag, or a ROS 2 bag (directory, .db3, .mcap).")] = None,
    time_col: Annotated[str, typer.Option("--time", help="Time column of --log, s.")] = "t",
    map_: Annotated[Optional[str], typer.Option("--map", help="DoF=column pairs for --log, e.g. roll=roll_rad.")] = None,
    angle_unit: Annotated[str, typer.Option(help="Unit of angle columns in --log: rad or deg.")] = "rad",
    topic: Annotated[Optional[str], typer.Option(
        help="Bag topics by role: imu=/deck/imu (required), position=/deck/fix, truth=/deck/pose.")] = None,
    pad_offset: Annotated[str, typer.Option(help="Bag: the pad centre from the deck's CG, m, deck FLU: x,y,z.")] = "0,0,0",
    imu_offset: Annotated[str, typer.Option(help="Bag: the deck sensor from the deck's CG, m, deck FLU: x,y,z.")] = "0,0,0",
    rate: Annotated[Optional[float], typer.Option(help="Bag: resample onto this clock, Hz (default: the IMU's median rate).")] = None,
    name: NameOpt = None,
) -> None:
    """Forecast the deck's motion and score methods side by side (pad error, RMSE, calibration, timing)."""
    from specfuse.evaluation.benchmark import run_log, run_scenario
    from specfuse.predict.methods import METHODS

    methods = list(METHODS) if method == "all" else [method]
    if method != "all" and method not in METHODS:
        raise InputError(f"--method {method!r} is not one of {', '.join(METHODS)}, all")
    within("--horizon", horizon, "s", 0.0, 3.0, lo_open=True)
    within("--warmup", warmup, "s", 0.0)
    if log is None and (stray := _given(ctx, {**_LOG_ONLY, **_BAG_ONLY})):
        raise InputError(f"{stray[0]} applies only with --log")
    if log is not None and (stray := _given(ctx, _SCENARIO_ONLY)):
        raise InputError(f"{stray[0]} does not apply with --log (the log is the run)")
    bag = log is not None and _is_bag(log)
    if log is not None and (stray := _given(ctx, _LOG_ONLY if bag else _BAG_ONLY)):
        raise InputError(f"{stray[0]} does not apply to {'a bag' if bag else 'a table'} (--log {log})")
    _plot_path(plot)
    if log is not None:
        if bag:
            run, info = _read_bag(log, topic, pad_offset, imu_offset, rate)
        else:
            from specfuse.evaluation.logs import parse_map, read_log

            run, info = read_log(str(log), time_col, parse_map(map_), angle_unit)
        span = float(np.nanmax(run.t) - np.nanmin(run.t))
        if span < warmup + 10.0:
            raise InputError(f"{log}: {span:.0f} s of data is too short for a {warmup:g} s warm-up (lower --warmup)")
        result, scores = run_log(run, methods, horizon, warmup, label=str(log))
        result["log"] = info.to_dict()
        bound = None
    else:
        from specfuse.world.build import check_record_length

        chosen = seed_list(seeds)
        if duration < warmup + 30.0:
            raise InputError(f"--duration {duration:g} leaves nothing to score after the {warmup:g} s warm-up")
        spec = load_scenario(scenario, name)
        if (why := _bound_blocks_fit(spec)) is not None:
            raise InputError(f"{spec.name}: {why}, and predict scores every method beside it")
        _world_duration(spec, duration)
        check_record_length(spec, duration)
        result, scores, _ = run_scenario(spec, methods, horizon, duration, chosen, warmup)
        bound = result.get("bound")
    if plot is not None:
        from specfuse.plots import plot_prediction

        plot_prediction(scores, bound, plot)
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    else:
        _prediction_table(result)


def _is_bag(path: Path) -> bool:
    from specfuse.evaluation.bags import is_bag

    return is_bag(path)


def _read_bag(path: Path, topic: str | None, pad_offset: str, imu_offset: str, rate: float | None):
    """A bag as a Run, every option checked first (one line naming the option if not)."""
    from specfuse.core.params import DeckGeometry
    from specfuse.evaluation.bags import parse_topics, read_bag

    if not path.exists():
        raise InputError(f"--log {str(path)!r}: no such file or directory")
    topics = parse_topics(topic)
    if rate is not None:
        within("--rate", rate, "Hz", 0.0, 1000.0, lo_open=True)
    geometry = DeckGeometry(vector3("--pad-offset", pad_offset, "m"), vector3("--imu-offset", imu_offset, "m"))
    return read_bag(path, topics, geometry, rate)


def _prediction_table(result: dict) -> None:
    per_method = result.get("methods", {result.get("method", "?"): result})
    table = Table(title=f"prediction: {next(iter(per_method.values()))['scenario']}")
    for col in ("method", "e_p cm", "/ FFT-KF", "heave 1s m", "pitch 1s deg", "1-sigma", "update ms", "forecast ms"):
        table.add_column(col, justify="right")
    for name, r in per_method.items():
        one = r["rmse"].get("1s", {})
        table.add_row(
            name,
            _fmt(r["e_p_cm"]) if r["e_p_cm"] is not None else "-",
            _fmt(r.get("ratio_to_fft_kf")) if r.get("ratio_to_fft_kf") is not None else "-",
            _fmt(one.get("heave_m", float("nan"))),
            _fmt(one.get("pitch_deg", float("nan"))),
            _fmt(r["coverage_1sigma"]),
            _fmt(r["update_ms"]["median"]),
            _fmt(r["forecast_ms"]["median"]),
        )
    Console(width=120).print(table)
    if result.get("bound"):
        typer.echo(f"optimal linear predictor (all twelve deck channels) pad RMS error: {result['bound']['e_p_bound_cm']:.3g} cm")


MethodOpt = Annotated[Optional[str], typer.Option(
    help="Deck predictor of the stack: specfuse, wiener, wiener-ridges, fft-kf, ar, persistence (default: the stack's, wiener).")]
StackOpt = Annotated[Optional[Path], typer.Option("--stack", help="Stack tuning YAML (any fields of `specfuse stack show`).")]
SystemOpt = Annotated[str, typer.Option(
    help="Landing system: specfuse (the full stack), or a baseline: fft-kf, nmpc, mpc-vio (docs/baselines.md).")]


def _trial_config(scenario: str, method: str | None, seed: int, max_time: float | None, gust: float,
                  battery_soc: float, tag_loss: float, deck_list: float, planner: bool | None = None,
                  svr: bool | None = None, stack_file: Path | None = None, name: str | None = None,
                  max_time_option: str = "--max-time", system: str = "specfuse", deck_vibration: float = 0.0,
                  deck_vibration_hz: float = 4.0):  # fmt: skip
    """A TrialConfig from CLI options (degrees converted here); a bad value is one InputError line in the option's units."""
    import math

    from specfuse.core.config import parse, read_yaml_mapping
    from specfuse.predict.methods import METHODS
    from specfuse.scenario import WIND_WARN_MPS
    from specfuse.sim.faults import Faults
    from specfuse.sim.trial import WORLD_FLIGHT_S, TrialConfig
    from specfuse.stack.config import StackConfig, load_stack_config
    from specfuse.stack.systems import SYSTEMS, landing_system

    if system not in SYSTEMS:
        raise InputError(f"--system {system!r} is not one of {', '.join(SYSTEMS)}")
    if method is not None and method not in METHODS:
        raise InputError(f"--method {method!r} is not one of {', '.join(METHODS)}")
    if max_time is not None:
        within(max_time_option, max_time, "s", 0.0, WORLD_FLIGHT_S - 5.0, lo_open=True)
    within("--gust", gust, "m/s", 0.0)
    within("--battery-soc", battery_soc, "", 0.0, 1.0, lo_open=True)
    within("--tag-loss", tag_loss, "s", 0.0)
    within("--deck-list", deck_list, "deg", -90.0, 90.0, lo_open=True, hi_open=True)
    within("--deck-vibration", deck_vibration, "cm", 0.0, 50.0)
    within("--deck-vibration-hz", deck_vibration_hz, "Hz", 0.0, 20.0, lo_open=True)
    if stack_file is not None:
        read_yaml_mapping(check_input_file("--stack", stack_file), what="stack file")  # type, size, encoding
    spec = load_scenario(scenario, name)
    if spec.wind.top_mps + gust > WIND_WARN_MPS and gust > 0:
        warnings.warn(f"--gust {gust:g} m/s on {spec.wind.top_mps:g} m/s of wind is more than a small quadrotor "
                      f"holds station in (about {WIND_WARN_MPS:g} m/s)", InputWarning, stacklevel=2)  # fmt: skip
    faults = parse(Faults, source="fault options", gust_peak_mps=gust, battery_soc=battery_soc, tag_loss_s=tag_loss,
                   deck_list_rad=math.radians(deck_list), deck_vibration_m=deck_vibration / 100.0,
                   deck_vibration_hz=deck_vibration_hz)  # fmt: skip
    base = StackConfig() if stack_file is None else load_stack_config(stack_file)
    chosen = {"method": method, "planner": planner, "velocity_matching": svr}
    options = {"method": "--method", "planner": "--planner", "velocity_matching": "--svr"}
    for key, value in landing_system(system).pinned.items():
        if chosen.get(key) is not None and chosen[key] != value:
            raise InputError(f"{options[key]} {chosen[key]!r} contradicts --system {system}, which flies {key}={value!r}")
    stack = replace(base, **{k: v for k, v in chosen.items() if v is not None})
    patience = {} if max_time is None else {"max_flight_s": max_time}
    return parse(TrialConfig, source="trial options", scenario=spec, seed=seed, system=system, stack=stack,
                 faults=faults, **patience)  # fmt: skip


MaxTimeOpt = Annotated[Optional[float], typer.Option(
    help="Longest flight before the trial is called off, s (default: the trial's patience, 180 s).")]
GustOpt = Annotated[float, typer.Option(help="Fault: a 1-cosine gust of this peak (m/s) from the start of the descent.")]
SocOpt = Annotated[float, typer.Option(help="Fault: battery state of charge at take-off (0-1].")]
TagLossOpt = Annotated[float, typer.Option(help="Fault: the camera sees nothing for this long (s) from the descent.")]
ListOpt = Annotated[float, typer.Option(help="Fault: the deck takes on this list (deg), ramped in from 3 s.")]
VibrationOpt = Annotated[float, typer.Option(
    help="Fault: the deck heaves this much more (cm amplitude) at --deck-vibration-hz, a hull resonance.")]
VibrationHzOpt = Annotated[float, typer.Option(help="Frequency of the --deck-vibration fault, Hz.")]
PlannerOpt = Annotated[Optional[bool], typer.Option(
    "--planner/--no-planner", help="Approach by HPO-RRT* (default) or a level straight line.", show_default=False)]
SvrOpt = Annotated[Optional[bool], typer.Option(
    "--svr/--no-svr", help="Velocity matching by the SVR in the final approach (default) or the forecast alone.",
    show_default=False)]


@app.command()
def land(
    scenario: ScenarioOpt = "paper-sim",
    system: SystemOpt = "specfuse",
    method: MethodOpt = None,
    seed: SeedOpt = 1,
    as_json: JsonOpt = False,
    plot: PlotOpt = None,
    max_time: MaxTimeOpt = None,
    gust: GustOpt = 0.0,
    battery_soc: SocOpt = 1.0,
    tag_loss: TagLossOpt = 0.0,
    deck_list: ListOpt = 0.0,
    deck_vibration: VibrationOpt = 0.0,
    deck_vibration_hz: VibrationHzOpt = 4.0,
    planner: PlannerOpt = None,
    svr: SvrOpt = None,
    stack: StackOpt = None,
    name: NameOpt = None,
    record: Annotated[Optional[Path], typer.Option(
        help="Also write the trial as MCAP with Foxglove schemas (poses, forecast, phases, motors): trial.mcap.")] = None,
) -> None:
    """Fly one landing trial in closed loop and report the touchdown, fail-safe events and timing."""
    from specfuse.sim.trial import run_trial

    _plot_path(plot)
    if record is not None:
        check_output_file("--record", record, (".mcap",), "MCAP recording")
    config = _trial_config(scenario, method, seed, max_time, gust, battery_soc, tag_loss, deck_list, planner, svr, stack,
                           name, system=system, deck_vibration=deck_vibration, deck_vibration_hz=deck_vibration_hz)  # fmt: skip
    if record is not None:
        from specfuse.sim.recording import record_trial

        result = record_trial(config, record)
    else:
        result = run_trial(config)
    if plot is not None:
        from specfuse.plots import plot_landing

        plot_landing(result, plot, config.limits)
    row = result.to_dict()
    if as_json:
        typer.echo(json.dumps(row, indent=2))
        return
    flat = {k: v for k, v in row.items() if k not in ("failsafe_events", "module_ms", "cycle_ms", "failed_on",
                                                       "velocity_matching")}  # fmt: skip
    if row["velocity_matching"]:
        flat["svr_weight"] = row["velocity_matching"]["svr_weight"]
    flat["cycle_ms (median / p99)"] = f"{row['cycle_ms']['median']:.3g} / {row['cycle_ms']['p99']:.3g}"
    _emit(flat, False, f"landing: {row['scenario']}, {row['system']} ({row['method']}), seed {seed}")
    for e in row["failsafe_events"]:
        typer.echo(f"  {e['t_s'] - result.t_start_s:7.2f} s  {e['from']:>9} -> {e['to']:<9} {e['reason']}")


def _scenario_names(values: list[str] | None) -> list[str]:
    """``--scenario`` values, each one name or a comma-separated list (``lake-1,lake-2``), in order, once each."""
    names = [n.strip() for v in values or ["paper-sim"] for n in v.split(",")]
    if not all(names):
        raise InputError(f"--scenario {','.join(values or [])!r} has an empty name")
    return list(dict.fromkeys(names))


def _system_names(text: str | None) -> list[str]:
    """``--systems a,b`` as known landing-system names (``all``: every registered one; default: the full SpecFuse system)."""
    from specfuse.stack.systems import SYSTEMS

    if text is not None and text.strip() == "all":
        return list(SYSTEMS)
    names = list(dict.fromkeys(n.strip() for n in (text or "specfuse").split(",")))
    for n in names:
        if n not in SYSTEMS:
            raise InputError(f"--system {n!r} is not one of {', '.join(SYSTEMS)}")
    return names


def _campaign_seeds(ctx: typer.Context, seeds: str, trials: int | None) -> list[int]:
    if trials is None:
        return seed_list(seeds)
    if _given(ctx, {"seeds": "--seeds"}):
        raise InputError("--trials and --seeds both name the seeds: give one")
    return seed_list(f"1-{trials}", "--trials")


@app.command()
def fly(
    connect: Annotated[str, typer.Option(help="The autopilot's MAVLink 2 link: udp:HOST:PORT (listen), udpout:, tcp:, tcpin:.")],
    deck: Annotated[str, typer.Option(help="The deck unit's MAVLink 2 stream, same forms as --connect.")],
    scenario: Annotated[str, typer.Option("--scenario", "-s", help="Preset or YAML whose deck sensor and pad geometry the stack is told.")] = "paper-sim",
    method: MethodOpt = None,
    stack: StackOpt = None,
    max_time: MaxTimeOpt = None,
    connect_timeout: Annotated[float, typer.Option(help="Wait this long for the vehicle's first HEARTBEAT, s.")] = 10.0,
    heartbeat_timeout: Annotated[float, typer.Option(help="Hold after this long without the vehicle's HEARTBEAT, s.")] = 1.5,
    state_timeout: Annotated[float, typer.Option(help="Hold after this long without the vehicle's state (HIGHRES_IMU), s.")] = 0.5,
    as_json: JsonOpt = False,
) -> None:
    """Fly the onboard stack on a PX4 (offboard) or ArduPilot (GUIDED) vehicle over MAVLink 2; arms nothing."""
    from specfuse.bridge.bridge import BridgeConfig, MavlinkBridge
    from specfuse.bridge.link import Link, open_link
    from specfuse.core.config import parse
    from specfuse.stack.compose import build_stack

    within("--connect-timeout", connect_timeout, "s", 0.0, 3600.0, lo_open=True)
    within("--heartbeat-timeout", heartbeat_timeout, "s", 0.0, 60.0, lo_open=True)
    within("--state-timeout", state_timeout, "s", 0.0, 60.0, lo_open=True)
    config = _trial_config(scenario, method, 1, max_time, 0.0, 1.0, 0.0, 0.0, stack_file=stack)
    bridge_config = parse(BridgeConfig, source="fly options", connect_timeout_s=connect_timeout,
                          heartbeat_timeout_s=heartbeat_timeout, state_timeout_s=state_timeout,
                          max_flight_s=config.max_flight_s)  # fmt: skip
    vehicle_link = Link(open_link(connect, "--connect"), connect, bind_on_heartbeat=True)
    deck_link = Link(open_link(deck, "--deck"), deck, bind_on_heartbeat=False)
    vessel = config.scenario.vessel
    from specfuse.core.params import DeckGeometry

    onboard = build_stack(config.stack, config.vehicle.vehicle, config.scenario.deck_imu.sensor_model(),
                          DeckGeometry(vessel.pad_offset_m, vessel.imu_offset_m), config.sensors.camera_offset_body_m)  # fmt: skip
    try:
        report = MavlinkBridge(onboard, vehicle_link, deck_link, bridge_config, config.stack.dt_s).run().to_dict()
    finally:
        onboard.close()
        vehicle_link.close()
        deck_link.close()
    if as_json:
        typer.echo(json.dumps(report, indent=2))
    else:
        flat = {k: v for k, v in report.items() if k != "events"}
        _emit(flat, False, f"fly: {connect}, deck {deck}")
        for e in report["events"]:
            typer.echo(f"  {e['t_s'] - (report['t_start_s'] or 0.0):7.2f} s  {e['from']:>9} -> {e['to']:<9} {e['reason']}")
    if report["outcome"] != "landed":
        raise typer.Exit(3)


@app.command()
def campaign(
    ctx: typer.Context,
    scenario: Annotated[Optional[list[str]], typer.Option(
        "--scenario", "-s", help="Preset names or scenario YAML paths, repeated or comma-separated (default paper-sim).")] = None,
    systems: Annotated[Optional[str], typer.Option(
        "--systems", "--system", help="Landing systems, comma-separated (specfuse,fft-kf), or all (default specfuse).")] = None,
    seeds: Annotated[str, typer.Option(help="Seeds, e.g. 1-50 or 1,4,7.")] = "1-10",
    trials: Annotated[Optional[int], typer.Option(min=1, help="Trials per scenario and system: seeds 1-N (instead of --seeds).")] = None,
    out: Annotated[Optional[Path], typer.Option(
        help="Folder for the Parquet results (DIR/trials); trials already stored there under the same key are skipped.")] = None,
    workers: Annotated[int, typer.Option(min=0, help="Local processes (0: one per core).")] = 0,
    dask: Annotated[Optional[str], typer.Option(help="Run on this Dask scheduler (e.g. tcp://10.0.0.5:8786) instead.")] = None,
    as_json: JsonOpt = False,
    method: MethodOpt = None,
    max_time: MaxTimeOpt = None,
    warmup: Annotated[float, typer.Option(help="Deck history the stack has seen before take-off, s.")] = 300.0,
    planner: PlannerOpt = None,
    svr: SvrOpt = None,
    stack: StackOpt = None,
    name: NameOpt = None,
    record_failed: Annotated[Optional[Path], typer.Option(
        help="Fly each failed trial again (same seed, same flight) and record it as DIR/seed-N.mcap.")] = None,
) -> None:
    """Many seeded landing trials of several scenarios and systems; parallel, stored as Parquet, resumable."""
    from specfuse.sim.campaign import CampaignInterrupted, run_campaign
    from specfuse.sim.runners import make_runner

    chosen = _campaign_seeds(ctx, seeds, trials)
    scenarios, names = _scenario_names(scenario), _system_names(systems)
    if name is not None and len(scenarios) > 1:
        raise InputError("--name applies to one --scenario, not to several")
    within("--warmup", warmup, "s", 0.0, 3600.0)
    if out is not None:
        check_output_dir("--out", out)
    if record_failed is not None:
        check_output_dir("--record-failed", record_failed)
    if dask is not None and _given(ctx, {"workers": "--workers"}):
        raise InputError("--workers applies to the local processes, not with --dask (the cluster has its workers)")
    cores = os.cpu_count() or 1
    if workers > MAX_WORKERS_PER_CORE * cores:
        raise InputError(f"--workers {workers}: at most {MAX_WORKERS_PER_CORE * cores} ({MAX_WORKERS_PER_CORE} per core of "
                         f"the {cores} here); each process flies a whole trial at full speed")  # fmt: skip
    bases = [replace(_trial_config(sc, method, chosen[0], max_time, 0.0, 1.0, 0.0, 0.0, planner, svr, stack, name,
                                   system=s), warmup_s=warmup) for sc in scenarios for s in names]  # fmt: skip
    runner = make_runner(workers or None, dask, len(bases) * len(chosen))
    progress = _CampaignProgress(len(bases) * len(chosen), enabled=not as_json)
    try:
        with progress, _sigterm_as_interrupt():
            result = run_campaign(bases, chosen, runner, out, on_result=progress.add)
    except CampaignInterrupted as stop:
        where = f"stored in {out}" if out is not None else "done, and not stored (no --out)"
        typer.echo(f"interrupted: {stop.done} of {stop.total} trials {where} ({stop.flown} flown now)", err=True)
        if out is not None:
            typer.echo(f"resume with: specfuse {shlex.join(ctx.obj['argv'])}" if ctx.obj else "resume with the same command",
                       err=True)  # fmt: skip
        raise typer.Exit(130) from None
    except KeyboardInterrupt:  # before the first trial (reading the stored ones)
        typer.echo("interrupted before any trial was flown", err=True)
        raise typer.Exit(130) from None
    if record_failed is not None:
        _record_failed(bases, result.rows, record_failed)
    _campaign_report(result, out, runner.name, as_json)


def _record_failed(bases: list, rows: list[dict], folder: Path) -> None:
    """Record every failed trial of ``rows`` again, one MCAP file per trial (a trial repeats exactly)."""
    from specfuse.sim.recording import record_trial

    by_key = {(b.scenario.name, b.system): b for b in bases}
    failed = [r for r in rows if not r["success"]]
    folder.mkdir(parents=True, exist_ok=True)
    for r in failed:
        name = f"seed-{r['seed']}.mcap" if len(bases) == 1 else f"{r['scenario']}-{r['system']}-seed-{r['seed']}.mcap"
        record_trial(replace(by_key[(r["scenario"], r["system"])], seed=r["seed"]), folder / name)
    typer.echo(f"recorded {len(failed)} failed trial(s) in {folder}", err=True)


def _campaign_report(result, out: Path | None, where: str, as_json: bool) -> None:
    """The campaign's summary per scenario and system: one JSON object, or a table and a line."""
    from specfuse.sim.campaign import summarise

    groups: dict[tuple[str, str], list[dict]] = {}
    for r in result.rows:
        groups.setdefault((r["scenario"], r["system"]), []).append(r)
    summaries = [{"scenario": sc, "system": sy, **summarise(rows)} for (sc, sy), rows in groups.items()]
    if as_json:
        typer.echo(json.dumps({"summary": summaries, "flown": result.flown, "kept": result.kept,
                               "distrusted": result.distrusted, "others": result.others, "trials": result.rows},
                              indent=2))  # fmt: skip
        return
    table = Table(title=f"landing campaign: {len(result.rows)} trials")
    for col in ("scenario", "system", "trials", "success", "95 % interval", "deviation cm", "time s", "e_p 1s cm",
                "cycle ms"):  # fmt: skip
        table.add_column(col, justify="right")
    for s in summaries:
        low, high = s["success_rate_ci95"]
        table.add_row(s["scenario"], s["system"], str(s["trials"]), f"{s['success_rate']:.1%}", f"{low:.1%}-{high:.1%}",
                      *("-" if s[k] is None else _fmt(s[k]) for k in
                        ("mean_deviation_cm", "mean_landing_time_s", "mean_prediction_error_cm", "cycle_ms_median")))  # fmt: skip
    Console(width=120).print(table)
    stored = f"; results in {out}" if out is not None else ""
    others = f" (beside {result.others} trials of other scenarios or systems)" if result.others else ""
    typer.echo(f"{result.flown} trials flown on {where}, {result.kept} read back{stored}{others}")


class _CampaignProgress:
    """A progress bar on stderr (a terminal only): trials done, success so far per system, time left."""

    def __init__(self, total: int, enabled: bool) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        console = Console(stderr=True)
        self._bar = Progress(TextColumn("trials"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rates]}"),
                             TextColumn("left"), TimeRemainingColumn(), console=console,
                             disable=not (enabled and console.is_terminal))  # fmt: skip
        self._task = self._bar.add_task("trials", total=total, rates="", start=False)
        self._wins: dict[str, list[int]] = {}
        self._started = False

    def __enter__(self) -> _CampaignProgress:
        self._bar.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self._bar.__exit__(*exc)

    def add(self, row: dict, fresh: bool) -> None:
        """Count one finished trial (``fresh``: flown now; else read back, which the time left ignores)."""
        wins = self._wins.setdefault(row["system"], [0, 0])
        wins[0] += bool(row["success"])
        wins[1] += 1
        rates = "  ".join(f"{s} {w / n:.1%}" for s, (w, n) in self._wins.items())
        if fresh and not self._started:  # the clock starts at the first trial flown, not at the ones read back
            self._started = True
            self._bar.reset(self._task, completed=self._bar.tasks[0].completed, rates=rates)
        self._bar.update(self._task, advance=1, rates=rates)


@contextmanager
def _sigterm_as_interrupt():
    """While the block runs, SIGTERM (a batch system's stop) stops it as Ctrl-C does."""
    def interrupt(signum, frame):  # noqa: ANN001 - signal's handler signature
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@app.command()
def report(
    out: Annotated[Path, typer.Argument(help="A campaign's --out folder (its trials/ dataset).")],
) -> None:
    """Write OUT/report.md (Tables I-IV, failure breakdown) and OUT/figures/*.png from the campaign's dataset alone."""
    from specfuse.evaluation.report import write_report

    if not out.is_dir():
        raise InputError(f"{str(out)!r} is not a folder (give a campaign's --out)")
    target, figures = write_report(out)
    typer.echo(f"report written to {target} with {len(figures)} figures in {target.parent / 'figures'}")


@app.command()
def bench(
    scenario: ScenarioOpt = "paper-sim",
    seed: SeedOpt = 1,
    flight: Annotated[float, typer.Option(help="Flight time of the timed trial, s.")] = 30.0,
    as_json: JsonOpt = False,
    name: NameOpt = None,
) -> None:
    """Time the onboard loop in a fresh process, paced to the wall clock: median and p99 ms per module, peak memory."""
    from specfuse.sim.timing import onboard_timing

    config = replace(_trial_config(scenario, None, seed, flight, 0.0, 1.0, 0.0, 0.0, name=name,
                                   max_time_option="--flight"), realtime=True)  # fmt: skip
    result = {"scenario": config.scenario.name, "seed": seed, **onboard_timing(config)}
    if as_json:
        typer.echo(json.dumps(result, indent=2))
        return
    table = Table(title=f"onboard loop: {result['scenario']}, seed {seed} (ms)")
    for col in ("module", "median", "p99"):
        table.add_column(col, justify="right")
    for name, v in result.items():
        if isinstance(v, dict):
            table.add_row(name, _fmt(v["median"]), _fmt(v["p99"]))
    Console(width=100).print(table)
    typer.echo(f"peak RSS {result['peak_rss_mb']} MB; trial wall time {result['wall_s']} s")


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="Folder for the figures.")] = Path("out"),
    seeds: Annotated[str, typer.Option(help="Seeds of the landing campaign.")] = "1-6",
) -> None:
    """The main job on the embedded defaults: a short landing campaign on paper-sim, with figures."""
    check_output_dir("--out", out)
    seed_list(seeds)
    out.mkdir(parents=True, exist_ok=True)
    sea(scenario="paper-sim", duration=300.0, seed=1, as_json=False, plot=out / "sea.png", export=None, name=None)
    if code := main(["campaign", "--scenario", "paper-sim", "--seeds", seeds]):
        raise typer.Exit(code)
    land(scenario="paper-sim", method=None, seed=5, as_json=False, plot=out / "landing.png", max_time=None,
         gust=0.0, battery_soc=1.0, tag_loss=0.0, deck_list=0.0, planner=None, svr=None, stack=None, name=None,
         record=None)  # fmt: skip
    typer.echo(f"figures written to {out / 'sea.png'} and {out / 'landing.png'}")


@scenario_app.command("list")
def scenario_list() -> None:
    """List the shipped presets with their descriptions."""
    for name in preset_names():
        typer.echo(f"{name:14s} {load_scenario(name).description}")


@scenario_app.command("show")
def scenario_show(name: Annotated[str, typer.Argument(help="Preset name or YAML path.")]) -> None:
    """Print a scenario as YAML (all fields, defaults included; no name, which a file takes from its own) to copy, edit and pass back."""
    typer.echo(load_scenario(name).to_yaml(), nl=False)


@stack_app.command("show")
def stack_show(path: Annotated[Optional[Path], typer.Argument(help="A stack YAML to validate and print in full.")] = None) -> None:
    """Print the stack's tuning as YAML (every field; the defaults, or a file's values over them) to edit and pass to --stack."""
    from specfuse.core.config import read_yaml_mapping
    from specfuse.stack.config import StackConfig, load_stack_config

    if path is not None:
        read_yaml_mapping(check_input_file("stack file", path), what="stack file")  # type, size, encoding
    typer.echo((StackConfig() if path is None else load_stack_config(path)).to_yaml(), nl=False)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001 - warnings' hook
    """An InputWarning as one ``warning:`` line on stderr; any other warning as Python shows it."""
    if issubclass(category, InputWarning):
        typer.echo(f"warning: {message}", err=True)
    else:
        sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))


def main(argv: list[str] | None = None) -> int:
    """Entry point: run the app and turn every user error into one line and exit code 2."""
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _run(argv)


def _run(argv: list[str] | None) -> int:
    try:
        code = app(args=argv, standalone_mode=False, obj={"argv": list(sys.argv[1:] if argv is None else argv)})
    except InputError as exc:
        typer.echo(f"error: {exc}", err=True)
        return 2
    except typer.Abort:
        typer.echo("error: aborted", err=True)
        return 130
    except typer.Exit as exc:
        return exc.exit_code
    except TyperException as exc:
        typer.echo(f"error: {exc.format_message()}", err=True)
        return 2
    except OSError as exc:
        typer.echo(f"error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "), err=True)
        return 2
    except MemoryError:  # the budget checks refuse what they foresee; this is the last line for the rest
        typer.echo("error: out of memory: ask for less (a shorter --duration, fewer components or seeds)", err=True)
        return 2
    return code if isinstance(code, int) else 0  # click hands back a typer.Exit's code without standalone mode


if __name__ == "__main__":
    sys.exit(main())
