"""The Wiener predictor on synthetic seas: it learns what the channels say, stays causal, fills
gaps without poisoning its moments, knows its own error, and notices a change of sea."""

import numpy as np
import pytest

from specfuse.predict.lagged import LagLayout, TickHistory, geometric_layout
from specfuse.predict.wiener import WienerConfig, WienerPredictor


def narrowband(n: int, dt: float, seed: int, period_s: float = 8.0, n_lines: int = 40, amp: float = 1.0):
    """A random sea of one DoF: ``n_lines`` sinusoids spread +-15 % about ``period_s`` with random
    phases, and its exact time derivative; variance ``amp**2 / 2`` (seeded)."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi / period_s * rng.uniform(0.85, 1.15, n_lines)
    phase = rng.uniform(0, 2 * np.pi, n_lines)
    t = np.arange(n) * dt
    a = amp / np.sqrt(n_lines)
    x = a * np.sin(np.outer(t, w) + phase).sum(axis=1)
    v = a * (w * np.cos(np.outer(t, w) + phase)).sum(axis=1)
    return t, x, v


def stream(p, x, rate=None, every=1):
    """Feed channel 2 (heave) with ``x`` and, if given, its rate as the heave's rate channel."""
    y = np.full(6, np.nan)
    r = np.full(6, np.nan)
    for i in range(x.size):
        y[2] = x[i]
        if rate is not None:
            r[2] = rate[i]
        p.update(y.copy(), r.copy() if rate is not None else None)
        yield i


def errors(p, x, horizon_s, start_s, rate=None, drop=None, truth=None):
    """1-channel forecast errors ``horizon_s`` ahead of ``truth`` (default ``x``) every second after
    ``start_s``, with the predicted std."""
    truth = x if truth is None else truth
    k = int(round(horizon_s / p.dt_s))
    xin = x.copy()
    if drop is not None:
        xin[drop] = np.nan
    out = []
    for i in stream(p, xin, rate):
        if i * p.dt_s >= start_s and i % int(round(1.0 / p.dt_s)) == 0 and i + k < x.size and p.ready:
            f = p.forecast(np.array([horizon_s]))
            out.append((f.mean[0, 2] - truth[i + k], f.std[0, 2]))
    return np.array(out)


DT = 0.1


@pytest.fixture(scope="module")
def sea():
    return narrowband(4000, DT, 1)


def test_a_noiseless_narrowband_sea_is_forecast_one_second_ahead_within_a_few_percent(sea):
    _, x, _ = sea
    e = errors(WienerPredictor(DT), x, 1.0, 200.0)
    assert e.shape[0] > 150
    assert np.sqrt(np.mean(e[:, 0] ** 2)) < 0.03 * x.std()


def test_a_measured_rate_sharpens_a_noisy_value(sea):
    """Values with 20 % noise: the exact rate channel carries what the noise hides."""
    _, x, v = sea
    noisy = x + np.random.default_rng(2).normal(0, 0.2 * x.std(), x.size)
    alone = WienerPredictor(DT)
    fused = WienerPredictor(DT)
    e_alone = errors(alone, noisy, 0.5, 200.0, truth=x)[:, 0]
    e_fused = errors(fused, noisy, 0.5, 200.0, rate=v, truth=x)[:, 0]
    assert np.sqrt(np.mean(e_fused**2)) < 0.6 * np.sqrt(np.mean(e_alone**2))


def test_forecasts_are_causal(sea):
    """Two streams equal up to a tick give the same forecast there, whatever follows."""
    _, x, _ = sea
    other = x.copy()
    other[2500:] = -3 * other[2500:]
    f = []
    for series in (x, other):
        p = WienerPredictor(DT)
        for i in stream(p, series[:2500]):
            pass
        f.append(p.forecast(np.array([0.0, 1.0, 3.0])).mean[:, 2])
    np.testing.assert_array_equal(f[0], f[1])


def test_single_dropped_ticks_do_not_poison_the_moments(sea):
    """A missing tick is bridged, not taken as 0: a lagged feature of 0 among its neighbours would be
    an extreme leverage point of nearly collinear features, and the fit would chase it."""
    _, x, _ = sea
    drop = np.random.default_rng(5).choice(np.arange(300, x.size), 15, replace=False)
    clean = np.sqrt(np.mean(errors(WienerPredictor(DT), x, 1.0, 200.0)[:, 0] ** 2))
    holed = np.sqrt(np.mean(errors(WienerPredictor(DT), x, 1.0, 200.0, drop=drop)[:, 0] ** 2))
    assert holed < 1.5 * clean + 0.005 * x.std(), (holed, clean)


def test_a_gap_of_several_seconds_leaves_finite_forecasts():
    _, x, _ = narrowband(3000, DT, 4)
    p = WienerPredictor(DT)
    xin = x.copy()
    xin[2000:2060] = np.nan  # 6 s
    for i in stream(p, xin):
        if i in (2030, 2059, 2100):
            f = p.forecast(np.linspace(0, 5, 11))
            assert np.all(np.isfinite(f.mean[:, 2])) and np.all(np.isfinite(f.std[:, 2]))
    e = errors(WienerPredictor(DT), x, 1.0, 200.0)
    assert np.isfinite(e).all()


def test_the_error_std_is_calibrated(sea):
    """On a stationary noisy sea the truth falls within one predicted sigma about 68 % of the time."""
    _, x, _ = sea
    noisy = x + np.random.default_rng(7).normal(0, 0.1 * x.std(), x.size)
    p = WienerPredictor(DT)
    out = []
    for i in stream(p, noisy):
        if i * DT > 200 and i % 5 == 0 and i + 20 < x.size and p.ready:
            f = p.forecast(np.array([1.0, 2.0]))
            out.append(np.abs(f.mean[:, 2] - noisy[[i + 10, i + 20]]) <= f.std[:, 2])
    assert 0.6 < np.mean(out) < 0.76


def test_the_innovation_flags_a_change_of_sea_and_the_model_adapts():
    """Heave four times larger from 250 s: the normalised innovation jumps from ~1, the old moments
    are discounted, and the error returns toward the new sea's level faster than by forgetting alone."""
    _, calm, _ = narrowband(5000, DT, 8, period_s=6.0)
    _, rough, _ = narrowband(5000, DT, 9, period_s=10.0, amp=4.0)
    x = np.where(np.arange(5000) < 2500, calm, rough)
    results = {}
    for name, cfg in (("discount", WienerConfig()), ("forget only", WienerConfig(discount=1.0))):
        p = WienerPredictor(DT, 6, cfg)
        nis, err = [], []
        for i in stream(p, x):
            if p.ready and 2000 <= i < 4980:
                nis.append((i, p.innovation()[2]))
                if i % 5 == 0:
                    err.append((i, p.forecast(np.array([2.0])).mean[0, 2] - x[i + 20]))
        nis, err = np.array(nis), np.array(err)
        results[name] = err
        before = np.nanmean(nis[(nis[:, 0] >= 2000) & (nis[:, 0] < 2480), 1])
        after = np.nanmean(nis[(nis[:, 0] >= 2505) & (nis[:, 0] < 2530), 1])
        assert 0.5 < before < 2.0 and after > 3.0, (name, before, after)
    window = lambda e, a, b: np.sqrt(np.mean(e[(e[:, 0] >= a) & (e[:, 0] < b), 1] ** 2))  # noqa: E731
    assert window(results["discount"], 2600, 3200) < 0.8 * window(results["forget only"], 2600, 3200)


def test_on_a_clean_sea_the_ridge_candidates_keep_the_lightest(sea):
    """Where the lightest ridge forecasts best, every knot keeps it: the same forecasts as that ridge alone, bit for bit."""
    _, x, _ = sea
    alone = WienerPredictor(DT, 6, WienerConfig(ridges=(1e-4,)))
    chooser = WienerPredictor(DT, 6, WienerConfig(ridges=(1e-4, 1e-2, 1e-1)))
    e_alone, e_chooser = errors(alone, x, 2.0, 150.0), errors(chooser, x, 2.0, 150.0)
    assert e_alone.shape[0] > 200 and np.array_equal(e_alone, e_chooser)
    assert not chooser._chosen.any()


def test_after_a_change_of_sea_the_ridge_candidates_keep_the_error_down():
    """Heave four times larger, at another period, from 250 s: the refits on moments still mostly of the old sea
    go wild with the lightest ridge; knots that measure a heavier one doing better take it, and the error
    in the minute after the change is a fraction of the lightest ridge's, with the steady error after as good."""
    _, calm, _ = narrowband(5000, DT, 8, period_s=6.0)
    _, rough, _ = narrowband(5000, DT, 9, period_s=10.0, amp=4.0)
    x = np.where(np.arange(5000) < 2500, calm, rough)
    rms = {}
    for ridges in ((1e-4,), (1e-4, 1e-2, 1e-1)):
        p = WienerPredictor(DT, 6, WienerConfig(ridges=ridges))
        err = np.array([(i, p.forecast(np.array([2.0])).mean[0, 2] - x[i + 20]) for i in stream(p, x)
                        if p.ready and 2000 <= i < 4980 and i % 5 == 0])  # fmt: skip
        window = lambda a, b: np.sqrt(np.mean(err[(err[:, 0] >= a) & (err[:, 0] < b), 1] ** 2))  # noqa: E731
        rms[len(ridges)] = (window(2600, 3200), window(3500, 4900))
    assert rms[3][0] < 0.5 * rms[1][0]
    assert rms[3][1] < 1.1 * rms[1][1]


def test_a_slow_clock_forecasts_ten_of_its_steps():
    """At 1 Hz the bins are single ticks and the knots reach 10 s; an 18 s swell stays forecastable."""
    t, x, _ = narrowband(1200, 1.0, 11, period_s=18.0)
    p = WienerPredictor(1.0)
    e = errors(p, x, 10.0, 400.0)
    assert e.shape[0] > 300
    assert np.sqrt(np.mean(e[:, 0] ** 2)) < 0.5 * x.std()


def test_bad_configs_are_refused():
    with pytest.raises(ValueError):
        WienerConfig(memory_tau_s=0.0)
    with pytest.raises(ValueError):
        WienerConfig(innovation_horizon_s=9.0, max_horizon_s=5.0)
    with pytest.raises(ValueError):
        WienerPredictor(0.02, 3)


def test_geometric_layout_follows_the_clock():
    fast = geometric_layout(0.02, 0.1, 2, 3)
    np.testing.assert_array_equal(fast.widths, [5, 5, 10, 10, 20, 20])
    np.testing.assert_array_equal(fast.starts, [0, 5, 10, 20, 30, 50])
    slow = geometric_layout(1.0, 0.1, 1, 6)  # 0.1 .. 3.2 s: single ticks until 1.6 s
    np.testing.assert_array_equal(slow.widths, [1, 1, 1, 1, 2, 3])
    assert slow.span == 9


def test_bin_means_equal_brute_force_with_missing_ticks():
    rng = np.random.default_rng(0)
    z = rng.normal(size=(300, 3))
    z[rng.uniform(size=z.shape) < 0.2] = np.nan
    h = TickHistory(3, 120)
    for row in z:
        h.push(row)
    layout = LagLayout(np.array([0, 3, 10]), np.array([3, 7, 40]))
    means, counts = h.bin_means(299, layout, np.arange(3))
    for i, (a, w) in enumerate(zip(layout.starts, layout.widths)):
        block = z[299 - a - w + 1 : 299 - a + 1]
        n = np.isfinite(block).sum(axis=0)
        expect = np.where(n > 0, np.nansum(block, axis=0) / np.maximum(n, 1), 0.0)
        np.testing.assert_allclose(means[i], expect, atol=1e-12)
        np.testing.assert_array_equal(counts[i], np.isfinite(block).sum(axis=0))
