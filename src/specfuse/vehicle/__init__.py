"""The simulated UAV: quadrotor rigid body, motors, aerodynamics, its LiPo battery and its sensors."""

from specfuse.vehicle.quadrotor import X40, Quadrotor, QuadrotorDynamics, QuadrotorParams
from specfuse.vehicle.sensors import UavSensors, UavSensorSpec

__all__ = ["X40", "Quadrotor", "QuadrotorDynamics", "QuadrotorParams", "UavSensorSpec", "UavSensors"]
