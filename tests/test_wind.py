"""Tests for specfuse.world.wind: Dryden statistics, exact discretisation, gusts, frames, validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, signal

from specfuse.world.wind import (
    Gust,
    WindField,
    WindParams,
    _dryden_vw_model,
    _u_series,
    _vw_series,
    dryden_low_altitude,
    dryden_psd,
    dryden_scale_lengths,
)

# Short scale lengths (altitude at the 10 ft clamp) and a strong convection speed keep the
# correlation times small, so modest records give tight statistics: tau = L/V is
# 23.06/20 = 1.15 s for u and v and 3.048/20 = 0.152 s for w.
SIGMA = (1.2, 0.9, 0.6)
PARAMS = WindParams(mean_mps=20.0, direction_rad=0.7, altitude_m=3.048, sigma_mps=SIGMA)

# Variance of the mean-square estimate over a record of length T: 2 sigma^4/T * integral of rho^2
# over all lags, i.e. a relative standard deviation sqrt(k tau/T) with k = 2 for the exponential
# autocorrelation of u and k = 5/4 for rho = (1 - |s|/(2 tau)) exp(-|s|/tau) of v and w.
K_RHO2 = np.array([2.0, 1.25, 1.25])


def _variance_tolerance(field: WindField, record_s: float) -> np.ndarray:
    """Four standard deviations of the relative error of the sample variance, per axis."""
    tau = field.scale_length_m / field.airspeed_mps
    return 4.0 * np.sqrt(K_RHO2 * tau / record_s)


@pytest.mark.parametrize(("dt_s", "record_s"), [(0.005, 7200.0), (0.05, 72000.0)])
def test_variance_equals_sigma_squared_for_any_dt(dt_s: float, record_s: float) -> None:
    field = WindField(PARAMS, record_s, np.random.default_rng(11), dt_s=dt_s)
    turb = field.turbulence(np.arange(round(record_s / dt_s) + 1) * dt_s)
    ratio = np.mean(turb**2, axis=0) / np.square(SIGMA)
    # Tolerances (u, v, w) 7/6/2 % and 2.3/1.8/0.65 %; an Euler step at dt = 0.05 s would inflate the
    # variance by a dt/2: 4 % for u, 20 % for w.
    np.testing.assert_array_less(np.abs(ratio - 1.0), _variance_tolerance(field, record_s))


@pytest.mark.parametrize("tau_s", [0.152, 5.0, 305.0])
@pytest.mark.parametrize("dt_s", [0.005, 0.05])
def test_discretisation_preserves_stationary_unit_variance(tau_s: float, dt_s: float) -> None:
    Ad, Lq, Lp, C = _dryden_vw_model(tau_s, dt_s)
    P = Lp @ Lp.T
    assert C @ P @ C == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(Ad @ P @ Ad.T + Lq @ Lq.T, P, rtol=0, atol=1e-12 * np.abs(P).max())


@pytest.mark.parametrize("tau_s", [0.152, 305.0])
def test_vectorised_filter_equals_state_recursion(tau_s: float) -> None:
    dt_s, n = 0.01, 3000
    z = np.random.default_rng(3).standard_normal((2, n))
    Ad, Lq, Lp, C = _dryden_vw_model(tau_s, dt_s)
    x, ref = Lp @ z[:, 0], np.empty(n)
    for k in range(n):
        if k:
            x = Ad @ x + Lq @ z[:, k]
        ref[k] = C @ x
    np.testing.assert_allclose(_vw_series(1.0, tau_s, dt_s, z), ref, rtol=0, atol=1e-10 * np.std(ref))


def test_longitudinal_filter_equals_ar1_recursion() -> None:
    tau_s, dt_s, n = 1.15, 0.05, 3000
    z = np.random.default_rng(4).standard_normal(n)
    phi = math.exp(-dt_s / tau_s)
    ref = np.empty(n)
    ref[0] = 1.3 * z[0]
    for k in range(1, n):
        ref[k] = phi * ref[k - 1] + 1.3 * math.sqrt(1.0 - phi**2) * z[k]
    np.testing.assert_allclose(_u_series(1.3, tau_s, dt_s, z), ref, rtol=0, atol=1e-12)


def test_record_starts_from_the_stationary_distribution() -> None:
    # Across 200 seeds the t = 0 values have variance sigma^2 (4-sigma tolerance 4 sqrt(2/200) = 40 %);
    # a filter started at rest would give zero.
    fields = (WindField(PARAMS, 1.0, np.random.default_rng(seed)) for seed in range(200))
    starts = np.array([field.turbulence(0.0)[0] for field in fields])
    np.testing.assert_allclose(np.mean(starts**2, axis=0), np.square(SIGMA), rtol=0.40)


def test_welch_psd_matches_dryden() -> None:
    dt_s, record_s, nperseg = 0.01, 14400.0, 2**14
    field = WindField(PARAMS, record_s, np.random.default_rng(5), dt_s=dt_s)
    turb = field.turbulence(np.arange(round(record_s / dt_s) + 1) * dt_s)
    f_hz, psd_hz = signal.welch(turb.T, fs=1.0 / dt_s, nperseg=nperseg)
    omega, psd = 2.0 * np.pi * f_hz, psd_hz / (2.0 * np.pi)  # per Hz -> per rad/s
    # A record sampled every dt has the continuous PSD folded about Nyquist (aliasing).
    omega_s = 2.0 * np.pi / dt_s
    args = (field.sigma_mps, field.scale_length_m, field.airspeed_mps)
    model = sum(dryden_psd(np.abs(omega + k * omega_s), *args) for k in range(-50, 51))
    corner = field.airspeed_mps / field.scale_length_m
    segments = record_s / (nperseg * dt_s)  # non-overlapping count: a conservative number of averages
    for axis in range(3):
        # 10 log bins over 0.2 to 10 corner frequencies (at most half Nyquist).
        edges = np.geomspace(0.2 * corner[axis], min(10.0 * corner[axis], 0.25 * omega_s), 11)
        ratios, tolerances = [], []
        for lo, hi in zip(edges[:-1], edges[1:]):
            sel = (omega >= lo) & (omega < hi)
            ratios.append(psd[axis, sel].mean() / model[axis, sel].mean())
            tolerances.append(4.0 / np.sqrt(segments * sel.sum()))  # 4 sigma of a chi-square mean
        assert abs(np.median(ratios) - 1.0) < 0.05, (axis, ratios)
        np.testing.assert_array_less(np.abs(np.array(ratios) - 1.0), tolerances)


def test_dryden_psd_integrates_to_sigma_squared() -> None:
    sigma, length, airspeed = np.array([1.7, 1.1, 0.4]), np.array([150.0, 80.0, 30.0]), 7.0
    for axis in range(3):
        total, _ = integrate.quad(
            lambda w: dryden_psd(np.array([w]), sigma, length, airspeed)[axis, 0], 0.0, np.inf, limit=200
        )
        assert total == pytest.approx(sigma[axis] ** 2, rel=1e-6)


def test_dryden_low_altitude_hand_values() -> None:
    # h = 100 ft (30.48 m), W20 = 10 m/s: 0.177 + 0.000823 * 100 = 0.2593,
    # L_u = L_v = 100 / 0.2593**1.2 = 505.17 ft = 153.98 m, L_w = 30.48 m,
    # sigma_w = 1.0 m/s, sigma_u = sigma_v = 1.0 / 0.2593**0.4 = 1.7158 m/s.
    sigma, length = dryden_low_altitude(10.0, 30.48)
    np.testing.assert_allclose(sigma, [1.7158, 1.7158, 1.0], rtol=1e-4)
    np.testing.assert_allclose(length, [153.98, 153.98, 30.48], rtol=1e-4)
    np.testing.assert_array_equal(dryden_scale_lengths(30.48), length)
    # Altitude is clamped to [10 ft, 1000 ft].
    np.testing.assert_array_equal(dryden_scale_lengths(1.0), dryden_scale_lengths(3.048))
    np.testing.assert_array_equal(dryden_low_altitude(10.0, 900.0)[0], dryden_low_altitude(10.0, 304.8)[0])


def test_default_intensities_and_convection_speed() -> None:
    field = WindField(WindParams(0.3, 0.0, 30.48, None), 10.0, np.random.default_rng(0))
    sigma, length = dryden_low_altitude(0.3, 30.48)
    np.testing.assert_array_equal(field.sigma_mps, sigma)
    np.testing.assert_array_equal(field.scale_length_m, length)
    assert field.airspeed_mps == 1.0


def test_same_seed_identical_different_seed_differs() -> None:
    t = np.linspace(0.0, 60.0, 777)
    a = WindField(PARAMS, 60.0, np.random.default_rng(42))(t)
    b = WindField(PARAMS, 60.0, np.random.default_rng(42))(t)
    c = WindField(PARAMS, 60.0, np.random.default_rng(43))(t)
    np.testing.assert_array_equal(a, b)
    assert np.max(np.abs(a - c)) > 0.1


def test_gust_profile_and_direction() -> None:
    gust = Gust(start_s=2.0, duration_s=4.0, peak_mps=5.0, direction_rad=2.0)
    calm = WindParams(0.0, 0.0, 10.0, (0.0, 0.0, 0.0), gusts=(gust,))
    field = WindField(calm, 10.0, np.random.default_rng(0))
    t = np.linspace(0.0, 10.0, 10001)
    wind = field(t)
    heading = np.array([math.cos(2.0), math.sin(2.0), 0.0])
    assert t[np.argmax(wind @ heading)] == pytest.approx(4.0)
    np.testing.assert_allclose(field(4.0)[0], 5.0 * heading, atol=1e-12)
    np.testing.assert_allclose(field(3.0)[0], 2.5 * heading, atol=1e-12)  # a quarter in: half the peak
    outside = (t < 2.0) | (t > 6.0)
    assert np.all(wind[outside] == 0.0)
    np.testing.assert_allclose(np.cross(wind, heading), 0.0, atol=1e-12)


def test_mean_direction_and_turbulence_axes() -> None:
    direction = 2.5
    params = WindParams(8.0, direction, 3.048, (1.0, 0.0, 0.0))
    field = WindField(params, 3600.0, np.random.default_rng(9))
    wind = field(np.linspace(0.0, 3600.0, 20001))
    mean = wind.mean(axis=0)
    assert math.atan2(mean[1], mean[0]) == pytest.approx(direction, abs=0.01)
    assert np.hypot(mean[0], mean[1]) == pytest.approx(8.0, abs=0.2)
    # u-only turbulence lies along the mean wind; v-only lies 90 deg counter-clockwise of it.
    along = np.array([math.cos(direction), math.sin(direction), 0.0])
    np.testing.assert_allclose(np.cross(wind - params.mean_mps * along, along), 0.0, atol=1e-12)
    lateral = WindField(WindParams(8.0, direction, 3.048, (0.0, 1.0, 0.0)), 60.0, np.random.default_rng(9))
    fluct = lateral(np.linspace(0.0, 60.0, 601)) - 8.0 * along
    left = np.array([-math.sin(direction), math.cos(direction), 0.0])
    np.testing.assert_allclose(np.cross(fluct, left), 0.0, atol=1e-12)
    assert np.std(fluct @ left) > 0.1


def test_call_shapes_and_time_range() -> None:
    field = WindField(PARAMS, 5.0, np.random.default_rng(1))
    assert field(1.0).shape == (1, 3)
    assert field(1.0, np.zeros((4, 3))).shape == (4, 3)
    assert field(np.array([0.5, 1.0]), np.zeros(3)).shape == (2, 3)
    with pytest.raises(ValueError, match="outside"):
        field(5.5)
    with pytest.raises(ValueError, match="outside"):
        field(np.array([1.0, -0.1]))


@pytest.mark.parametrize(
    ("kwargs", "field_name"),
    [
        ({"mean_mps": -1.0}, "mean_mps"),
        ({"altitude_m": 0.0}, "altitude_m"),
        ({"sigma_mps": (1.0, -0.1, 0.5)}, r"sigma_mps\.1"),
        ({"gusts": ({"start_s": 1.0, "duration_s": 0.0, "peak_mps": 2.0, "direction_rad": 0.0},)}, r"gusts\.0\.duration_s"),
        ({"gusts": (Gust(1.0, 2.0, 2.0, 0.0), {"start_s": 1.0, "duration_s": 2.0, "peak_mps": -2.0, "direction_rad": 0.0})},
         r"gusts\.1\.peak_mps"),
    ],
)
def test_bad_parameters_raise_naming_the_field(kwargs: dict, field_name: str) -> None:
    base = {"mean_mps": 5.0, "direction_rad": 0.0, "altitude_m": 10.0, "sigma_mps": None}
    with pytest.raises(ValueError, match=field_name):
        WindParams(**{**base, **kwargs})
