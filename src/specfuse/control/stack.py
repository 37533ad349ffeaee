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

The stack never sees the truth: only :class:`~specfuse.vehicle.sensors.SensorFrame`, the deck
stream and the battery voltage the autopilot measures. It is the same code for every
predictor method (a stack is a composition, not a fork).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from specfuse.control.attitude import AttitudeGains, GeometricController
from specfuse.control.estimator import EstimatorConfig, UavEstimator
from specfuse.control.guidance import Guidance, GuidanceConfig, PadOutlook, Reference
from specfuse.control.mpc import MpcConfig, TrackingMpc
from specfuse.control.pad_tracker import PadTracker, TrackerConfig
from specfuse.control.supervisor import Phase, Supervisor, SupervisorConfig, SupervisorInputs
from specfuse.control.velocity_matching import MatcherConfig, VelocityMatcher
from specfuse.numerics import uniform_gradient
from specfuse.plan import FlightLimits, Goal, Planner, PlannerConfig, RrtConfig, ThreatMap, VesselGeometry
from specfuse.predict.base import NotReadyError
from specfuse.predict.deck import DeckGeometry, DeckPredictor
from specfuse.predict.methods import method_factory
from specfuse.scenario import DeckImuSpec
from specfuse.vehicle.quadrotor import Quadrotor
from specfuse.vehicle.sensors import SensorFrame

PREDICTION_SCORE_HORIZON_S = 1.0
"""Horizon at which each cycle's pad forecast is scored (``prediction_error_cm``), s."""

MODULES = ("predict", "estimate", "plan", "svr", "mpc", "control", "cycle")
"""The timed parts of a cycle, in order; ``cycle`` is their sum."""
MATCHED_PHASES = (Phase.DESCEND, Phase.TOUCHDOWN)
"""The phases in which the velocity matcher corrects the reference (the final approach)."""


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
class StackConfig:
    """Everything the onboard stack is tuned by.

    The MPC may ask for 6 m/s^2 upward (3 down, 4 horizontally): close above the paper-sim deck
    the UAV follows heave accelerations of up to ~3 m/s^2 under downdrafts of ~2 m/s^2, and with
    4 m/s^2 a rising deck caught up with it (seed 45).

    ``actuation_delay_s``: the MPC plans from the state this far ahead and the pad forecast starts
    there, since a command takes that long to become acceleration. 0.12 s is the lag of the
    horizontal acceleration behind the command through the attitude loop and the motors, fitted as a
    pure delay on the real plant (``test_attitude.py``; the vertical axis, the motors alone, lags
    about 0.04 s). With 0.08 s the UAV's acceleration overshot the command in the final approach.
    The state there is predicted with the commands sent during the last delay (whole control
    periods), which are the ones that act until then, not with the last command alone.
    """

    method: str = "specfuse"
    dt_s: float = 0.02
    actuation_delay_s: float = 0.12
    mpc: MpcConfig = field(
        default_factory=lambda: MpcConfig(
            q_position=(1000.0, 1000.0, 400.0),
            r_increment=(0.5, 0.5, 0.5),
            accel_min_mps2=(-4.0, -4.0, -3.0),
            accel_max_mps2=(4.0, 4.0, 6.0),
            solve_period_s=0.02,
        )
    )
    guidance: GuidanceConfig = field(default_factory=GuidanceConfig)
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    planner: bool = True
    velocity_matching: bool = True
    matcher: MatcherConfig = field(default_factory=MatcherConfig)
    planner_horizon_s: float = 15.0
    planner_seed: int = 0
    planner_iterations: int = 200
    attitude: AttitudeGains = field(default_factory=AttitudeGains)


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


class OnboardStack:
    """Predictor, estimator, tag fusion, supervisor, guidance, MPC and attitude control.

    Parameters
    ----------
    config : the stack's tuning.
    quad : the vehicle model the controllers use (mass, inertia, mixer).
    deck_imu : the deck sensor's specification (sets the predictor's clock and noise).
    geometry : pad and deck-sensor lever arms on the vessel.
    camera_offset_body_m : the downward camera's position, body FLU from the CG, m.
    """

    def __init__(
        self,
        config: StackConfig,
        quad: Quadrotor,
        deck_imu: DeckImuSpec,
        geometry: DeckGeometry,
        camera_offset_body_m: np.ndarray,
    ) -> None:
        self.config = config
        self.predictor = DeckPredictor(method_factory(config.method, deck_imu), geometry, rate_hz=deck_imu.rate_hz)
        self.estimator = UavEstimator(config.estimator, config.dt_s)
        self.tracker = PadTracker(camera_offset_body_m, config.tracker)
        self.supervisor = Supervisor(config.supervisor)
        gear = -float(np.min(np.asarray(quad.params.leg_tips_body_m)[:, 2]))
        self.guidance = Guidance(config.guidance, gear)
        self.mpc = TrackingMpc(config.mpc)
        self.controller = GeometricController(quad, config.attitude)
        self.matcher = VelocityMatcher(config.matcher, config.dt_s) if config.velocity_matching else None
        self.planner = None
        if config.planner:
            # Iteration limits, not wall-clock budgets: a simulated trial must not depend on the machine's load.
            plan_config = PlannerConfig(
                rrt=RrtConfig(time_budget_s=math.inf, max_iterations=config.planner_iterations),
                limits=FlightLimits.from_quadrotor(quad.params),
                time_budget_s=math.inf,
                replan_search_budget_s=math.inf,
            )
            self.planner = Planner(plan_config, np.random.default_rng(config.planner_seed))
        self.planner_ms: dict[str, list[float]] = {"plan_full": [], "replan": [], "replan_search": []}
        """Wall time of each planner call in flight, ms: the first full plan, then each replan, and
        the replans that searched (the others found the current plan still valid and kept it)."""
        self._vessel = VesselGeometry.usv55(tuple(float(v) for v in geometry.pad_offset_m))
        self._plan = None
        self._next_plan_s = -np.inf
        n = config.mpc.horizon
        self._grid = np.arange(n + 2) * config.mpc.dt_s
        self._score_index = n + 2
        self._accel_prev = np.zeros(3)
        # The commands sent over the last actuation delay, oldest first: they are what accelerates
        # the UAV until the next command takes effect (the delay in whole control periods).
        self._in_flight = np.zeros((max(0, round(config.actuation_delay_s / config.dt_s)), 3))
        self._collective = quad.hover_thrust_n * 4.0
        self._saturated = False
        self._started = False

    # -- inputs ---------------------------------------------------------------------------
    def feed_deck(self, t_s: float, sample: np.ndarray) -> None:
        """One deck IMU/GNSS sample as it arrives over the link (also used before take-off)."""
        self.predictor.update(t_s, sample)

    def observe_pad(self, t_s: float) -> None:
        """Before the flight: show the velocity matcher the pad's velocity at the cycle time ``t_s``.

        In flight each cycle does this; a stack that waits on the deck (or hovers) before its landing
        calls it every ``dt_s`` so the SVR has a history to learn from when the final approach begins.
        The velocities are the forecast's, differenced over the controller's step as in the cycle.
        """
        if self.matcher is None or not self.predictor.ready:
            return
        t0, step = t_s + self.config.actuation_delay_s, self.config.mpc.dt_s
        h = self.matcher.config.skill_horizon_s
        pos = self.predictor.forecast(t0 + np.array([0.0, step, h - step, h + step])).pad_mean
        self.matcher.observe(t0, (pos[1] - pos[0]) / step, (pos[3] - pos[2]) / (2.0 * step))

    def start(self, t_s: float, position_m: np.ndarray, velocity_mps: np.ndarray, quaternion: np.ndarray) -> None:
        """Initialise the estimator (from the autopilot's first fix) and begin the approach."""
        self.estimator.initialise(t_s, position_m, velocity_mps, quaternion)
        self.guidance.start(position_m, self._outlook(t_s))
        self._started = True

    # -- the cycle ------------------------------------------------------------------------
    def cycle(self, t_s: float, frame: SensorFrame, deck_samples: list[tuple[float, np.ndarray]],
              battery_v: float) -> CycleOutput:  # fmt: skip
        """Run one control cycle at time ``t_s`` on this cycle's sensor outputs."""
        if not self._started:
            raise ValueError("stack: call start() before cycle()")
        clock = time.perf_counter
        t0 = clock()
        for t_deck, sample in deck_samples:
            self.predictor.update(t_deck, sample)
        pad = self._outlook(t_s)
        t1 = clock()
        self.estimator.predict(frame.imu, self._collective)
        for fix in frame.gnss:
            self.estimator.update_gnss(fix)
        self.tracker.record(t_s, self._raw_pad_now)
        for tag in frame.tags:
            self.tracker.update(tag, self.estimator.estimate_at(tag.t_measured_s))
        est = self.estimator.estimate
        t2 = clock()
        pad = self._corrected(t_s, pad)
        state = state_after_commands(est.position_m, est.velocity_mps, self._in_flight, self.config.dt_s)
        was = self.supervisor.phase
        clearance = float(state[2] - pad.position_m[0, 2]) - self.guidance.gear_height_m
        phase = self._supervise(t_s, pad, state[:3], clearance, est.external_accel_mps2, battery_v)
        if was is Phase.APPROACH and phase is not Phase.APPROACH:
            self.guidance.start(state[:3], pad)  # the guidance takes over from wherever the plan left the UAV
        ref = self.guidance.reference(phase, pad, self.config.mpc.horizon, clearance)
        if phase is Phase.APPROACH and self.planner is not None:
            ref = self._planned(t_s, pad, state, ref)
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
        return CycleOutput(cmd.motor_thrusts_n, phase, ref.state[0, :3], self._pad_1s, pad.p_conf, cmd.saturated, timings,
                           pad.times_s[: ref.state.shape[0]], ref.state[:, 3:], unmatched)  # fmt: skip

    # -- helpers --------------------------------------------------------------------------
    def _outlook(self, t_s: float) -> PadOutlook:
        """The pad over the horizon from the predictor (no tag offset yet); the mean track if not ready."""
        ahead = t_s + self.config.actuation_delay_s + self._grid
        times = np.concatenate([[t_s], ahead, [t_s + PREDICTION_SCORE_HORIZON_S]])
        mean = self.predictor.mean_pad(times)
        try:
            f = self.predictor.forecast(times)
        except NotReadyError:
            self._raw_pad_now, self._pad_1s = mean[0], None
            m = mean[1:-1]
            zeros, normal = np.zeros_like(m), np.tile([0.0, 0.0, 1.0], (ahead.size, 1))
            return PadOutlook(ahead, m, zeros, zeros, m, normal, np.zeros(ahead.size),
                              np.full((ahead.size, 3), np.inf), 0.0, 0.0)  # fmt: skip
        self._raw_pad_now, self._pad_1s = f.pad_mean[0], f.pad_mean[-1]
        pos = f.pad_mean[1:-1]
        dt = self.config.mpc.dt_s
        vel = uniform_gradient(pos, dt)
        acc = uniform_gradient(vel, dt)
        att = f.attitude_mean[1:-1]
        normal = f.deck_normal[1:-1]
        incl = np.arccos(np.clip(normal[:, 2], -1.0, 1.0))
        p_conf = self.predictor.p_conf(t_s)
        return PadOutlook(ahead, pos, vel, acc, mean[1:-1], normal, incl, f.pad_std[1:-1], float(att[0, 2]), p_conf)

    def _planned(self, t_s: float, pad: PadOutlook, state: np.ndarray, ref: Reference) -> Reference:
        """The approach reference from the HPO-RRT* planner, replanned every ``replan_period_s``.

        The goal is the hold point above the pad on the mean track; the threat map is the
        forecast deck with its fixtures. Until a plan verifies (or when the planner can only
        offer a braking trajectory) the guidance's level straight-line profile stands.
        """
        assert self.planner is not None
        if t_s >= self._next_plan_s and self.predictor.ready:
            self._next_plan_s = t_s + self.planner.config.replan_period_s
            times = t_s + np.arange(0.0, self.config.planner_horizon_s + 1e-9, 0.1)
            threats = ThreatMap.from_deck_forecast(self.predictor.forecast(times), self._vessel)
            hold = self.guidance.config.hold_height_m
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
            self.planner_ms["plan_full" if first else "replan"].append(ms)
            if not first and result.searched:
                self.planner_ms["replan_search"].append(ms)
            if result.status in ("planned", "replanned", "kept"):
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

    def _corrected(self, t_s: float, pad: PadOutlook) -> PadOutlook:
        """The outlook with the tag tracker's correction added (the pad in the UAV's own frame)."""
        dp, dv = self.tracker.correction(t_s, pad.times_s - t_s)
        return PadOutlook(pad.times_s, pad.position_m + dp, pad.velocity_mps + dv, pad.accel_mps2,
                          pad.mean_position_m + dp[0], pad.normal, pad.inclination_rad, pad.std_m,
                          pad.heading_rad, pad.p_conf)  # fmt: skip

    def _supervise(self, t_s: float, pad: PadOutlook, position_m: np.ndarray, clearance: float,
                   external_accel_mps2: np.ndarray, battery_v: float) -> Phase:  # fmt: skip
        g = self.guidance
        tau = pad.times_s - pad.times_s[0]
        ahead = tau <= g.descent_time_s() + g.config.calm_lookahead_s
        horizontal_error = float(np.linalg.norm(position_m[:2] - pad.position_m[0, :2] - g.aim_offset_xy(pad)))
        mismatch = g.mismatch_rad(pad, external_accel_mps2)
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
        )
        return self.supervisor.step(inputs)
