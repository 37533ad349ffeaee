"""Response amplitude operators: the shipped BEM table and a parametric second-order model.

Both map wave frequency ``omega`` (rad/s) and heading relative to the bow ``beta`` (rad,
0 following seas, pi head seas) to complex RAOs ``(6, n)`` in the ``exp(+i omega t)``
convention of :mod:`specfuse.core.conventions`: translations in m/m, rotations in rad/m.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np
from scipy.interpolate import PchipInterpolator

from specfuse.core.conventions import GRAVITY_MPS2

DEFAULT_TABLE = "usv55_rao.npz"
"""The precomputed Capytaine table of the default 5.5 m USV (see docs/hydrodynamics.md)."""


class RaoModel(Protocol):
    """Anything that gives the six complex RAOs for paired frequencies and headings."""

    def __call__(self, omega_rad_s: np.ndarray, beta_rad: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class RaoTable:
    """RAOs tabulated on a (heading, frequency) grid, interpolated bilinearly.

    Attributes
    ----------
    omega_rad_s : (n_omega,) increasing wave frequencies, rad/s.
    heading_rad : (n_heading,) increasing headings in [0, 2 pi), rad.
    rao : (6, n_heading, n_omega) complex RAOs.
    meta : hull description (mass, dimensions, natural periods, provenance).
    """

    omega_rad_s: np.ndarray
    heading_rad: np.ndarray
    rao: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n_h, n_w = self.heading_rad.size, self.omega_rad_s.size
        if self.rao.shape != (6, n_h, n_w):
            raise ValueError(f"rao has shape {self.rao.shape}, expected (6, {n_h}, {n_w})")
        if np.any(np.diff(self.omega_rad_s) <= 0) or np.any(np.diff(self.heading_rad) <= 0):
            raise ValueError("omega_rad_s and heading_rad must be strictly increasing")

    @classmethod
    def load(cls, path: str | Path | None = None) -> RaoTable:
        """Read a table written by :meth:`save` (default: the shipped USV table)."""
        path = Path(path) if path is not None else Path(__file__).parent / "data" / DEFAULT_TABLE
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta_json"])) if "meta_json" in data else {}
            return cls(data["omega_rad_s"], data["heading_rad"], data["rao"], meta)

    def save(self, path: str | Path) -> None:
        """Write the table as a compressed ``.npz`` (the format :meth:`load` reads)."""
        np.savez_compressed(
            path,
            omega_rad_s=self.omega_rad_s,
            heading_rad=self.heading_rad,
            rao=self.rao,
            meta_json=np.array(json.dumps(self.meta)),
        )

    def __call__(self, omega_rad_s: np.ndarray, beta_rad: np.ndarray) -> np.ndarray:
        """Interpolated RAOs ``(6, n)``: PCHIP in frequency (no kinks between the BEM
        frequencies, no overshoot at resonances), linear and periodic in heading.
        Frequencies outside the table are clamped to it.
        """
        w = np.clip(np.asarray(omega_rad_s, float), self.omega_rad_s[0], self.omega_rad_s[-1])
        b = np.mod(np.asarray(beta_rad, float), 2.0 * np.pi)
        w, b = np.broadcast_arrays(w, b)
        at_w = self._in_frequency(w.ravel())  # (6, n_heading, n)
        h = np.append(self.heading_rad, self.heading_rad[0] + 2.0 * np.pi)
        ih = np.clip(np.searchsorted(h, b.ravel(), side="right") - 1, 0, self.heading_rad.size - 1)
        fh = (b.ravel() - h[ih]) / (h[ih + 1] - h[ih])
        ih1 = (ih + 1) % self.heading_rad.size
        cols = np.arange(w.size)
        out = (1 - fh) * at_w[:, ih, cols] + fh * at_w[:, ih1, cols]
        return out.reshape((6,) + w.shape)

    def _in_frequency(self, w: np.ndarray) -> np.ndarray:
        real = PchipInterpolator(self.omega_rad_s, self.rao.real, axis=2)(w)
        imag = PchipInterpolator(self.omega_rad_s, self.rao.imag, axis=2)(w)
        return real + 1j * imag


@dataclass(frozen=True)
class ParametricRao:
    """Quick-study RAOs: Froude-Krylov excitation on a rectangular waterplane x 2nd-order response.

    Long waves are followed exactly (heave -> elevation, roll and pitch -> the local wave
    slope, surge and sway -> the surface particles' horizontal orbit); the hull averages
    shorter waves over its length ``L`` and beam ``B`` (``sinc`` for heave, the
    moment-weighted ``3 (sin x - x cos x) / x^3`` for the rotations); heave, roll and
    pitch then pass through a damped oscillator of the given natural period and damping
    ratio. Yaw is the rotation of the horizontal orbit field along the hull.
    """

    length_m: float
    beam_m: float
    heave_period_s: float
    roll_period_s: float
    pitch_period_s: float
    heave_damping: float
    roll_damping: float
    pitch_damping: float

    def __call__(self, omega_rad_s: np.ndarray, beta_rad: np.ndarray) -> np.ndarray:
        w, b = np.broadcast_arrays(np.asarray(omega_rad_s, float), np.asarray(beta_rad, float))
        k = w**2 / GRAVITY_MPS2
        kx, ky = k * np.cos(b), k * np.sin(b)
        ax, ay = 0.5 * kx * self.length_m, 0.5 * ky * self.beam_m
        heave_fk = _sinc(ax) * _sinc(ay)
        out = np.empty((6,) + w.shape, dtype=complex)
        out[0] = -1j * np.cos(b) * _sinc(ax)
        out[1] = -1j * np.sin(b) * _sinc(ay)
        out[2] = heave_fk * _oscillator(w, self.heave_period_s, self.heave_damping)
        out[3] = -1j * ky * _moment_avg(ay) * _sinc(ax) * _oscillator(w, self.roll_period_s, self.roll_damping)
        out[4] = 1j * kx * _moment_avg(ax) * _sinc(ay) * _oscillator(w, self.pitch_period_s, self.pitch_damping)
        out[5] = -np.sin(b) * kx * _moment_avg(ax)
        return out


def _sinc(x: np.ndarray) -> np.ndarray:
    """``sin(x) / x`` with the limit 1 at 0."""
    return np.sinc(x / np.pi)


def _moment_avg(x: np.ndarray) -> np.ndarray:
    """``3 (sin x - x cos x) / x^3``: a slope averaged with a linear (moment) weight."""
    x = np.asarray(x, float)
    small = np.abs(x) < 1e-3
    xs = np.where(small, 1.0, x)
    return np.where(small, 1.0 - x**2 / 10.0, 3.0 * (np.sin(xs) - xs * np.cos(xs)) / xs**3)


def _oscillator(omega: np.ndarray, period_s: float, damping: float) -> np.ndarray:
    """Unit-static-gain second-order response ``wn^2 / (wn^2 - w^2 + 2 i zeta wn w)``."""
    wn = 2.0 * np.pi / period_s
    return wn**2 / (wn**2 - omega**2 + 2j * damping * wn * omega)
