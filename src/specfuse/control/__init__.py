"""Onboard control: the fail-safe supervisor, landing guidance, velocity matching, the MPC and attitude control."""

from specfuse.control.attitude import AttitudeGains, GeometricController
from specfuse.control.guidance import Guidance, GuidanceConfig
from specfuse.control.mpc import MpcConfig, TrackingMpc
from specfuse.control.supervisor import Phase, PhaseChange, Rule, Supervisor, SupervisorConfig, SupervisorInputs
from specfuse.control.velocity_matching import MatcherConfig, VelocityMatcher

__all__ = [
    "AttitudeGains", "GeometricController", "Guidance", "GuidanceConfig", "MatcherConfig", "MpcConfig", "Phase",
    "PhaseChange", "Rule", "Supervisor", "SupervisorConfig", "SupervisorInputs", "TrackingMpc", "VelocityMatcher",
]  # fmt: skip
