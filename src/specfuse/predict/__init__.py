"""Onboard deck-motion prediction: the stream cleaning, the SpecFuse predictor and its baselines, by name."""

from specfuse.predict.base import NotReadyError, SignalForecast
from specfuse.predict.deck import DeckForecast, DeckPredictor, MeanPadTrack
from specfuse.predict.methods import METHODS, PREDICTORS, make_predictor, method_factory

__all__ = [
    "METHODS", "PREDICTORS", "DeckForecast", "DeckPredictor", "MeanPadTrack", "NotReadyError", "SignalForecast",
    "make_predictor", "method_factory",
]  # fmt: skip
