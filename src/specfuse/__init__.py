"""SpecFuse: forecast a ship deck's motion from its IMU and land a quadrotor on it, in simulation and in flight.

The names a user needs are here (imported on first use, so ``import specfuse`` stays light and the
onboard packages never load the simulator):

    >>> import specfuse as sf
    >>> world = sf.build_world(sf.load_scenario("paper-sim"), seed=1, duration_s=60.0)
    >>> predictor = sf.make_predictor("specfuse", world.deck_geometry, world.deck_sensor)

See the README's Python section for a forecast and a trial end to end.
"""

from __future__ import annotations

from importlib import import_module

__version__ = "0.1.0"

_EXPORTS = {
    # the deck predictor
    "make_predictor": "specfuse.predict.methods",
    "PREDICTORS": "specfuse.predict.methods",
    "METHODS": "specfuse.predict.methods",
    "DeckPredictor": "specfuse.predict.deck",
    "DeckForecast": "specfuse.predict.deck",
    "NotReadyError": "specfuse.predict.base",
    # what the flight software is told and receives
    "DeckSample": "specfuse.core.messages",
    "SensorFrame": "specfuse.core.messages",
    "DeckGeometry": "specfuse.core.params",
    "DeckSensorModel": "specfuse.core.params",
    "VehicleModel": "specfuse.core.params",
    "InputError": "specfuse.core.errors",
    # the onboard stack
    "StackConfig": "specfuse.stack.config",
    "load_stack_config": "specfuse.stack.config",
    "build_stack": "specfuse.stack.compose",
    "OnboardStack": "specfuse.stack.onboard",
    "Phase": "specfuse.control.supervisor",
    # the simulator
    "Scenario": "specfuse.scenario",
    "load_scenario": "specfuse.scenario",
    "preset_names": "specfuse.scenario",
    "World": "specfuse.world.build",
    "build_world": "specfuse.world.build",
    "Quadrotor": "specfuse.vehicle.quadrotor",
    "X40": "specfuse.vehicle.quadrotor",
    "UavSensors": "specfuse.vehicle.sensors",
    "UavSensorSpec": "specfuse.vehicle.sensors",
    "Faults": "specfuse.sim.faults",
    "simulate": "specfuse.sim.trial",
    "run_trial": "specfuse.sim.trial",
    "TrialConfig": "specfuse.sim.trial",
    "TrialOptions": "specfuse.sim.trial",
    "TrialResult": "specfuse.sim.trial",
    "Outcome": "specfuse.sim.trial",
}

__all__ = ["__version__", *_EXPORTS]


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'specfuse' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
