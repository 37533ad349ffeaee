"""Trajectory planning (HPO-RRT*): threat map, space-time RRT*, smoothing and SQP, replanning.

See :mod:`specfuse.plan.planner` for the entry point and ``docs``-level notes in each module.
"""

from specfuse.plan.cost import CostWeights, PathCost, polyline_cost
from specfuse.plan.goal import Goal
from specfuse.plan.planner import Planner, PlannerConfig, PlanResult
from specfuse.plan.rrt import RrtConfig, RrtResult, RrtTree, SpaceTimeRrtStar
from specfuse.plan.smooth import Feasibility, SmoothConfig, SmoothResult, TrajectoryOptimizer, check_trajectory, shortcut
from specfuse.plan.threats import Capsule, ThreatMap, VesselGeometry, usv55_fixtures
from specfuse.plan.trajectory import FlightLimits, Trajectory, TrajectorySample, flat_rotation, motor_thrust_n, tilt_rad

__all__ = [
    "Capsule", "CostWeights", "Feasibility", "FlightLimits", "Goal", "PathCost", "PlanResult", "Planner",
    "PlannerConfig", "RrtConfig", "RrtResult", "RrtTree", "SmoothConfig", "SmoothResult", "SpaceTimeRrtStar",
    "ThreatMap", "Trajectory", "TrajectoryOptimizer", "TrajectorySample", "VesselGeometry", "check_trajectory",
    "flat_rotation", "motor_thrust_n", "polyline_cost", "shortcut", "tilt_rad", "usv55_fixtures",
]  # fmt: skip
