"""The small core every part of SpecFuse may import: conventions, geometry, messages, parameter types,
role interfaces, the config mechanism, a registry and errors. It imports nothing else of SpecFuse."""

from specfuse.core.errors import InputError
from specfuse.core.messages import DeckSample, GnssSample, ImuSample, RigidBodyState, SensorFrame, TagSample
from specfuse.core.params import DeckGeometry, DeckSensorModel, VehicleModel

__all__ = [
    "DeckGeometry", "DeckSample", "DeckSensorModel", "GnssSample", "ImuSample", "InputError", "RigidBodyState",
    "SensorFrame", "TagSample", "VehicleModel",
]  # fmt: skip
