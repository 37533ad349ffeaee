"""The prediction methods by name: a registry of factories of :class:`~specfuse.core.interfaces.SignalPredictor`.

A method is built for the deck sensor it will see: the SpecFuse filter takes the sensor's noise
from its :class:`~specfuse.core.params.DeckSensorModel` (the baselines estimate what they need).
SpecFuse fuses the gyro and the accelerometer as well as attitude and GNSS; the baselines see
attitude and GNSS only, as in the paper. :func:`make_predictor` wraps a method in the stream
cleaning of :class:`~specfuse.predict.deck.DeckPredictor`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.interfaces import SignalPredictor
from specfuse.core.params import DeckGeometry, DeckSensorModel
from specfuse.core.registry import Registry
from specfuse.predict.ar import ARPredictor
from specfuse.predict.deck import DeckPredictor
from specfuse.predict.fft_kf import FFTKFPredictor
from specfuse.predict.persistence import PersistencePredictor
from specfuse.predict.specfuse import SpecFuseConfig, SpecFusePredictor
from specfuse.predict.wiener import WienerConfig, WienerPredictor

__all__ = ["DEFAULT_METHOD", "METHODS", "PREDICTORS", "make_predictor", "method_factory", "specfuse_config"]

MethodFactory = Callable[[float], SignalPredictor]
"""``dt_s -> SignalPredictor``: a method, ready to be built (again, after a reset) on a clock."""

PREDICTORS: Registry[Callable[[DeckSensorModel | None], MethodFactory]] = Registry("prediction method")
"""Prediction methods by name, SpecFuse first: ``PREDICTORS.get(name)(sensor) -> MethodFactory``."""


@PREDICTORS.register("specfuse")
def _specfuse(sensor: DeckSensorModel | None) -> MethodFactory:
    config = SpecFuseConfig() if sensor is None else specfuse_config(sensor)
    return lambda dt: SpecFusePredictor(dt, 6, config)


@PREDICTORS.register("wiener")
def _wiener(sensor: DeckSensorModel | None) -> MethodFactory:
    return lambda dt: WienerPredictor(dt, 6)


@PREDICTORS.register("wiener-ridges")
def _wiener_ridges(sensor: DeckSensorModel | None) -> MethodFactory:
    """The Wiener predictor solved for three ridges, each knot and DoF forecasting with the one its own errors favour
    (docs/decisions/0017-wiener-ridge-from-the-stream.md)."""
    return lambda dt: WienerPredictor(dt, 6, WienerConfig(ridges=WIENER_RIDGES))


@PREDICTORS.register("fft-kf")
def _fft_kf(sensor: DeckSensorModel | None) -> MethodFactory:
    return lambda dt: FFTKFPredictor(dt, 6)


@PREDICTORS.register("ar")
def _ar(sensor: DeckSensorModel | None) -> MethodFactory:
    return lambda dt: ARPredictor(dt, 6)


@PREDICTORS.register("persistence")
def _persistence(sensor: DeckSensorModel | None) -> MethodFactory:
    return lambda dt: PersistencePredictor(dt, 6)


WIENER_RIDGES = (1e-4, 1e-2, 1e-1)
"""The ridge candidates of ``wiener-ridges``: the default's, and two and three decades heavier."""

METHODS = PREDICTORS.names()
"""The registered method names, SpecFuse (the paper's) first."""

DEFAULT_METHOD = "wiener"
"""The method the landing stack flies: the one closest to the predictability bound in open and closed
loop (docs/decisions/0010-deck-predictor-at-the-bound.md)."""


def method_factory(name: str, sensor: DeckSensorModel | None = None) -> MethodFactory:
    """``dt_s -> SignalPredictor`` for the method ``name``; ``ValueError`` naming the known ones otherwise."""
    try:
        return PREDICTORS.get(name)(sensor)
    except KeyError as exc:
        raise ValueError(str(exc)) from None


def make_predictor(method: str, geometry: DeckGeometry, sensor: DeckSensorModel | None = None) -> DeckPredictor:
    """A deck predictor running ``method`` on the stream of the deck sensor ``sensor`` (default: 50 Hz, typical noise)."""
    sensor = DeckSensorModel() if sensor is None else sensor
    return DeckPredictor(method_factory(method, sensor), geometry, rate_hz=sensor.rate_hz)


def specfuse_config(sensor: DeckSensorModel) -> SpecFuseConfig:
    """SpecFuse's measurement noise from the deck sensor's specification."""
    pos = (sensor.gnss_noise_m, sensor.gnss_noise_m, sensor.gnss_vertical_noise_m)
    att = (sensor.attitude_noise_rad,) * 3
    rate = (math.inf,) * 3 + (sensor.gyro_noise_radps,) * 3
    # The CG's acceleration: the accelerometer's noise and the attitude's, which tilts gravity into it.
    accel = (math.hypot(sensor.accel_noise_mps2, GRAVITY_MPS2 * sensor.attitude_noise_rad),) * 3 + (math.inf,) * 3
    return SpecFuseConfig(noise_std=tuple(max(v, 1e-6) for v in pos + att), rate_noise_std=rate,
                          accel_noise_std=tuple(max(v, 1e-6) for v in accel))  # fmt: skip
