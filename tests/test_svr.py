"""The pad-velocity SVR: its kernel, the hand evaluation, skill against persistence, background
retraining that never blocks, determinism, config checks and the tangential correction."""

import math
import time
from dataclasses import replace

import numpy as np
import pytest
from sklearn.metrics.pairwise import polynomial_kernel, rbf_kernel

from specfuse.core.config import parse, to_dict
from specfuse.control.svr import (
    PadVelocitySvr,
    SvrConfig,
    fit_model,
    mixed_kernel,
    training_set,
    velocity_correction,
)
from specfuse.core.errors import InputError
from specfuse.predict.base import NotReadyError
from specfuse.world.build import build_world

DT = 0.02


def sea(seed: int, duration_s: float, noise_mps: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """(clean, noisy) pad velocity (n, 3): three sinusoids per axis, periods 4.5, 6 and 7.5 s."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, DT)
    v = np.zeros((t.size, 3))
    for period in (4.5, 6.0, 7.5):
        amp, phase = rng.uniform(0.15, 0.4, 2), rng.uniform(0.0, 2.0 * np.pi, 2)
        v[:, :2] += amp * np.sin(2.0 * np.pi * t[:, None] / period + phase)
    v[:, 2] = 0.3 * np.sin(2.0 * np.pi * t / 6.0)
    return v, v + noise_mps * rng.standard_normal(v.shape)


def fed(config: SvrConfig, velocity: np.ndarray, start: int = 0) -> PadVelocitySvr:
    """A predictor that has observed ``velocity`` (n, 3) at 50 Hz from sample ``start``."""
    svr = PadVelocitySvr(config, DT)
    for i, v in enumerate(velocity, start):
        svr.observe(i * DT, v)
    return svr


def skill(svr: PadVelocitySvr, clean: np.ndarray, noisy: np.ndarray, first: int, last: int,
          tau_s: float) -> tuple[float, float]:  # fmt: skip
    """(SVR, persistence) RMSE of the horizontal velocity ``tau_s`` ahead, observing samples first..last."""
    k = round(tau_s / DT)
    err, pers = [], []
    for i in range(first, last):
        svr.observe(i * DT, noisy[i])
        err.append(svr.predict(np.array([tau_s]))[0, :2] - clean[i + k, :2])
        pers.append(noisy[i, :2] - clean[i + k, :2])
    return float(np.sqrt(np.mean(np.square(err)))), float(np.sqrt(np.mean(np.square(pers))))


# -- the kernel -----------------------------------------------------------------------------
def test_mixed_kernel_is_symmetric_psd_and_reduces_to_its_parts(rng):
    a = rng.standard_normal((60, 7))
    for degree in (1, 2, 3):
        kw = dict(alpha=0.7, gamma=0.3, degree=degree, coef0=0.5)
        k = mixed_kernel(a, a, **kw)
        assert np.allclose(k, k.T, atol=1e-12)
        eig = np.linalg.eigvalsh(0.5 * (k + k.T))
        assert eig.min() > -1e-9 * eig.max()
        rbf = mixed_kernel(a, a[:20], **{**kw, "alpha": 1.0})
        poly = mixed_kernel(a, a[:20], **{**kw, "alpha": 0.0})
        assert np.allclose(rbf, rbf_kernel(a, a[:20], gamma=0.3), rtol=0, atol=1e-12)
        assert np.allclose(poly, polynomial_kernel(a, a[:20], degree=degree, gamma=1 / 7, coef0=0.5), atol=1e-12)
        assert np.allclose(mixed_kernel(a, a[:20], **kw), 0.7 * rbf + 0.3 * poly, atol=1e-12)


# -- the hand evaluation equals scikit-learn --------------------------------------------------
@pytest.mark.parametrize("config", [SvrConfig(), SvrConfig(alpha=0.4, rbf_gamma=0.05, poly_degree=2, epsilon=0.05)])
def test_hand_evaluation_equals_sklearn_predict(config, rng):
    _, noisy = sea(1, 20.0)
    model = fit_model(noisy[:, :2], config, DT, 20.0)
    queries = np.vstack([model.train_features[::7], rng.standard_normal((25, model.train_features.shape[1]))])
    hand = model.decision(queries)
    gram = mixed_kernel(queries, model.train_features, alpha=config.alpha, gamma=config.rbf_gamma,
                        degree=config.poly_degree, coef0=config.poly_coef0)  # fmt: skip
    for j, est in enumerate(model.estimators):
        assert np.max(np.abs(hand[:, j] - est.predict(gram))) < 1e-9
    # and PadVelocitySvr.predict at the horizons is scikit-learn's output, de-standardised
    svr = fed(config, noisy)
    m = svr.retrain_now()
    z = (svr.latest_features() - m.feature_mean) @ m.feature_map
    g = mixed_kernel(z[None, :], m.train_features, alpha=config.alpha, gamma=config.rbf_gamma,
                     degree=config.poly_degree, coef0=config.poly_coef0)  # fmt: skip
    sk = np.array([e.predict(g)[0] for e in m.estimators]) * m.target_scale + m.target_mean
    expected = sk.reshape(2, -1) + noisy[-1, :2, None]
    got = svr.predict(np.array(config.horizons_s))
    assert np.max(np.abs(got[:, :2].T - expected)) < 1e-9
    assert np.all(got[:, 2] == 0.0)
    svr.close()


def test_training_rows_are_lagged_history(rng):
    cfg = SvrConfig(max_train_samples=50)
    hist = rng.standard_normal((1000, 2))
    x, y = training_set(hist, cfg, DT)
    assert 40 < x.shape[0] <= 50 and x.shape[1] == 16 and y.shape == (x.shape[0], 10)
    row = 1000 - 1 - 50  # the newest row whose 1 s horizon is observed
    assert np.array_equal(x[-1, :8], hist[row - 6 * np.arange(8), 0])
    assert np.array_equal(x[-1, 8:], hist[row - 6 * np.arange(8), 1])
    assert np.array_equal(y[-1], np.concatenate([hist[row + np.array([10, 20, 30, 40, 50]), a] for a in (0, 1)]))


# -- skill -------------------------------------------------------------------------------------
def test_beats_persistence_half_a_second_ahead_on_waves():
    clean, noisy = sea(7, 41.5)
    n_train = round(20.0 / DT)
    svr = fed(SvrConfig(), noisy[:n_train])
    svr.retrain_now()
    rmse, persistence = skill(svr, clean, noisy, n_train, round(40.0 / DT), 0.5)
    svr.close()
    assert rmse < 0.5 * persistence, (rmse, persistence)


def test_beats_persistence_on_paper_sim_deck_motion(paper_sim):
    world = build_world(paper_sim, 3, 45.0)
    t = np.arange(0.0, 42.0, DT)
    v = world.vessel.point(t, world.pad_offset_m).velocity
    n_train = round(20.0 / DT)
    svr = fed(SvrConfig(), v[:n_train])
    svr.retrain_now()
    rmse, persistence = skill(svr, v, v, n_train, round(40.0 / DT), 0.5)
    svr.close()
    assert rmse < 0.8 * persistence, (rmse, persistence)


# -- background retraining ----------------------------------------------------------------------
def test_background_retrain_does_not_block_observe_or_predict():
    # A larger training set than the default makes the fit long enough to sample many calls.
    cfg = SvrConfig(history_s=30.0, max_train_samples=1400)
    _, noisy = sea(2, 60.0)
    n = round(30.0 / DT)
    svr = fed(cfg, noisy[:n])
    svr.retrain_now()
    tau = np.arange(31) * DT + 0.08
    t = (n - 1) * DT
    assert svr.maybe_retrain(t)
    latencies, i = [], n
    while svr.busy:
        start = time.perf_counter()
        svr.observe(i * DT, noisy[i % noisy.shape[0]])
        svr.predict(tau)
        latencies.append(time.perf_counter() - start)
        i += 1
    svr.wait()
    fit_s = svr.model.fit_time_s
    assert svr.model.trained_at_s == t
    svr.close()
    assert len(latencies) > 20
    assert max(latencies) < fit_s / 5, (max(latencies), fit_s)


def test_model_swaps_in_whole():
    _, noisy = sea(3, 40.0)
    svr = fed(SvrConfig(), noisy[:1000])
    old = svr.retrain_now()
    for i in range(1000, 1150):  # 3 s more: the next model differs
        svr.observe(i * DT, noisy[i])
    tau = np.linspace(0.0, 1.2, 25)
    before = svr.predict(tau)
    assert svr.model is old
    expected_model = fit_model(svr.history(), svr.config, DT, 1149 * DT)
    t_last = 1149 * DT
    assert svr.maybe_retrain(t_last)
    seen = []
    while svr.busy:
        seen.append(svr.predict(tau))
    svr.wait()
    after = svr.predict(tau)
    assert svr.model is not old and svr.model.trained_at_s == t_last
    assert not np.allclose(before, after, atol=1e-6)
    for p in seen:
        assert np.array_equal(p, before) or np.allclose(p, after, rtol=0, atol=1e-12)
    # the background model is the one a synchronous fit on the same snapshot gives
    assert np.array_equal(svr.model.dual, expected_model.dual)
    assert np.array_equal(svr.model.intercept, expected_model.intercept)
    assert not svr.maybe_retrain(t_last + 1.0)  # the period has not elapsed
    svr.close()


def test_each_observation_moves_the_prediction():
    """predict evaluates the kernels once per observation: a second call in the same cycle reuses
    them, a new observation does not."""
    _, noisy = sea(5, 30.0)
    svr = fed(SvrConfig(), noisy[:1200])
    svr.retrain_now()
    tau = np.array([0.0, svr.config.horizons_s[-1]])
    first = svr.predict(tau)
    assert np.array_equal(svr.predict(tau), first)
    svr.observe(1200 * DT, noisy[1200])
    moved = svr.predict(tau)
    expected = svr.model.velocities(svr.latest_features())[:, -1]
    assert np.array_equal(moved[1, :2], expected) and np.array_equal(moved[0, :2], noisy[1200, :2])
    assert not np.array_equal(moved, first)
    svr.close()


def test_same_data_same_model():
    _, noisy = sea(4, 25.0)
    a, b = fed(SvrConfig(), noisy), fed(SvrConfig(), noisy)
    ma, mb = a.retrain_now(), b.retrain_now()
    for name in ("feature_mean", "feature_map", "support", "dual", "intercept", "target_mean", "target_scale"):
        assert np.array_equal(getattr(ma, name), getattr(mb, name)), name
    tau = np.linspace(0.0, 1.0, 11)
    assert np.array_equal(a.predict(tau), b.predict(tau))
    a.close()
    b.close()


def test_swap_delay_makes_the_swap_time_reproducible():
    cfg = SvrConfig(swap_delay_s=0.4, retrain_period_s=2.0)
    _, noisy = sea(5, 30.0)
    runs = []
    for pause_s in (0.0, 0.002):  # different wall-clock pacing, same observation sequence
        svr = PadVelocitySvr(cfg, DT)
        out, installed = [], []
        for i in range(noisy.shape[0]):
            svr.observe(i * DT, noisy[i])
            svr.maybe_retrain(i * DT)
            if svr.ready:
                out.append(svr.predict(np.array([0.3, 0.7])))
                installed.append(svr.model.trained_at_s)
            if pause_s and i % 100 == 0:
                time.sleep(pause_s)
        svr.close()
        runs.append((np.array(out), installed))
    assert runs[0][1] == runs[1][1]
    assert np.array_equal(runs[0][0], runs[1][0])
    first = runs[0][1][0]
    assert math.isclose(first, cfg.min_history_s - DT, abs_tol=DT)
    assert len(set(runs[0][1])) >= 9  # retrained every 2 s from 10 s to 30 s


def test_not_ready_until_enough_history():
    _, noisy = sea(6, 12.0)
    svr = PadVelocitySvr(SvrConfig(), DT)
    for i in range(round(9.0 / DT)):
        svr.observe(i * DT, noisy[i])
        assert not svr.maybe_retrain(i * DT)
    assert not svr.ready
    with pytest.raises(NotReadyError):
        svr.predict(np.array([0.5]))
    with pytest.raises(NotReadyError):
        svr.retrain_now()
    with pytest.raises(ValueError, match="t_s"):
        svr.observe(0.0, noisy[0])
    with pytest.raises(ValueError, match="pad_velocity_world"):
        svr.observe(10.0, np.array([np.nan, 0.0, 0.0]))
    svr.close()


def test_missed_cycles_are_interpolated():
    svr = PadVelocitySvr(SvrConfig(), DT)
    svr.observe(0.0, np.array([0.0, 1.0, 0.0]))
    svr.observe(4 * DT, np.array([0.4, 0.6, 0.0]))  # three cycles missed
    hist = svr.history()
    assert np.allclose(hist, [[0.0, 1.0], [0.1, 0.9], [0.2, 0.8], [0.3, 0.7], [0.4, 0.6]])
    svr.close()


# -- configuration ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    "field, value",
    [
        ("alpha", 1.5),
        ("rbf_gamma", 0.0),
        ("poly_degree", 1.5),
        ("poly_coef0", -1.0),
        ("penalty_c", 0.0),
        ("epsilon", -0.1),
        ("history_s", math.nan),
        ("min_history_s", 30.0),
        ("n_lags", 0),
        ("lag_spacing_s", -0.1),
        ("horizons_s", (0.5, 0.2)),
        ("horizons_s", ()),
        ("retrain_period_s", 0.0),
        ("max_train_samples", 5),
        ("worker_nice", 25),
        ("swap_delay_s", -1.0),
    ],
)
def test_bad_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        replace(SvrConfig(), **{field: value})
    with pytest.raises(InputError, match=field) as info:  # as a user's file or option reports it
        parse(SvrConfig, {**to_dict(SvrConfig()), field: value}, source="svr")
    assert "\n" not in str(info.value)


def test_bad_dt_or_too_short_history_names_the_field():
    with pytest.raises(ValueError, match="dt_s"):
        PadVelocitySvr(SvrConfig(), 0.0)
    with pytest.raises(ValueError, match="min_history_s"):
        PadVelocitySvr(SvrConfig(min_history_s=1.5), DT)


# -- the correction ----------------------------------------------------------------------------
def test_correction_is_tangential_and_matches_the_target(rng):
    k = 40
    normal = rng.normal([0.0, 0.0, 1.0], 0.3, (k, 3))
    n_unit = normal / np.linalg.norm(normal, axis=1, keepdims=True)
    svr_v = rng.standard_normal((k, 3))
    forecast = rng.standard_normal((k, 3))
    weight = 0.6
    corr = velocity_correction(svr_v, forecast, normal, weight)
    assert np.max(np.abs(np.sum(corr * n_unit, axis=1))) < 1e-12
    # the forecast plus the correction has the blended target's tangential velocity
    target = forecast.copy()
    target[:, :2] = weight * svr_v[:, :2] + (1 - weight) * forecast[:, :2]

    def tangential(v):
        return v - np.sum(v * n_unit, axis=1, keepdims=True) * n_unit

    assert np.allclose(tangential(forecast + corr), tangential(target), atol=1e-12)
    # a level deck: the horizontal difference itself; weight 0: nothing
    level = np.tile([0.0, 0.0, 2.0], (k, 1))
    flat = velocity_correction(svr_v, forecast, level, 1.0)
    assert np.allclose(flat[:, :2], svr_v[:, :2] - forecast[:, :2]) and np.all(flat[:, 2] == 0.0)
    assert np.all(velocity_correction(svr_v, forecast, normal, 0.0) == 0.0)
    ramp = np.linspace(0.0, 1.0, k)
    assert np.allclose(velocity_correction(svr_v, forecast, level, ramp)[:, :2], ramp[:, None] * flat[:, :2])


@pytest.mark.parametrize(
    "args, field",
    [
        ((np.zeros((3, 3)), np.zeros((3, 3)), np.tile([0.0, 0.0, 1.0], (3, 1)), 1.5), "weight"),
        ((np.zeros((3, 3)), np.zeros((2, 3)), np.tile([0.0, 0.0, 1.0], (3, 1)), 0.5), "forecast_velocity"),
        ((np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), 0.5), "normal"),
        ((np.zeros((3, 2)), np.zeros((3, 3)), np.tile([0.0, 0.0, 1.0], (3, 1)), 0.5), "svr_velocity"),
    ],
)
def test_correction_rejects_bad_inputs(args, field):
    with pytest.raises(ValueError, match=field):
        velocity_correction(*args)
