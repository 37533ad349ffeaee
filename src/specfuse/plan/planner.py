"""The planning layer: HPO-RRT*, then the smoother, with warm-started replanning and safe fallbacks.

``plan`` searches cold; ``replan`` is meant to be called every control cycle and does work only
when it must: at most once per ``replan_period_s`` (5 Hz), and then only if the forecast moved
(:meth:`~specfuse.plan.threats.ThreatMap.max_shift_m` over the rest of the plan above
``replan_shift_m`` = 0.15 m, a quarter of the hard margin), the goal moved as much, or the UAV is
more than ``replan_deviation_m`` = 0.5 m off its reference. A current reference that no longer
verifies against the new map forces a replan at once, whatever the rate. A replan seeds the tree
with the last trajectory (every ``seed_spacing_s`` = 0.75 s, at most ``max_seeds`` = 6, checked as one
chain in one batch), so it usually has a solution at once and stops ``replan_improve_iterations`` = 1
iterations later, within ``replan_search_budget_s`` = 4 ms; its smoothing runs
``replan_sqp_iterations`` = 1 SQP iteration from a fine fit that is already close to the last plan.

Budgets: the tree search stops at ``rrt.time_budget_s`` (8 ms); the smoother does not start another
time-stretch attempt after ``time_budget_s`` (12 ms) from the call. (The onboard stack of a simulated
trial turns the budgets off and limits iterations instead, so a trial depends only on its seed:
:func:`specfuse.stack.compose.planner_for`.) Never an infeasible reference:
a plan is returned only after it verifies on a dense grid
(clearance, tilt, per-motor thrust, speed, acceleration). Otherwise the last safe trajectory is
kept if it still verifies against the new map and the UAV is within ``replan_deviation_m`` of it
(status ``"kept"``), else the result is a braking
trajectory to a hover with status ``"hold"``: the supervisor should hold (it is not checked
against the map, as no verified alternative exists).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np

from specfuse.core.config import PositiveOrInf, NonNegativeInt, Positive, config
from specfuse.plan.goal import Goal
from specfuse.plan.rrt import RrtConfig, RrtResult, SpaceTimeRrtStar
from specfuse.plan.smooth import SmoothConfig, TrajectoryOptimizer, check_trajectory
from specfuse.plan.trajectory import FlightLimits, Trajectory

Status = Literal["planned", "replanned", "kept", "hold"]


@config
class PlannerConfig:
    """Search, smoothing, limits and the replanning policy (module docstring)."""

    rrt: RrtConfig = RrtConfig()
    smooth: SmoothConfig = SmoothConfig()
    limits: FlightLimits = FlightLimits()
    time_budget_s: PositiveOrInf = 0.012
    replan_period_s: Positive = 0.2
    replan_shift_m: Positive = 0.15
    replan_deviation_m: Positive = 0.5
    replan_improve_iterations: NonNegativeInt = 1
    replan_sqp_iterations: NonNegativeInt = 1
    replan_search_budget_s: PositiveOrInf = 0.004
    seed_spacing_s: Positive = 0.75
    max_seeds: NonNegativeInt = 6
    hold_decel_mps2: Positive = 2.0


@dataclass(frozen=True)
class PlanResult:
    """One planning call: the reference to fly, its status, wall time, cost ``C`` (inf for a hold),
    the tree iterations, a one-line reason, and whether it searched (a ``kept`` plan may come
    straight from the checks, or after a search that found nothing better)."""

    trajectory: Trajectory
    status: Status
    plan_ms: float
    cost: float
    iterations: int
    reason: str
    searched: bool = True

    def to_dict(self) -> dict:
        return {"status": self.status, "plan_ms": self.plan_ms, "cost": self.cost, "iterations": self.iterations,
                "reason": self.reason, "searched": self.searched, "t_start_s": self.trajectory.t_start_s,
                "t_end_s": self.trajectory.t_end_s}  # fmt: skip


class Planner:
    """HPO-RRT* planner with replanning (module docstring).

    Parameters
    ----------
    config : search, smoothing, limits, replanning policy.
    rng : the Generator all sampling draws from (seed it for reproducible plans).
    """

    def __init__(self, config: PlannerConfig | None = None, rng: np.random.Generator | None = None) -> None:
        if rng is None:
            raise ValueError("planner: rng must be a seeded numpy Generator")
        self.config = PlannerConfig() if config is None else config
        self.rng = rng
        self.rrt = SpaceTimeRrtStar(self.config.rrt, self.config.limits)
        self.optimizer = TrajectoryOptimizer(self.config.smooth, self.config.limits, self.config.rrt.weights)
        self._safe: PlanResult | None = None
        self._threats = None
        self._goal_end: np.ndarray | None = None
        self._t_plan = -math.inf
        self.last_search: RrtResult | None = None

    @property
    def replan_period_s(self) -> float:
        """How often :meth:`replan` is meant to be called, s."""
        return self.config.replan_period_s

    @property
    def last_safe(self) -> PlanResult | None:
        """The last verified plan (what ``kept`` returns)."""
        return self._safe

    def plan(self, t_now: float, position: np.ndarray, velocity: np.ndarray, threats, goal: Goal, *,
             acceleration: np.ndarray | None = None, yaw_rad: float = 0.0) -> PlanResult:  # fmt: skip
        """A cold plan from the UAV's state at ``t_now`` to ``goal`` through ``threats``."""
        return self._search(time.perf_counter(), t_now, position, velocity, acceleration, threats, goal, yaw_rad,
                            None, None, "planned", "cold plan")  # fmt: skip

    def replan(self, t_now: float, position: np.ndarray, velocity: np.ndarray, threats, goal: Goal, *,
               acceleration: np.ndarray | None = None, yaw_rad: float = 0.0, force: bool = False) -> PlanResult:  # fmt: skip
        """Keep the current plan, or replan warm-started from it (module docstring). ``force``: replan now."""
        t_begin = time.perf_counter()
        c = self.config
        last = self._safe
        if last is None:
            return self._search(t_begin, t_now, position, velocity, acceleration, threats, goal, yaw_rad,
                                None, None, "planned", "no plan yet")  # fmt: skip
        traj = last.trajectory
        pos = np.asarray(position, float)
        reason = ""
        if force:
            reason = "forced"
        elif t_now - self._t_plan >= c.replan_period_s and t_now < traj.t_end_s:
            # The reasons in order, each computed only if the one before it did not fire.
            grid = np.linspace(t_now, traj.t_end_s, 16)
            shift = threats.max_shift_m(self._threats, grid) if self._threats is not None else math.inf
            if shift > c.replan_shift_m:
                reason = f"forecast moved {shift:.2f} m"
            elif (moved := float(np.linalg.norm(goal.at(np.array([traj.t_end_s]))[0] - self._goal_end))) > c.replan_shift_m:
                reason = f"goal moved {moved:.2f} m"
            elif (off := float(np.linalg.norm(pos - traj.kinematics(t_now)[0]))) > c.replan_deviation_m:
                reason = f"UAV {off:.2f} m off the reference"
        # A search verifies what it returns, so the current plan is checked only when it would be kept.
        if not reason and not (t_now < traj.t_end_s and self._verify(traj, threats, t_now)):
            reason = "current plan no longer verifies"
        if not reason:
            ms = (time.perf_counter() - t_begin) * 1e3
            return PlanResult(traj, "kept", ms, last.cost, 0, "current plan still valid", searched=False)
        seeds = self._seeds(traj, t_now)
        return self._search(t_begin, t_now, pos, velocity, acceleration, threats, goal, yaw_rad, seeds,
                            c.replan_improve_iterations, "replanned", reason)  # fmt: skip

    # -- internals ------------------------------------------------------------------------
    def _verify(self, traj: Trajectory, threats, t_from: float) -> bool:
        s = self.config.smooth
        exempt = traj.t_end_s - s.final_descent_s if s.final_descent_s > 0 else math.inf
        return check_trajectory(traj, threats, self.config.limits, t_from=t_from, exempt_after_s=exempt,
                                step_s=s.verify_step_s, speed_tolerance=s.speed_tolerance).ok  # fmt: skip

    def _seeds(self, traj: Trajectory, t_now: float) -> np.ndarray:
        c = self.config
        t = t_now + c.seed_spacing_s * np.arange(1, c.max_seeds + 1)
        t = np.append(t[t < traj.t_end_s - 1e-3], traj.t_end_s)
        p, _, _ = traj.kinematics(t)
        return np.column_stack([t, p])

    def _search(self, t_begin, t_now, position, velocity, acceleration, threats, goal, yaw_rad, seeds, improve,
                status: Status, reason: str) -> PlanResult:  # fmt: skip
        c = self.config
        p0 = np.asarray(position, float).reshape(3)
        v0 = np.asarray(velocity, float).reshape(3)
        budget = None if seeds is None else min(c.replan_search_budget_s, c.rrt.time_budget_s)
        search = self.rrt.solve(t_now, p0, v0, threats, goal, self.rng, seeds=seeds, improve_iterations=improve,
                                time_budget_s=budget)  # fmt: skip
        self.last_search = search
        if not search.solved:
            return self._fallback(t_begin, t_now, p0, v0, threats, yaw_rad, search.iterations, "no path within the budget")
        sqp = None if seeds is None else c.replan_sqp_iterations
        smooth = self.optimizer.optimize(search.path, acceleration, v0, goal, threats, yaw_rad, c.rrt.space_time, sqp,
                                         t_begin + c.time_budget_s)  # fmt: skip
        if smooth.trajectory is None:
            return self._fallback(t_begin, t_now, p0, v0, threats, yaw_rad, search.iterations, "smoothing did not verify")
        traj = smooth.trajectory
        cost = smooth.feasibility.cost.total
        ms = (time.perf_counter() - t_begin) * 1e3
        result = PlanResult(traj, status, ms, cost, search.iterations, reason)
        self._safe, self._threats, self._t_plan = result, threats, t_now
        self._goal_end = goal.at(np.array([traj.t_end_s]))[0]
        return result

    def _fallback(self, t_begin, t_now, p0, v0, threats, yaw_rad, iterations, why) -> PlanResult:
        last = self._safe
        off = math.inf if last is None else float(np.linalg.norm(p0 - last.trajectory.kinematics(t_now)[0]))
        near = off <= self.config.replan_deviation_m
        if near and t_now < last.trajectory.t_end_s and self._verify(last.trajectory, threats, t_now):
            ms = (time.perf_counter() - t_begin) * 1e3
            return PlanResult(last.trajectory, "kept", ms, last.cost, iterations, f"{why}; last plan still verifies")
        brake = Trajectory.brake(t_now, p0, v0, self.config.hold_decel_mps2, yaw_rad)
        ms = (time.perf_counter() - t_begin) * 1e3
        return PlanResult(brake, "hold", ms, math.inf, iterations, f"{why}; no verified plan: hold")
