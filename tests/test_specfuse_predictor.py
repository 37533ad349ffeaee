"""The SpecFuse predictor and its three steps: similarity period detection, DFT, oscillator-bank KF.

The end-to-end tests run on a synthetic random sea: each channel a sum of many random-phase
sinusoids drawn from a JONSWAP-like spectrum (frequencies jittered inside their bins, so the
sum never repeats), sampled at 50 Hz with white sensor noise; the second channel, roll-like,
also gets its exact rate through a noisy gyro.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import linalg

from specfuse.core.interfaces import SignalPredictor
from specfuse.predict.base import NotReadyError
from specfuse.predict.oscillator_kf import OscillatorBankKF, oscillator_transition, stationary_covariance
from specfuse.predict.similarity import detect_period
from specfuse.predict.spectral import dft_components, significant, welch_variance
from specfuse.predict.specfuse import SpecFuseConfig, SpecFusePredictor

DT = 0.02
NOISE = (0.01, 1e-3)  # value noise per tick: m, rad
GYRO = 2e-3  # rad/s
DURATION_S = 240.0
GAP = (150.0, 155.0)  # all-NaN interval of the gap run, s
HORIZONS = np.array([0.5, 1.0, 2.0, 3.0])


def chain_matrix(omega: float, a: float, order: int) -> np.ndarray:
    """The continuous-time matrix of a chain of ``order`` damped oscillators."""
    big = np.zeros((2 * order, 2 * order))
    for s in range(order):
        big[2 * s, 2 * s + 1] = 1.0
        big[2 * s + 1, 2 * s] = -(omega**2)
        big[2 * s + 1, 2 * s + 1] = -2.0 * a
        if s + 1 < order:
            big[2 * s + 1, 2 * s + 2] = omega**2
    return big


# -- step 1: similarity-based period detection ----------------------------------------------
def test_detects_the_period_of_a_noisy_sinusoid() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(600) * 0.1
    x = np.sin(2 * np.pi * t / 8.0 + 0.3) + 0.05 * rng.standard_normal(t.size)
    assert abs(int(detect_period(x[None, :], 50, 30, 250)[0]) - 80) <= 1


def test_two_tones_give_a_multiple_of_their_common_period() -> None:
    t = np.arange(1200) * 0.1
    x = np.sin(2 * np.pi * t / 6.0) + 0.7 * np.sin(2 * np.pi * t / 8.0 + 1.0)  # common period 24 s
    lag = int(detect_period(x[None, :], 50, 30, 600)[0])
    assert lag % 240 == 0


def test_flat_signals_resolve_to_the_shortest_lag() -> None:
    flat = np.vstack([np.zeros(400), np.full(400, 3.2)])
    np.testing.assert_array_equal(detect_period(flat, 50, 30, 250), [30, 30])
    with pytest.raises(ValueError):
        detect_period(flat[:, :100], 50, 30, 250)


# -- step 2: DFT, the amplitude cut, Welch energies -----------------------------------------
@pytest.mark.parametrize("phase", [0.4, 2.0, -2.5, -0.9])  # one per quadrant
def test_dft_recovers_amplitude_frequency_and_phase(phase: float) -> None:
    n, dt, k = 200, 0.1, 12
    t = np.arange(n) * dt
    comps = dft_components(1.7 * np.sin(2 * np.pi * k / (n * dt) * t + phase) + 0.4, dt)
    i = int(np.argmax(comps.amplitude))
    assert comps.freq_hz[i] == pytest.approx(k / (n * dt))
    assert comps.amplitude[i] == pytest.approx(1.7, rel=1e-12)
    assert comps.phase_rad[i] == pytest.approx(phase, abs=1e-12)
    assert np.delete(comps.amplitude, i).max() < 1e-12
    assert comps.bin_hz == pytest.approx(1.0 / (n * dt))


def test_amplitude_cut_keeps_exactly_the_components_above_it() -> None:
    n, dt = 400, 0.1
    t = np.arange(n) * dt
    bins, amps = [5, 9, 20, 33, 47], [1.0, 0.5, 0.021, 0.019, 0.0105]
    x = sum(a * np.sin(2 * np.pi * k / (n * dt) * t + k) for k, a in zip(bins, amps))
    comps = dft_components(x, dt)
    kept = significant(comps.amplitude, 0.02, 100)
    np.testing.assert_array_equal(comps.freq_hz[kept] * n * dt, [5, 9, 20])
    np.testing.assert_array_equal(significant(comps.amplitude, 0.02, 2), [4, 8])  # the two largest
    assert significant(np.zeros(10), 0.02, 5).size == 0


def test_welch_energy_of_a_sinusoid_and_of_white_noise() -> None:
    rng = np.random.default_rng(2)
    n, window = 3000, 600
    t = np.arange(n) * 0.1
    tone = 0.8 * np.sin(2 * np.pi * 0.15 * t + 1.0)
    assert welch_variance(tone, window, 0.0).sum() == pytest.approx(0.8**2 / 2, rel=0.01)
    noise = 0.3 * rng.standard_normal(n)
    assert welch_variance(noise, window, 0.0).sum() == pytest.approx(0.09, rel=0.05)
    assert welch_variance(noise, window, 0.09).sum() < 0.2 * 0.09  # the floor is removed; what is left is scatter


# -- step 3: the oscillator bank ------------------------------------------------------------
@pytest.mark.parametrize("order", [1, 2, 3])
def test_transition_is_the_matrix_exponential(order: int) -> None:
    for omega, a, h in [(1.3, 0.07, 0.77), (0.6, 0.2, 3.0), (5.0, 0.01, 0.1)]:
        expected = linalg.expm(chain_matrix(omega, a, order) * h)
        np.testing.assert_allclose(oscillator_transition(omega, a, h, order), expected, atol=1e-12)


@pytest.mark.parametrize("order", [1, 2, 3])
def test_stationary_covariance_and_process_noise(order: int) -> None:
    omega, a, dt = np.array([0.8, 2.0, 4.5]), np.array([0.05, 0.3, 0.02]), 0.1
    p_inf = stationary_covariance(omega, a, order)
    for i in range(omega.size):
        big = chain_matrix(omega[i], a[i], order)
        b = np.zeros(2 * order)
        b[-1] = 1.0
        ref = linalg.solve_continuous_lyapunov(big, -np.outer(b, b))
        np.testing.assert_allclose(p_inf[i], ref / ref[0, 0], rtol=1e-9, atol=1e-12)
        f = oscillator_transition(omega[i], a[i], dt, order)
        q = p_inf[i] - f @ p_inf[i] @ f.T
        assert np.linalg.eigvalsh(0.5 * (q + q.T)).min() > -1e-14 * np.abs(p_inf[i]).max()  # rounding of the difference


def _chain_generator(omega: float, a: float, q: int) -> np.ndarray:
    """The continuous-time matrix of one line written out: stages [[0, 1], [-w^2, -2a]], coupled by w^2."""
    out = np.zeros((2 * q, 2 * q))
    for s in range(q):
        out[2 * s, 2 * s + 1] = 1.0
        out[2 * s + 1, 2 * s : 2 * s + 2] = -(omega**2), -2.0 * a
        if s + 1 < q:
            out[2 * s + 1, 2 * s + 2] = omega**2
    return out


LEVEL_TAU = [20.0, 30.0, 25.0]


def small_bank(rng: np.random.Generator) -> tuple[OscillatorBankKF, list[tuple[np.ndarray, ...]]]:
    """A 3-channel bank (value only; value and rate; value and acceleration) and, per channel,
    its dense F, Q, P_inf, H, R (the acceleration row from the written-out dynamics, A^2)."""
    c, m, q, dt = 3, 3, 2, 0.1
    omega, a, var = rng.uniform(0.8, 3.0, (c, m)), np.full((c, m), 0.1), rng.uniform(0.1, 1.0, (c, m))
    r = np.array([[0.01, np.inf], [0.02, 0.05], [0.03, 0.2]])
    level_var = np.array([0.1, 0.2, 0.15])
    bank = OscillatorBankKF(omega, a, var, q, level_var, np.array(LEVEL_TAU), r, dt, 3.0, 10**6,
                            derivative=np.array([1, 1, 2]))  # fmt: skip
    bank.extend_grid()
    dense = []
    for ch in range(c):
        f = linalg.block_diag(*[oscillator_transition(omega[ch, i], a[ch, i], dt, q) for i in range(m)])
        lines = [stationary_covariance(omega[ch, i], a[ch, i], q) * var[ch, i] for i in range(m)]
        p_inf = linalg.block_diag(*lines)
        f = linalg.block_diag(f, np.exp(-dt / LEVEL_TAU[ch]))
        p_inf = linalg.block_diag(p_inf, level_var[ch])
        h = np.zeros((2, 2 * q * m + 1))
        h[0, 0:-1:2 * q] = 1.0
        h[0, -1] = 1.0
        if ch == 1:
            h[1, 1:-1:2 * q] = 1.0
        if ch == 2:
            for i in range(m):
                gen = _chain_generator(omega[ch, i], a[ch, i], q)
                h[1, 2 * q * i : 2 * q * (i + 1)] = (gen @ gen)[0]
        rr = np.diag([r[ch, 0], r[ch, 1] if ch else 1.0])
        dense.append((f, p_inf - f @ p_inf @ f.T, p_inf, h, rr))
    return bank, dense


def test_filter_and_forecasts_match_brute_force_propagation() -> None:
    rng = np.random.default_rng(3)
    bank, dense = small_bank(rng)
    x = [np.zeros(bank.n) for _ in dense]
    p = [d[2].copy() for d in dense]
    for k in range(40):
        y, rate = rng.standard_normal(3), rng.standard_normal(3)
        bank.predict()
        bank.update(y, rate)
        for ch, (f, q, _, h, rr) in enumerate(dense):
            if k:
                x[ch], p[ch] = f @ x[ch], f @ p[ch] @ f.T + q
            gain = p[ch] @ h.T @ np.linalg.inv(h @ p[ch] @ h.T + rr)
            x[ch] = x[ch] + gain @ (np.array([y[ch], rate[ch]]) - h @ x[ch])
            p[ch] = p[ch] - gain @ h @ p[ch]
    for _ in range(3):  # a gap: forecasts continue from the propagated state
        bank.predict()
        x = [d[0] @ xi for d, xi in zip(dense, x)]
        p = [d[0] @ pi @ d[0].T + d[1] for d, pi in zip(dense, p)]
    np.testing.assert_allclose(bank.x, np.array(x), atol=1e-10)
    steps = np.arange(0, 28)
    mean, var = bank.forecast_mean(steps * bank.dt_s), bank.forecast_var(steps * bank.dt_s)
    for ch, (f, q, _, h, _) in enumerate(dense):
        xs, ps = x[ch].copy(), p[ch].copy()
        for j in steps:
            assert mean[j, ch] == pytest.approx(h[0] @ xs, abs=1e-5 * np.abs(xs).max())
            assert var[j, ch] == pytest.approx(h[0] @ ps @ h[0], rel=1e-9)
            xs, ps = f @ xs, f @ ps @ f.T + q
    # between filter steps the mean is the Hermite interpolant of the exact trajectory
    h_frac = np.array([0.037, 0.55, 1.234])
    def exact_mean(ch: int, hf: float) -> float:
        blocks = [oscillator_transition(bank.omega[ch, i], bank.zeta_omega[ch, i], hf, 2) for i in range(bank.m)]
        return dense[ch][3][0] @ linalg.block_diag(*blocks, np.exp(-hf / LEVEL_TAU[ch])) @ x[ch]

    exact = [[exact_mean(ch, hf) for ch in range(3)] for hf in h_frac]
    np.testing.assert_allclose(bank.forecast_mean(h_frac), exact, atol=2e-3 * np.abs(exact).max())


def test_grid_products_kept_by_recursion_match_the_grid_through_gaps_partial_updates_and_restarts() -> None:
    """The bank keeps the forecast grid's products with its gain factors (``G L`` and ``G P H'``) by a
    recursion that shifts them one row per step; after 60 steps with gaps, partial measurements and a
    restart they must still equal the products taken from the grid itself, and so must the variance."""
    rng = np.random.default_rng(8)
    bank, _ = small_bank(rng)
    for k in range(60):
        bank.predict()
        if k in (20, 21, 22):  # a gap: no measurement at all
            continue
        y, rate = rng.standard_normal(3), rng.standard_normal(3)
        if k % 7 == 3:
            rate[1] = np.nan  # channel 1 without its rate: a partial update
        if k == 40:
            bank.restart(np.array([False, False, True]))
        bank.update(y, rate)
    grid = bank._grid[:, : bank.horizon_steps, 0]
    direct_gl, direct_w = grid @ bank._l, grid @ bank._pht
    np.testing.assert_allclose(bank._gl, direct_gl, rtol=1e-9, atol=1e-12 * np.abs(direct_gl).max())
    np.testing.assert_allclose(bank._w, direct_w, rtol=1e-9, atol=1e-12 * np.abs(direct_w).max())
    quad = np.einsum("chp,cpq,chq->ch", direct_w, bank._re_inv, direct_w)
    expected = np.maximum(bank.var_model[:, None] + bank._dvar - quad, 0.0)
    steps = np.arange(bank.horizon_steps)
    np.testing.assert_allclose(bank.forecast_var(steps * bank.dt_s), expected.T, rtol=1e-9)


def test_amplitudes_phases_give_the_papers_forecast_for_light_damping() -> None:
    omega = np.array([[1.1, 2.3, 3.9]])
    amp, phase = np.array([0.8, 0.3, 0.05]), np.array([2.5, -0.4, -2.0])
    r = np.array([[1e-4, np.inf]])
    bank = OscillatorBankKF(omega, np.full((1, 3), 1e-5), np.ones((1, 3)), 3, np.zeros(1), np.ones(1), r, 0.1, 3.0, 10)
    bank.extend_grid()
    v = np.zeros((1, 3, 6))
    v[0, :, 0], v[0, :, 1] = amp * np.sin(phase), omega[0] * amp * np.cos(phase)
    bank.x = np.append(v.ravel(), 0.0)[None, :]
    a, phi = bank.amplitudes_phases()
    np.testing.assert_allclose(a[0], amp)
    np.testing.assert_allclose(phi[0], phase)
    h = np.linspace(0.0, 3.0, 31)
    paper = (a[0] * np.sin(np.outer(h, omega[0]) + phi[0])).sum(axis=1)
    np.testing.assert_allclose(bank.forecast_mean(h)[:, 0], paper, atol=1e-3)


# -- end to end -----------------------------------------------------------------------------
def random_sea(seed: int, n_ticks: int, tp_s: float, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """A JONSWAP-like random sea of standard deviation ``scale`` and its time derivative."""
    rng = np.random.default_rng(seed)
    wp = 2.0 * np.pi / tp_s
    edges = np.linspace(0.5 * wp, 4.0 * wp, 401)
    omega = edges[:-1] + np.diff(edges) * rng.uniform(size=400)
    sigma = np.where(omega < wp, 0.07, 0.09)
    s = omega**-5 * np.exp(-1.25 * (wp / omega) ** 4) * 3.3 ** np.exp(-((omega - wp) ** 2) / (2 * sigma**2 * wp**2))
    amp = np.sqrt(2.0 * s * np.diff(edges))
    amp *= scale / np.sqrt(0.5 * np.sum(amp**2))
    phase = rng.uniform(0.0, 2.0 * np.pi, 400)
    arg = np.outer(np.arange(n_ticks) * DT, omega) + phase
    return np.sin(arg) @ amp, np.cos(arg) @ (amp * omega)


@pytest.fixture(scope="module")
def sea() -> dict[str, np.ndarray]:
    n = int(DURATION_S / DT)
    heave, _ = random_sea(11, n, 8.0, 0.5)
    roll, roll_rate = random_sea(12, n, 5.5, 0.05)
    truth = np.stack([heave, roll], axis=1)
    rng = np.random.default_rng(13)
    y = truth + rng.standard_normal(truth.shape) * NOISE
    rate = np.stack([np.full(n, np.nan), roll_rate + GYRO * rng.standard_normal(n)], axis=1)
    return {"truth": truth, "y": y, "rate": rate}


def run(sea: dict[str, np.ndarray], gap: bool) -> dict[str, np.ndarray]:
    """Feed the sea tick by tick; every 10th tick once ready, forecast ``HORIZONS``."""
    config = SpecFuseConfig(noise_std=NOISE, rate_noise_std=(np.inf, GYRO))
    p = SpecFusePredictor(DT, n_channels=2, config=config)
    assert isinstance(p, SignalPredictor)
    y, rate = sea["y"].copy(), sea["rate"].copy()
    if gap:
        y[int(GAP[0] / DT) : int(GAP[1] / DT)] = np.nan
        rate[int(GAP[0] / DT) : int(GAP[1] / DT)] = np.nan
    n = y.shape[0] - int(HORIZONS.max() / DT)
    out: dict[str, list] = {"t": [], "mean": [], "std": [], "k": []}
    ready_at = None
    for k in range(n):
        if not p.ready:
            with pytest.raises(NotReadyError):
                p.forecast(HORIZONS)
        p.update(y[k], rate[k])
        if p.ready and ready_at is None:
            ready_at = k * DT
        if p.ready and k % 10 == 0:
            f = p.forecast(HORIZONS)
            out["t"].append(k * DT)
            out["k"].append(k)
            out["mean"].append(f.mean)
            out["std"].append(f.std)
    res = {key: np.array(val) for key, val in out.items()}
    res["ready_at"] = np.array(ready_at)
    idx = res["k"][:, None] + np.round(HORIZONS / DT).astype(int)
    res["err"] = res["mean"] - sea["truth"][idx]
    res["persistence"] = sea["y"][res["k"]][:, None, :] - sea["truth"][idx]
    return res


@pytest.fixture(scope="module")
def clean(sea: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return run(sea, gap=False)


@pytest.fixture(scope="module")
def gapped(sea: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return run(sea, gap=True)


def rmse(err: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(err**2, axis=0))


def test_ready_within_40_s(clean: dict[str, np.ndarray]) -> None:
    assert clean["ready_at"] <= 40.0


def test_beats_persistence_at_1_s(clean: dict[str, np.ndarray]) -> None:
    settled = clean["t"] >= 60.0
    ours = rmse(clean["err"][settled, 1])
    persistence = rmse(clean["persistence"][settled, 1])
    assert np.all(ours < 0.5 * persistence), (ours, persistence)


def test_one_sigma_coverage(clean: dict[str, np.ndarray]) -> None:
    settled = clean["t"] >= 60.0
    inside = np.abs(clean["err"][settled]) < clean["std"][settled]
    assert 0.61 <= inside.mean() <= 0.75, inside.mean(axis=0)


def test_deterministic(clean: dict[str, np.ndarray], gapped: dict[str, np.ndarray]) -> None:
    before = clean["t"] < GAP[0]  # the two runs saw identical input until the gap
    np.testing.assert_array_equal(clean["mean"][before], gapped["mean"][before])
    np.testing.assert_array_equal(clean["std"][before], gapped["std"][before])


def test_gap_forecasts_stay_finite_and_accuracy_recovers(
    clean: dict[str, np.ndarray], gapped: dict[str, np.ndarray]
) -> None:
    assert np.all(np.isfinite(gapped["mean"])) and np.all(np.isfinite(gapped["std"]))
    t = gapped["t"]
    during = (t >= GAP[0]) & (t < GAP[1])
    assert np.all(gapped["std"][during][-1] > clean["std"][during][-1])  # honest about the gap
    after = (t >= GAP[1] + 10.0) & (t < GAP[1] + 60.0)
    np.testing.assert_array_less(rmse(gapped["err"][after, 1]), 1.25 * rmse(clean["err"][after, 1]))
