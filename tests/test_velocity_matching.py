"""The velocity matcher: the SVR's weight follows its measured skill against the forecast's."""

import numpy as np
import pytest

from specfuse.control.svr import SvrConfig
from specfuse.control.velocity_matching import MatcherConfig, VelocityMatcher
from specfuse.core.errors import InputError

DT = 0.02


def pad_velocity(t: np.ndarray) -> np.ndarray:
    """A two-component swell's horizontal pad velocity (m/s), (n, 3)."""
    vx = 0.4 * np.sin(2 * np.pi * t / 7.0) + 0.15 * np.sin(2 * np.pi * t / 4.3 + 1.0)
    vy = 0.25 * np.cos(2 * np.pi * t / 7.0 + 0.5)
    return np.column_stack([vx, vy, np.zeros_like(t)])


def fly(forecast_ahead, seconds: float = 40.0) -> VelocityMatcher:
    """Feed a matcher ``seconds`` of cycles; ``forecast_ahead(t)`` is the forecast 0.5 s after ``t``."""
    config = MatcherConfig(svr=SvrConfig(swap_delay_s=0.2, retrain_period_s=4.0), skill_memory_s=10.0)
    matcher = VelocityMatcher(config, DT)
    for t in np.arange(0.0, seconds, DT):
        matcher.observe(float(t), pad_velocity(np.array([t]))[0], forecast_ahead(t))
    return matcher


@pytest.fixture(scope="module")
def against_persistence():
    """The forecast holds today's velocity: the SVR, which learns the swell, must take over."""
    m = fly(lambda t: pad_velocity(np.array([t]))[0])
    yield m
    m.close()


def test_the_svr_takes_the_weight_from_a_forecast_that_only_holds_the_value(against_persistence):
    m = against_persistence
    forecast_rmse, svr_rmse = m.rmse_mps
    assert svr_rmse < 0.5 * forecast_rmse
    assert m.weight > 0.7


def test_an_exact_forecast_keeps_all_the_weight():
    m = fly(lambda t: pad_velocity(np.array([t + 0.5]))[0])
    try:
        assert m.rmse_mps[0] < 1e-12 and m.rmse_mps[1] > 0.0
        assert m.weight == 0.0
        tau = np.arange(0.0, 1.0, 0.1)
        assert not m.correction(tau, pad_velocity(tau), np.tile([0.0, 0.0, 1.0], (tau.size, 1))).any()
    finally:
        m.close()


def test_the_correction_is_tangential_and_moves_toward_the_svr(against_persistence):
    m = against_persistence
    tau = np.arange(0.0, 1.0, 0.1)
    held = np.tile(pad_velocity(np.array([40.0 - DT]))[0], (tau.size, 1))
    normal = np.tile([np.sin(0.2), 0.0, np.cos(0.2)], (tau.size, 1))
    dv = m.correction(tau, held, normal)
    np.testing.assert_allclose(dv @ normal[0], 0.0, atol=1e-12)
    svr = m.svr.predict(tau)
    # Moving the held forecast toward the SVR's: closer to the SVR's horizontal velocity at 0.5 s on.
    late = tau >= 0.5
    assert np.all(np.linalg.norm((held + dv - svr)[late, :2], axis=1) < np.linalg.norm((held - svr)[late, :2], axis=1))


def test_no_weight_before_enough_comparisons():
    m = fly(lambda t: pad_velocity(np.array([t]))[0], seconds=12.0)  # first fit at 10 s, 2 s scored
    try:
        assert m.weight == 0.0
    finally:
        m.close()


def test_bad_settings_are_named():
    with pytest.raises(ValueError, match="skill_horizon_s"):
        MatcherConfig(skill_horizon_s=0.0)
