"""One landing trial: the world, the plant and its sensors in closed loop with the onboard stack.

Timeline (world time): the deck sensor has streamed for ``warmup_s`` before take-off, so the
predictor starts the flight with that much history (it runs on the ship's computer from
power-on). The UAV starts hovering ``start_offset_m`` from the pad (vessel axes: astern,
port, up) moving with the vessel, and flies until touchdown, ``max_flight_s``, a crash, or a
latched battery fail-safe. Deck samples reach the stack ``link_latency_s`` after they are
taken. Every 20 ms the sensors sample the truth, the stack computes motor commands and the
plant integrates them; after each step the leg tips are checked against the deck plane.

Pad truth on the control grid is computed once for the whole flight (one vectorised call).
"""

from __future__ import annotations

import math
import resource
import time
from dataclasses import dataclass, field, replace

import numpy as np

from specfuse.control.stack import MATCHED_PHASES, OnboardStack, StackConfig
from specfuse.control.supervisor import Phase
from specfuse.errors import InputError
from specfuse.predict.deck import DeckGeometry
from specfuse.scenario import Scenario
from specfuse.sim.faults import Faults, ListingVessel
from specfuse.sim.touchdown import Touchdown, TouchdownLimits, evaluate_touchdown, gear_clearance_m, over_landing_area
from specfuse.vehicle.quadrotor import POSITION, QUATERNION, VELOCITY, X40, Quadrotor, QuadrotorParams
from specfuse.vehicle.sensors import UavSensors, UavSensorSpec
from specfuse.world.build import World, build_world
from specfuse.world.vessel import DeckState
from specfuse.world.wind import Gust

_BATTERY_NOISE_V = 0.02
WORLD_FLIGHT_S = 605.0
"""Flight time every world is realised for (the wind's realisation depends on its length, so a
fixed length keeps a seed's world the same whatever ``max_flight_s``); flights are capped below it."""
MAX_FLIGHT_S = 180.0
"""Default patience: the longest flight before a trial is called off (``timeout``). The X40 hovers
on 11 A from its 5 A h pack, about 27 min, so 3 min of waiting for a calm deck costs 11 % of it; a
real vehicle would wait while its battery fail-safe allows, a simulated campaign needs an end."""
PRIME_S = 30.0
"""Pre-flight seconds the stack's velocity matcher observes the pad (its SVR learns from 20 s)."""
_HOVER_END_S = 3.0
"""A latched battery fail-safe ends the trial after this long in hover (the outcome is known)."""


@dataclass(frozen=True)
class TrialConfig:
    """One trial: the scenario, the seed, the stack and the faults."""

    scenario: Scenario
    seed: int
    stack: StackConfig = field(default_factory=StackConfig)
    sensors: UavSensorSpec = field(default_factory=UavSensorSpec)
    vehicle: QuadrotorParams = X40
    faults: Faults = field(default_factory=Faults)
    limits: TouchdownLimits = field(default_factory=TouchdownLimits)
    warmup_s: float = 300.0
    max_flight_s: float = MAX_FLIGHT_S
    start_offset_m: tuple[float, float, float] = (-6.0, 2.0, 4.0)
    link_latency_s: float = 0.05
    realtime: bool = False
    """Pace the flight to the wall clock (each cycle starts no earlier than its simulated time):
    background work, such as the SVR's refits every 2 s, then competes with the control cycle as
    on a vehicle rather than ~5x more often, as in a simulation run as fast as it can."""

    def __post_init__(self) -> None:
        checks = (("warmup_s", self.warmup_s, 0.0 <= self.warmup_s <= 3600.0, "in [0, 3600]"),
                  ("max_flight_s", self.max_flight_s, 0.0 < self.max_flight_s <= WORLD_FLIGHT_S - 5.0, "in (0, 600]"),
                  ("link_latency_s", self.link_latency_s, 0.0 <= self.link_latency_s <= 1.0, "in [0, 1]"))  # fmt: skip
        for name, value, ok, rule in checks:
            if not (math.isfinite(value) and ok):
                raise InputError(f"trial: {name}={value!r} is invalid; it must be {rule}")


@dataclass(frozen=True)
class TrialLog:
    """Time series of a trial on the control grid (truth unless named ``est``)."""

    t_s: np.ndarray
    uav_m: np.ndarray
    uav_est_m: np.ndarray
    pad_m: np.ndarray
    reference_m: np.ndarray
    phase: tuple[str, ...]
    p_conf: np.ndarray


@dataclass(frozen=True)
class TrialResult:
    """The outcome, its metrics and the log."""

    config: TrialConfig
    outcome: str
    touchdown: Touchdown | None
    landing_time_s: float | None
    prediction_error_cm: float | None
    events: tuple[dict, ...]
    cycle_ms: dict[str, dict[str, float]]
    wall_s: float
    warmup_wall_s: float
    log: TrialLog
    velocity_matching: dict | None = None

    @property
    def success(self) -> bool:
        return self.touchdown is not None and self.touchdown.success

    def to_dict(self) -> dict:
        """The JSON of ``specfuse land --json``."""
        td = self.touchdown
        rnd = lambda v, n=3: None if v is None else round(float(v), n)  # noqa: E731
        return {
            "scenario": self.config.scenario.name,
            "method": self.config.stack.method,
            "seed": self.config.seed,
            "success": self.success,
            "outcome": self.outcome,
            "failed_on": list(td.failed_on) if td else [],
            "landing_deviation_cm": rnd(td and td.deviation_m * 100.0, 2),
            "attitude_error_deg": rnd(td and math.degrees(td.attitude_error_rad), 2),
            "touchdown_rel_speed_mps": rnd(td and td.normal_speed_mps),
            "touchdown_tangential_speed_mps": rnd(td and td.tangential_speed_mps),
            "landing_time_s": rnd(self.landing_time_s, 2),
            "prediction_error_cm": rnd(self.prediction_error_cm, 2),
            "prediction_horizon_s": 1.0,
            "failsafe_events": list(self.events),
            "cycle_ms": self.cycle_ms["cycle"],
            "module_ms": {k: v for k, v in self.cycle_ms.items() if k != "cycle"},
            "velocity_matching": self.velocity_matching,
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1),
            "wall_s": round(self.wall_s, 3),
            "flight_wall_s": round(self.wall_s - self.warmup_wall_s, 3),
        }


def _faulty_world(config: TrialConfig, duration_s: float) -> World:
    world = build_world(config.scenario, config.seed, duration_s)
    f = config.faults
    if f.deck_list_rad:
        vessel = ListingVessel(world.vessel, f.deck_list_rad, config.warmup_s + f.deck_list_start_s, f.deck_list_ramp_s)
        world = replace(world, vessel=vessel)
    return world


def run_trial(config: TrialConfig) -> TrialResult:
    """Simulate one landing trial (deterministic for a given config)."""
    wall0 = time.perf_counter()
    world = _faulty_world(config, config.warmup_s + WORLD_FLIGHT_S)
    quad = Quadrotor(config.vehicle)
    geometry = DeckGeometry(world.pad_offset_m, world.imu_offset_m)
    stack = OnboardStack(config.stack, quad, config.scenario.deck_imu, geometry,
                         np.asarray(config.sensors.camera_offset_body_m))  # fmt: skip
    try:
        return _fly(config, world, quad, stack, wall0)
    finally:
        stack.close()


def _fly(config: TrialConfig, world: World, quad: Quadrotor, stack: OnboardStack, wall0: float) -> TrialResult:
    """The trial's timeline (module docstring) with the stack built."""
    dt = config.stack.dt_s
    steps = int(round(config.max_flight_s / dt))
    t_start = config.warmup_s
    sensor_seed, start_seed, battery_seed = np.random.SeedSequence([config.seed, 0x5F]).spawn(3)
    sensors = UavSensors(config.sensors, np.random.default_rng(sensor_seed), dt)
    battery_rng = np.random.default_rng(battery_seed)

    deck = world.deck_imu()
    arrive = deck.t + config.link_latency_s
    k_deck = int(np.searchsorted(arrive, t_start, side="right"))
    # The last PRIME_S before take-off also go through the velocity matcher, one cycle at a time.
    n_prime = int(round(min(PRIME_S, t_start) / dt))
    fed = 0
    for tick in t_start - dt * np.arange(n_prime, 0, -1):
        k = int(np.searchsorted(arrive, tick, side="right"))
        for i in range(fed, k):
            stack.feed_deck(float(deck.t[i]), deck.values[i])
        fed = k
        stack.observe_pad(float(tick))
    for i in range(fed, k_deck):
        stack.feed_deck(float(deck.t[i]), deck.values[i])
    warmup_wall = time.perf_counter() - wall0

    grid = t_start + np.arange(steps + 1) * dt
    pad_truth = world.pad(grid)
    heading = world.vessel.heading_rad
    c, s = math.cos(heading), math.sin(heading)
    ox, oy, oz = config.start_offset_m
    start = pad_truth.position[0] + np.array([c * ox - s * oy, s * ox + c * oy, oz])
    state = quad.hover_state(start, yaw_rad=heading, soc=config.faults.battery_soc)
    state[VELOCITY] = world.vessel.speed_mps * np.array([c, s, 0.0])
    noisy_start = start + np.random.default_rng(start_seed).normal(0.0, config.sensors.gnss_noise_m, 3)
    stack.start(t_start, noisy_start, state[VELOCITY], state[QUATERNION])

    f = config.faults
    trigger = Phase(f.trigger_phase)
    gust: Gust | None = None
    tag_blackout_until = -math.inf
    triggered = False

    def wind_fn(times: np.ndarray, pos: np.ndarray) -> np.ndarray:
        w = world.wind(times, pos)
        if gust is not None:
            w[:, :2] += gust.speed(times)[:, None] * np.array([math.cos(gust.direction_rad), math.sin(gust.direction_rad)])
        return w

    log_uav, log_est, log_ref, log_phase, log_conf = [], [], [], [], []
    final_refs: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # final approach: times, reference v, without the SVR
    timings: dict[str, list[float]] = {}
    forecasts: list[tuple[float, np.ndarray]] = []
    touchdown: Touchdown | None = None
    outcome = "timeout"
    battery_hover_since: float | None = None
    flight_wall0 = time.perf_counter()
    for k in range(steps):
        t = float(grid[k])
        if config.realtime:
            time.sleep(max(0.0, flight_wall0 + k * dt - time.perf_counter()))
        normal = pad_truth.rotation[k][:, 2]
        sf = quad.specific_force_body(state, wind_fn(np.array([t]), state[POSITION])[0])
        frame = sensors.sample(t, state, sf, pad_truth.position[k], normal)
        if t < tag_blackout_until:
            frame = replace(frame, tags=())
        k_end = int(np.searchsorted(arrive, t, side="right"))
        samples = [(float(deck.t[i]), deck.values[i]) for i in range(k_deck, k_end)]
        k_deck = k_end
        battery_v = quad.battery_voltage_v(state) + float(battery_rng.normal(0.0, _BATTERY_NOISE_V))
        out = stack.cycle(t, frame, samples, battery_v)
        for name, value in out.timings_ms.items():
            timings.setdefault(name, []).append(value)
        if out.pad_forecast_1s_m is not None:
            forecasts.append((t + 1.0, out.pad_forecast_1s_m))
        log_uav.append(state[POSITION].copy())
        log_est.append(stack.estimator.estimate.position_m)
        log_ref.append(out.reference_m)
        log_phase.append(out.phase.value)
        log_conf.append(out.p_conf)
        if out.phase in MATCHED_PHASES and out.reference_velocity_mps is not None:
            ahead = out.reference_times_s - out.reference_times_s[0] <= _MATCHED_AHEAD_S + 1e-9
            final_refs.append((out.reference_times_s[ahead], out.reference_velocity_mps[ahead], out.unmatched_velocity_mps[ahead]))
        if out.phase is trigger and not triggered:
            triggered = True
            if f.gust_peak_mps:
                direction = config.scenario.wind.direction_deg * math.pi / 180.0
                direction = direction if f.gust_direction_rad is None else f.gust_direction_rad
                gust = Gust(t + f.gust_delay_s, f.gust_duration_s, f.gust_peak_mps, direction)
            if f.tag_loss_s:
                tag_blackout_until = t + f.tag_loss_s

        nxt = quad.step(state, out.motor_thrusts_n, dt, wind_fn, t)
        c0 = gear_clearance_m(quad, state, pad_truth.position[k], normal)
        c1 = gear_clearance_m(quad, nxt, pad_truth.position[k + 1], pad_truth.rotation[k + 1][:, 2])
        if c1 <= 0.0 and over_landing_area(nxt[POSITION], pad_truth.position[k + 1], pad_truth.rotation[k + 1]):
            frac = min(max(c0 / (c0 - c1), 0.0), 1.0) if c0 > c1 else 1.0
            contact = state + frac * (nxt - state)
            contact[QUATERNION] /= np.linalg.norm(contact[QUATERNION])
            touchdown = evaluate_touchdown(quad, world.vessel, world.pad_offset_m, t + frac * dt, contact, config.limits)
            stack.supervisor.land(touchdown.t_s, "gear on deck")
            outcome = "landed" if touchdown.success else "landed outside the envelope"
            break
        state = nxt
        _, qx, qy, _ = state[QUATERNION]
        upright = 1.0 - 2.0 * (qx * qx + qy * qy)  # body z . world z
        if upright < 0.0 or not np.isfinite(state).all():
            outcome = "crash"
            break
        if out.phase is Phase.HOVER and stack.supervisor.events and "battery" in stack.supervisor.events[-1].reason:
            battery_hover_since = t if battery_hover_since is None else battery_hover_since
            if t - battery_hover_since >= _HOVER_END_S:
                outcome = "hover (battery)"
                break
    else:
        final = stack.supervisor.phase
        outcome = final.value if final in (Phase.HOVER, Phase.WAVE_OFF) else "timeout"

    n_log = len(log_uav)
    pred_err = None
    if forecasts:
        t_f = np.array([tf for tf, _ in forecasts])
        keep = t_f <= grid[n_log - 1] + 1.0 if n_log else t_f < 0
        truth = world.pad(t_f[keep]).position
        est = np.array([p for _, p in forecasts])[keep]
        if len(est):
            pred_err = float(np.mean(np.linalg.norm(est - truth, axis=1)) * 100.0)
    timings.update({name: v for name, v in stack.planner_ms.items() if v})  # the planner's own calls
    summary = {
        name: {"median": round(float(np.median(v)), 4), "p99": round(float(np.percentile(v, 99)), 4)}
        for name, v in timings.items()
    }
    log = TrialLog(grid[:n_log], np.array(log_uav), np.array(log_est), pad_truth.position[:n_log], np.array(log_ref),
                   tuple(log_phase), np.array(log_conf))  # fmt: skip
    return TrialResult(
        config=config,
        outcome=outcome,
        touchdown=touchdown,
        landing_time_s=None if touchdown is None else touchdown.t_s - t_start,
        prediction_error_cm=pred_err,
        events=tuple(e.to_dict() for e in stack.supervisor.events),
        cycle_ms=summary,
        wall_s=time.perf_counter() - wall0,
        warmup_wall_s=warmup_wall,
        log=log,
        velocity_matching=_matching_summary(stack, pad_truth, final_refs),
    )


_MATCHED_AHEAD_S = 0.5
"""How far along each cycle's reference its velocity is compared with the truth, s (the SVR's
correction is zero at the first state, where its prediction is anchored on the latest observation)."""


def _matching_summary(stack: OnboardStack, pad_truth: DeckState, final_refs: list) -> dict | None:
    """The velocity matcher at the end of the flight (the SVR's weight, both RMS errors against the
    nowcast) and, against the truth, the reference velocity's tangential error over the final approach.

    ``reference_tangential_rmse_mps``: RMS, over the cycles in ``descend``/``touchdown`` and each one's
    reference states up to ``_MATCHED_AHEAD_S`` ahead, of the deck-plane part of (reference velocity -
    true pad velocity at that state's time), with the SVR's correction (``svr``) and without it
    (``forecast``). Both come from the same cycles of the same flight, so their difference is the
    SVR's effect on the velocity the MPC is asked to fly, free of the trial-to-trial spread that a
    comparison of touchdowns carries. The truth is the flight's own pad truth on the control grid,
    interpolated linearly (at 20 ms a relative error of about 1e-4 for 4-8 s waves); reference states
    past the grid's end are left out.
    """
    m = stack.matcher
    if m is None:
        return None
    forecast, svr = m.rmse_mps
    out = {"svr_weight": round(m.weight, 3), "forecast_rmse_mps": round(forecast, 4), "svr_rmse_mps": round(svr, 4)}
    if final_refs:
        times, matched, plain = (np.concatenate(parts) for parts in zip(*final_refs))
        inside = times <= pad_truth.t[-1]
        times, grid = times[inside], pad_truth.t
        v_pad = np.column_stack([np.interp(times, grid, pad_truth.velocity[:, i]) for i in range(3)])
        normal = np.column_stack([np.interp(times, grid, pad_truth.rotation[:, i, 2]) for i in range(3)])

        def tangential_rms(v: np.ndarray) -> float:
            e = v[inside] - v_pad
            e -= np.sum(e * normal, axis=1, keepdims=True) * normal
            return round(float(np.sqrt(np.mean(np.sum(e * e, axis=1)))), 5)

        out["reference_tangential_rmse_mps"] = {"svr": tangential_rms(matched), "forecast": tangential_rms(plain),
                                                "cycles": len(final_refs)}  # fmt: skip
    return out

