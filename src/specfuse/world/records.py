"""Sampled records of a world (the sea run and the wind run) and their summary statistics.

A record holds the time series the CLI reports, plots and exports. Statistics here are
plain estimates from the samples (4 x std for Hs, the Welch peak for Tp), so they can be
compared with the scenario's nominal values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from specfuse.core.conventions import DOF_NAMES
from specfuse.world.build import World
from specfuse.world.deck_imu import CHANNELS, DeckImuSamples
from specfuse.world.vessel import DeckState

DOF_COLUMNS = ("surge_m", "sway_m", "heave_m", "roll_rad", "pitch_rad", "yaw_rad")
PAD_COLUMNS = ("pad_x_m", "pad_y_m", "pad_z_m")
CG_COLUMNS = ("cg_x_m", "cg_y_m", "cg_z_m")
WELCH_SEGMENT_S = 300.0
"""Welch segment length for measured spectra, s (resolution 1/300 Hz)."""


def welch_psd(x: np.ndarray, fs_hz: float, segment_s: float = WELCH_SEGMENT_S) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD in units^2 s/rad against angular frequency (rad/s)."""
    nperseg = int(min(x.size, segment_s * fs_hz))
    f, p = signal.welch(x, fs=fs_hz, nperseg=nperseg, detrend="constant")
    return 2.0 * np.pi * f, p / (2.0 * np.pi)


@dataclass(frozen=True)
class SeaRecord:
    """One sampled sea run: elevation at the origin, true deck motion, pad, deck sensor."""

    world: World
    t: np.ndarray
    elevation_m: np.ndarray
    motions: np.ndarray
    pad: DeckState
    imu: DeckImuSamples

    @property
    def rate_hz(self) -> float:
        return 1.0 / (self.t[1] - self.t[0])

    def summary(self) -> dict:
        """Measured statistics (SI, angles in degrees for reporting)."""
        waves = self.world.scenario.waves
        omega, psd = welch_psd(self.elevation_m, self.rate_hz)
        deck_std = {
            f"{name}_{'deg' if i >= 3 else 'm'}": float(
                np.degrees(self.motions[:, i].std()) if i >= 3 else self.motions[:, i].std()
            )
            for i, name in enumerate(DOF_NAMES)
        }
        return {
            "scenario": self.world.scenario.name,
            "seed": self.world.seed,
            "duration_s": self.world.duration_s,
            "hs_measured_m": float(4.0 * self.elevation_m.std()),
            "hs_spec_m": waves.hs_m,
            "tp_s": float(2.0 * np.pi / omega[np.argmax(psd[1:]) + 1]),
            "tp_spec_s": waves.tp_s,
            "deck_std": deck_std,
            "pad_heave_std_m": float(self.pad.position[:, 2].std()),
            "pad_speed_std_mps": float(np.linalg.norm(self.pad.velocity - self.pad.velocity.mean(0), axis=1).std()),
            "max_inclination_deg": float(np.degrees(self.pad.inclination_rad.max())),
            "imu_dropped_fraction": float(np.isnan(self.imu.values[:, 0]).mean()),
        }

    def columns(self) -> dict[str, np.ndarray]:
        """The export table's columns, in order: time, true DoF, pad and CG (world), measurements."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        cols.update({name: self.motions[:, i] for i, name in enumerate(DOF_COLUMNS)})
        cols.update({name: self.pad.position[:, i] for i, name in enumerate(PAD_COLUMNS)})
        cg = self.world.vessel.point(self.t, np.zeros(3)).position
        cols.update({name: cg[:, i] for i, name in enumerate(CG_COLUMNS)})
        cols.update({name: self.imu.values[:, i] for i, name in enumerate(CHANNELS)})
        return cols


def record_sea(world: World) -> SeaRecord:
    """Sample the world on the deck sensor's clock over its whole duration."""
    imu = world.deck_imu()
    t = imu.t
    return SeaRecord(
        world=world,
        t=t,
        elevation_m=world.waves.elevation(t),
        motions=world.vessel.motions(t),
        pad=world.pad(t),
        imu=imu,
    )


@dataclass(frozen=True)
class WindRecord:
    """One sampled wind run at the deck: ENU velocity and the turbulence components."""

    world: World
    t: np.ndarray
    velocity_mps: np.ndarray
    turbulence_mps: np.ndarray

    def summary(self) -> dict:
        wind = self.world.wind
        speed = np.linalg.norm(self.velocity_mps[:, :2], axis=1)
        return {
            "scenario": self.world.scenario.name,
            "seed": self.world.seed,
            "duration_s": self.world.duration_s,
            "mean_mps": float(np.linalg.norm(self.velocity_mps.mean(0))),
            "mean_spec_mps": self.world.scenario.wind.mean_mps,
            "max_horizontal_mps": float(speed.max()),
            "std_mps": dict(zip("uvw", map(float, self.turbulence_mps.std(0)))),
            "sigma_spec_mps": dict(zip("uvw", map(float, wind.sigma_mps))),
            "scale_length_m": dict(zip("uvw", map(float, wind.scale_length_m))),
        }


def record_wind(world: World, rate_hz: float = 50.0) -> WindRecord:
    """Sample the wind at the pad's mean position over the world's duration."""
    t = np.arange(0.0, world.duration_s, 1.0 / rate_hz)
    return WindRecord(world, t, world.wind(t), world.wind.turbulence(t))
