"""The UAV's onboard sensors: noise and bias statistics, GNSS timing, tag visibility, dropouts, seeds."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from specfuse.core.errors import InputError
from specfuse.vehicle.quadrotor import BODY_RATE, QUATERNION, VELOCITY, X40, QuadrotorDynamics, rigid_body_state
from specfuse.core.messages import SensorFrame
from specfuse.vehicle.sensors import UavSensors, UavSensorSpec

DT = 0.02
PLANT = QuadrotorDynamics(X40)
PAD = np.zeros(3)
UP = np.array([0.0, 0.0, 1.0])
CLEAN_TAG = UavSensorSpec(tag_noise_base_m=0.0, tag_noise_slope_1pm=0.0, tag_dropout_probability=0.0)


def _hover(position, yaw_rad=0.0) -> np.ndarray:
    return PLANT.hover_state(np.asarray(position, dtype=float), yaw_rad)


def _run(sensors: UavSensors, states, pad=PAD, normal=UP, t0=0.0) -> list[tuple[float, SensorFrame]]:
    """Sample ``states`` (one per cycle, or one state held) from ``t0`` on; returns (t, frame) per cycle."""
    out = []
    for k, x in enumerate(states):
        t = t0 + k * DT
        out.append((t, sensors.sample(t, rigid_body_state(x), PLANT.specific_force_body(x, np.zeros(3)), pad, normal)))
    return out


def _tags(spec: UavSensorSpec, state: np.ndarray, cycles: int = 10, pad=PAD, normal=UP, seed=0):
    frames = _run(UavSensors(spec, np.random.default_rng(seed), DT), [state] * cycles, pad, normal)
    return [tag for _, frame in frames for tag in frame.tags]


def _quat_conj_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """``conj(p) * q`` (Hamilton) for unit quaternions ``(w, x, y, z)``."""
    pw, pv = p[0], -p[1:]
    qw, qv = q[0], q[1:]
    return np.concatenate(([pw * qw - pv @ qv], pw * qv + qw * pv + np.cross(pv, qv)))


def test_imu_noise_bias_and_attitude_statistics():
    spec = UavSensorSpec()
    sensors = UavSensors(spec, np.random.default_rng(4), DT)
    x = _hover([0.0, 0.0, 5.0], yaw_rad=0.7)
    x[BODY_RATE] = [0.1, -0.2, 0.3]
    force = PLANT.specific_force_body(x, np.zeros(3))
    n = 5000
    imu = [sensors.sample(k * DT, rigid_body_state(x), force, PAD, UP).imu for k in range(n)]
    accel_err = np.array([s.accel_body_mps2 for s in imu]) - force
    gyro_err = np.array([s.gyro_body_radps for s in imu]) - x[BODY_RATE]
    # the bias is constant over the trial, the noise white with the spec's deviation
    np.testing.assert_allclose(accel_err.mean(0), sensors.accel_bias_mps2, atol=5 * 0.05 / math.sqrt(n))
    np.testing.assert_allclose(gyro_err.mean(0), sensors.gyro_bias_radps, atol=5 * 0.005 / math.sqrt(n))
    np.testing.assert_allclose(accel_err.std(0), 0.05, rtol=0.05)
    np.testing.assert_allclose(gyro_err.std(0), 0.005, rtol=0.05)
    lag1 = np.corrcoef(accel_err[:-1, 0], accel_err[1:, 0])[0, 1]
    assert abs(lag1) < 0.05
    # AHRS: truth followed by a small body-frame rotation of 0.003 rad per axis
    delta = np.array([_quat_conj_mul(x[QUATERNION], s.attitude_quat) for s in imu])
    assert np.all(delta[:, 0] > 0.999)
    np.testing.assert_allclose(np.linalg.norm([s.attitude_quat for s in imu], axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose((2.0 * delta[:, 1:]).std(0), 0.003, rtol=0.05)
    np.testing.assert_allclose((2.0 * delta[:, 1:]).mean(0), 0.0, atol=5 * 0.003 / math.sqrt(n))


def test_biases_are_drawn_once_per_trial_from_the_spec():
    spec = UavSensorSpec(imu_accel_bias_mps2=0.1, imu_gyro_bias_radps=0.01)
    trials = [UavSensors(spec, np.random.default_rng(seed), DT) for seed in range(1500)]
    accel = np.array([s.accel_bias_mps2 for s in trials])
    gyro = np.array([s.gyro_bias_radps for s in trials])
    assert accel.std() == pytest.approx(0.1, rel=0.05)
    assert gyro.std() == pytest.approx(0.01, rel=0.05)
    assert abs(accel.mean()) < 5 * 0.1 / math.sqrt(accel.size)
    assert abs(np.corrcoef(accel[:, 0], accel[:, 1])[0, 1]) < 0.1  # independent per axis


def test_gnss_rate_latency_and_noise():
    sensors = UavSensors(UavSensorSpec(), np.random.default_rng(2), DT)
    velocity = np.array([2.0, -1.0, 0.5])
    start = np.array([10.0, 20.0, 5.0])

    def state(t):
        x = _hover(start + velocity * t)
        x[VELOCITY] = velocity
        return x

    n = 10000  # 200 s
    released, fixes = [], []
    for k in range(n):
        t = k * DT
        x = state(t)
        frame = sensors.sample(t, rigid_body_state(x), PLANT.specific_force_body(x, np.zeros(3)), PAD, UP)
        for fix in frame.gnss:
            released.append(t)
            fixes.append(fix)
    captured = np.array([f.t_measured_s for f in fixes])
    # 10 Hz, each delivered exactly 0.1 s (five cycles) after capture, in order
    np.testing.assert_allclose(np.diff(captured), 0.1, atol=1e-9)
    np.testing.assert_allclose(np.array(released) - captured, 0.1, atol=1e-9)
    assert captured[0] == 0.0 and len(fixes) == 1999  # the last capture (199.9 s) is still in the queue
    # the fix is the truth at capture time (not at delivery) plus noise of the spec
    pos_err = np.array([f.position_m for f in fixes]) - (start + np.outer(captured, velocity))
    vel_err = np.array([f.velocity_mps for f in fixes]) - velocity
    np.testing.assert_allclose(pos_err.mean(0), 0.0, atol=5 * 0.03 / math.sqrt(len(fixes)))
    np.testing.assert_allclose(pos_err.std(0), [0.02, 0.02, 0.03], rtol=0.1)
    np.testing.assert_allclose(vel_err.std(0), 0.05, rtol=0.1)


def test_latency_off_the_control_clock_is_delivered_at_the_next_cycle():
    spec = dataclasses.replace(CLEAN_TAG, gnss_latency_s=0.05, gnss_rate_hz=7.0)
    frames = _run(UavSensors(spec, np.random.default_rng(0), DT), [_hover([0.0, 0.0, 3.0])] * 500)
    gnss = [(t, f.t_measured_s) for t, frame in frames for f in frame.gnss]
    tags = [(t, s.t_measured_s) for t, frame in frames for s in frame.tags]
    for pairs, latency, rate in ((gnss, 0.05, 7.0), (tags, 0.03, 30.0)):
        delay = np.array([t - c for t, c in pairs])
        assert np.all(delay >= latency - 1e-9) and np.all(delay < latency + DT - 1e-9)
        # capture instants lie on the control clock, on average at the sensor's rate
        captured = np.array([c for _, c in pairs])
        np.testing.assert_allclose(captured / DT, np.round(captured / DT), atol=1e-6)
        assert len(pairs) / frames[-1][0] == pytest.approx(rate, rel=0.03)


def test_tag_measures_the_pad_in_body_axes_from_the_camera():
    spec = dataclasses.replace(CLEAN_TAG, camera_offset_body_m=(0.1, 0.0, -0.05))
    x = _hover([1.0, 2.0, 4.0], yaw_rad=math.pi / 2)  # nose north: body x = world +y, body y = world -x
    tags = _tags(spec, x, pad=np.array([1.5, 2.5, 0.5]))
    assert tags
    # pad - CG = (0.5, 0.5, -3.5) world = (0.5, -0.5, -3.5) body; minus the camera offset
    np.testing.assert_allclose(tags[0].tag_in_camera_m, [0.4, -0.5, -3.45], atol=1e-12)
    assert tags[0].range_m == pytest.approx(math.sqrt(0.4**2 + 0.5**2 + 3.45**2), abs=1e-12)


@pytest.mark.parametrize(
    ("position", "pad", "seen"),
    [
        ([0.0, 0.0, 3.0], [0.0, 0.0, 0.0], True),  # straight below
        ([2.0, 0.0, 3.0], [0.0, 0.0, 0.0], True),  # 0.60 rad off the axis, inside the 0.70 rad cone
        ([4.0, 0.0, 3.0], [0.0, 0.0, 0.0], False),  # 0.94 rad off the axis
        ([0.0, 0.0, 11.5], [0.0, 0.0, 0.0], True),  # 11.45 m
        ([0.0, 0.0, 12.5], [0.0, 0.0, 0.0], False),  # 12.45 m, beyond the 12 m range
        ([0.0, 0.0, 0.15], [0.0, 0.0, 0.0], True),  # camera 0.10 m above the tag
        ([0.0, 0.0, 0.10], [0.0, 0.0, 0.0], False),  # 0.05 m, closer than the 0.08 m minimum
    ],
)
def test_tag_view_cone_and_range(position, pad, seen):
    assert bool(_tags(CLEAN_TAG, _hover(position), pad=np.array(pad))) is seen


def test_tag_pointing_away_is_not_seen():
    x = _hover([0.0, 0.0, 3.0])
    x[QUATERNION] = [math.cos(0.4), math.sin(0.4), 0.0, 0.0]  # rolled 0.8 rad: the cone misses the pad
    assert not _tags(CLEAN_TAG, x)
    x[QUATERNION] = [math.cos(0.2), math.sin(0.2), 0.0, 0.0]  # rolled 0.4 rad: still in view
    assert _tags(CLEAN_TAG, x)


def test_tag_is_not_seen_from_below_the_deck():
    flipped = _hover([0.0, 0.0, -2.0])
    flipped[QUATERNION] = [0.0, 1.0, 0.0, 0.0]  # upside down: the camera looks up at the pad
    assert not _tags(CLEAN_TAG, flipped, normal=UP)
    assert _tags(CLEAN_TAG, flipped, normal=-UP)  # the same geometry with the tag facing down is seen
    # a tilted deck: a camera 1 m beside the pad and 0.3 m up, pitched to look straight at it
    pitch = math.atan2(1.0, 0.3)
    camera = np.array([1.0, 0.0, 0.3])
    beside = _hover(camera + 0.05 * np.array([math.sin(pitch), 0.0, math.cos(pitch)]))
    beside[QUATERNION] = [math.cos(0.5 * pitch), 0.0, math.sin(0.5 * pitch), 0.0]
    leaning_away = np.array([-math.sin(0.5), 0.0, math.cos(0.5)])  # the deck plane rises above the camera
    leaning_toward = np.array([math.sin(0.5), 0.0, math.cos(0.5)])
    assert not _tags(CLEAN_TAG, beside, normal=leaning_away)
    tags = _tags(CLEAN_TAG, beside, normal=leaning_toward)
    assert tags
    np.testing.assert_allclose(tags[0].tag_in_camera_m, [0.0, 0.0, -math.hypot(1.0, 0.3)], atol=1e-12)


def test_tag_outage_window_and_rate():
    spec = dataclasses.replace(CLEAN_TAG, tag_outages_s=((1.0, 2.0), (2.5, 2.6)))
    tags = _tags(spec, _hover([0.0, 0.0, 3.0]), cycles=200)
    captured = np.array([s.t_measured_s for s in tags])
    assert not np.any((captured >= 1.0 - 1e-9) & (captured < 2.0 - 1e-9))
    assert not np.any((captured >= 2.5 - 1e-9) & (captured < 2.6 - 1e-9))
    assert np.any(captured < 1.0) and np.any((captured >= 2.0) & (captured < 2.5)) and np.any(captured > 2.6)


def test_dropout_fraction_matches_the_probability():
    spec = dataclasses.replace(CLEAN_TAG, tag_dropout_probability=0.3)
    seen = len(_tags(spec, _hover([0.0, 0.0, 3.0]), cycles=3000, seed=8))
    kept = len(_tags(CLEAN_TAG, _hover([0.0, 0.0, 3.0]), cycles=3000, seed=8))
    assert kept == pytest.approx(1800, abs=2)  # 30 Hz for 60 s
    assert seen / kept == pytest.approx(0.7, abs=0.04)


def test_tag_noise_grows_with_range():
    spec = UavSensorSpec(tag_dropout_probability=0.0)
    stds = []
    for height in (1.0, 6.0):
        tags = _tags(spec, _hover([0.0, 0.0, height]), cycles=2500, seed=3)
        err = np.array([s.tag_in_camera_m for s in tags]) - [0.0, 0.0, -(height - 0.05)]
        distance = height - 0.05
        np.testing.assert_allclose(err.std(0), 0.002 + 0.002 * distance**2, rtol=0.1)
        stds.append(err.std())
    assert stds[1] > 10.0 * stds[0]


def _moving_states(n: int) -> list[np.ndarray]:
    states = []
    for k in range(n):
        t = k * DT
        x = _hover([math.sin(t), 0.5 * t, 3.0 + 0.3 * math.cos(t)], yaw_rad=0.1 * t)
        x[VELOCITY] = [math.cos(t), 0.5, -0.3 * math.sin(t)]
        x[BODY_RATE] = [0.0, 0.0, 0.1]
        states.append(x)
    return states


def _flatten(frames) -> list[np.ndarray]:
    out = []
    for _, f in frames:
        out += [f.imu.accel_body_mps2, f.imu.gyro_body_radps, f.imu.attitude_quat]
        out += [np.r_[g.t_measured_s, g.position_m, g.velocity_mps] for g in f.gnss]
        out += [np.r_[s.t_measured_s, s.tag_in_camera_m, s.range_m] for s in f.tags]
    return out


def test_same_seed_same_frames_other_seed_other_frames():
    states = _moving_states(300)
    a = _flatten(_run(UavSensors(UavSensorSpec(), np.random.default_rng(11), DT), states))
    b = _flatten(_run(UavSensors(UavSensorSpec(), np.random.default_rng(11), DT), states))
    c = _flatten(_run(UavSensors(UavSensorSpec(), np.random.default_rng(12), DT), states))
    assert len(a) == len(b) and all(np.array_equal(u, v) for u, v in zip(a, b))
    assert not np.array_equal(a[0], c[0])
    assert any(u.shape == v.shape and not np.array_equal(u, v) for u, v in zip(a[3:], c[3:]))


def test_frame_contents_and_positions():
    frames = _run(UavSensors(UavSensorSpec(), np.random.default_rng(0), DT), _moving_states(50))
    t, frame = frames[10]
    assert frame.imu.t_s == t
    assert frame.imu.accel_body_mps2.shape == (3,) and frame.imu.attitude_quat.shape == (4,)
    assert all(g.position_m.shape == (3,) and g.velocity_mps.shape == (3,) for _, f in frames for g in f.gnss)
    assert sum(len(f.gnss) for _, f in frames) == 9  # captures at 0.0 ... 0.8 s, delivered by 0.98 s
    assert np.all(np.abs(frames[0][1].imu.accel_body_mps2 - [0.0, 0.0, 9.80665]) < 0.5)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("imu_accel_noise_mps2", -0.1),
        ("imu_gyro_bias_radps", float("nan")),
        ("gnss_rate_hz", 0.0),
        ("gnss_latency_s", -0.01),
        ("tag_rate_hz", float("inf")),
        ("tag_fov_half_angle_rad", 0.0),
        ("tag_max_range_m", 0.05),
        ("tag_noise_slope_1pm", -1.0),
        ("tag_dropout_probability", 1.0),
        ("tag_outages_s", ((2.0, 1.0),)),
        ("tag_outages_s", (1.0, 2.0)),
        ("camera_offset_body_m", (0.0, 0.0)),
    ],
)
def test_bad_spec_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        UavSensorSpec(**{field: value})


def test_bad_control_period():
    with pytest.raises(ValueError, match="dt_control_s"):
        UavSensors(UavSensorSpec(), np.random.default_rng(0), 0.0)
