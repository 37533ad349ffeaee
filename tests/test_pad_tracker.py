"""The tag/forecast fusion on its own: it learns the forecast's error from fixes, honours their delay, gates outliers."""

import math

import numpy as np
import pytest

from specfuse.core.messages import TagSample
from specfuse.estimate.estimator import UavEstimate
from specfuse.estimate.pad_tracker import PadTracker, TrackerConfig

CAMERA = np.array([0.0, 0.0, -0.05])
LEVEL = np.array([1.0, 0.0, 0.0, 0.0])
UAV = np.array([2.0, -1.0, 3.0])


def _uav(t: float, position=UAV) -> UavEstimate:
    z = np.zeros(3)
    return UavEstimate(t, np.asarray(position, float), z, LEVEL, z, z, np.full(3, 0.02))


def _fix(t: float, pad: np.ndarray, rng: np.random.Generator, noise_m: float = 0.002, uav=UAV) -> TagSample:
    """The tag's measurement from a level UAV at ``uav`` of a pad truly at ``pad``."""
    rel = np.asarray(pad, float) - np.asarray(uav, float) - CAMERA + rng.normal(0.0, noise_m, 3)
    return TagSample(t, rel, float(np.linalg.norm(rel)))


def test_no_fix_no_correction():
    tracker = PadTracker(CAMERA)
    pos, vel = tracker.correction(1.0, np.array([0.0, 0.5]))
    assert not pos.any() and not vel.any()
    assert tracker.age_s(1.0) == math.inf


def test_a_constant_forecast_error_is_learnt():
    rng = np.random.default_rng(1)
    tracker = PadTracker(CAMERA)
    predicted, offset = np.array([1.0, 0.5, 0.4]), np.array([0.06, -0.04, 0.02])
    for k in range(60):
        t = k / 30.0
        tracker.record(t, predicted)
        assert tracker.update(_fix(t, predicted + offset, rng), _uav(t))
    pos, vel = tracker.correction(2.0, np.array([0.0]))
    np.testing.assert_allclose(pos[0], offset, atol=3e-3)
    np.testing.assert_allclose(vel[0], 0.0, atol=0.05)
    assert tracker.fixes == 60 and tracker.rejected == 0


def test_a_drifting_error_is_learnt_with_its_rate_and_the_rate_fades():
    rng = np.random.default_rng(2)
    tracker = PadTracker(CAMERA, TrackerConfig(drift_time_s=0.5))
    rate = np.array([0.1, 0.0, -0.05])
    for k in range(90):
        t = k / 30.0
        predicted = np.array([1.0, 0.5, 0.4])
        tracker.record(t, predicted)
        tracker.update(_fix(t, predicted + rate * t, rng, noise_m=0.001), _uav(t))
    t_last = 89 / 30.0
    _, vel_now = tracker.correction(t_last, np.array([0.0]))
    np.testing.assert_allclose(vel_now[0], rate, atol=0.02)
    _, vel_later = tracker.correction(t_last + 1.0, np.array([0.0]))  # two drift times without a fix
    np.testing.assert_allclose(vel_later[0], vel_now[0] * math.exp(-1.0 / 0.5), atol=1e-12)


def test_a_delayed_fix_is_compared_with_the_forecast_of_its_capture_time():
    rng = np.random.default_rng(3)
    tracker = PadTracker(CAMERA)
    pad_at = lambda t: np.array([0.5 * t, 0.0, 0.4])  # noqa: E731 - the forecast moves 0.5 m/s and is right
    for k in range(10):
        tracker.record(k * 0.02, pad_at(k * 0.02))
    captured = 0.06  # exposed three cycles ago, delivered now (t = 0.18)
    assert tracker.update(_fix(captured, pad_at(captured), rng, noise_m=0.0), _uav(captured))
    pos, _ = tracker.correction(0.18, np.array([0.0]))
    np.testing.assert_allclose(pos[0], 0.0, atol=1e-9)  # against the forecast now, it would read 6 cm


def test_an_outlier_is_rejected_and_a_lasting_change_restarts_the_filter():
    rng = np.random.default_rng(4)
    config = TrackerConfig(max_rejects=5)
    tracker = PadTracker(CAMERA, config)
    predicted = np.array([1.0, 0.5, 0.4])
    for k in range(30):
        tracker.record(k / 30.0, predicted)
        tracker.update(_fix(k / 30.0, predicted, rng), _uav(k / 30.0))
    t = 1.0
    tracker.record(t, predicted)
    assert not tracker.update(_fix(t, predicted + [2.0, 0.0, 0.0], rng), _uav(t))  # 2 m off: a false detection
    assert tracker.rejected == 1
    np.testing.assert_allclose(tracker.correction(t, np.array([0.0]))[0][0], 0.0, atol=5e-3)
    for k in range(1, 7):  # the same 2 m, again and again: the filter, not the camera, is wrong
        tk = t + k / 30.0
        tracker.record(tk, predicted)
        tracker.update(_fix(tk, predicted + [2.0, 0.0, 0.0], rng), _uav(tk))
    assert tracker.rejected == 5
    np.testing.assert_allclose(tracker.correction(tk, np.array([0.0]))[0][0], [2.0, 0.0, 0.0], atol=5e-3)


@pytest.mark.parametrize("field", ["rate_noise", "gate_m", "max_rejects"])
def test_bad_tuning_names_the_field(field):
    with pytest.raises(ValueError, match=field):
        TrackerConfig(**{field: 0})


def test_the_offset_keeps_the_frames_offset_and_leaves_out_the_wave_error():
    """A forecast off by a fixed offset plus a wave-period error: the correction follows both, the offset only the first."""
    rng = np.random.default_rng(4)
    tracker = PadTracker(CAMERA)
    predicted, offset = np.array([1.0, 0.5, 0.4]), np.array([0.05, -0.03, 0.04])
    assert not tracker.offset().any()
    for k in range(60 * 30):
        t = k / 30.0
        wave = np.array([0.0, 0.0, 0.4 * math.sin(2.0 * math.pi * t / 6.5)])  # a persistence-like heave error
        tracker.record(t, predicted)
        tracker.update(_fix(t, predicted + offset + wave, rng), _uav(t))
    pos, _ = tracker.correction(t, np.array([0.0]))
    assert abs(pos[0][2] - (offset[2] + wave[2])) < 0.03  # the correction follows the wave
    np.testing.assert_allclose(tracker.offset(), offset, atol=0.02)  # the 0.4 m wave averages out of the offset


def _correction_error_at_height(config: TrackerConfig, height_m: float = 3.4, seconds: float = 12.0) -> float:
    """RMS error per axis (m) of the correction 0.3 s ahead, over the last half of a hold at ``height_m`` above
    a pad the forecast misses by a constant offset, fixed at 25 Hz with the camera's noise at that range."""
    rng = np.random.default_rng(7)
    tracker = PadTracker(CAMERA, config)
    predicted, offset = np.array([1.0, 0.5, 0.4]), np.array([0.03, -0.02, 0.01])
    uav = predicted + [0.0, 0.0, height_m]
    noise = 0.002 + 0.002 * height_m**2  # the simulated camera's noise per axis (vehicle.sensors)
    errors = []
    for k in range(int(seconds * 25)):
        t = k / 25.0
        tracker.record(t, predicted)
        tracker.update(_fix(t, predicted + offset, rng, noise_m=noise, uav=uav), _uav(t, uav))
        if t >= seconds / 2:
            errors.append(tracker.correction(t, np.array([0.3]))[0][0] - offset)
    return float(np.sqrt(np.mean(np.square(errors))))


def test_the_correction_averages_the_camera_noise_at_the_hold_height():
    noise = 0.002 + 0.002 * 3.4**2
    assert _correction_error_at_height(TrackerConfig()) < 0.6 * noise
    assert _correction_error_at_height(TrackerConfig(rate_noise=0.6)) > noise  # a fast rate does worse than one fix


def test_the_camera_is_one_part_of_a_fix_noise():
    with pytest.raises(ValueError, match="camera_noise_m"):
        TrackerConfig(camera_noise_m=0.02, fix_noise_m=0.01)
