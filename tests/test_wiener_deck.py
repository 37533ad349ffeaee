"""The Wiener predictor behind the deck predictor: confident on a steady sea, losing confidence when
the sea changes faster than it adapts and regaining it; and the trend the deck adds back to a
forecast is the one the predictor learnt about."""

import numpy as np
import pytest

from specfuse.core.messages import DeckSample
from specfuse.predict.deck import DeckPredictor, _Trend
from specfuse.evaluation.scoring import simulated_run
from specfuse.predict.methods import method_factory
from specfuse.scenario import load_scenario
from specfuse.world.build import build_world

DURATION = 260.0
CHANGE_AT = 160.0


@pytest.fixture(scope="module")
def seas():
    calm = simulated_run(build_world(load_scenario("sea-state-3"), 4, DURATION))
    rough = simulated_run(build_world(load_scenario("sea-state-5"), 4, DURATION))
    return calm, rough


def test_p_conf_falls_when_the_sea_changes_and_recovers(seas):
    calm, rough = seas
    deck = DeckPredictor(method_factory("wiener", calm.imu_spec.sensor_model()), calm.geometry)
    conf = []
    for k, t in enumerate(calm.t):
        deck.update(DeckSample.from_channels(t, calm.imu[k] if t < CHANGE_AT else rough.imu[k]))
        conf.append((t, deck.p_conf(t)))
    conf = np.array(conf)
    window = lambda a, b: conf[(conf[:, 0] >= a) & (conf[:, 0] < b), 1]  # noqa: E731
    assert np.median(window(CHANGE_AT - 40.0, CHANGE_AT)) > 0.85
    assert window(CHANGE_AT, CHANGE_AT + 10.0).min() < 0.5
    assert np.median(window(CHANGE_AT + 50.0, DURATION)) > 0.8
    f = deck.forecast(deck.t_last + np.linspace(0.0, 15.0, 151))  # the planner's horizon, past the last knot
    assert np.all(np.isfinite(f.pad_mean)) and np.all(np.isfinite(f.pad_std))


def test_the_trend_shift_is_the_trend_after_the_predicted_ticks():
    """``_Trend.shift`` equals feeding the predicted residuals tick by tick to a copy of the trend."""
    rng = np.random.default_rng(1)
    dt, tau = 0.02, 120.0
    trend = _Trend(tau, np.array([True, True, False, False, False, True]))
    t = np.arange(3000) * dt
    for k in range(t.size):
        trend.add(t[k], list(np.array([1.0, 0.3, 0.0, 0.0, 0.0, 0.01]) * t[k] + rng.normal(0, 0.2, 6)), dt)
    step, n = 5, 20
    grid = np.arange(1, n + 1) * step
    resid = 0.3 * np.sin(0.9 * grid * dt)[:, None] * np.ones((1, 6))
    shift = trend.shift(t[-1], dt, grid, resid)
    assert shift.shape == (n + 1, 6) and not shift[0].any()  # the present first: no movement yet
    shift = shift[1:]
    # brute force: every tick of the grid step at that step's mean residual, as the shift assumes
    import copy

    twin, now, brute = copy.deepcopy(trend), t[-1], []
    mean_r = 0.5 * (np.vstack([resid[:1], resid[:-1]]) + resid)
    for j in range(n):
        for _ in range(step):
            now += dt
            twin.add(now, list(np.array(trend.values_at(now)) + mean_r[j]), dt)
        brute.append(np.array(twin.values_at(now)) - np.array(trend.values_at(now)))
    # the shift lumps each step's ticks at its end: equal to within a step's worth of drift
    np.testing.assert_allclose(shift, np.array(brute), rtol=0.05, atol=1e-6)
    assert np.abs(shift[-1]).max() > 1e-4  # the effect is there to be corrected
