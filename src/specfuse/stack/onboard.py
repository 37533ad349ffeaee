"""The onboard stack: sensor outputs in, motor commands out, one 50 Hz cycle at a time.

Each cycle runs, in order and timed separately:

``predict``  feed the deck samples that arrived over the radio link to the
             :class:`~specfuse.predict.deck.DeckPredictor`; forecast the pad over the controller's
             horizon (plus the 1 s point the prediction error is scored at); add the tag offset;
``estimate`` propagate the UAV estimator with this cycle's IMU sample, apply delayed GNSS fixes,
             then the tag fixes (each against the estimate at its capture time);
``plan``     the supervisor picks the phase from the stack's own estimates, the guidance turns
             it into a reference;
``svr``      the velocity matcher records the pad's velocity, retrains its SVR in the background
             and, in ``descend`` and ``touchdown``, shifts the reference toward the SVR's pad velocity
             by its measured skill (:mod:`specfuse.control.velocity_matching`);
``mpc``      the receding-horizon QP (OSQP, warm-started) gives the acceleration to fly;
``control``  the geometric attitude controller turns it into four motor thrusts.

The stack never sees the truth: only :class:`~specfuse.core.messages.SensorFrame`, the deck
stream and the battery voltage the autopilot measures. Its parts are handed in (built by
:func:`specfuse.stack.compose.build_stack` from a :class:`~specfuse.stack.config.StackConfig`), so
the same cycle flies every composition: a baseline is a different set of parts, not a fork.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from specfuse.control.attitude import GeometricController
from specfuse.control.guidance import Guidance, PadOutlook, Reference
from specfuse.control.supervisor import Phase, PhaseChange, Rule, Supervisor, SupervisorInputs
from specfuse.control.velocity_matching import VelocityMatcher
from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.interfaces import DeckForecaster, MotionPlanner, PositionController, StateEstimator
from specfuse.core.messages import DeckSample, SensorFrame
from specfuse.core.numerics import uniform_gradient
from specfuse.estimate.environment import EnvironmentEstimate, EnvironmentEstimator
from specfuse.estimate.forecast_check import ForecastCheck, ForecastErrors
from specfuse.estimate.heave import PadHeave
from specfuse.estimate.pad_tracker import PadTracker
from specfuse.plan import Goal, ThreatMap, Trajectory, VesselGeometry
from specfuse.predict.base import NotReadyError
from specfuse.predict.quiescence import DeckAcceleration, LandableOutlook, QuiescenceConfig, landable_outlook
from specfuse.stack.config import StackConfig

__all__ = ["MATCHED_PHASES", "MODULES", "CycleOutput", "OnboardStack", "StackReport", "state_after_commands"]

PREDICTION_SCORE_HORIZON_S = 1.0
"""Horizon at which each cycle's pad forecast is scored (``prediction_error_cm``), s."""

MODULES = ("predict", "estimate", "plan", "svr", "mpc", "control", "cycle")
"""The timed parts of a cycle, in order; ``cycle`` is their sum."""
MATCHED_PHASES = (Phase.DESCEND, Phase.TOUCHDOWN)
"""The phases in which the velocity matcher corrects the reference (the final approach)."""
_PLANNED_PHASES = (Phase.APPROACH, Phase.HOLD)
"""The phases the planner is called in: its trajectory flown in the approach; in a hold, whether it has a path again."""


def state_after_commands(position_m: np.ndarray, velocity_mps: np.ndarray, commands_mps2: np.ndarray,
                         period_s: float) -> np.ndarray:  # fmt: skip
    """The state ``[p, v]`` (6,) after the accelerations ``commands_mps2`` (k, 3), oldest first,
    each held for ``period_s``: where the UAV will be when this cycle's command starts to act, if
    the commands sent over the last actuation delay are the ones acting until then."""
    k = commands_mps2.shape[0]
    lever = period_s * ((k - 1 - np.arange(k)) * period_s + 0.5 * period_s)  # each command's weight in p
    return np.concatenate([position_m + velocity_mps * (k * period_s) + lever @ commands_mps2,
                           velocity_mps + period_s * commands_mps2.sum(axis=0)])  # fmt: skip


@dataclass(frozen=True)
class CycleOutput:
    """One cycle's result: the motor commands and what the trial logs."""

    motor_thrusts_n: np.ndarray
    phase: Phase
    reference_m: np.ndarray
    pad_forecast_1s_m: np.ndarray | None
    p_conf: float
    saturated: bool
    timings_ms: dict[str, float]
    reference_times_s: np.ndarray | None = None
    """The times (N+1,) of the reference's states (from the cycle time plus the actuation delay), s."""
    reference_velocity_mps: np.ndarray | None = None
    """The reference velocities (N+1, 3) there, world ENU, as the MPC got them."""
    unmatched_velocity_mps: np.ndarray | None = None
    """The same without the SVR's correction (equal to them where the SVR does not act)."""
    estimated_position_m: np.ndarray | None = None
    """The UAV's own position estimate this cycle, world ENU, m."""
    planner_status: str | None = None
    """The last planner call's status (``planned``, ``replanned``, ``kept``, ``hold``), None before any."""
    forecast_errors: ForecastErrors | None = None
    """The forecast's realised errors at the touchdown's horizon (:mod:`specfuse.estimate.forecast_check`)."""
    accel_command_mps2: np.ndarray | None = None
    """The acceleration (3,) the attitude controller's thrust gives with the estimated external acceleration, world
    ENU, gravity excluded: the MPC's command inside the tilt limit and the thrust-axis cone, the feedforward an
    autopilot is sent (so it meets the deck inside the cone too)."""
    reference_yaw_rad: float | None = None
    """The heading the attitude controller is asked to hold (rad, ENU: counter-clockwise from east)."""
    predicted_path_m: np.ndarray | None = None
    """The MPC's predicted positions (N+1, 3) at ``reference_times_s``, world ENU, m."""
    planned_trajectory: Trajectory | None = None
    """The approach planner's current trajectory (the same object until the next plan), None before one."""
    pad_forecast_1s_std_m: np.ndarray | None = None
    """The standard deviation (3,) of ``pad_forecast_1s_m``, m (None when it is None)."""


@dataclass(frozen=True)
class StackReport:
    """What a flight left in the stack worth reporting: the planner's call times and the velocity matcher's skill.

    ``planner_ms``: wall time of each planner call, ms: the first full plan, then each replan, and the
    replans that searched (the others found the current plan still valid). ``svr_weight`` and
    ``svr_rmse_mps`` (forecast, SVR): the matcher's weight and its measured errors, None without one.
    ``environment``: the wind and wave estimates so far, None without an environment estimator.
    """

    planner_ms: dict[str, tuple[float, ...]]
    svr_weight: float | None
    svr_rmse_mps: tuple[float, float] | None
    environment: EnvironmentEstimate | None = None


class OnboardStack:
    """Predictor, estimator, tag fusion, supervisor, guidance, planner, velocity matching, MPC and attitude control.

    Every part is handed in; :func:`specfuse.stack.compose.build_stack` builds the usual ones.

    Parameters
    ----------
    config : the stack's timing (control period, actuation delay, planner horizon).
    predictor : the deck predictor (:class:`~specfuse.core.interfaces.DeckForecaster`).
    estimator : the UAV state estimator (:class:`~specfuse.core.interfaces.StateEstimator`).
    tracker : the tag/forecast fusion.
    check : the forecast's realised errors at the touchdown's horizon, from the tag fixes and the deck IMU.
    supervisor, guidance, mpc, controller : the fail-safe state machine, the reference, the position controller
        (the linear MPC, :class:`~specfuse.control.mpc.TrackingMpc`, or another ``PositionController``), attitude control.
    collective_n : the collective thrust the motors start at (hover), N.
    matcher : the SVR velocity matcher, or None to fly the forecast alone.
    planner : the approach planner (:class:`~specfuse.core.interfaces.MotionPlanner`), or None for the
        guidance's level straight line.
    vessel : the vessel's solid parts, for the planner's threat map.
    environment : the online wind and wave estimator (fed the deck stream and each cycle's estimate), or None.
    quiescence : the deck's landing limits and windows the supervisor times the descent by
        (:mod:`specfuse.predict.quiescence`), or None to descend as soon as ready and wait at the final height.
    """

    def __init__(
        self,
        config: StackConfig,
        *,
        predictor: DeckForecaster,
        estimator: StateEstimator,
        tracker: PadTracker,
        check: ForecastCheck,
        heave: PadHeave,
        supervisor: Supervisor,
        guidance: Guidance,
        mpc: PositionController,
        controller: GeometricController,
        collective_n: float,
        matcher: VelocityMatcher | None = None,
        planner: MotionPlanner | None = None,
        vessel: VesselGeometry | None = None,
        environment: EnvironmentEstimator | None = None,
        quiescence: QuiescenceConfig | None = None,
    ) -> None:
        if planner is not None and vessel is None:
            raise ValueError("stack: a planner needs the vessel's geometry for its threat map")
        self.config = config
        self.predictor = predictor
        self.estimator = estimator
        self.tracker = tracker
        self.check = check
        self.heave = heave
        self.supervisor = supervisor
        self.guidance = guidance
        self.mpc = mpc
        self.controller = controller
        self.matcher = matcher
        self.planner = planner
        self.environment = environment
        self.quiescence = quiescence
        self.deck_accel = DeckAcceleration()
        self._vessel = vessel
        self._planner_ms: dict[str, list[float]] = {"plan_full": [], "replan": [], "replan_search": []}
        self._plan = None
        self._planner_status: str | None = None
        self._next_plan_s = -np.inf
        n = mpc.config.horizon
        self._grid = np.arange(n + 2) * mpc.config.dt_s
        self._accel_prev = np.zeros(3)
        # The commands sent over the last actuation delay, oldest first: they are what accelerates
        # the UAV until the next command takes effect (the delay in whole control periods).
        self._in_flight = np.zeros((max(0, round(config.actuation_delay_s / config.dt_s)), 3))
        self._collective = float(collective_n)
        self._saturated = False
        self._started = False
        # The touchdown's horizon in whole control periods, so the forecasts' target times are cycle times.
        self._reference_now_m = np.full(3, np.nan)  # the reference's position this cycle (NaN before the first)
        self._authority_mps2 = GRAVITY_MPS2 * math.tan(controller.gains.max_tilt_rad)
        horizon = check.config.horizon_s or guidance.descent_time_s()
        self._check_horizon_s = max(1, round(horizon / config.dt_s)) * config.dt_s

    @property
    def phase(self) -> Phase:
        """The flight phase the supervisor chose last."""
        return self.supervisor.phase

    @property
    def events(self) -> tuple[PhaseChange, ...]:
        """Every phase change so far, oldest first, each with its reason and rule."""
        return tuple(self.supervisor.events)

    def touched_down(self, t_s: float, reason: str) -> None:
        """The gear met the deck at ``t_s`` (the plant, or the autopilot's landing detector, says so)."""
        self.supervisor.land(t_s, reason)

    def report(self) -> StackReport:
        """The planner's call times and the velocity matcher's measured skill so far."""
        m = self.matcher
        rmse = None if m is None else tuple(m.rmse_mps)
        env = None if self.environment is None else self.environment.estimate()
        return StackReport({k: tuple(v) for k, v in self._planner_ms.items()}, None if m is None else m.weight, rmse,
                           env)  # fmt: skip

    # -- inputs ---------------------------------------------------------------------------
    def feed_deck(self, sample: DeckSample) -> None:
        """One deck IMU/GNSS sample as it arrives over the link (also used before take-off)."""
        self.predictor.update(sample)
        self.heave.update(sample)
        self.deck_accel.update(sample)
        self.check.check_attitude(sample.t_s, sample.attitude_rad)
        if self.environment is not None:
            self.environment.observe_deck(sample)

    def feed_deck_history(self, t_s: np.ndarray, channels: np.ndarray) -> None:
        """Many deck samples at once (``(n,)`` times, ``(n, 12)`` channels as :meth:`DeckSample.channels`), as
        :meth:`feed_deck` one by one would leave the stack: a simulator's history before take-off, in bulk."""
        self.predictor.update_many(t_s, channels)
        for t, c in zip(np.asarray(t_s, float).tolist(), np.asarray(channels, float).tolist()):
            sample = DeckSample(t, tuple(c[0:3]), tuple(c[3:6]), tuple(c[6:9]), tuple(c[9:12]))
            self.heave.update(sample)
            self.deck_accel.update(sample)
            self.check.check_attitude(t, sample.attitude_rad)
            if self.environment is not None:
                self.environment.observe_deck(sample)

    def observe_pad(self, t_s: float) -> None:
        """Before the flight: show the velocity matcher the pad's velocity at the cycle time ``t_s``.

        In flight each cycle does this; a stack that waits on the deck (or hovers) before its landing
        calls it every ``dt_s`` so the SVR has a history to learn from when the final approach begins.
        The velocities are the forecast's, differenced over the controller's step as in the cycle.
        """
        if self.matcher is None or not self.predictor.ready:
            return
        t0, step = t_s + self.config.actuation_delay_s, self.mpc.config.dt_s
        h = self.matcher.config.skill_horizon_s
        pos = self.predictor.forecast(t0 + np.array([0.0, step, h - step, h + step])).pad_mean
        self.matcher.observe(t0, (pos[1] - pos[0]) / step, (pos[3] - pos[2]) / (2.0 * step))

    def start(self, t_s: float, position_m: np.ndarray, velocity_mps: np.ndarray, quaternion: np.ndarray) -> None:
        """Initialise the estimator (from the autopilot's first fix) and begin the approach."""
        self.estimator.initialise(t_s, position_m, velocity_mps, quaternion)
        self.guidance.start(position_m, self._outlook(t_s)[0])
        self._started = True

    # -- the cycle ------------------------------------------------------------------------
    def cycle(self, t_s: float, frame: SensorFrame, deck_samples: list[DeckSample], battery_v: float) -> CycleOutput:
        """Run one control cycle at time ``t_s`` on this cycle's sensor outputs."""
        if not self._started:
            raise ValueError("stack: call start() before cycle()")
        clock = time.perf_counter
        t0 = clock()
        for sample in deck_samples:
            self.feed_deck(sample)
        pad, pad_now, pad_1s, pad_1s_std = self._outlook(t_s)
        t1 = clock()
        self.estimator.predict(frame.imu, self._collective)
        for fix in frame.gnss:
            self.estimator.update_gnss(fix)
        self.tracker.record(t_s, pad_now)
        for tag in frame.tags:
            uav_then = self.estimator.estimate_at(tag.t_measured_s)
            self.tracker.update(tag, uav_then)
            self.check.check_pad(tag.t_measured_s, self.tracker.pad_position(tag, uav_then),
                                 self.tracker.camera_noise_std_m(tag))
        est = self.estimator.estimate
        if self.environment is not None:
            self.environment.observe_uav(t_s, est.velocity_mps, est.quaternion, est.external_accel_mps2)
        t2 = clock()
        pad = self._corrected(t_s, pad)
        self._record_forecast(t_s, pad)
        state = state_after_commands(est.position_m, est.velocity_mps, self._in_flight, self.config.dt_s)
        was = self.supervisor.phase
        clearance = float(state[2] - pad.position_m[0, 2]) - self.guidance.gear_height_m
        phase = self._supervise(t_s, pad, state, clearance, est.external_accel_mps2, battery_v)
        if phase is not was:
            if phase is Phase.HOLD:
                self.guidance.hold(state[:3], state[3:])
            elif phase is Phase.DITCH:
                self.guidance.ditch(state[:3], pad)
            elif (was in _PLANNED_PHASES and phase is not Phase.APPROACH) or phase is Phase.APPROACH:
                self.guidance.start(state[:3], pad)  # the guidance takes over from wherever the UAV is
        ref = self.guidance.reference(phase, pad, self.mpc.config.horizon, clearance,
                                      stage=self.quiescence is not None and not self.supervisor.cleared_to_final)  # fmt: skip
        if phase in _PLANNED_PHASES and self.planner is not None:
            planned = self._planned(t_s, pad, state, ref)  # in a hold: only whether a verified path exists again
            ref = planned if phase is Phase.APPROACH else ref
        self._reference_now_m = ref.state[0, :3]
        t3 = clock()
        unmatched = ref.state[:, 3:]
        if self.matcher is not None:
            ref = self._matched(pad, ref, phase)
        t3b = clock()
        sol = self.mpc.solve(state, self._accel_prev, ref.state, ref.accel_mps2, ref.z_min_m)
        t4 = clock()
        cmd = self.controller.command(
            sol.accel_mps2, ref.yaw_rad, est.quaternion, est.body_rate_radps, est.external_accel_mps2, ref.thrust_axis_limit
        )
        t5 = clock()
        self._accel_prev = sol.accel_mps2
        if self._in_flight.shape[0]:
            self._in_flight = np.vstack([self._in_flight[1:], sol.accel_mps2])
        self._collective = float(np.sum(cmd.motor_thrusts_n))
        self._saturated = cmd.saturated
        ms = [(b - a) * 1e3 for a, b in ((t0, t1), (t1, t2), (t2, t3), (t3, t3b), (t3b, t4), (t4, t5))]
        timings = dict(zip(MODULES, [*ms, sum(ms)]))
        return CycleOutput(cmd.motor_thrusts_n, phase, ref.state[0, :3], pad_1s, pad.p_conf, cmd.saturated, timings,
                           pad.times_s[: ref.state.shape[0]], ref.state[:, 3:], unmatched, est.position_m,
                           self._planner_status, self.check.errors(), accel_command_mps2=cmd.accel_mps2,
                           reference_yaw_rad=float(ref.yaw_rad), predicted_path_m=sol.state_plan[:, :3],
                           planned_trajectory=self._plan, pad_forecast_1s_std_m=pad_1s_std)  # fmt: skip

    # -- helpers --------------------------------------------------------------------------
    def _outlook(self, t_s: float) -> tuple[PadOutlook, np.ndarray, np.ndarray | None, np.ndarray | None]:
        """The pad over the horizon from the predictor (no tag offset yet; the mean track if not ready), the
        predicted pad now and the pad forecast ``PREDICTION_SCORE_HORIZON_S`` ahead with its sigma (None if not ready)."""
        ahead = t_s + self.config.actuation_delay_s + self._grid
        times = np.concatenate([[t_s], ahead, [t_s + PREDICTION_SCORE_HORIZON_S]])
        mean = self.predictor.mean_pad(times)
        try:
            f = self.predictor.forecast(times)
        except NotReadyError:
            m = mean[1:-1]
            zeros, normal = np.zeros_like(m), np.tile([0.0, 0.0, 1.0], (ahead.size, 1))
            outlook = PadOutlook(ahead, m, zeros, zeros, m, normal, np.zeros(ahead.size),
                                 np.full((ahead.size, 3), np.inf), 0.0, 0.0, self.heave.std_m)  # fmt: skip
            return outlook, mean[0], None, None
        pos = f.pad_mean[1:-1]
        dt = self.mpc.config.dt_s
        vel = uniform_gradient(pos, dt)
        acc = uniform_gradient(vel, dt)
        att = f.attitude_mean[1:-1]
        normal = f.deck_normal[1:-1]
        incl = np.arccos(np.clip(normal[:, 2], -1.0, 1.0))
        p_conf = self.predictor.p_conf(t_s)
        outlook = PadOutlook(ahead, pos, vel, acc, mean[1:-1], normal, incl, f.pad_std[1:-1], float(att[0, 2]), p_conf,
                             self.heave.std_m)  # fmt: skip
        return outlook, f.pad_mean[0], f.pad_mean[-1], f.pad_std[-1]

    def _planned(self, t_s: float, pad: PadOutlook, state: np.ndarray, ref: Reference) -> Reference:
        """The approach reference from the HPO-RRT* planner, replanned every ``replan_period_s``.

        The goal is the hold point above the pad on the mean track; the threat map is the
        forecast deck with its fixtures. Until the first plan the guidance's level straight-line
        profile stands; when the planner can only offer a braking trajectory (``hold``) that is
        flown, and the supervisor holds until a verified plan returns.
        """
        assert self.planner is not None and self._vessel is not None
        if t_s >= self._next_plan_s and self.predictor.ready:
            self._next_plan_s = t_s + self.planner.replan_period_s
            times = t_s + np.arange(0.0, self.config.planner_horizon_s + 1e-9, 0.1)
            threats = ThreatMap.from_deck_forecast(self.predictor.forecast(times), self._vessel)
            hold = self.guidance.hold_height(pad)
            track = self.predictor.mean_pad_track()  # frozen: the goal stays put while the planner works
            goal = Goal(lambda t: track(t) + [0.0, 0.0, hold], 0.3, t_s + 1.0, times[-1])
            t_plan = float(pad.times_s[0])
            first = self._plan is None
            started = time.perf_counter()
            if first:
                result = self.planner.plan(t_plan, state[:3], state[3:], threats, goal, acceleration=self._accel_prev,
                                           yaw_rad=pad.heading_rad)  # fmt: skip
            else:
                result = self.planner.replan(t_plan, state[:3], state[3:], threats, goal, acceleration=self._accel_prev,
                                             yaw_rad=pad.heading_rad)  # fmt: skip
            ms = (time.perf_counter() - started) * 1e3
            self._planner_ms["plan_full" if first else "replan"].append(ms)
            if not first and result.searched:
                self._planner_ms["replan_search"].append(ms)
            self._planner_status = result.status
            # A hold's trajectory brakes to a stop: no verified path exists, so the UAV waits where it is.
            self._plan = result.trajectory
        if self._plan is None:
            return ref
        p, v, a, _ = self._plan.sample(pad.times_s[: ref.state.shape[0]])
        return Reference(np.hstack([p, v]), a[:-1], ref.z_min_m, ref.yaw_rad, None)

    def _matched(self, pad: PadOutlook, ref: Reference, phase: Phase) -> Reference:
        """Feed the matcher this cycle's pad velocity; in the final approach, shift the reference by its correction.

        The correction changes the reference velocity and, by its running integral, the reference
        position, so the MPC (which weighs position far above velocity) follows it.
        """
        assert self.matcher is not None
        tau = pad.times_s - pad.times_s[0]
        ahead = np.array([np.interp(self.matcher.config.skill_horizon_s, tau, pad.velocity_mps[:, i]) for i in range(3)])
        self.matcher.observe(float(pad.times_s[0]), pad.velocity_mps[0], ahead)
        if phase not in MATCHED_PHASES:
            return ref
        n = ref.state.shape[0]
        dv = self.matcher.correction(tau[:n], pad.velocity_mps[:n], pad.normal[:n])
        if not dv.any():
            return ref
        dp = np.vstack([np.zeros(3), np.cumsum(0.5 * (dv[1:] + dv[:-1]) * np.diff(tau[:n])[:, None], axis=0)])
        return Reference(ref.state + np.hstack([dp, dv]), ref.accel_mps2, ref.z_min_m, ref.yaw_rad, ref.thrust_axis_limit)

    def close(self) -> None:
        """Stop background workers (the SVR's fitting thread)."""
        if self.matcher is not None:
            self.matcher.close()

    def _record_forecast(self, t_s: float, pad: PadOutlook) -> None:
        """The corrected pad and the deck normal forecast one touchdown's horizon ahead, for the forecast check."""
        t = t_s + self._check_horizon_s
        pos = [float(np.interp(t, pad.times_s, pad.position_m[:, i])) for i in range(3)]
        normal = [float(np.interp(t, pad.times_s, pad.normal[:, i])) for i in range(3)]
        self.check.record(t, np.array(pos), np.array(normal))

    def _corrected(self, t_s: float, pad: PadOutlook) -> PadOutlook:
        """The outlook with the tag tracker's correction added (the pad in the UAV's own frame); the mean track
        moves by the correction's slow part only, so a forecast's wave error cannot bring the holds down to the deck."""
        dp, dv = self.tracker.correction(t_s, pad.times_s - t_s)
        return PadOutlook(pad.times_s, pad.position_m + dp, pad.velocity_mps + dv, pad.accel_mps2,
                          pad.mean_position_m + self.tracker.offset(), pad.normal, pad.inclination_rad, pad.std_m,
                          pad.heading_rad, pad.p_conf, pad.heave_std_m)  # fmt: skip

    def _supervise(self, t_s: float, pad: PadOutlook, state: np.ndarray, clearance: float,
                   external_accel_mps2: np.ndarray, battery_v: float) -> Phase:  # fmt: skip
        g = self.guidance
        position_m = state[:3]
        tau = pad.times_s - pad.times_s[0]
        ahead = tau <= g.descent_time_s() + g.config.calm_lookahead_s
        horizontal_error = float(np.linalg.norm(position_m[:2] - pad.position_m[0, :2] - g.aim_offset_xy(pad)))
        mismatch = g.mismatch_rad(pad, external_accel_mps2)
        errors = self.check.errors()
        window_wait = self._window_wait_s(t_s)
        inputs = SupervisorInputs(
            t_s=t_s,
            p_conf=pad.p_conf,
            battery_v=battery_v,
            inclination_now_rad=float(pad.inclination_rad[0]),
            inclination_ahead_rad=float(pad.inclination_rad[ahead].max()),
            tag_age_s=self.tracker.age_s(t_s),
            saturated=self._saturated,
            horizontal_error_m=horizontal_error,
            at_hold_point=g.at_hold_point(position_m, pad),
            at_final_height=g.at_final_height(position_m, pad),
            calm_window=g.calm_window(pad, mismatch),
            clearance_m=clearance,
            contact_mismatch_rad=float(np.interp(g.time_to_contact_s(clearance), tau, mismatch)),
            planner_hold=self._planner_status == "hold",
            reference_error_m=float(np.linalg.norm(position_m - self._reference_now_m)),
            distance_from_pad_m=float(np.linalg.norm(position_m[:2] - pad.mean_position_m[0, :2])),
            wind_push_mps2=float(np.hypot(external_accel_mps2[0], external_accel_mps2[1])),
            authority_mps2=self._authority_mps2,
            forecast_horizontal_m=errors.horizontal_m,
            forecast_vertical_m=errors.vertical_m,
            forecast_tilt_rad=errors.tilt_rad,
            window_wait_s=window_wait,
        )
        return self.supervisor.step(inputs)

    def landable_outlook(self, t_s: float) -> LandableOutlook | None:
        """The deck's landable probability over the quiescence outlook from ``t_s`` (None: no quiescence, or not ready)."""
        q = self.quiescence
        if q is None or not self.predictor.ready:
            return None
        times = t_s + np.arange(0.0, q.horizon_s + 0.5 * q.step_s, q.step_s)
        return landable_outlook(self.predictor.forecast(times), self.heave.std_m, self.deck_accel.std_mps2, q)

    def _window_wait_s(self, t_s: float) -> float:
        """:attr:`SupervisorInputs.window_wait_s`, in ``descend``: how long after the contact a lowering to the final
        height begun now would make (the lowering, the settling there, the committed descent) the next landable
        window opens (``inf``: none within the outlook); NaN without window timing."""
        if self.supervisor.phase is not Phase.DESCEND:
            return math.nan
        out = self.landable_outlook(t_s)
        if out is None:
            return math.nan
        g = self.guidance
        contact = t_s + g.lowering_time_s() + self.supervisor.config.final_settle_s + g.descent_time_s()
        later = out.times_s[out.times_s >= contact - 1e-9].tolist()
        return next((max(t - contact, 0.0) for t in later if out.open_at(t)), math.inf)
