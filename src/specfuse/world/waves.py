"""A seeded, non-repeating realisation of a (directional) wave spectrum.

The sea is a sum of ``n`` sinusoids, one per frequency bin: each takes a frequency drawn
uniformly inside its bin (so no two realisations share a frequency grid and the sum has no
period within any landing window), an amplitude ``sqrt(2 S(omega) d omega)``, a uniform
random phase and, for short-crested seas, its own direction drawn from the cos-2s
distribution (the single-summation method, which avoids phase locking between
directions), stratified over neighbouring components. Elevation is evaluated at arbitrary times and points, vectorised in chunks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.world.spectrum import cos2s_quantile, frequency_band, jonswap

_CHUNK = 4096  # time samples per block of the (time x component) phase matrix
_BLOCK = 256  # inner block length of the uniform-grid factorisation
_DIRECTION_BLOCK = 16  # neighbouring components whose directions are stratified together


@dataclass(frozen=True)
class WaveComponents:
    """A realised sea: one entry per sinusoid (all arrays of shape ``(n,)``).

    Attributes
    ----------
    omega_rad_s : angular frequency, rad/s (absolute, Earth-fixed).
    amplitude_m : amplitude, m.
    phase_rad : phase at t = 0 at the world origin, rad.
    direction_rad : ENU azimuth each component travels toward, rad.
    """

    omega_rad_s: np.ndarray
    amplitude_m: np.ndarray
    phase_rad: np.ndarray
    direction_rad: np.ndarray

    @property
    def wavenumber_rad_m(self) -> np.ndarray:
        """Deep-water wavenumber ``omega^2 / g``, rad/m."""
        return self.omega_rad_s**2 / GRAVITY_MPS2

    @property
    def complex_amplitude(self) -> np.ndarray:
        """``a exp(i phase)``: the complex amplitude at the origin, m."""
        return self.amplitude_m * np.exp(1j * self.phase_rad)

    def elevation(self, t: np.ndarray, x_m: float = 0.0, y_m: float = 0.0) -> np.ndarray:
        """Free-surface elevation (m) at a fixed point for times ``t`` (s)."""
        k = self.wavenumber_rad_m
        spatial = k * (np.cos(self.direction_rad) * x_m + np.sin(self.direction_rad) * y_m)
        coeff = self.complex_amplitude * np.exp(-1j * spatial)
        return harmonic_sum(t, self.omega_rad_s, coeff[:, None])[:, 0]


def harmonic_sum(t: np.ndarray, omega: np.ndarray, coeff: np.ndarray) -> np.ndarray:
    """``Re sum_k coeff[k, j] exp(i omega[k] t)`` for every time: shape ``(len(t), m)``.

    ``coeff`` is ``(n, m)``: ``m`` signals sharing the ``n`` frequencies. On a uniform
    time grid ``t = t0 + (a * nb + b) dt`` the phase factor splits into
    ``exp(i w (t0 + a nb dt)) * exp(i w b dt)`` and the sum becomes one complex matrix
    product per signal (BLAS instead of ``len(t) * n`` complex exponentials); other
    grids are evaluated directly in chunks of time.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.size >= 4 * _BLOCK and _is_uniform(t):
        return _harmonic_sum_uniform(t, omega, coeff)
    out = np.empty((t.size, coeff.shape[1]))
    for start in range(0, t.size, _CHUNK):
        block = t[start : start + _CHUNK]
        out[start : start + _CHUNK] = (np.exp(1j * np.outer(block, omega)) @ coeff).real
    return out


def _is_uniform(t: np.ndarray) -> bool:
    step = np.diff(t)
    return bool(step[0] > 0 and np.allclose(step, step[0], rtol=1e-9, atol=1e-12))


def _harmonic_sum_uniform(t: np.ndarray, omega: np.ndarray, coeff: np.ndarray) -> np.ndarray:
    dt = (t[-1] - t[0]) / (t.size - 1)
    n_outer = -(-t.size // _BLOCK)
    outer = np.exp(1j * np.outer(t[0] + np.arange(n_outer) * _BLOCK * dt, omega))
    inner = np.exp(1j * np.outer(np.arange(_BLOCK) * dt, omega))
    out = np.empty((n_outer * _BLOCK, coeff.shape[1]))
    for j in range(coeff.shape[1]):
        out[:, j] = (inner @ (outer * coeff[:, j]).T).real.T.ravel()
    return out[: t.size]


def _stratified_uniform(n: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform draws stratified within each block of ``_DIRECTION_BLOCK`` neighbouring components.

    Every band of that many adjacent frequencies then samples the spreading distribution
    evenly, so the realised directional spectrum of any band is the target one: with
    independent draws each band's response would carry a fixed random error of
    ``1/sqrt(block)`` that a long-memory predictor could learn.
    """
    block = _DIRECTION_BLOCK
    strata = np.concatenate([rng.permutation(block) for _ in range(-(-n // block))])[:n]
    return (strata + rng.uniform(size=n)) / block


def realise(
    hs_m: float,
    tp_s: float,
    gamma: float,
    heading_rad: float,
    spreading_s: float | None,
    n_components: int,
    rng: np.random.Generator,
) -> WaveComponents:
    """Draw a realisation of a JONSWAP sea (``gamma = 1`` gives Pierson-Moskowitz).

    Parameters
    ----------
    hs_m, tp_s, gamma : spectrum parameters (m, s, -).
    heading_rad : mean ENU azimuth the waves travel toward, rad.
    spreading_s : cos-2s exponent, or ``None`` for long-crested waves.
    n_components : number of sinusoids.
    rng : the only source of randomness.
    """
    lo, hi = frequency_band(hs_m, tp_s, gamma)
    edges = np.linspace(lo, hi, n_components + 1)
    width = np.diff(edges)
    omega = edges[:-1] + width * rng.uniform(size=n_components)
    amplitude = np.sqrt(2.0 * jonswap(omega, hs_m, tp_s, gamma) * width)
    # Rescale so the realisation's variance is the spectrum's m0 (the band holds 99.9 %).
    amplitude *= hs_m / (4.0 * np.sqrt(0.5 * np.sum(amplitude**2)))
    phase = rng.uniform(0.0, 2.0 * np.pi, size=n_components)
    if spreading_s is None:
        direction = np.full(n_components, heading_rad)
    else:
        direction = cos2s_quantile(_stratified_uniform(n_components, rng), heading_rad, spreading_s)
    return WaveComponents(omega, amplitude, phase, direction)
