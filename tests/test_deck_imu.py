"""The deck IMU/GNSS stream: physics of the clean signal, noise, bias, dropouts, seeds."""

import numpy as np
import pytest

from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.scenario import DeckImuSpec
from specfuse.world.deck_imu import CHANNELS, sample_deck_imu
from specfuse.world.rao import ParametricRao
from specfuse.world.vessel import Vessel
from specfuse.world.waves import WaveComponents, realise

RAO = ParametricRao(5.5, 2.0, 1.6, 2.6, 1.7, 0.25, 0.08, 0.25)
QUIET = DeckImuSpec(attitude_noise_deg=0, gyro_noise_dps=0, gyro_bias_dps=0, accel_noise_mps2=0,
                    accel_bias_mps2=0, gnss_noise_m=0, gnss_vertical_noise_m=0)  # fmt: skip
OFFSET = np.array([0.5, 0.2, 0.3])


def _vessel(hs=1.8):
    sea = realise(hs, 6.5, 3.3, 2.6, None, 300, np.random.default_rng(3))
    return Vessel(sea, RAO, 0.2, 1.0, 0.1)


def test_calm_sea_reads_gravity_and_heading():
    calm = WaveComponents(np.array([1.0]), np.array([0.0]), np.array([0.0]), np.array([0.0]))
    imu = sample_deck_imu(Vessel(calm, RAO, 0.2, 1.5, 0.1), OFFSET, QUIET, 10.0, np.random.default_rng(0))
    np.testing.assert_allclose(imu.specific_force_mps2, np.tile([0, 0, GRAVITY_MPS2], (imu.t.size, 1)), atol=1e-12)
    np.testing.assert_allclose(imu.attitude_rad[:, 2], 0.2)
    np.testing.assert_allclose(np.diff(imu.gnss_position_m[:, 0]) / np.diff(imu.t), 1.5 * np.cos(0.2))


def test_clean_signals_are_the_truth():
    vessel = _vessel()
    imu = sample_deck_imu(vessel, OFFSET, QUIET, 60.0, np.random.default_rng(0))
    assert imu.values.shape == (3000, len(CHANNELS))
    np.testing.assert_allclose(imu.attitude_rad[:, :2], vessel.motions(imu.t)[:, 3:5])
    np.testing.assert_allclose(imu.gnss_position_m, vessel.point(imu.t, OFFSET).position)
    # for small angles the body rates are the Euler-angle rates
    for axis in (0, 1):
        euler_rate = np.gradient(imu.attitude_rad[:, axis], imu.t)
        assert np.corrcoef(imu.gyro_radps[:, axis], euler_rate)[0, 1] > 0.95


def test_noise_bias_dropouts_and_outliers():
    vessel = _vessel()
    spec = DeckImuSpec(dropout_prob=0.05, outlier_prob=0.01, gyro_bias_dps=0.5)
    clean = sample_deck_imu(vessel, OFFSET, QUIET, 600.0, np.random.default_rng(0))
    noisy = sample_deck_imu(vessel, OFFSET, spec, 600.0, np.random.default_rng(1))
    dropped = np.isnan(noisy.values).all(axis=1)
    assert dropped.mean() == pytest.approx(0.05, abs=0.01)
    err = (noisy.values - clean.values)[~dropped]
    robust_std = 1.4826 * np.median(np.abs(err - np.median(err, 0)), 0)
    assert robust_std[0] == pytest.approx(np.radians(0.05), rel=0.1)
    assert robust_std[11] == pytest.approx(0.03, rel=0.1)
    big = np.abs(err[:, 9]) > 5 * 0.02
    assert 0 < big.sum() < 0.01 * err.shape[0]  # outliers land on one channel of ~1 % of rows
    assert np.abs(np.median(err[:, 3:6], 0)).max() > 1e-4  # the gyro carries a bias


def test_same_seed_same_stream():
    vessel = _vessel()
    spec = DeckImuSpec(dropout_prob=0.1, outlier_prob=0.05)
    a = sample_deck_imu(vessel, OFFSET, spec, 30.0, np.random.default_rng(5))
    b = sample_deck_imu(vessel, OFFSET, spec, 30.0, np.random.default_rng(5))
    np.testing.assert_array_equal(a.values, b.values)
