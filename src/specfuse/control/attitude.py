"""Geometric attitude controller on SO(3) (Lee, Leok, McClamroch 2010): desired acceleration and yaw to motor thrusts.

Frames and units follow :mod:`specfuse.core.conventions` (world ENU, body FLU, quaternion ``(w, x, y, z)``
body to world, SI).

Force and attitude
    ``F = m (a_des - a_ext + g e_z)``; its tilt from vertical is limited to ``max_tilt_rad`` keeping
    the vertical component (altitude first); a downward ``F`` cannot be produced and becomes zero.
    An optional thrust-axis limit ``(n, angle)`` then turns ``F`` onto the cone of half-angle
    ``angle`` about ``n`` (used at touchdown to align with the deck normal); when ``n`` is within
    ``max_tilt_rad`` of vertical the result stays inside the tilt cone too (both are convex caps
    of the sphere), otherwise the axis limit wins. ``b3_des = F / |F|``, ``b1_des`` from the yaw
    (``b2 = b3 x b1c`` normalised, ``b1 = b2 x b3``), and
    ``e_R = vee(R_des^T R - R^T R_des) / 2``, ``e_w = w`` (the desired rate is taken as zero: the
    MPC's bandwidth, 3-4 rad/s, is five times lower). Collective ``f = F . (R e_z)``.

Moment, with the motor lag compensated
    A plain PD ``M = -k_R e_R - k_w e_w`` cannot be well damped at a 50 Hz command rate with the
    0.04 s motor lag: at 15 rad/s of natural frequency its closed-loop damping is 0.16. The
    controller therefore also feeds back the moment the motors are producing now, ``M_act``:
    ``M = M_ff - k_R e_R - k_w e_w - k_M (M_act - M_ff)`` with ``M_ff = w x J w``, a full-state
    feedback of the per-axis chain angle, rate, first-order moment. ``M_act`` is the allocation of
    the motor thrusts passed in (ESC telemetry), or, when none are, of the controller's own model
    of them: each period its clipped commands through ``exp(-period / tau)``, exact for the plant's
    first-order, zero-order-hold motors when called once per ``period_s``.

Mixing with priorities
    Roll and pitch moments first (scaled down together if their thrust spread exceeds one motor's
    range), then the collective (moved into what the roll and pitch moments leave), yaw last
    (scaled down until every motor is inside ``[0, thrust_max_n]``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated

import numpy as np
from pydantic import Field

from specfuse.core.config import NonNegative, Positive, config
from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.geometry import matrix_to_quat, quat_elements
from specfuse.core.params import VehicleModel

__all__ = ["AttitudeCommand", "AttitudeGains", "GeometricController"]


def _triple(values: tuple[float, ...] | np.ndarray) -> tuple[float, float, float]:
    """Three Python floats (the hot path is scalar arithmetic)."""
    x, y, z = (float(v) for v in values)
    return x, y, z


@config
class AttitudeGains:
    """Gains of :class:`GeometricController`, per body axis ``(roll, pitch, yaw)``.

    The defaults are the per-axis discrete-time pole placement for the X40 (``Ixx = Iyy = 0.011``,
    ``Izz = 0.020`` kg m^2, motor lag 0.04 s) at a 0.02 s command period, of the chain angle, rate,
    lagged moment: roll and pitch at 18 rad/s natural frequency, damping 0.8, the motor pole kept at
    25 rad/s (a 30 deg tilt levels to 1 deg in about 0.3 s, under 1 % overshoot); yaw, which has about a
    tenth of the moment authority, at 8 rad/s, damping 0.8. Every axis stays stable with the inertia
    off by -30..+60 % or the motor lag off by a factor of two (worst damping then 0.26 roll/pitch,
    0.37 yaw).

    Attributes
    ----------
    k_attitude : tuple of float
        ``k_R``, N m/rad.
    k_rate : tuple of float
        ``k_w``, N m s/rad.
    k_moment : tuple of float
        ``k_M``, feedback of the moment being produced (motor-lag compensation), dimensionless.
    max_tilt_rad : float
        Largest tilt of the thrust axis from vertical, rad (45 deg, the paper's attitude limit:
        1 g of horizontal acceleration at constant altitude for 1.41 x the hover thrust, on a
        thrust-to-weight of 3.4; it leaves room to follow the deck on top of the ~25 deg lean
        the paper-sim wind needs; ``docs/decisions/0032-attitude-tilt-limit.md``).
    period_s : float
        Command period the gains were placed for and the motor model steps by, s.
    """

    k_attitude: tuple[NonNegative, NonNegative, NonNegative] = (2.68, 2.68, 1.127)
    k_rate: tuple[NonNegative, NonNegative, NonNegative] = (0.375, 0.375, 0.282)
    k_moment: tuple[NonNegative, NonNegative, NonNegative] = (0.973, 0.973, 0.474)
    max_tilt_rad: Annotated[float, Field(gt=0, lt=0.5 * math.pi)] = math.radians(45.0)
    period_s: Positive = 0.02


@dataclass(frozen=True)
class AttitudeCommand:
    """One controller output.

    Attributes
    ----------
    motor_thrusts_n : ndarray, shape (4,)
        Motor thrust commands, N, inside ``[0, thrust_max_n]``.
    collective_n : float
        Sum of ``motor_thrusts_n``, N.
    quaternion_des : ndarray, shape (4,)
        Desired attitude ``(w, x, y, z)``, ``w >= 0``.
    saturated : bool
        The requested wrench could not be produced: tilt limit active, downward force
        requested, or the mixer had to cut the collective or the roll/pitch moments (a cut yaw moment does not count).
        The thrust-axis cone is a constraint the caller chose and does not count.
    accel_mps2 : ndarray, shape (3,)
        The world acceleration (gravity excluded) the thrust force asked for gives with the given external
        acceleration: the request inside the tilt limit and the thrust-axis cone, what an autopilot that flies
        an acceleration setpoint must be sent to keep them, m/s^2.
    """

    motor_thrusts_n: np.ndarray
    collective_n: float
    quaternion_des: np.ndarray
    saturated: bool
    accel_mps2: np.ndarray


_ZERO3 = np.zeros(3)


class GeometricController:
    """SO(3) attitude controller and prioritising mixer for one vehicle (:class:`~specfuse.core.params.VehicleModel`).

    Stateful only through its model of the motor thrusts (see the module docstring): call
    :meth:`command` once per ``gains.period_s``, or pass measured thrusts, and :meth:`reset` when
    the vehicle's motors are set by something else.
    """

    def __init__(self, vehicle: VehicleModel, gains: AttitudeGains = AttitudeGains()) -> None:
        p = vehicle
        self._mass = p.mass_kg
        self._inertia = _triple(p.inertia_kgm2)
        self._tmax = p.thrust_max_n
        self._gains = gains
        self._kr = _triple(gains.k_attitude)
        self._kw = _triple(gains.k_rate)
        self._km = _triple(gains.k_moment)
        self._tan_tilt = math.tan(gains.max_tilt_rad)
        alloc = p.allocation_matrix()
        self._moment_rows = alloc[1:].tolist()  # thrusts -> (roll, pitch, yaw) N m
        inv = np.linalg.inv(alloc)
        self._cf = float(np.mean(inv[:, 0]))  # collective share of each motor (1/4 for an X frame)
        self._cx, self._cy, self._cz = inv[:, 1].tolist(), inv[:, 2].tolist(), inv[:, 3].tolist()
        self._lag = math.exp(-gains.period_s / p.motor_time_constant_s)
        self._hover = p.hover_thrust_n
        self._thrust_model = [self._hover] * 4

    @property
    def gains(self) -> AttitudeGains:
        """The gains."""
        return self._gains

    def reset(self, motor_thrusts_n: np.ndarray | None = None) -> None:
        """Set the motor-thrust model to ``motor_thrusts_n`` (4,) N, or to hover thrust."""
        if motor_thrusts_n is None:
            self._thrust_model = [self._hover] * 4
        else:
            self._thrust_model = [float(v) for v in np.asarray(motor_thrusts_n, dtype=float).reshape(4)]

    def command(
        self,
        accel_des_mps2: np.ndarray,
        yaw_des_rad: float,
        quaternion: np.ndarray,
        body_rate_radps: np.ndarray,
        external_accel_mps2: np.ndarray = _ZERO3,
        thrust_axis_limit: tuple[np.ndarray, float] | None = None,
        motor_thrusts_n: np.ndarray | None = None,
    ) -> AttitudeCommand:
        """Motor thrusts for a world acceleration ``accel_des_mps2`` (3,) (gravity excluded) and heading.

        ``quaternion`` (4,) and ``body_rate_radps`` (3,) are the vehicle's attitude and FLU rate;
        ``external_accel_mps2`` (3,) the estimated non-thrust, non-gravity acceleration (drag, wind),
        world, which the thrust cancels; ``thrust_axis_limit = (n, angle)`` keeps the thrust axis
        within ``angle`` (rad) of the world unit vector ``n``; ``motor_thrusts_n`` (4,) the thrusts
        the motors produce now, N (None: the controller's own model).
        """
        ax, ay, az = np.asarray(accel_des_mps2, dtype=float).tolist()
        ex, ey, ez = np.asarray(external_accel_mps2, dtype=float).tolist()
        qw, qx, qy, qz = np.asarray(quaternion, dtype=float).tolist()
        p, q, r = np.asarray(body_rate_radps, dtype=float).tolist()
        m = self._mass
        fx, fy, fz = m * (ax - ex), m * (ay - ey), m * (az - ez + GRAVITY_MPS2)
        saturated = False

        # Tilt limit, keeping the vertical component; no downward force.
        if fz < 0.0:
            fx = fy = fz = 0.0
            saturated = True
        fh = math.hypot(fx, fy)
        hmax = fz * self._tan_tilt
        if fh > hmax:
            s = hmax / fh
            fx, fy = fx * s, fy * s
            fh = hmax
            saturated = True
        fmag = math.sqrt(fh * fh + fz * fz)
        if fmag > 0.0:
            dx, dy, dz = fx / fmag, fy / fmag, fz / fmag
        else:
            dx, dy, dz = 0.0, 0.0, 1.0

        # Thrust-axis cone about n.
        if thrust_axis_limit is not None:
            n_vec, angle = thrust_axis_limit
            nx, ny, nz = np.asarray(n_vec, dtype=float).tolist()
            nn = math.sqrt(nx * nx + ny * ny + nz * nz)
            if not (nn > 0.0 and math.isfinite(nn) and 0.0 <= angle <= math.pi):
                msg = f"attitude: thrust_axis_limit={thrust_axis_limit!r} needs a non-zero axis and an angle in [0, pi]"
                raise ValueError(msg)
            nx, ny, nz = nx / nn, ny / nn, nz / nn
            c = dx * nx + dy * ny + dz * nz
            ca = math.cos(angle)
            if c < ca - 1e-12:
                ux, uy, uz = dx - c * nx, dy - c * ny, dz - c * nz
                un = math.sqrt(ux * ux + uy * uy + uz * uz)
                if un < 1e-9:  # d opposite to n: any perpendicular will do
                    ux, uy, uz = (1.0, 0.0, 0.0) if abs(nx) < 0.9 else (0.0, 1.0, 0.0)
                    k = ux * nx + uy * ny + uz * nz
                    ux, uy, uz = ux - k * nx, uy - k * ny, uz - k * nz
                    un = math.sqrt(ux * ux + uy * uy + uz * uz)
                sa = math.sin(angle)
                dx, dy, dz = ca * nx + sa * ux / un, ca * ny + sa * uy / un, ca * nz + sa * uz / un
                fmag = max(fx * dx + fy * dy + fz * dz, 0.0)  # a chosen constraint, not saturation

        # Desired frame: b3 = d, b1 from the yaw.
        cy, sy = math.cos(yaw_des_rad), math.sin(yaw_des_rad)
        b2x, b2y, b2z = -dz * sy, dz * cy, dx * sy - dy * cy  # d x (cos, sin, 0)
        nb2 = math.sqrt(b2x * b2x + b2y * b2y + b2z * b2z)
        if nb2 < 1e-6:  # thrust axis horizontal along the heading: take b2 horizontal
            b2x, b2y, b2z, nb2 = -sy, cy, 0.0, 1.0
        b2x, b2y, b2z = b2x / nb2, b2y / nb2, b2z / nb2
        b1x, b1y, b1z = b2y * dz - b2z * dy, b2z * dx - b2x * dz, b2x * dy - b2y * dx

        # Current attitude R (columns are the body axes in the world).
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_elements(qw, qx, qy, qz)
        # E = R_des^T R: E_ij = (column i of R_des) . (column j of R).
        e01 = b1x * r01 + b1y * r11 + b1z * r21
        e02 = b1x * r02 + b1y * r12 + b1z * r22
        e10 = b2x * r00 + b2y * r10 + b2z * r20
        e12 = b2x * r02 + b2y * r12 + b2z * r22
        e20 = dx * r00 + dy * r10 + dz * r20
        e21 = dx * r01 + dy * r11 + dz * r21
        er = (0.5 * (e21 - e12), 0.5 * (e02 - e20), 0.5 * (e10 - e01))
        collective = fmag * (dx * r02 + dy * r12 + dz * r22)

        # Moment produced now, and the moment command.
        if motor_thrusts_n is None:
            thrust_now = self._thrust_model
        else:
            thrust_now = np.asarray(motor_thrusts_n, dtype=float).tolist()
        m_act = [row[0] * thrust_now[0] + row[1] * thrust_now[1] + row[2] * thrust_now[2] + row[3] * thrust_now[3]
                 for row in self._moment_rows]  # fmt: skip
        jx, jy, jz = self._inertia
        ff = ((jz - jy) * q * r, (jx - jz) * r * p, (jy - jx) * p * q)  # w x J w
        w = (p, q, r)
        kr, kw, km = self._kr, self._kw, self._km
        mx, my, mz = (ff[i] - kr[i] * er[i] - kw[i] * w[i] - km[i] * (m_act[i] - ff[i]) for i in range(3))

        thrusts, clipped = self._mix(collective, mx, my, mz)
        saturated = saturated or clipped
        lag = self._lag
        self._thrust_model = [c + (t - c) * lag for c, t in zip(thrusts, thrust_now)]
        quat_des = matrix_to_quat(np.array([[b1x, b2x, dx], [b1y, b2y, dy], [b1z, b2z, dz]]))
        accel = np.array([fmag * dx / m + ex, fmag * dy / m + ey, fmag * dz / m + ez - GRAVITY_MPS2])
        return AttitudeCommand(np.array(thrusts), sum(thrusts), quat_des, saturated, accel)

    def _mix(self, collective: float, mx: float, my: float, mz: float) -> tuple[list[float], bool]:
        """Motor thrusts for the wrench, keeping roll/pitch, then collective, then yaw; and whether roll/pitch or collective was cut."""
        tmax, cx, cy, cz = self._tmax, self._cx, self._cy, self._cz
        clipped = False
        rp = [cx[i] * mx + cy[i] * my for i in range(4)]
        lo, hi = min(rp), max(rp)
        if hi - lo > tmax:  # roll/pitch alone exceed one motor's range: scale them, centre the collective
            s = tmax / (hi - lo)
            rp = [v * s for v in rp]
            lo, hi = lo * s, hi * s
            clipped = True
        share = collective * self._cf  # collective per motor
        c_lo, c_hi = -lo, tmax - hi
        if share < c_lo or share > c_hi:
            share = min(max(share, c_lo), c_hi)
            clipped = True
        base = [share + v for v in rp]
        yaw = [cz[i] * mz for i in range(4)]
        beta = 1.0
        for b, y in zip(base, yaw):
            if y > 0.0 and b + y > tmax:
                beta = min(beta, (tmax - b) / y)
            elif y < 0.0 and b + y < 0.0:
                beta = min(beta, -b / y)
        beta = max(beta, 0.0)  # yaw gives way first; a cut yaw moment is not a loss of control
        return [min(max(b + beta * y, 0.0), tmax) for b, y in zip(base, yaw)], clipped

