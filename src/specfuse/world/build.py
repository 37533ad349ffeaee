"""Assemble a seeded world (sea, vessel, wind, deck sensor) from a validated scenario.

This is where scenario degrees become radians. One integer seed fans out through
``numpy.random.SeedSequence.spawn`` into independent streams for the waves, the wind and
the deck sensor, so each part is reproducible on its own.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from specfuse.core.params import DeckGeometry, DeckSensorModel
from specfuse.scenario import Scenario
from specfuse.world.deck_imu import DeckImuSamples, sample_deck_imu
from specfuse.world.rao import ParametricRao, RaoModel, RaoTable
from specfuse.world.vessel import DeckState, Vessel
from specfuse.world.waves import WaveComponents, realise
from specfuse.world.wind import Gust, WindField, WindParams

__all__ = ["World", "build_world", "rao_model", "wind_params"]

_DEG = np.pi / 180.0


@dataclass(frozen=True)
class World:
    """Everything a trial happens in; the deck sensor draws from its own seeded stream."""

    scenario: Scenario
    seed: int
    duration_s: float
    waves: WaveComponents
    vessel: Vessel
    wind: WindField
    pad_offset_m: np.ndarray
    imu_offset_m: np.ndarray
    _imu_seed: np.random.SeedSequence

    def pad(self, t: np.ndarray) -> DeckState:
        """Kinematics of the landing pad's centre."""
        return self.vessel.point(t, self.pad_offset_m)

    def deck_imu(self) -> DeckImuSamples:
        """The deck IMU/GNSS stream over the whole duration (same seed, same samples)."""
        rng = np.random.default_rng(self._imu_seed)
        spec = self.scenario.deck_imu
        return sample_deck_imu(self.vessel, self.imu_offset_m, spec, self.duration_s, rng)

    @property
    def deck_geometry(self) -> DeckGeometry:
        """Where the pad and the deck sensor sit, as the flight software is told."""
        return DeckGeometry(tuple(self.pad_offset_m.tolist()), tuple(self.imu_offset_m.tolist()))

    @property
    def deck_sensor(self) -> DeckSensorModel:
        """The deck sensor's rate and noise, as the flight software is told (SI)."""
        return self.scenario.deck_imu.sensor_model()


@lru_cache(maxsize=1)
def _bem_table() -> RaoTable:
    return RaoTable.load()


def rao_model(scenario: Scenario) -> tuple[RaoModel, float]:
    """The scenario's RAO model and the CG height above the waterline (m)."""
    spec = scenario.vessel
    if spec.rao == "bem-usv55":
        table = _bem_table()
        return table, float(table.meta["cog_m"][2])
    p = spec.parametric.model_dump()
    cog = p.pop("cog_height_m")
    return ParametricRao(**p), cog


def wind_params(scenario: Scenario) -> WindParams:
    """The scenario's wind in SI, gusts without a direction blowing with the mean wind."""
    w = scenario.wind
    gusts = tuple(
        Gust(
            start_s=g.start_s,
            duration_s=g.duration_s,
            peak_mps=g.peak_mps,
            direction_rad=(w.direction_deg if g.direction_deg is None else g.direction_deg) * _DEG,
        )
        for g in w.gusts
    )
    return WindParams(
        mean_mps=w.mean_mps,
        direction_rad=w.direction_deg * _DEG,
        altitude_m=w.altitude_m,
        sigma_mps=w.sigma_uvw,
        gusts=gusts,
    )


def build_world(scenario: Scenario, seed: int, duration_s: float) -> World:
    """Realise the scenario for ``duration_s`` seconds with the given seed."""
    if duration_s <= 0:
        raise ValueError(f"duration_s must be positive, got {duration_s}")
    wave_seed, wind_seed, imu_seed = np.random.SeedSequence(seed).spawn(3)
    ws = scenario.waves
    waves = realise(
        ws.hs_m,
        ws.tp_s,
        ws.peak_enhancement,
        ws.heading_deg * _DEG,
        ws.spreading_s,
        ws.n_components,
        np.random.default_rng(wave_seed),
    )
    rao, cog_height = rao_model(scenario)
    vs = scenario.vessel
    vessel = Vessel(waves, rao, vs.heading_deg * _DEG, vs.speed_mps, cog_height)
    wind = WindField(wind_params(scenario), duration_s, np.random.default_rng(wind_seed))
    return World(
        scenario=scenario,
        seed=seed,
        duration_s=duration_s,
        waves=waves,
        vessel=vessel,
        wind=wind,
        pad_offset_m=np.asarray(vs.pad_offset_m, float),
        imu_offset_m=np.asarray(vs.imu_offset_m, float),
        _imu_seed=imu_seed,
    )
