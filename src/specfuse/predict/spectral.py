"""Spectral decomposition of a whole-period window: DFT, Welch-averaged energies, the amplitude cut.

The paper takes the DFT of the window ``[T, t]`` that spans whole periods and keeps the
components whose amplitude reaches 2 % of the largest. Here the window's DFT bins fix the
frequencies of the oscillator bank's lines. A single window's periodogram of a random sea
scatters by 100 % per bin, so each bin's energy is instead the average of that window
length's periodogram over the whole history (half-overlapping windows ending now, Welch's
method), Hann-tapered: a rectangular window's leakage spreads the peak's energy over distant
bins, and those phantom lines would tell the filter that the sea is rougher than it is. The
measurement noise's flat floor is subtracted. The cut keeps the bins whose amplitude reaches
a given fraction of the largest; the energy of the others is returned as a residual, which
the filter treats as extra measurement noise (without it, the filter would believe the
unmodelled motion does not exist).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Components:
    """Harmonic components of one channel: frequency (Hz), amplitude, phase (rad), bin width (Hz)."""

    freq_hz: np.ndarray
    amplitude: np.ndarray
    phase_rad: np.ndarray
    bin_hz: float


def dft_components(window: np.ndarray, dt_s: float) -> Components:
    """One-sided DFT of a mean-removed window: every positive-frequency bin below Nyquist.

    ``x(t_k) ~ sum_i A_i sin(2 pi f_i t_k + phi_i)`` with ``t_k = k dt_s`` measured from the
    window's first sample; phases via ``atan2``, so every quadrant is right.
    """
    n = window.size
    spectrum = np.fft.rfft(window - window.mean())
    k = np.arange(1, (n - 1) // 2 + 1)
    coeff = spectrum[k]
    # X_k = (n / 2) A exp(i (phi - pi / 2)) for A sin(2 pi f t + phi) on bin k
    phase = np.angle(coeff) + 0.5 * np.pi
    phase = np.mod(phase + np.pi, 2.0 * np.pi) - np.pi
    return Components(k / (n * dt_s), 2.0 * np.abs(coeff) / n, phase, 1.0 / (n * dt_s))


def welch_variance(
    history: np.ndarray, window_len: int, noise_var: float, valid: np.ndarray | None = None
) -> np.ndarray:
    """Variance (units^2) in each positive bin of a ``window_len`` DFT, averaged over the history.

    Hann-tapered, half-overlapping windows ending at the latest sample; the bins are those of
    :func:`dft_components` for the same length. ``noise_var`` is the variance of the white
    measurement noise per sample; its floor ``2 noise_var / window_len`` per bin is removed.
    Windows with a sample flagged invalid in ``valid`` are left out while any clean one is left.
    """
    taper = np.hanning(window_len + 1)[:-1]
    ends = np.arange(history.size, window_len - 1, -max(window_len // 2, 1))
    index = ends[:, None] - window_len + np.arange(window_len)
    if valid is not None:
        clean = valid[index].all(axis=1)
        index = index[clean] if clean.any() else index
    segments = history[index]
    segments = (segments - segments.mean(axis=1, keepdims=True)) * taper
    power = np.abs(np.fft.rfft(segments, axis=1)) ** 2
    k = np.arange(1, (window_len - 1) // 2 + 1)
    variance = 2.0 / (window_len * np.sum(taper**2)) * power[:, k].mean(axis=0)
    return np.maximum(variance - 2.0 * noise_var / window_len, 0.0)


def significant(amplitude: np.ndarray, cut: float, max_count: int) -> np.ndarray:
    """Sorted indices of the components with ``A >= cut * max(A)``, at most the ``max_count`` largest."""
    if amplitude.size == 0 or not np.any(amplitude > 0):
        return np.zeros(0, dtype=int)
    keep = np.flatnonzero(amplitude >= cut * amplitude.max())
    if keep.size > max_count:
        keep = keep[np.argsort(amplitude[keep])[::-1][:max_count]]
    return np.sort(keep)


@dataclass(frozen=True)
class Lines:
    """Spectral lines of one channel for the oscillator bank.

    Attributes
    ----------
    freq_hz, variance : (k,) centre (Hz) and energy (units^2) of each kept line.
    bin_hz : DFT bin width, Hz (sets the lines' width).
    residual : energy of the bins under the cut, units^2.
    residual_derivative : energy of a measured derivative (rate or acceleration) in those
        bins, from that measurement's own spectrum (0 without one), units^2/s^2 or /s^4.
    """

    freq_hz: np.ndarray
    variance: np.ndarray
    bin_hz: float
    residual: float
    residual_derivative: float


def spectral_lines(
    history: np.ndarray,
    valid: np.ndarray,
    window_len: int,
    dt_s: float,
    noise_var: float,
    cut: float,
    max_lines: int,
    derivative: tuple[np.ndarray, np.ndarray, float] | None = None,
) -> Lines:
    """Lines of one channel: the DFT bins of the latest ``window_len`` samples (the whole-period
    window) with their Welch-averaged energies (:func:`welch_variance`), cut at ``cut`` of the
    largest amplitude ``sqrt(2 variance)``.

    ``history`` and ``valid`` are ``(n,)`` samples every ``dt_s`` seconds and their flags;
    ``noise_var`` is the white measurement noise's variance per sample (units^2).
    ``derivative`` is the same channel's measured derivative (history, flags, noise variance),
    whose energy in the dropped bins is measured on its own spectrum: scaling the value's
    (noise-dominated) high-frequency bins by ``w^2`` or ``w^4`` instead would call the
    derivative far noisier than it is.
    """
    bins = dft_components(history[-window_len:], dt_s)
    variance = welch_variance(history, window_len, noise_var, valid)
    keep = significant(np.sqrt(2.0 * variance), cut, max_lines)
    dropped = np.ones(variance.size, dtype=bool)
    dropped[keep] = False
    residual_derivative = 0.0
    if derivative is not None:
        d_history, d_valid, d_noise_var = derivative
        residual_derivative = float(welch_variance(d_history, window_len, d_noise_var, d_valid)[dropped].sum())
    return Lines(
        freq_hz=bins.freq_hz[keep],
        variance=variance[keep],
        bin_hz=bins.bin_hz,
        residual=float(variance[dropped].sum()),
        residual_derivative=residual_derivative,
    )
