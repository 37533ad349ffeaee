"""The UAV state estimator, driven by the real plant and sensors: accuracy, delay replay, disturbance, covariance."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from specfuse.core.geometry import quat_to_matrix
from specfuse.estimate.estimator import EstimatorConfig, UavEstimator
from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.errors import InputError
from specfuse.vehicle.quadrotor import (
    BODY_RATE,
    MOTOR_THRUST,
    POSITION,
    QUATERNION,
    VELOCITY,
    X40,
    QuadrotorDynamics,
    rigid_body_state,
)
from specfuse.core.messages import GnssSample, ImuSample
from specfuse.vehicle.sensors import UavSensors, UavSensorSpec

DT = 0.02
PLANT = QuadrotorDynamics(X40)
WIND = np.array([3.0, -2.0, 0.0])
SETTLE = 100  # cycles (2 s) left out of the error statistics


def _reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 1.5 m circle at 0.8 rad/s (1.2 m/s, ~1 m/s^2) with a 0.3 m vertical sinusoid at 1.3 rad/s."""
    w, r, h, wz = 0.8, 1.5, 0.3, 1.3
    c, s = math.cos(w * t), math.sin(w * t)
    p = np.array([r * c, r * s, 3.0 + h * math.sin(wz * t)])
    v = np.array([-r * w * s, r * w * c, h * wz * math.cos(wz * t)])
    a = np.array([-r * w * w * c, -r * w * w * s, -h * wz * wz * math.sin(wz * t)])
    return p, v, a


def _truth_controller(t: float, x: np.ndarray) -> np.ndarray:
    """Test harness only: a geometric tracking controller on the true state, heading held at 0."""
    p, v, a = _reference(t)
    acc = a + 4.0 * (p - x[POSITION]) + 3.0 * (v - x[VELOCITY]) + [0.0, 0.0, GRAVITY_MPS2]
    rot = quat_to_matrix(x[QUATERNION])
    thrust = X40.vehicle.mass_kg * acc @ rot[:, 2]
    b3 = acc / np.linalg.norm(acc)
    b2 = np.cross(b3, [1.0, 0.0, 0.0])
    b2 /= np.linalg.norm(b2)
    desired = np.column_stack([np.cross(b2, b3), b2, b3])
    e = 0.5 * (desired.T @ rot - rot.T @ desired)
    e_rot = np.array([e[2, 1], e[0, 2], e[1, 0]])
    moments = np.array(X40.vehicle.inertia_kgm2) * (-150.0 * e_rot - 25.0 * x[BODY_RATE])
    return PLANT.motor_thrusts(thrust, moments)


@dataclasses.dataclass
class Flight:
    """A recorded closed-loop flight: per cycle the time, true state, true specific force, frame, thrust command."""

    t: np.ndarray
    states: np.ndarray
    forces: np.ndarray
    frames: list
    thrust_cmd: np.ndarray
    sensors: UavSensors


def _fly(cycles: int, wind=WIND, spec: UavSensorSpec | None = None, seed: int = 1) -> Flight:
    wind = np.asarray(wind, dtype=float)
    sensors = UavSensors(spec or UavSensorSpec(), np.random.default_rng(seed), DT)
    x = PLANT.hover_state(_reference(0.0)[0])
    x[VELOCITY] = _reference(0.0)[1]
    cmd = np.full(4, PLANT.hover_thrust_n)  # what the motors were last told
    ts, states, forces, frames, thrusts = [], [], [], [], []
    for k in range(cycles):
        t = k * DT
        force = PLANT.specific_force_body(x, wind)
        frames.append(sensors.sample(t, rigid_body_state(x), force, np.zeros(3), np.array([0.0, 0.0, 1.0])))
        ts.append(t)
        states.append(x)
        forces.append(force)
        thrusts.append(float(cmd.sum()))
        cmd = _truth_controller(t, x)
        x = PLANT.step(x, cmd, DT, lambda tt, pos: wind[None, :], t)
    return Flight(np.array(ts), np.array(states), np.array(forces), frames, np.array(thrusts), sensors)


def _estimate(flight: Flight, config=EstimatorConfig(), gnss=lambda t, fix: fix, each=None) -> dict[str, np.ndarray]:
    """Run the estimator over a flight; ``gnss(t, fix)`` may alter each fix; ``each(est, k)`` is called per cycle."""
    est = UavEstimator(config, DT, X40.vehicle)
    x0 = flight.states[0]
    est.initialise(flight.t[0], x0[POSITION], x0[VELOCITY], flight.frames[0].imu.attitude_quat)
    keys = ("position_m", "velocity_mps", "body_rate_radps", "external_accel_mps2", "position_std_m")
    out: dict[str, list] = {key: [] for key in keys}
    for k, frame in enumerate(flight.frames):
        est.predict(frame.imu, flight.thrust_cmd[k])
        for fix in frame.gnss:
            est.update_gnss(gnss(flight.t[k], fix))
        e = est.estimate
        assert e.t_s == flight.t[k]
        for key in keys:
            out[key].append(getattr(e, key))
        if each is not None:
            each(est, k)
    result = {key: np.array(value) for key, value in out.items()}
    result["estimator"] = est
    return result


def _rms(err: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(err[SETTLE:] ** 2, axis=0))


@pytest.fixture(scope="module")
def flight() -> Flight:
    return _fly(2000)


@pytest.fixture(scope="module")
def run(flight):
    return _estimate(flight)


def test_flight_is_a_real_workout(flight):
    speed = np.linalg.norm(flight.states[:, VELOCITY], axis=1)
    assert speed[SETTLE:].min() > 0.9  # always moving, ~1 m/s^2 of centripetal acceleration
    tilt = np.degrees(np.arccos(np.clip([quat_to_matrix(q)[2, 2] for q in flight.states[:, QUATERNION]], -1, 1)))
    assert tilt.max() > 5.0


def test_tracks_position_and_velocity(flight, run):
    pos_rms = _rms(run["position_m"] - flight.states[:, POSITION])
    vel_rms = _rms(run["velocity_mps"] - flight.states[:, VELOCITY])
    assert np.all(pos_rms < 0.02), pos_rms
    assert np.all(vel_rms < 0.05), vel_rms
    # the reported standard deviation is honest (within a factor of two of the actual error)
    std = run["position_std_m"][SETTLE:].mean(0)
    assert np.all(pos_rms / std > 0.5) and np.all(pos_rms / std < 2.0)


def test_latency_compensation_matters(flight, run):
    """The same fixes applied as if captured on delivery (0.1 s late) leave a much larger error."""
    stale = _estimate(flight, gnss=lambda t, fix: dataclasses.replace(fix, t_measured_s=t))
    good = _rms(run["position_m"] - flight.states[:, POSITION])[:2]
    bad = _rms(stale["position_m"] - flight.states[:, POSITION])[:2]
    assert np.all(bad > 4.0 * good), (good, bad)
    assert np.all(bad > 0.05)


def test_replay_equals_fixes_applied_without_delay():
    """With the fixes delivered 0.1 s late, the replayed history equals a filter that got them on time."""
    prompt = _fly(300, spec=UavSensorSpec(gnss_latency_s=0.0), seed=5)
    late = _fly(300, spec=UavSensorSpec(gnss_latency_s=0.1), seed=5)  # the same random stream
    on_time = _estimate(prompt)
    lag = 5  # cycles of latency
    checked = []

    def compare(est, k):
        if k >= lag:
            past = est.estimate_at(late.t[k - lag])
            assert past.t_s == late.t[k - lag]
            np.testing.assert_allclose(past.position_m, on_time["position_m"][k - lag], rtol=0, atol=1e-12)
            np.testing.assert_allclose(past.velocity_mps, on_time["velocity_mps"][k - lag], rtol=0, atol=1e-12)
            np.testing.assert_allclose(past.position_std_m, on_time["position_std_m"][k - lag], rtol=1e-12)
            checked.append(k)

    _estimate(late, each=compare)
    assert len(checked) == 300 - lag


def test_out_of_order_fixes_give_the_in_order_result(flight):
    """Fixes delivered pairwise swapped (the later capture first) end where in-order delivery does."""
    ordered = UavEstimator(EstimatorConfig(), DT, X40.vehicle)
    swapped = UavEstimator(EstimatorConfig(), DT, X40.vehicle)
    x0 = flight.states[0]
    for est in (ordered, swapped):
        est.initialise(0.0, x0[POSITION], x0[VELOCITY], flight.frames[0].imu.attitude_quat)
    held, compared = [], 0
    for k, frame in enumerate(flight.frames[:400]):
        for est in (ordered, swapped):
            est.predict(frame.imu, flight.thrust_cmd[k])
        for fix in frame.gnss:
            ordered.update_gnss(fix)
            held.append(fix)
        if len(held) == 2:  # two fixes captured 0.1 s apart: deliver the newer first
            swapped.update_gnss(held[1])
            swapped.update_gnss(held[0])
            held.clear()
            a, b = ordered.estimate, swapped.estimate
            np.testing.assert_allclose(b.position_m, a.position_m, rtol=0, atol=1e-9)
            np.testing.assert_allclose(b.velocity_mps, a.velocity_mps, rtol=0, atol=1e-9)
            np.testing.assert_allclose(swapped.covariance, ordered.covariance, rtol=1e-9, atol=1e-15)
            compared += 1
    assert compared == 39


def test_estimate_at_reads_the_history(flight):
    est = _estimate(flight)["estimator"]
    now = flight.t[-1]
    latest = est.estimate
    assert est.estimate_at(now).t_s == now and est.estimate_at(now + 5.0).t_s == now
    np.testing.assert_array_equal(est.estimate_at(now).position_m, latest.position_m)
    for back in (0.3, 0.31, 0.999):
        k = int(math.floor((now - back) / DT + 1e-9))  # the newest cycle at or before
        past = est.estimate_at(now - back)
        assert past.t_s == pytest.approx(flight.t[k], abs=1e-12)
        truth = flight.states[k]
        assert np.linalg.norm(past.position_m - truth[POSITION]) < 0.05
        assert np.linalg.norm(past.position_m - flight.states[-1][POSITION]) > 0.2  # it moved on since
        np.testing.assert_allclose(past.quaternion, flight.frames[k].imu.attitude_quat)
    with pytest.raises(ValueError, match="older than the history"):
        est.estimate_at(now - 1.5)


def test_external_accel_tracks_wind_drag(flight, run):
    true_ext = _true_external_accel(flight.states, flight.forces)
    assert np.linalg.norm(true_ext[SETTLE:, :2], axis=1).min() > 0.3  # the drag is well worth observing
    err = run["external_accel_mps2"] - true_ext
    assert np.abs(err[SETTLE:]).max() < 0.2
    assert np.all(_rms(err) < 0.08)


def test_covariance_stays_symmetric_positive_definite(flight):
    worst = {"asym": 0.0, "eig": np.inf}

    def check(est, k):
        p = est.covariance
        worst["asym"] = max(worst["asym"], float(np.abs(p - p.transpose(0, 2, 1)).max()))
        worst["eig"] = min(worst["eig"], float(np.linalg.eigvalsh(p).min()))

    _estimate(flight, each=check)
    assert worst["asym"] < 1e-18
    assert worst["eig"] > 0.0


def test_biases_are_estimated_and_removed():
    spec = UavSensorSpec(imu_accel_bias_mps2=0.15, imu_gyro_bias_radps=0.03)
    flight = _fly(2000, spec=spec, seed=8)
    bias = flight.sensors.accel_bias_mps2
    assert np.abs(bias).max() > 0.1  # the draw is large enough to matter
    run = _estimate(flight, config=EstimatorConfig(initial_accel_bias_std_mps2=0.2))
    est = run["estimator"]
    # a world-frame random walk: it follows the body bias seen through the recent (few-degree) tilts
    recent = np.mean([quat_to_matrix(q) @ bias for q in flight.states[-500:, QUATERNION]], axis=0)
    np.testing.assert_allclose(est.accel_bias_mps2, recent, atol=0.02)
    np.testing.assert_allclose(est.gyro_bias_radps, flight.sensors.gyro_bias_radps, atol=0.002)
    rate_err = run["body_rate_radps"] - flight.states[:, BODY_RATE]
    assert np.abs(rate_err[-500:].mean(0)).max() < 0.003
    assert np.all(_rms(run["position_m"] - flight.states[:, POSITION]) < 0.03)
    # the disturbance estimate does not mistake the accelerometer bias for drag
    ext_err = run["external_accel_mps2"] - _true_external_accel(flight.states, flight.forces)
    assert np.all(np.sqrt(np.mean(ext_err[-1000:] ** 2, axis=0)) < 0.06)


def test_integrates_a_linear_acceleration_exactly_over_uneven_steps():
    est = UavEstimator(EstimatorConfig(), DT, X40.vehicle)
    level = np.array([1.0, 0.0, 0.0, 0.0])
    est.initialise(0.0, np.zeros(3), np.zeros(3), level)
    jerk = np.array([0.5, -0.2, 0.1])
    t = 0.0
    for step in [0.0, 0.02, 0.02, 0.04, 0.02, 0.013, 0.02, 0.06, 0.02] * 5:
        t += step
        accel = jerk * t + [0.0, 0.0, GRAVITY_MPS2]
        est.predict(ImuSample(t, accel, np.zeros(3), level), X40.vehicle.mass_kg * GRAVITY_MPS2)
    e = est.estimate
    assert e.t_s == pytest.approx(t)
    np.testing.assert_allclose(e.position_m, jerk * t**3 / 6.0, rtol=1e-10)
    np.testing.assert_allclose(e.velocity_mps, jerk * t**2 / 2.0, rtol=1e-10)
    # the external acceleration here is the jerk ramp itself (thrust commanded at hover, level)
    assert e.external_accel_mps2[0] == pytest.approx(jerk[0] * t, abs=0.5 * jerk[0])


def test_fix_older_than_the_history_is_dropped():
    est = UavEstimator(EstimatorConfig(history_s=0.2), DT, X40.vehicle)
    level = np.array([1.0, 0.0, 0.0, 0.0])
    est.initialise(0.0, np.zeros(3), np.zeros(3), level)
    for k in range(1, 30):
        est.predict(ImuSample(k * DT, np.array([0.0, 0.0, GRAVITY_MPS2]), np.zeros(3), level), 17.6)
    before = est.estimate
    est.update_gnss(GnssSample(0.1, np.ones(3), np.zeros(3)))
    assert est.dropped_measurements == 1
    np.testing.assert_array_equal(est.estimate.position_m, before.position_m)
    est.update_gnss(GnssSample(29 * DT - 0.1, np.ones(3), np.zeros(3)))
    assert est.dropped_measurements == 1
    assert np.all(est.estimate.position_m > 0.5)  # pulled toward the fix (prior 0.1 m, fix 0.02 m)


def test_used_before_initialise():
    est = UavEstimator(EstimatorConfig(), DT, X40.vehicle)
    imu = ImuSample(0.0, np.array([0.0, 0.0, GRAVITY_MPS2]), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    for call in (lambda: est.predict(imu, 17.6), lambda: est.update_gnss(GnssSample(0.0, np.zeros(3), np.zeros(3))),
                 lambda: est.estimate, lambda: est.estimate_at(0.0)):  # fmt: skip
        with pytest.raises(ValueError, match="estimator: call initialise"):
            call()


def test_imu_from_the_past_is_refused():
    est = UavEstimator(EstimatorConfig(), DT, X40.vehicle)
    level = np.array([1.0, 0.0, 0.0, 0.0])
    est.initialise(1.0, np.zeros(3), np.zeros(3), level)
    with pytest.raises(ValueError, match="older than the estimate"):
        est.predict(ImuSample(0.9, np.array([0.0, 0.0, GRAVITY_MPS2]), np.zeros(3), level), 17.6)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("accel_noise_mps2", 0.0),
        ("accel_bias_walk", -1e-3),
        ("gnss_noise_m", float("nan")),
        ("gnss_velocity_noise_mps", -0.1),
        ("disturbance_tau_s", 0.0),
        ("history_s", float("inf")),
        ("motor_time_constant_s", -0.04),
        ("mass_kg", 0.0),
    ],
)
def test_bad_config_names_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        EstimatorConfig(**{field: value})


def test_bad_period():
    with pytest.raises(ValueError, match="dt_s"):
        UavEstimator(EstimatorConfig(), -0.02, X40.vehicle)


def _true_external_accel(states: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """World acceleration beyond thrust and gravity, from the plant: ``R (f - T/m e_z)``."""
    return np.array([
        quat_to_matrix(x[QUATERNION]) @ (f - [0.0, 0.0, x[MOTOR_THRUST].sum() / X40.vehicle.mass_kg])
        for x, f in zip(states, forces)
    ])  # fmt: skip


def test_external_accel_follows_the_motor_lag_through_collective_steps():
    """Square-wave collective (level, open loop, calm air): thrust steps are not disturbances."""
    sensors = UavSensors(UavSensorSpec(), np.random.default_rng(3), DT)
    est = UavEstimator(EstimatorConfig(), DT, X40.vehicle)
    x = PLANT.hover_state([0.0, 0.0, 10.0])
    est.initialise(0.0, x[POSITION], x[VELOCITY], x[QUATERNION])
    calm = np.zeros(3)
    cmd = PLANT.hover_thrust_n
    err = []
    for k in range(300):
        t = k * DT
        force = PLANT.specific_force_body(x, calm)
        frame = sensors.sample(t, rigid_body_state(x), force, np.zeros(3), np.array([0.0, 0.0, 1.0]))
        est.predict(frame.imu, 4.0 * cmd)
        for fix in frame.gnss:
            est.update_gnss(fix)
        err.append(est.estimate.external_accel_mps2 - _true_external_accel(x[None], force[None])[0])
        cmd = PLANT.hover_thrust_n * (1.3 if (t // 0.5) % 2 == 0 else 0.7)
        x = PLANT.step(x, np.full(4, cmd), DT, lambda tt, pos: np.zeros((1, 3)), t)
    assert abs(x[VELOCITY][2]) > 0.1 or abs(x[POSITION][2] - 10.0) > 0.1  # it did move vertically
    assert np.abs(np.array(err)[25:]).max() < 0.15
