"""The predictability bound: the error of the optimal linear (Wiener-Kolmogorov) predictor.

In a linear, Gaussian, stationary sea of known spectrum no predictor that sees only the past
noisy measurements beats the best linear one, so its mean-square error is a floor under every
deck-motion predictor. The deck's cross-covariance comes from the directional wave spectrum
and the complex RAOs, in absolute frequency with the encounter frequency in the phase only::

    R_ij(tau) = E[x_i(t + tau) x_j(t)]
              = sum_(omega, theta) S D dw dtheta Re{RAO_i RAO_j^* exp(i omega_e tau)},

which needs no Jacobian of the ``omega -> omega_e`` map. A time derivative of order ``m``
multiplies a channel's RAO by ``(i omega_e)^m``, so rates and accelerations come from the same
spectrum.

Information sets: ``dof_rmse`` predicts each DoF from its own measured past (values only);
``dof_rmse_multivariate`` and the pad from all twelve channels the deck predictor fuses (see
``_CHANNELS``): the six values, the gyro's roll, pitch and yaw rates and the accelerometer's
surge, sway and heave accelerations.

Measurement model (an approximation): each channel is truth plus white noise; surge, sway and
heave through the sensor point's GNSS (horizontal, vertical sigma; removing the IMU lever arm
with the measured attitude adds under 1 mm, neglected), roll, pitch and yaw through the attitude
noise, the Euler rates through the gyro noise and the CG accelerations through the accelerometer
noise plus gravity tilted by the attitude noise (``g sigma_att``, taken as independent of the
attitude channel's noise). Euler rates are taken as the body rates and the accelerometer's lever
arm as removed exactly. Biases, dropouts and outliers are not modelled.

Sampling: every ``dt_s`` (``k = dt_s * rate_hz`` IMU samples) the predictor sees the mean of the
last ``k`` raw samples, modelled exactly: the signal passes ``H(w) = mean_l exp(-i w l / rate_hz)``
and the noise variance is ``sigma^2 / k``. (Calling the mean an instantaneous sample would be
optimistic by up to 7 % at 0.5 s: its centroid is ``(k - 1) / (2 rate_hz)`` old.) Block means
are a function of the raw samples, so this bound is at or above the every-sample one (on
paper-sim at 0.1 s, by under 5 %).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import linalg

from specfuse.core.conventions import DOF_NAMES, GRAVITY_MPS2, ROTATIONS
from specfuse.scenario import Scenario
from specfuse.world.build import rao_model
from specfuse.world.spectrum import cos2s_spreading, frequency_band, jonswap

_DEG = np.pi / 180.0
_PHASE_STEP_RAD = 0.2  # phase advance per frequency step at the longest lag
_BIN_PHASE_STEP_RAD = 0.05  # the same, per encounter-frequency bin (short-crested seas)
_N_DIRECTIONS = 72  # periodic grid over the circle for short-crested seas
_LOADING = 1e-9  # diagonal loading, as a fraction of each channel's measured variance
# (DoF, time-derivative order) of each observed channel: the six values (GNSS, attitude), the
# gyro's roll, pitch and yaw rates, the accelerometer's surge, sway and heave accelerations.
_CHANNELS = np.array([(j, 0) for j in range(6)] + [(3, 1), (4, 1), (5, 1), (0, 2), (1, 2), (2, 2)])


@dataclass(frozen=True)
class PredictabilityBound:
    """RMSE of the optimal linear predictor of the true motion at ``t + h``, SI units.

    ``pad_rmse_norm`` is ``sqrt(E|e|^2)`` of the 3-D pad error; a mean error norm ``E|e|`` is
    never larger: for an isotropic Gaussian error it is ``sqrt(8 / (3 pi)) = 0.92`` times it.
    """

    horizons_s: np.ndarray  # (h,)
    memory_s: float
    dt_s: float
    dof_rmse: np.ndarray  # (h, 6) from each DoF's own past, m or rad
    dof_rmse_multivariate: np.ndarray  # (h, 6) from all channels' past (values, rates, accels)
    pad_rmse: np.ndarray  # (h, 3) world ENU axes, m
    pad_rmse_norm: np.ndarray  # (h,) m
    dof_std: np.ndarray  # (6,) signal std, m or rad

    def to_dict(self) -> dict:
        """JSON-ready dict, one entry per DoF name (rotations also in degrees, ``*_deg``)."""
        out = {"horizons_s": self.horizons_s.tolist(), "memory_s": self.memory_s, "dt_s": self.dt_s}
        for j, name in enumerate(DOF_NAMES):
            cols = {"std": self.dof_std[j], "rmse": self.dof_rmse[:, j],
                    "rmse_multivariate": self.dof_rmse_multivariate[:, j]}  # fmt: skip
            out[name] = {k: np.asarray(v).tolist() for k, v in cols.items()}
            if j >= ROTATIONS.start:
                out[name] |= {f"{k}_deg": np.degrees(v).tolist() for k, v in cols.items()}
        pad = dict(zip("xyz", self.pad_rmse.T.tolist()))
        return out | {"pad_rmse_m": pad | {"norm": self.pad_rmse_norm.tolist()}}


@dataclass(frozen=True)
class _CrossSpectrum:
    """Cross-spectral masses ``g`` ``(n, c^2)`` (flat c x c; SI units) at ``omega_e``.

    ``g_ab = r_a r_b^*``, so ``covariance`` is ``E[x_a(t + tau) x_b(t)]``.
    """

    omega_e: np.ndarray
    g: np.ndarray

    def covariance(self, lags_s: np.ndarray, gain: np.ndarray | float = 1.0) -> np.ndarray:
        """``Re sum_n gain_n g_n exp(i omega_n tau)``: ``(n_lags, c, c)``."""
        c = int(round(np.sqrt(self.g.shape[1])))
        phase = np.exp(1j * np.outer(lags_s, self.omega_e)) * gain
        return (phase @ self.g).real.reshape(-1, c, c)

    def derivatives(self, dof: np.ndarray, order: np.ndarray) -> _CrossSpectrum:
        """Channels ``d^order_a x_(dof_a) / dt^order_a``: ``g_ab = g_pq (i w)^m_a (-i w)^m_b``.

        Then ``R_ab(tau) = (-1)^m_b d^(m_a + m_b) R_pq / dtau^(m_a + m_b)``.
        """
        c = int(round(np.sqrt(self.g.shape[1])))
        f = (1j * self.omega_e[:, None]) ** np.asarray(order)  # (n, channels)
        g = self.g.reshape(-1, c, c)[:, dof[:, None], dof[None, :]] * f[:, :, None]
        return _CrossSpectrum(self.omega_e, (g * f[:, None, :].conj()).reshape(f.shape[0], -1))

    def block_mean_gain(self, k: int, rate_hz: float) -> np.ndarray:
        """``H(omega_e)`` of the mean of ``k`` raw samples ending now, at ``rate_hz``."""
        return np.exp(-1j * np.outer(self.omega_e, np.arange(k) / rate_hz)).mean(axis=1)


def _cross_spectrum(scenario: Scenario, max_lag_s: float) -> _CrossSpectrum:
    """Spectrum x spreading x RAO outer products on a (direction, frequency) grid.

    Band and normalisation are the world's (:func:`specfuse.world.waves.realise`): the 99.9 %
    energy band, rescaled to hold all of ``m0``. Trapezoidal weights, the phase ``omega tau``
    advancing at most ``_PHASE_STEP_RAD`` per step at ``max_lag_s`` (spectrally accurate here:
    a 4x finer step changes no bound in the 4th digit). Short-crested seas add a periodic
    direction grid, and their masses are deposited linearly on a uniform encounter-frequency
    grid of ``_BIN_PHASE_STEP_RAD`` (phasor error under ``step^2 / 8``; bounds move < 0.1 %).
    """
    ws, vs = scenario.waves, scenario.vessel
    rao, _ = rao_model(scenario)
    lo, hi = frequency_band(ws.hs_m, ws.tp_s, ws.peak_enhancement)
    omega = np.linspace(lo, hi, max(1000, int(np.ceil((hi - lo) * max_lag_s / _PHASE_STEP_RAD))))
    s = jonswap(omega, ws.hs_m, ws.tp_s, ws.peak_enhancement) * np.gradient(omega)
    s[[0, -1]] *= 0.5
    s *= ws.hs_m**2 / 16.0 / s.sum()
    heading = ws.heading_deg * _DEG
    if ws.spreading_s is None:
        theta, d = np.array([heading]), np.ones(1)
    else:
        theta = heading + np.linspace(-np.pi, np.pi, _N_DIRECTIONS, endpoint=False)
        d = cos2s_spreading(theta, heading, ws.spreading_s)
        theta, d = theta[d > 1e-12 * d.max()], d[d > 1e-12 * d.max()]
    beta = np.repeat(theta - vs.heading_deg * _DEG, omega.size)
    w = np.tile(omega, theta.size)
    r = rao(w, np.mod(beta, 2.0 * np.pi))  # (6, P)
    weight = np.outer(d / d.sum(), s).ravel()
    g = (weight * r[:, None, :] * r[None, :, :].conj()).reshape(36, -1).T
    omega_e = w - w**2 / GRAVITY_MPS2 * vs.speed_mps * np.cos(beta)
    if ws.spreading_s is None:
        return _CrossSpectrum(omega_e, g)
    e0, e1 = omega_e.min(), omega_e.max()
    n_bins = int(np.ceil((e1 - e0) * max_lag_s / _BIN_PHASE_STEP_RAD)) + 2
    pos = (omega_e - e0) / (e1 - e0) * (n_bins - 1)
    i = np.minimum(pos.astype(int), n_bins - 2)
    binned = np.zeros(n_bins * 36, dtype=complex)
    for node, frac in ((i, i + 1 - pos), (i + 1, pos - i)):
        idx = (node[:, None] * 36 + np.arange(36)).ravel()
        val = (g * frac[:, None]).ravel()
        binned += np.bincount(idx, val.real, binned.size)
        binned += 1j * np.bincount(idx, val.imag, binned.size)
    return _CrossSpectrum(np.linspace(e0, e1, n_bins), binned.reshape(n_bins, 36))


def deck_covariance(scenario: Scenario, lags_s: ArrayLike) -> np.ndarray:
    """``R_ij(tau) = E[x_i(t + tau) x_j(t)]`` of the six DoF, ``(n_lags, 6, 6)`` in m and rad."""
    lags = np.atleast_1d(np.asarray(lags_s, float))
    return _cross_spectrum(scenario, max(float(np.abs(lags).max()), 1.0)).covariance(lags)


def _blocks(scenario: Scenario, dt_s: float) -> tuple[int, np.ndarray]:
    """IMU samples per ``dt_s`` (a whole number) and the noise variance of their mean per channel
    of ``_CHANNELS`` ``(12,)``: the six values, three rates, three accelerations."""
    spec = scenario.deck_imu
    k = int(round(dt_s * spec.rate_hz))
    if k < 1 or abs(k - dt_s * spec.rate_hz) > 1e-6:
        raise ValueError(f"dt_s = {dt_s} s is not a whole number of {spec.rate_hz} Hz IMU samples")
    a, h, v = spec.attitude_noise_deg * _DEG, spec.gnss_noise_m, spec.gnss_vertical_noise_m
    gyro, accel = spec.gyro_noise_dps * _DEG, np.hypot(spec.accel_noise_mps2, GRAVITY_MPS2 * a)
    return k, np.array([h, h, v, a, a, a, gyro, gyro, gyro, accel, accel, accel]) ** 2 / k


def _n_samples(memory_s: float, dt_s: float) -> int:
    n = int(round(memory_s / dt_s))
    if n < 1:
        raise ValueError(f"memory_s = {memory_s} s holds no sample at dt_s = {dt_s} s")
    return n


def _pad_matrix(scenario: Scenario) -> np.ndarray:
    """``(3, 6)`` map from the DoF to the pad's ENU displacement, to first order in the angles."""
    c, s = np.cos(scenario.vessel.heading_deg * _DEG), np.sin(scenario.vessel.heading_deg * _DEG)
    r_heading = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    x, y, z = scenario.vessel.pad_offset_m
    skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return r_heading @ np.hstack([np.eye(3), -skew])  # omega x r = -[r]x omega


def _toeplitz_mse(c: np.ndarray, r: np.ndarray, var: float) -> float:
    """``var - r^T T(c)^-1 r`` with ``T(c)`` symmetric Toeplitz, diagonally loaded."""
    c = c.copy()
    c[0] += _LOADING * c[0]
    return max(var - float(r @ linalg.solve_toeplitz(c, r)), 0.0)


def linear_predictor_bound(
    autocov: np.ndarray, noise_var: float, dt_s: float, horizon_s: float, memory_s: float
) -> float:
    """MSE of the best linear predictor of ``x(t + h)`` from ``n = memory_s / dt_s`` noisy samples.

    ``autocov[k]`` is the signal's autocovariance at lag ``k dt_s`` (length at least
    ``n + h / dt_s``); ``horizon_s`` must be a multiple of ``dt_s``; ``noise_var`` is the white
    measurement noise's variance per sample. Solved by Levinson recursion.
    """
    autocov = np.asarray(autocov, float)
    n, k = _n_samples(memory_s, dt_s), int(round(horizon_s / dt_s))
    if abs(k * dt_s - horizon_s) > 1e-9 * max(1.0, horizon_s):
        raise ValueError(f"horizon_s = {horizon_s} s is not a multiple of dt_s = {dt_s} s")
    if autocov.size < n + k:
        raise ValueError(f"autocov has {autocov.size} lags, need {n + k}")
    c = autocov[:n].copy()
    c[0] += noise_var
    return _toeplitz_mse(c, autocov[k : k + n], float(autocov[0]))


def _block_toeplitz(r_obs: np.ndarray) -> np.ndarray:
    """``(cn, cn)`` covariance of ``[y(t), y(t - dt), ...]`` from ``R(k dt)``, ``(n, c, c)``."""
    n, c = r_obs.shape[:2]
    full = np.concatenate([r_obs[:0:-1].transpose(0, 2, 1), r_obs])  # lags -(n-1) .. n-1
    a = np.arange(n)
    blocks = full[a[None, :] - a[:, None] + n - 1]  # block (a, b) = R((b - a) dt)
    return blocks.transpose(0, 2, 1, 3).reshape(c * n, c * n)


def _multivariate_mse(
    r_obs: np.ndarray, r_ahead: np.ndarray, var: np.ndarray, noise: np.ndarray, targets: np.ndarray
) -> np.ndarray:
    """MSE ``(h, t)`` of the targets ``targets @ x`` (``targets`` ``(t, c)``) from all c channels.

    ``r_obs[a]`` is the measured signal's ``R(a dt)`` ``(c, c)``, ``r_ahead[q, a]`` the
    truth-to-measured ``R(h_q + a dt)``, ``noise`` ``(c,)`` the white measurement noise's
    variances, ``var`` the targets' variances. Channels are scaled to unit measured
    variance and the diagonal loaded by ``_LOADING`` (white noise 90 dB below each channel, which
    keeps Cholesky safe in a noiseless, band-limited sea) before Cholesky.
    """
    n, c = r_obs.shape[:2]
    var_meas = np.diag(r_obs[0]) + noise
    scale = np.sqrt(np.where(var_meas > 0, var_meas, 1.0))
    sigma = _block_toeplitz(r_obs / np.outer(scale, scale))
    sigma[np.diag_indices(c * n)] += np.tile(noise / scale**2 + _LOADING, n)
    factor = linalg.cho_factor(sigma, lower=True, check_finite=False)
    rhs = np.einsum("ti,qaim->qtam", targets, r_ahead) / scale  # (h, t, n, c)
    rhs = rhs.reshape(-1, c * n).T
    explained = np.einsum("kc,kc->c", rhs, linalg.cho_solve(factor, rhs, check_finite=False))
    return np.maximum(var - explained.reshape(r_ahead.shape[0], -1), 0.0)


def _bound_from_cov(
    scenario: Scenario, cs: _CrossSpectrum, horizons: np.ndarray, memory_s: float, dt_s: float,
    n_channels: int = len(_CHANNELS),
) -> PredictabilityBound:
    """The bound from the first ``n_channels`` of ``_CHANNELS`` (6: the values only)."""
    n, (k, noise) = _n_samples(memory_s, dt_s), _blocks(scenario, dt_s)
    dof, order = _CHANNELS[:n_channels].T
    obs = cs.derivatives(dof, order)
    gain = obs.block_mean_gain(k, scenario.deck_imu.rate_hz)
    r_obs = obs.covariance(np.arange(n) * dt_s, np.abs(gain) ** 2)  # measured vs measured
    ahead = (horizons[:, None] + np.arange(n) * dt_s).ravel()  # truth ahead vs measured
    uniq, inverse = np.unique(np.round(ahead, 9), return_inverse=True)
    r_ahead = obs.covariance(uniq, gain.conj())[inverse].reshape(horizons.size, n, *r_obs.shape[1:])
    r_true = cs.covariance(np.zeros(1))[0]
    uni = np.empty((horizons.size, 6))
    for j in range(6):
        c = r_obs[:, j, j].copy()
        c[0] += noise[j]
        uni[:, j] = [_toeplitz_mse(c, r, r_true[j, j]) for r in r_ahead[:, :, j, j]]
    targets = np.vstack([np.eye(6), _pad_matrix(scenario)])  # of the six true values
    var = np.einsum("ti,ij,tj->t", targets, r_true, targets)
    targets = np.pad(targets, ((0, 0), (0, n_channels - 6)))  # not of the true derivatives
    multi = _multivariate_mse(r_obs, r_ahead, var, noise[:n_channels], targets)
    return PredictabilityBound(
        horizons_s=horizons,
        memory_s=float(memory_s),
        dt_s=float(dt_s),
        dof_rmse=np.sqrt(uni),
        dof_rmse_multivariate=np.sqrt(multi[:, :6]),
        pad_rmse=np.sqrt(multi[:, 6:]),
        pad_rmse_norm=np.sqrt(multi[:, 6:].sum(axis=1)),
        dof_std=np.sqrt(np.diag(r_true)),
    )


def predictability_bound(
    scenario: Scenario,
    horizons_s: ArrayLike = (0.5, 1.0, 2.0, 3.0),
    memory_s: float = 30.0,
    dt_s: float = 0.1,
    inertial: bool = True,
) -> PredictabilityBound:
    """The Wiener bound per DoF (own past; all channels) and for the pad, at each horizon (s).

    The predictor sees ``memory_s / dt_s`` noisy block means of the deck IMU/GNSS, one every
    ``dt_s`` (a whole number of IMU samples); the horizon counts from the end of the last one.
    ``inertial=False`` drops the gyro's rates and the accelerometer's accelerations from the
    multivariate bound and the pad (the information set of a value-only predictor).
    """
    horizons = np.atleast_1d(np.asarray(horizons_s, float))
    cs = _cross_spectrum(scenario, memory_s + horizons.max())
    n_channels = len(_CHANNELS) if inertial else 6
    return _bound_from_cov(scenario, cs, horizons, memory_s, dt_s, n_channels)


def bound_vs_memory(
    scenario: Scenario, horizon_s: float, memories_s: ArrayLike, dt_s: float = 0.1
) -> np.ndarray:
    """Multivariate (all channels) bound RMSE against memory (s): ``(n_memories, 9)``, six DoF then
    pad x, y, z."""
    memories = np.atleast_1d(np.asarray(memories_s, float))
    cs = _cross_spectrum(scenario, memories.max() + horizon_s)
    rows = []
    for m in memories:
        b = _bound_from_cov(scenario, cs, np.array([float(horizon_s)]), m, dt_s)
        rows.append(np.concatenate([b.dof_rmse_multivariate[0], b.pad_rmse[0]]))
    return np.array(rows)
