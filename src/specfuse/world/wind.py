"""Wind at the deck: mean + Dryden turbulence (MIL-F-8785C low altitude) + discrete 1-cosine gusts.

Turbulence components are ``u`` (along the mean wind), ``v`` (90 deg counter-clockwise of ``u``)
and ``w`` (up). Each is the output of an exactly discretised shaping filter driven by unit
white noise and started from its stationary distribution, so the record's variance is
``sigma**2`` whatever the time step. Directions follow :mod:`specfuse.core.conventions` (ENU,
azimuths counter-clockwise from East, naming where the wind blows toward).
"""

from __future__ import annotations

import math


import numpy as np
from scipy import linalg, signal

from specfuse.core.config import NonNegative, Positive, config

_FT_M = 0.3048
"""Metres per foot (the MIL-F-8785C formulas are in feet)."""


@config
class Gust:
    """Discrete 1-cosine gust ``v(t) = peak/2 (1 - cos(2 pi (t - start)/duration))`` inside the pulse.

    Attributes: ``start_s`` (s), ``duration_s`` (s, full pulse length), ``peak_mps`` (m/s, >= 0)
    and ``direction_rad`` (ENU azimuth the gust blows toward).
    """

    start_s: float
    duration_s: Positive
    peak_mps: NonNegative
    direction_rad: float

    def speed(self, t: np.ndarray) -> np.ndarray:
        """Gust speed in m/s at times ``t`` (s); zero outside ``[start, start + duration]``."""
        phase = (np.asarray(t, dtype=float) - self.start_s) / self.duration_s
        pulse = 0.5 * self.peak_mps * (1.0 - np.cos(2.0 * np.pi * phase))
        return np.where((phase >= 0.0) & (phase <= 1.0), pulse, 0.0)


@config
class WindParams:
    """Wind description: mean speed (m/s) toward ``direction_rad``, Dryden turbulence, gusts.

    ``altitude_m`` sets the Dryden scale lengths, and the intensities too when ``sigma_mps``
    (u, v, w in m/s) is ``None``.
    """

    mean_mps: NonNegative
    direction_rad: float
    altitude_m: Positive
    sigma_mps: tuple[NonNegative, NonNegative, NonNegative] | None
    gusts: tuple[Gust, ...] = ()


def _altitude_ft(altitude_m: float) -> float:
    if not (math.isfinite(altitude_m) and altitude_m > 0.0):
        raise ValueError(f"wind: altitude_m={altitude_m!r} is invalid; it must be finite and > 0")
    return min(max(altitude_m / _FT_M, 10.0), 1000.0)


def dryden_scale_lengths(altitude_m: float) -> np.ndarray:
    """Low-altitude Dryden scale lengths ``(L_u, L_v, L_w)`` in m at ``altitude_m`` (clamped, 10-1000 ft)."""
    h = _altitude_ft(altitude_m)
    l_uv = h / (0.177 + 0.000823 * h) ** 1.2
    return np.array([l_uv, l_uv, h]) * _FT_M


def dryden_low_altitude(mean_mps: float, altitude_m: float) -> tuple[np.ndarray, np.ndarray]:
    """MIL-F-8785C low-altitude ``(sigma (3,) m/s, scale_length (3,) m)``, ``mean_mps`` taken as W20."""
    h = _altitude_ft(altitude_m)
    sigma_w = 0.1 * mean_mps
    sigma_uv = sigma_w / (0.177 + 0.000823 * h) ** 0.4
    return np.array([sigma_uv, sigma_uv, sigma_w]), dryden_scale_lengths(altitude_m)


def dryden_psd(
    omega_rad_s: np.ndarray, sigma_mps: np.ndarray, scale_length_m: np.ndarray, airspeed_mps: float
) -> np.ndarray:
    """One-sided Dryden PSDs ``(3, n)``, (m/s)^2 per rad/s, at ``omega_rad_s``; each integrates to sigma^2."""
    sigma = np.asarray(sigma_mps, dtype=float)[:, None]
    length = np.asarray(scale_length_m, dtype=float)[:, None]
    x2 = (length * np.asarray(omega_rad_s, dtype=float)[None, :] / airspeed_mps) ** 2
    base = sigma**2 * length / (np.pi * airspeed_mps)
    psd = base * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2
    psd[0] = 2.0 * base[0] / (1.0 + x2[0])
    return psd


def _dryden_vw_model(tau_s: float, dt_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Unit-sigma lateral/vertical shaping filter with ``tau = L/V`` (s), discretised exactly.

    ``C (sI - A)^-1 B = sqrt(tau) (1 + sqrt(3) tau s)/(1 + tau s)^2`` is ``sqrt(pi) H(s)/sigma``, so unit
    (two-sided PSD 1) white noise gives the one-sided Dryden PSD with unit variance. Returns ``Ad``,
    ``chol(Qd)`` (Van Loan), ``chol(P)`` (stationary covariance) and ``C``.
    """
    a = 1.0 / tau_s
    A = np.array([[0.0, 1.0], [-a * a, -2.0 * a]])
    BBt = np.array([[0.0, 0.0], [0.0, 1.0]])
    C = np.array([tau_s**-1.5, math.sqrt(3.0) * tau_s**-0.5])
    F = linalg.expm(np.block([[-A, BBt], [np.zeros((2, 2)), A.T]]) * dt_s)
    Ad = F[2:, 2:].T
    Qd = Ad @ F[:2, 2:]
    P = linalg.solve_continuous_lyapunov(A, -BBt)
    return Ad, np.linalg.cholesky(0.5 * (Qd + Qd.T)), np.linalg.cholesky(P), C


def _u_series(sigma: float, tau_s: float, dt_s: float, z: np.ndarray) -> np.ndarray:
    """Exact AR(1) record of the longitudinal component (m/s) from unit normals ``z`` (n,)."""
    drive = z * math.sqrt(-math.expm1(-2.0 * dt_s / tau_s))
    drive[0] = z[0]  # stationary start, x_0 ~ N(0, 1)
    return sigma * signal.lfilter([1.0], [1.0, -math.exp(-dt_s / tau_s)], drive)


def _vw_series(sigma: float, tau_s: float, dt_s: float, z: np.ndarray) -> np.ndarray:
    """Exact record of a lateral/vertical component (m/s) from unit normals ``z`` (2, n).

    ``x_k = Ad x_{k-1} + r_k`` from rest with ``r_0 = chol(P) z_0`` (so ``x_0`` is stationary) and
    ``r_k = chol(Qd) z_k``; ``y = C x`` is applied as the transfer function
    ``C adj(I - Ad q^-1)/(1 - p q^-1)^2`` (``p = exp(-dt/tau)`` is the double eigenvalue of ``Ad``),
    the double pole as two first-order passes.
    """
    Ad, Lq, Lp, C = _dryden_vw_model(tau_s, dt_s)
    r = Lq @ z
    r[:, 0] = Lp @ z[:, 0]
    s = signal.lfilter([C[0], C[1] * Ad[1, 0] - C[0] * Ad[1, 1]], [1.0], r[0])
    s += signal.lfilter([C[1], C[0] * Ad[0, 1] - C[1] * Ad[0, 0]], [1.0], r[1])
    pole = [1.0, -math.exp(-dt_s / tau_s)]
    return sigma * signal.lfilter([1.0], pole, signal.lfilter([1.0], pole, s))


class WindField:
    """Seeded wind record on ``[0, duration_s]``; ``wind(t, pos)`` gives ``(n, 3)`` ENU wind velocity in m/s.

    Turbulence is frozen in space (Taylor's hypothesis, convection speed ``V = max(mean, 1 m/s)``),
    so ``pos`` only broadcasts. ``rng`` is the only source of randomness: one seed, one record.
    """

    def __init__(
        self, params: WindParams, duration_s: float, rng: np.random.Generator, dt_s: float = 0.01
    ) -> None:
        for name, value in (("duration_s", duration_s), ("dt_s", dt_s)):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"wind: {name}={value!r} is invalid; it must be finite and > 0")
        self._params = params
        self._dt = float(dt_s)
        self._duration = float(duration_s)
        self._airspeed = max(params.mean_mps, 1.0)
        if params.sigma_mps is None:
            self._sigma, self._length = dryden_low_altitude(params.mean_mps, params.altitude_m)
        else:
            self._sigma = np.array(params.sigma_mps, dtype=float)
            self._length = dryden_scale_lengths(params.altitude_m)
        n = max(math.ceil(duration_s / dt_s - 1e-9), 1) + 1
        z = rng.standard_normal((5, n))
        tau = self._length / self._airspeed
        self._turb = np.stack(
            [
                _u_series(self._sigma[0], tau[0], self._dt, z[0]),
                _vw_series(self._sigma[1], tau[1], self._dt, z[1:3]),
                _vw_series(self._sigma[2], tau[2], self._dt, z[3:5]),
            ],
            axis=1,
        )
        c, s = math.cos(params.direction_rad), math.sin(params.direction_rad)
        self._uvw_to_enu = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        self._mean = params.mean_mps * np.array([c, s, 0.0])

    @property
    def sigma_mps(self) -> np.ndarray:
        """Turbulence intensities ``(u, v, w)`` used, m/s."""
        return self._sigma.copy()

    @property
    def scale_length_m(self) -> np.ndarray:
        """Dryden scale lengths ``(L_u, L_v, L_w)`` used, m."""
        return self._length.copy()

    @property
    def airspeed_mps(self) -> float:
        """Convection speed ``V`` used in the shaping filters, m/s."""
        return self._airspeed

    def _times(self, t: float | np.ndarray) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
        inside = (t >= 0.0) & (t <= self._duration + 1e-9)
        if not np.all(inside):
            bad = t[~inside][0]
            raise ValueError(f"wind: t={bad!r} s is outside the generated record [0, {self._duration}] s")
        return t

    def turbulence(self, t: float | np.ndarray) -> np.ndarray:
        """Turbulence ``(n, 3)`` in m/s as (u along the mean wind, v 90 deg CCW of u, w up) at ``t`` (s)."""
        x = self._times(t) / self._dt
        i = np.minimum(np.floor(x).astype(int), self._turb.shape[0] - 2)
        f = (x - i)[:, None]
        return (1.0 - f) * self._turb[i] + f * self._turb[i + 1]

    def __call__(self, t: float | np.ndarray, pos: np.ndarray | None = None) -> np.ndarray:
        """World ENU wind velocity ``(n, 3)`` in m/s at times ``t`` (s), broadcast against ``pos`` (m)."""
        t = self._times(t)
        if pos is not None:
            rows = np.asarray(pos).reshape(-1, 3).shape[0]
            t = np.broadcast_to(t, np.broadcast_shapes(t.shape, (rows,)))
        wind = self.turbulence(t) @ self._uvw_to_enu.T + self._mean
        for g in self._params.gusts:
            heading = np.array([math.cos(g.direction_rad), math.sin(g.direction_rad)])
            wind[:, :2] += g.speed(t)[:, None] * heading
        return wind
