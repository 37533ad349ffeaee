"""The UAV state estimator of the onboard stack: it sees only the sensors, never the truth.

Translation
    A linear Kalman filter per world axis on ``(position, velocity, accelerometer bias)``, the
    three axes stacked as ``(3, 3)`` states and ``(3, 3, 3)`` covariances. It is driven by the
    measured world acceleration ``a = R(q_ahrs) f_imu - g e_z``, taken as linear between two IMU
    samples (exact for a linearly varying acceleration), less the bias state. The bias is a world-frame
    random walk, so it stands for the body accelerometer bias as long as the heading changes
    slowly against the bias's time to converge (tens of seconds). A GNSS fix (diagonal noise) is
    applied as sequential scalar updates ``P -= K (H P)``, symmetrised after each fix.
Delayed measurements
    A ring buffer holds, for each control cycle of the last ``history_s``, the posterior state and
    covariance, the measured acceleration and the GNSS fixes applied there. A fix is applied at the
    stored cycle at or before its capture time and the filter replayed to the present, re-applying
    any fix stored along the way; a fix older than the buffer is dropped (and counted).
Attitude and body rate
    The AHRS quaternion as delivered; the gyro less a bias estimated by low-passing, with time constant
    ``gyro_bias_tau_s``, the difference between the mean gyro of two samples and the rate implied by
    the two AHRS quaternions (the AHRS noise telescopes out of that average).
External acceleration
    ``R (f_imu - b) - (T_hat / m) R e_z``, the world acceleration thrust and gravity do not explain
    (drag, wind), low-passed with ``disturbance_tau_s``; ``T_hat`` follows the commanded collective
    thrust through the first-order motor lag.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from specfuse.core.config import NonNegative, Positive, config
from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.geometry import quat_elements
from specfuse.core.messages import GnssSample, ImuSample
from specfuse.core.params import VehicleModel

__all__ = ["EstimatorConfig", "UavEstimate", "UavEstimator"]

_EPS_S = 1e-9
"""Tolerance on the control clock, s."""


@config
class EstimatorConfig:
    """Noise model and time constants of :class:`UavEstimator`; the defaults match the default sensors.

    Attributes
    ----------
    accel_noise_mps2 : float
        White noise per axis of the measured world acceleration per sample, m/s^2 (the process noise).
    accel_bias_walk : float
        Random-walk intensity of the accelerometer bias, m/s^2/sqrt(s).
    gnss_noise_m, gnss_vertical_noise_m, gnss_velocity_noise_mps : float
        GNSS noise per axis: horizontal and vertical position, m, and velocity, m/s.
    disturbance_tau_s : float
        Time constant of the low-pass on the external acceleration, s (0.1 s). The attitude
        controller cancels this estimate, so its lag is the lag of the gust rejection; 0.1 s
        follows gusts of a few seconds closely while smoothing the raw estimate's noise
        (``docs/decisions/0033-disturbance-time-constant.md``).
    history_s : float
        How far back a delayed measurement can be applied, s.
    initial_position_std_m, initial_velocity_std_mps, initial_accel_bias_std_mps2 : float
        Prior standard deviations per axis at :meth:`UavEstimator.initialise`.
    gyro_bias_tau_s : float
        Time constant of the gyro-bias estimate, s.
    """

    accel_noise_mps2: Positive = 0.05
    accel_bias_walk: NonNegative = 1e-3
    gnss_noise_m: Positive = 0.02
    gnss_vertical_noise_m: Positive = 0.03
    gnss_velocity_noise_mps: Positive = 0.05
    disturbance_tau_s: Positive = 0.1
    history_s: Positive = 1.0
    initial_position_std_m: Positive = 0.1
    initial_velocity_std_mps: Positive = 0.1
    initial_accel_bias_std_mps2: Positive = 0.05
    gyro_bias_tau_s: Positive = 10.0


@dataclass(frozen=True)
class UavEstimate:
    """The estimated UAV state at ``t_s`` (s), world ENU / body FLU, SI.

    ``external_accel_mps2`` is the low-passed world acceleration not explained by thrust and
    gravity (drag, wind); ``position_std_m`` the filter's standard deviation per axis.
    """

    t_s: float
    position_m: np.ndarray
    velocity_mps: np.ndarray
    quaternion: np.ndarray
    body_rate_radps: np.ndarray
    external_accel_mps2: np.ndarray
    position_std_m: np.ndarray


def _model(dt: float, cfg: EstimatorConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Transition ``F`` (3, 3), its transpose and the process noise ``Q`` (3, 3) over a step of ``dt`` s."""
    f = np.array([[1.0, dt, -0.5 * dt * dt], [0.0, 1.0, -dt], [0.0, 0.0, 1.0]])
    g = np.array([0.5 * dt * dt, dt, 0.0])
    q = cfg.accel_noise_mps2**2 * np.outer(g, g)
    q[2, 2] = cfg.accel_bias_walk**2 * dt
    return f, f.T.copy(), q


class UavEstimator:
    """Position/velocity/bias Kalman filter with delayed-measurement replay, plus attitude and disturbance.

    Parameters
    ----------
    config : EstimatorConfig
        Noise model and time constants.
    dt_s : float
        Nominal control period, s (sizes the history; other step lengths are handled too).
    vehicle : VehicleModel
        The vehicle's mass and motor lag (the thrust it produces from the commands).
    """

    def __init__(self, config: EstimatorConfig, dt_s: float, vehicle: VehicleModel) -> None:
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"estimator: dt_s={dt_s!r} is invalid; it must be finite and > 0")
        self._cfg = config
        self._mass_kg = vehicle.mass_kg
        self._motor_tau_s = vehicle.motor_time_constant_s
        self._dt = float(dt_s)
        self._models: dict[float, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._nominal = _model(self._dt, config)
        self._r_position = np.array([config.gnss_noise_m**2, config.gnss_noise_m**2, config.gnss_vertical_noise_m**2])
        self._r_velocity = np.full(3, config.gnss_velocity_noise_mps**2)
        n = int(math.ceil(config.history_s / self._dt - 1e-9)) + 2
        self._n = n
        self._t = np.full(n, -np.inf)
        self._x = np.zeros((n, 3, 3))
        self._p = np.zeros((n, 3, 3, 3))
        self._acc = np.zeros((n, 3))
        self._u = np.zeros((n, 3, 3))
        self._step = np.zeros(n)
        self._fixes: list[list[np.ndarray] | None] = [None] * n
        self._quat = np.zeros((n, 4))
        self._rate = np.zeros((n, 3))
        self._ext = np.zeros((n, 3))
        self._head = -1
        self._count = 0
        self._have_acc = False
        self._ext_ready = False
        self._thrust: float | None = None
        self._gyro_prev: np.ndarray | None = None
        self._quat_prev: np.ndarray | None = None
        self._gyro_bias = np.zeros(3)
        self._dropped = 0

    def _model(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The step model for ``dt`` s: the nominal one within 1 ns, else cached by ``dt`` rounded to 1 ns."""
        if abs(dt - self._dt) < _EPS_S:
            return self._nominal
        key = round(dt, 9)
        if key not in self._models:
            if len(self._models) > 64:
                self._models.clear()
            self._models[key] = _model(key, self._cfg)
        return self._models[key]

    @property
    def config(self) -> EstimatorConfig:
        """The estimator configuration."""
        return self._cfg

    def initialise(self, t_s: float, position_m: np.ndarray, velocity_mps: np.ndarray, quaternion: np.ndarray) -> None:
        """Start (or restart) the filter at ``t_s`` (s) from a position (m), velocity (m/s) and attitude.

        The covariance starts from the configured prior standard deviations, the bias estimates at zero.
        """
        cfg = self._cfg
        self._t[:] = -np.inf
        self._fixes = [None] * self._n
        self._head, self._count = 0, 1
        self._t[0] = float(t_s)
        self._x[0] = 0.0
        self._x[0, :, 0] = np.asarray(position_m, dtype=float).reshape(3)
        self._x[0, :, 1] = np.asarray(velocity_mps, dtype=float).reshape(3)
        self._p[0] = np.diag([cfg.initial_position_std_m**2, cfg.initial_velocity_std_mps**2,
                              cfg.initial_accel_bias_std_mps2**2])  # fmt: skip
        q = np.asarray(quaternion, dtype=float).reshape(4)
        self._quat[0] = q / np.linalg.norm(q)
        self._rate[0] = 0.0
        self._ext[0] = 0.0
        self._acc[0] = 0.0
        self._step[0] = 0.0
        self._have_acc = False
        self._ext_ready = False
        self._thrust = None
        self._gyro_prev = None
        self._quat_prev = None
        self._gyro_bias = np.zeros(3)
        self._dropped = 0

    def _require(self) -> None:
        if self._count == 0:
            raise ValueError("estimator: call initialise before predict, update_gnss or estimate")

    def predict(self, imu: ImuSample, collective_thrust_cmd_n: float) -> None:
        """Advance to the IMU sample's time (one control cycle).

        Parameters
        ----------
        imu : ImuSample
            This cycle's IMU/AHRS sample.
        collective_thrust_cmd_n : float
            Collective thrust, N, commanded over the cycle that just ended (the command computed at
            the previous cycle; best the sum of the clipped motor commands actually sent).
        """
        self._require()
        cfg, h = self._cfg, self._head
        t = float(imu.t_s)
        dt = t - self._t[h]
        if dt < -_EPS_S:
            raise ValueError(f"estimator: IMU sample at t={t!r} s is older than the estimate at {self._t[h]!r} s")
        q = np.asarray(imu.attitude_quat, dtype=float)
        gyro = np.asarray(imu.gyro_body_radps, dtype=float)
        qw, qx, qy, qz = q.tolist()
        e = quat_elements(qw, qx, qy, qz)
        rot = np.array([e[0:3], e[3:6], e[6:9]])
        specific_world = rot @ np.asarray(imu.accel_body_mps2, dtype=float)
        acc = specific_world.copy()
        acc[2] -= GRAVITY_MPS2

        step = dt > _EPS_S
        if step:
            prev, h = h, (h + 1) % self._n
            self._head = h
            self._count = min(self._count + 1, self._n)
            a0 = self._acc[prev] if self._have_acc else acc
            u = self._u[h]
            u[:, 0] = (dt * dt / 3.0) * a0 + (dt * dt / 6.0) * acc  # exact for a linear acceleration
            u[:, 1] = (0.5 * dt) * (a0 + acc)
            self._t[h] = t
            self._acc[h] = acc
            self._step[h] = dt
            self._fixes[h] = None
            self._propagate(prev, h)
        elif not self._have_acc:
            self._acc[h] = acc
        self._have_acc = True

        # gyro bias: mean gyro of two samples against the rate the two AHRS quaternions imply
        if step and self._gyro_prev is not None:
            pw, px, py, pz = self._quat_prev.tolist()
            dw = pw * qw + px * qx + py * qy + pz * qz  # conj(q_prev) * q
            sign = 2.0 if dw >= 0.0 else -2.0
            implied = sign / dt * np.array([
                pw * qx - px * qw - py * qz + pz * qy,
                pw * qy + px * qz - py * qw - pz * qx,
                pw * qz - px * qy + py * qx - pz * qw,
            ])  # fmt: skip
            alpha = -math.expm1(-dt / cfg.gyro_bias_tau_s)
            self._gyro_bias += alpha * (0.5 * (gyro + self._gyro_prev) - implied - self._gyro_bias)
        self._gyro_prev = gyro
        self._quat_prev = q

        # external acceleration: what thrust (through the motor lag) and gravity leave unexplained
        cmd = float(collective_thrust_cmd_n)
        if self._thrust is None:
            self._thrust = cmd
        elif step:
            self._thrust = cmd + (self._thrust - cmd) * math.exp(-dt / self._motor_tau_s)
        raw = specific_world - self._x[h, :, 2] - (self._thrust / self._mass_kg) * rot[:, 2]
        prev_ext = self._ext[(h - 1) % self._n] if step else self._ext[h]
        if not self._ext_ready:
            self._ext[h] = raw
            self._ext_ready = True
        else:
            self._ext[h] = prev_ext + (-math.expm1(-max(dt, 0.0) / cfg.disturbance_tau_s)) * (raw - prev_ext)
        self._quat[h] = q
        self._rate[h] = gyro - self._gyro_bias

    def _propagate(self, prev: int, cur: int) -> None:
        """Prior at slot ``cur`` from the posterior at slot ``prev`` (stored in place, fixes not applied)."""
        f, f_t, q = self._model(self._step[cur])
        np.matmul(self._x[prev], f_t, out=self._x[cur])
        self._x[cur] += self._u[cur]
        self._p[cur] = f @ self._p[prev] @ f_t + q

    def _apply_fix(self, slot: int, z: np.ndarray) -> None:
        """Update slot ``slot`` with a GNSS fix ``z`` (3, 2): position and velocity per axis.

        The noise is diagonal, so position and velocity are applied as two sequential scalar updates
        per axis, ``P -= K (H P)`` with ``K = P H^T / s``, then symmetrised.
        """
        x, p = self._x[slot], self._p[slot]
        for i, r in ((0, self._r_position), (1, self._r_velocity)):
            c = p[:, :, i]  # P H^T per axis, (3, 3)
            k = c / (c[:, i] + r)[:, None]
            x = x + k * (z[:, i] - x[:, i])[:, None]
            p = p - k[:, :, None] * c[:, None, :]
        self._x[slot] = x
        self._p[slot] = 0.5 * (p + p.transpose(0, 2, 1))

    def _slot_at(self, t: float) -> int | None:
        """Ring index of the newest stored cycle at or before ``t`` (s), or ``None`` if older than the history."""
        h, n, count = self._head, self._n, self._count
        times = self._t
        if t >= times[h] - _EPS_S:
            return h
        back = min(max(int(round((times[h] - t) / self._dt)), 0), count - 1)
        while back < count - 1 and times[(h - back) % n] > t + _EPS_S:
            back += 1
        while back > 0 and times[(h - back + 1) % n] <= t + _EPS_S:
            back -= 1
        slot = (h - back) % n
        return slot if times[slot] <= t + _EPS_S else None

    def update_gnss(self, sample: GnssSample) -> None:
        """Apply a (delayed) GNSS fix at its capture time and replay the filter to the present.

        The fix is applied at the newest stored cycle at or before ``t_measured_s``; one older than
        the history is dropped (see :attr:`dropped_measurements`).
        """
        self._require()
        slot = self._slot_at(float(sample.t_measured_s))
        if slot is None:
            self._dropped += 1
            return
        z = np.column_stack((np.asarray(sample.position_m, dtype=float), np.asarray(sample.velocity_mps, dtype=float)))
        if self._fixes[slot] is None:
            self._fixes[slot] = []
        self._fixes[slot].append(z)
        self._apply_fix(slot, z)
        while slot != self._head:
            nxt = (slot + 1) % self._n
            self._propagate(slot, nxt)
            for fix in self._fixes[nxt] or ():
                self._apply_fix(nxt, fix)
            slot = nxt

    def _snapshot(self, slot: int) -> UavEstimate:
        x = self._x[slot]
        return UavEstimate(
            float(self._t[slot]),
            x[:, 0].copy(),
            x[:, 1].copy(),
            self._quat[slot].copy(),
            self._rate[slot].copy(),
            self._ext[slot].copy(),
            np.sqrt(self._p[slot, :, 0, 0]),
        )

    @property
    def estimate(self) -> UavEstimate:
        """The estimate at the latest cycle."""
        self._require()
        return self._snapshot(self._head)

    def estimate_at(self, t_s: float) -> UavEstimate:
        """The stored estimate of the newest cycle at or before ``t_s`` (s), for delay compensation.

        It includes every fix applied since (the history is revised by replays); its ``t_s`` is the
        cycle's time. A time after the latest cycle gives the latest estimate.

        Raises
        ------
        ValueError
            If ``t_s`` is older than the history.
        """
        self._require()
        slot = self._slot_at(float(t_s))
        if slot is None:
            oldest = self._t[(self._head - self._count + 1) % self._n]
            raise ValueError(f"estimator: t={t_s!r} s is older than the history (oldest cycle {oldest!r} s)")
        return self._snapshot(slot)

    @property
    def covariance(self) -> np.ndarray:
        """Covariance (3, 3, 3) at the latest cycle: per world axis, of (position, velocity, accel bias)."""
        self._require()
        return self._p[self._head].copy()

    @property
    def accel_bias_mps2(self) -> np.ndarray:
        """Estimated accelerometer bias (3,), m/s^2, world axes."""
        self._require()
        return self._x[self._head, :, 2].copy()

    @property
    def gyro_bias_radps(self) -> np.ndarray:
        """Estimated gyro bias (3,), rad/s, body FLU."""
        return self._gyro_bias.copy()

    @property
    def dropped_measurements(self) -> int:
        """How many fixes arrived too late for the history since :meth:`initialise`."""
        return self._dropped
