"""The deck predictor on the raw stream: forecasts stay finite through every kind of bad input,
p_conf drops when the data stops being trustworthy and recovers when good data returns."""

import numpy as np
import pytest

from specfuse.predict.base import NotReadyError
from specfuse.core.messages import DeckSample
from specfuse.core.params import DeckGeometry
from specfuse.predict.deck import DeckPredictor
from specfuse.evaluation.scoring import simulated_run
from specfuse.predict.methods import method_factory
from specfuse.scenario import load_scenario
from specfuse.world.build import build_world

DURATION = 200.0
FAULT_AT = 140.0  # s: after every method is ready


@pytest.fixture(scope="module")
def run():
    return simulated_run(build_world(load_scenario("paper-sim"), 3, DURATION))


def _deck(run, method="specfuse"):
    return DeckPredictor(method_factory(method, run.imu_spec.sensor_model()), run.geometry)


def _stream(run, deck, fault=None, until=DURATION):
    """Feed the run (optionally through ``fault(t, sample) -> list of (t, sample)``); record p_conf."""
    conf = []
    for t, sample in zip(run.t, run.imu):
        if t > until:
            break
        for tt, ss in fault(t, sample.copy()) if fault is not None else [(t, sample)]:
            deck.update(DeckSample.from_channels(tt, ss))
        conf.append((t, deck.p_conf(t)))
    return np.array(conf)


def _conf_at(conf, t0, t1):
    sel = (conf[:, 0] >= t0) & (conf[:, 0] < t1)
    return conf[sel, 1]


def _forecast_ok(deck):
    f = deck.forecast(deck.t_last + np.linspace(0.0, 3.0, 16))
    for arr in (f.dof_mean, f.dof_std, f.pad_mean, f.pad_std):
        assert np.all(np.isfinite(arr))
    assert 0.0 <= f.p_conf <= 1.0


def test_too_short_history_says_so(run):
    deck = _deck(run)
    _stream(run, deck, until=10.0)
    assert not deck.ready and deck.p_conf() == 0.0
    with pytest.raises(NotReadyError, match="history"):
        deck.forecast(np.array([11.0]))


def test_clean_stream_is_confident(run):
    deck = _deck(run)
    conf = _stream(run, deck)
    _forecast_ok(deck)
    assert np.median(_conf_at(conf, 100.0, DURATION)) > 0.85


def _check_drop_and_recovery(run, fault, window, method="specfuse"):
    deck = _deck(run, method)
    conf = _stream(run, deck, fault)
    _forecast_ok(deck)
    before = np.median(_conf_at(conf, FAULT_AT - 20.0, FAULT_AT))
    during = np.min(_conf_at(conf, *window))
    after = np.median(_conf_at(conf, window[1] + 15.0, DURATION))
    assert during < 0.8 <= before, (before, during)
    assert after > 0.8, after
    return deck


def test_nan_and_inf_samples(run):
    def fault(t, s):
        if FAULT_AT <= t < FAULT_AT + 4.0:
            s[:] = np.nan if t < FAULT_AT + 2.0 else np.inf
        return [(t, s)]

    _check_drop_and_recovery(run, fault, (FAULT_AT, FAULT_AT + 4.0))


def test_gap_of_several_seconds(run):
    def fault(t, s):
        return [] if FAULT_AT <= t < FAULT_AT + 5.0 else [(t, s)]

    deck = _check_drop_and_recovery(run, fault, (FAULT_AT + 1.0, FAULT_AT + 5.0))
    assert deck.stats.gaps_over_1s == 1 and deck.stats.missing_ticks >= 249


def test_duplicate_and_out_of_order_timestamps(run):
    def fault(t, s):
        if FAULT_AT <= t < FAULT_AT + 4.0:  # the stream replays stale stamps
            return [(FAULT_AT - 1.0, s), (t - 0.5, s)]
        return [(t, s), (t, s)]  # every sample delivered twice

    deck = _check_drop_and_recovery(run, fault, (FAULT_AT + 1.0, FAULT_AT + 4.0))
    assert deck.stats.duplicate_or_out_of_order > run.t.size


def test_ten_sigma_spikes_are_rejected(run):
    rng = np.random.default_rng(0)
    noise = np.array([8.7e-4] * 3 + [1.7e-3] * 3 + [0.02] * 3 + [0.02, 0.02, 0.03])

    def fault(t, s):
        if FAULT_AT <= t < FAULT_AT + 5.0 and rng.uniform() < 0.3:
            ch = rng.choice([0, 1, 9, 10, 11])
            s[ch] += rng.choice([-1.0, 1.0]) * 10.0 * noise[ch]
        return [(t, s)]

    clean = _deck(run)
    _stream(run, clean, until=FAULT_AT + 5.0)
    deck = _check_drop_and_recovery(run, fault, (FAULT_AT, FAULT_AT + 5.0))
    assert deck.stats.spikes > 0.5 * 0.3 * 250


def test_flat_signal_from_a_stuck_sensor(run):
    stuck = {}

    def fault(t, s):
        if FAULT_AT <= t < FAULT_AT + 6.0:
            stuck.setdefault("value", s.copy())
            s = stuck["value"].copy()
        return [(t, s)]

    deck = _check_drop_and_recovery(run, fault, (FAULT_AT, FAULT_AT + 6.0))
    assert deck.stats.frozen > 0.9 * 5.5 * 50  # every stuck tick after the first 0.5 s


def _pad_error_at(run, horizon_s, drop_channels=slice(0, 0)):
    """RMS pad forecast error (m) ``horizon_s`` ahead, every 0.5 s after 60 s, with some IMU channels removed."""
    deck = _deck(run)
    ahead = int(round(horizon_s * 50))
    err = []
    for k, (t, sample) in enumerate(zip(run.t, run.imu)):
        sample = sample.copy()
        sample[drop_channels] = np.nan
        deck.update(DeckSample.from_channels(t, sample))
        if t >= 60.0 and k % 25 == 0 and k + ahead < run.t.size:
            err.append(deck.forecast(np.array([run.t[k + ahead]])).pad_mean[0] - run.truth_pad[k + ahead])
    return float(np.sqrt(np.mean(np.sum(np.square(err), axis=1))))


def test_the_accelerometer_sharpens_the_short_horizon_forecast(run):
    """SpecFuse fuses the deck accelerometer: without it the 0.3 s pad forecast is far worse."""
    with_accel = _pad_error_at(run, 0.3)
    without = _pad_error_at(run, 0.3, drop_channels=slice(6, 9))
    assert with_accel < 0.5 * without, (with_accel, without)


def test_sudden_change_of_sea():
    calm = simulated_run(build_world(load_scenario("sea-state-3"), 4, DURATION))
    rough = simulated_run(build_world(load_scenario("sea-state-5"), 4, DURATION))
    deck = DeckPredictor(method_factory("specfuse", calm.imu_spec.sensor_model()), calm.geometry)
    conf = []
    for k, t in enumerate(calm.t):
        sample = calm.imu[k] if t < FAULT_AT else rough.imu[k]
        deck.update(DeckSample.from_channels(t, sample))
        conf.append((t, deck.p_conf(t)))
    conf = np.array(conf)
    _forecast_ok(deck)
    assert np.median(_conf_at(conf, FAULT_AT - 20.0, FAULT_AT)) > 0.8
    assert np.min(_conf_at(conf, FAULT_AT, FAULT_AT + 10.0)) < 0.5
    assert np.median(_conf_at(conf, FAULT_AT + 40.0, DURATION)) > 0.8


def test_pad_forecast_matches_its_own_geometry(run):
    """With the lever arm, the pad forecast is the CG forecast plus the rotated pad offset; the deck
    normal is the rotation's third column."""
    deck = _deck(run, "persistence")
    _stream(run, deck, until=120.0)
    f = deck.forecast(deck.t_last + np.array([0.0, 1.0]))
    from specfuse.core.geometry import euler_to_matrix

    rot = euler_to_matrix(f.attitude_mean[:, 0], f.attitude_mean[:, 1], f.attitude_mean[:, 2])
    np.testing.assert_allclose(f.pad_mean, f.cg_mean + rot @ run.geometry.pad_offset_m, atol=1e-12)
    np.testing.assert_array_equal(f.deck_normal, rot[:, :, 2])  # the deck's normal from the same attitude
    truth = run.truth_pad[np.searchsorted(run.t, deck.t_last)]
    assert np.linalg.norm(f.pad_mean[0] - truth) < 0.1  # now-cast within 10 cm of the true pad


def test_the_mean_pad_track_is_a_snapshot(run):
    """The planner's goal rides on ``mean_pad_track()``: it equals ``mean_pad`` when taken, follows the
    vessel's mean course (within a metre of the true pad, which also heaves and sways), and does not
    move when later samples update the predictor."""
    deck = _deck(run, "persistence")
    _stream(run, deck, until=100.0)
    track = deck.mean_pad_track()
    times = deck.t_last + np.array([0.0, 2.0, 5.0])
    before = track(times)
    np.testing.assert_array_equal(before, deck.mean_pad(times))
    truth = run.truth_pad[np.searchsorted(run.t, deck.t_last)]
    assert np.linalg.norm(before[0, :2] - truth[:2]) < 1.0
    for t, sample in zip(run.t, run.imu):
        if 100.0 < t <= 130.0:
            deck.update(DeckSample.from_channels(t, sample))
    np.testing.assert_array_equal(track(times), before)
    assert not np.array_equal(deck.mean_pad(times), before)  # the live trend did move
