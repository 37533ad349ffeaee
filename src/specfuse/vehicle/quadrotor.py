"""Quadrotor plant: 6-DoF rigid body, first-order motors, rotor and body drag, battery, in the wind.

:class:`QuadrotorDynamics` is the physics as pure functions of an 18-element state vector;
:class:`Quadrotor` holds one such state and is the simulator's :class:`~specfuse.core.interfaces.Plant`.

Frames and units follow :mod:`specfuse.core.conventions`: world ENU, body FLU, quaternion
``(w, x, y, z)`` rotating body vectors into the world, SI units.

Geometry (X frame, seen from above)
    Motor ``i`` sits at azimuth ``45 + 90 i`` deg counter-clockwise from the nose, ``arm_length_m``
    from the centre of gravity in the rotor plane (which contains the CG): 0 front-left,
    1 rear-left, 2 rear-right, 3 front-right. Motors 0 and 2 spin counter-clockwise seen from
    above, 1 and 3 clockwise, so each rotor's drag torque ``k_m T_i`` turns the body the other way:
    yaw moment ``k_m (-T_0 + T_1 - T_2 + T_3)``.

State vector (18,), see the index constants below
    position (m, world), velocity (m/s, world), quaternion ``R_WB``, body rate (rad/s, body FLU),
    motor thrusts (N), battery state of charge (0..1).

Dynamics
    ``m dv/dt = R (T e_z + D_b) - m g e_z`` and ``I dw/dt = M - w x I w``, with body drag
    ``D_b,i = -(c1_i + c2_i |v_a|) v_a,b,i`` on the air-relative velocity ``v_a = v - wind``
    (``v_a,b`` its body components). Each motor's thrust follows its clipped command through
    ``tau dT/dt = T_cmd - T``. Rotor gyroscopic moments, rotational aerodynamic damping,
    ground effect and contact forces are not modelled (touchdown is detected from the leg tips
    by the caller).

Integration
    Commands are held over one control period (zero-order hold), so the motor lag is solved
    exactly; the rigid body takes fixed RK4 substeps at ``rate_hz`` with the quaternion
    renormalised after each. Thrust, moments and wind are evaluated for every RK4 stage of the
    control period in one vectorised call each; the wind is sampled at the position held at
    the start of the period (the UAV moves well under a metre in 20 ms, against Dryden scale
    lengths of tens of metres). The 13-element rigid-body derivative itself is scalar Python,
    where numpy's per-call overhead on 3-vectors would dominate (``docs/decisions/0050-rk4-rate.md``).
"""

from __future__ import annotations

import math

import numpy as np

from specfuse.core.config import NonNegative, Positive, Unit, config
from specfuse.core.conventions import AIR_DENSITY_KGPM3, GRAVITY_MPS2
from specfuse.core.geometry import quat_elements, quat_from_yaw, quat_to_matrix
from specfuse.core.interfaces import WindModel
from specfuse.core.messages import RigidBodyState
from specfuse.core.params import VehicleModel
from specfuse.vehicle.battery import LIPO_6S_5000MAH, LiPoBattery, rotor_power_w

__all__ = [
    "BODY_RATE", "MIN_RATE_HZ", "MOTOR_THRUST", "POSITION", "QUATERNION", "SOC", "STATE_SIZE", "VELOCITY", "X40",
    "Quadrotor", "QuadrotorDynamics", "QuadrotorParams", "rigid_body_state",
]  # fmt: skip

POSITION = slice(0, 3)
"""State indices of the position, m, world ENU."""
VELOCITY = slice(3, 6)
"""State indices of the velocity, m/s, world ENU."""
QUATERNION = slice(6, 10)
"""State indices of the attitude quaternion ``(w, x, y, z)``, body FLU to world ENU."""
BODY_RATE = slice(10, 13)
"""State indices of the angular velocity, rad/s, body FLU."""
MOTOR_THRUST = slice(13, 17)
"""State indices of the four motor thrusts, N, in motor order."""
SOC = 17
"""State index of the battery state of charge (0 empty, 1 full)."""
STATE_SIZE = 18
"""Length of the state vector."""

MIN_RATE_HZ = 200.0
"""Lowest accepted RK4 substep rate, Hz."""



@config
class QuadrotorParams:
    """Physical parameters of the simulated quadrotor; no field has a default (see :data:`X40` for a preset).

    Attributes
    ----------
    vehicle : VehicleModel
        What the flight software knows: mass, inertia, X-frame arm length, motor thrust limit and lag,
        rotor drag torque coefficient, landing-gear points.
    rotor_radius_m : float
        Propeller radius, m (the rotor disk area enters the power model).
    drag_linear_nspm : tuple of float
        Linear drag coefficients ``c1`` along body ``(x, y, z)``, N/(m/s).
    drag_quadratic_kgpm : tuple of float
        Quadratic drag coefficients ``c2 = rho Cd A / 2`` along body ``(x, y, z)``, N/(m/s)^2.
    figure_of_merit : float
        Rotor figure of merit (ideal over actual hover power), in ``(0, 1]``.
    drive_efficiency : float
        Electrical-to-shaft efficiency of ESC and motor together, in ``(0, 1]``.
    avionics_power_w : float
        Constant electrical load of flight controller, companion computer and radios, W.
    air_density_kgpm3 : float
        Air density for the rotor power model, kg/m^3.
    battery : LiPoBattery
        The flight battery.
    """

    vehicle: VehicleModel
    rotor_radius_m: Positive
    drag_linear_nspm: tuple[NonNegative, NonNegative, NonNegative]
    drag_quadratic_kgpm: tuple[NonNegative, NonNegative, NonNegative]
    figure_of_merit: Unit
    drive_efficiency: Unit
    avionics_power_w: NonNegative
    air_density_kgpm3: Positive
    battery: LiPoBattery

    def __post_init__(self) -> None:
        arm = self.vehicle.arm_length_m
        if 2.0 * self.rotor_radius_m > math.sqrt(2.0) * arm:
            raise ValueError(
                f"rotor_radius_m={self.rotor_radius_m!r} is invalid; adjacent propellers would overlap "
                f"(it must be <= arm_length_m / sqrt(2) = {arm / math.sqrt(2.0):.4f} m)"
            )


X40 = QuadrotorParams(
    vehicle=VehicleModel(
        mass_kg=1.8,
        inertia_kgm2=(0.011, 0.011, 0.020),
        arm_length_m=0.20,
        thrust_max_n=15.0,
        motor_time_constant_s=0.04,
        yaw_moment_coeff_m=0.016,
        leg_tips_body_m=tuple(
            (0.15 / math.sqrt(2.0) * sx, 0.15 / math.sqrt(2.0) * sy, -0.12) for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))
        ),
    ),
    rotor_radius_m=0.127,
    drag_linear_nspm=(0.20, 0.20, 0.10),
    drag_quadratic_kgpm=(0.025, 0.025, 0.05),
    figure_of_merit=0.55,
    drive_efficiency=0.75,
    avionics_power_w=20.0,
    air_density_kgpm3=AIR_DENSITY_KGPM3,
    battery=LIPO_6S_5000MAH,
)
"""The paper's 40 cm quadrotor: 0.40 m motor-to-motor diagonal (arms 0.20 m), 10-inch propellers.

Mass budget 1.8 kg: the central body (6S 5 Ah battery, avionics, frame plates) 1.30 kg, taken as
a 0.16 x 0.10 x 0.08 m box; four motors with propellers, 0.09 kg each, at the arm tips; four
arms, 0.035 kg each, as rods.
That gives ``Ixx = 0.0099``, ``Iyy = 0.0116``, ``Izz = 0.0201`` kg m^2, rounded to a symmetric
``(0.011, 0.011, 0.020)``. Hover takes 4.41 N per motor of the 15 N available (thrust-to-weight
3.4). ``k_m = (C_Q / C_T) D = 0.016`` m for a 10 x 4.5 propeller (``C_Q / C_T`` about 0.063).
Drag: ``c2 = rho Cd A / 2`` with ``Cd A`` = 0.04 m^2 side-on and 0.08 m^2 from above; the linear
terms stand for the rotors' H-force and blade flapping, linearised about hover. At 8 m/s of
wind the drag is 3.2 N, about 10 deg of tilt to hold station. Landing-gear tips sit under the
arms, 0.15 m out from the vertical axis and 0.12 m below the CG. Propulsion: figure of merit 0.55,
ESC and motor 75 % efficient, 20 W of avionics (a Jetson Orin NX class computer and the autopilot).
"""


def _rigid_body_rates(s: list[float], u: list[float], k: tuple[float, ...]) -> list[float]:
    """Time derivative of ``s`` = (velocity, quaternion, body rate), 10 values (the position's is the velocity).

    ``u`` = (collective thrust N, roll, pitch, yaw moments N m, wind m/s world x, y, z);
    ``k`` = (1/m, g, Ixx, Iyy, Izz, c1 x, y, z, c2 x, y, z).
    """
    vx, vy, vz, qw, qx, qy, qz, p, q, r = s
    thrust, mx, my, mz, wx, wy, wz = u
    inv_m, g, ixx, iyy, izz, c1x, c1y, c1z, c2x, c2y, c2z = k
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = quat_elements(qw, qx, qy, qz)
    ax, ay, az = vx - wx, vy - wy, vz - wz  # air-relative velocity, world
    speed = math.sqrt(ax * ax + ay * ay + az * az)
    fx = -(c1x + c2x * speed) * (r00 * ax + r10 * ay + r20 * az)  # body-frame force, N
    fy = -(c1y + c2y * speed) * (r01 * ax + r11 * ay + r21 * az)
    fz = thrust - (c1z + c2z * speed) * (r02 * ax + r12 * ay + r22 * az)
    return [
        inv_m * (r00 * fx + r01 * fy + r02 * fz),
        inv_m * (r10 * fx + r11 * fy + r12 * fz),
        inv_m * (r20 * fx + r21 * fy + r22 * fz) - g,
        -0.5 * (qx * p + qy * q + qz * r),
        0.5 * (qw * p + qy * r - qz * q),
        0.5 * (qw * q + qz * p - qx * r),
        0.5 * (qw * r + qx * q - qy * p),
        (mx - (izz - iyy) * q * r) / ixx,
        (my - (ixx - izz) * r * p) / iyy,
        (mz - (iyy - ixx) * p * q) / izz,
    ]


def _rk4_substep(
    x: list[float], h: float, u0: list[float], um: list[float], u1: list[float], k: tuple[float, ...]
) -> list[float]:
    """One classical RK4 step of length ``h`` (s) of the 13 rigid-body states; quaternion renormalised.

    Inputs ``u`` are taken at the step's start, middle and end. Positions do not enter the
    derivative, so they are advanced from the stage velocities in closed form:
    ``p + h v + h^2 (a1 + a2 + a3) / 6``.
    """
    s, hh = x[3:], 0.5 * h
    k1 = _rigid_body_rates(s, u0, k)
    k2 = _rigid_body_rates([a + hh * b for a, b in zip(s, k1)], um, k)
    k3 = _rigid_body_rates([a + hh * b for a, b in zip(s, k2)], um, k)
    k4 = _rigid_body_rates([a + h * b for a, b in zip(s, k3)], u1, k)
    c = h * h / 6.0
    pos = [x[i] + h * s[i] + c * (k1[i] + k2[i] + k3[i]) for i in range(3)]
    s = [a + h / 6.0 * (b1 + 2.0 * (b2 + b3) + b4) for a, b1, b2, b3, b4 in zip(s, k1, k2, k3, k4)]
    norm = math.sqrt(s[3] * s[3] + s[4] * s[4] + s[5] * s[5] + s[6] * s[6])
    return pos + s[:3] + [e / norm for e in s[3:7]] + s[7:]


def rigid_body_state(state: np.ndarray) -> RigidBodyState:
    """The pose and twist part of a state vector (18,), as copies."""
    x = np.asarray(state, dtype=float)
    return RigidBodyState(x[POSITION].copy(), x[VELOCITY].copy(), x[QUATERNION].copy(), x[BODY_RATE].copy())


class QuadrotorDynamics:
    """The quadrotor's physics on state vectors: mixer, propagation, battery readings, landing-gear points.

    Parameters
    ----------
    params : QuadrotorParams
        Physical parameters (stored, never modified).
    rate_hz : float, optional
        RK4 substep rate, Hz, at least :data:`MIN_RATE_HZ`; each control period is split into
        ``ceil(dt * rate_hz)`` equal substeps (at 200 Hz, four per 20 ms period, 2 s of random
        differential thrust in a gusty wind end 1.4e-8 m from a 6400 Hz integration).
    """

    def __init__(self, params: QuadrotorParams, rate_hz: float = 200.0) -> None:
        if not (math.isfinite(rate_hz) and rate_hz >= MIN_RATE_HZ):
            raise ValueError(f"quadrotor: rate_hz={rate_hz!r} is invalid; it must be >= {MIN_RATE_HZ:g}")
        self._params = params
        vehicle = params.vehicle
        self._rate_hz = float(rate_hz)
        self._alloc = vehicle.allocation_matrix()
        self._alloc_inv = np.linalg.inv(self._alloc)
        self._legs = np.array(vehicle.leg_tips_body_m, dtype=float)
        self._disk_area_m2 = math.pi * params.rotor_radius_m**2
        self._schedules: dict[float, tuple[int, np.ndarray, np.ndarray, np.ndarray]] = {}
        self._k = (
            1.0 / vehicle.mass_kg,
            GRAVITY_MPS2,
            *vehicle.inertia_kgm2,
            *params.drag_linear_nspm,
            *params.drag_quadratic_kgpm,
        )

    @property
    def params(self) -> QuadrotorParams:
        """The physical parameters."""
        return self._params

    @property
    def rate_hz(self) -> float:
        """RK4 substep rate, Hz."""
        return self._rate_hz

    @property
    def hover_thrust_n(self) -> float:
        """Thrust of each motor in hover, ``m g / 4``, N."""
        return self._params.vehicle.hover_thrust_n

    def allocation_matrix(self) -> np.ndarray:
        """Mixer ``A`` (4, 4) of :meth:`~specfuse.core.params.VehicleModel.allocation_matrix`."""
        return self._alloc.copy()

    def motor_thrusts(self, thrust_n: float, moments_nm: np.ndarray) -> np.ndarray:
        """Motor thrusts (4,), N, for a collective thrust (N) and body moments (3,) N m, clipped to the limits.

        The exact inverse of :meth:`allocation_matrix`, then each motor clipped to ``[0, thrust_max_n]``;
        a wrench outside the attainable set is therefore only approximated (prioritising among
        the axes is the attitude controller's job).
        """
        wrench = np.concatenate(([thrust_n], np.asarray(moments_nm, dtype=float).reshape(3)))
        return np.clip(self._alloc_inv @ wrench, 0.0, self._params.vehicle.thrust_max_n)

    def hover_state(self, position_m: np.ndarray, yaw_rad: float = 0.0, soc: float = 1.0) -> np.ndarray:
        """State (18,) at rest, level, heading ``yaw_rad`` (rad), motors at hover thrust, at ``position_m`` (m)."""
        x = np.zeros(STATE_SIZE)
        x[POSITION] = np.asarray(position_m, dtype=float).reshape(3)
        x[QUATERNION] = quat_from_yaw(yaw_rad)
        x[MOTOR_THRUST] = self.hover_thrust_n
        x[SOC] = soc
        return x

    def electrical_power_w(self, thrust_n: np.ndarray) -> np.ndarray:
        """Battery power, W, for motor thrusts ``(..., 4)`` N: rotor power / drive efficiency + avionics."""
        p = self._params
        shaft = rotor_power_w(thrust_n, self._disk_area_m2, p.figure_of_merit, p.air_density_kgpm3)
        return shaft.sum(axis=-1) / p.drive_efficiency + p.avionics_power_w

    def battery_current_a(self, state: np.ndarray) -> float:
        """Battery current, A, drawn in ``state`` (from its motor thrusts and charge)."""
        power = self.electrical_power_w(state[MOTOR_THRUST])
        return float(self._params.battery.current_for_power(state[SOC], power))

    def battery_voltage_v(self, state: np.ndarray) -> float:
        """Battery terminal voltage, V, in ``state`` (sagging under the current it draws)."""
        return float(self._params.battery.terminal_voltage(state[SOC], self.battery_current_a(state)))

    def specific_force_body(self, state: np.ndarray, wind_mps: np.ndarray) -> np.ndarray:
        """What an ideal accelerometer at the CG reads (3,), m/s^2, body FLU: ``(T e_z + D_b) / m``.

        ``wind_mps`` (3,) is the world wind at the vehicle; gravity is not sensed.
        """
        p = self._params
        rot = quat_to_matrix(state[QUATERNION])
        air_body = rot.T @ (state[VELOCITY] - np.asarray(wind_mps, dtype=float))
        speed = float(np.linalg.norm(air_body))
        drag = -(np.asarray(p.drag_linear_nspm) + np.asarray(p.drag_quadratic_kgpm) * speed) * air_body
        drag[2] += float(np.sum(state[MOTOR_THRUST]))
        return drag / p.vehicle.mass_kg

    def leg_tips_world(self, state: np.ndarray) -> np.ndarray:
        """World positions (4, 3), m, of the landing-gear tips in ``state``."""
        return state[POSITION] + self._legs @ quat_to_matrix(state[QUATERNION]).T

    def step(
        self, state: np.ndarray, motor_commands_n: np.ndarray, dt_control: float, wind_fn: WindModel, t: float
    ) -> np.ndarray:
        """Propagate ``state`` over one control period holding the motor commands.

        Parameters
        ----------
        state : ndarray, shape (18,)
            State at time ``t`` (layout in the module docstring).
        motor_commands_n : ndarray, shape (4,)
            Commanded thrust of each motor, N, clipped to ``[0, thrust_max_n]`` (what the ESCs can do).
        dt_control : float
            Control period, s (0.02 at 50 Hz).
        wind_fn : callable
            ``wind_fn(times (m,), position (3,)) -> (m, 3)`` world wind, m/s (a
            :class:`~specfuse.world.wind.WindField`); a ``(1, 3)`` answer is taken as constant.
        t : float
            Time at the start of the period, s.

        Returns
        -------
        ndarray, shape (18,)
            State at ``t + dt_control``.
        """
        x = np.asarray(state, dtype=float)
        cmd = np.asarray(motor_commands_n, dtype=float)
        if x.shape != (STATE_SIZE,) or cmd.shape != (4,) or not np.isfinite(cmd).all():
            raise ValueError(f"quadrotor: step needs a ({STATE_SIZE},) state and four finite motor commands")
        n, offsets, lag, simpson = self._schedule(dt_control)
        cmd = np.minimum(np.maximum(cmd, 0.0), self._params.vehicle.thrust_max_n)
        thrust = cmd + (x[MOTOR_THRUST] - cmd) * lag  # exact first-order response at every stage time
        wind = np.broadcast_to(np.asarray(wind_fn(t + offsets, x[POSITION]), dtype=float), (2 * n + 1, 3))
        inputs = np.hstack((thrust @ self._alloc.T, wind)).tolist()
        body, h = x[:13].tolist(), dt_control / n
        for i in range(n):
            body = _rk4_substep(body, h, inputs[2 * i], inputs[2 * i + 1], inputs[2 * i + 2], self._k)
        battery = self._params.battery
        current = battery.current_for_power(x[SOC], self.electrical_power_w(thrust))
        soc = battery.step(float(x[SOC]), float(simpson @ current), dt_control)
        return np.concatenate((body, thrust[-1], [soc]))

    def _schedule(self, dt_control: float) -> tuple[int, np.ndarray, np.ndarray, np.ndarray]:
        """Substeps ``n``, the ``2n + 1`` RK4 stage offsets (s), motor lag factors and Simpson mean weights.

        Cached per control period; ``lag[j] = exp(-offset_j / tau)`` (column) and
        ``simpson @ f`` is the composite-Simpson mean of ``f`` over the period.
        """
        if dt_control not in self._schedules:
            if not (math.isfinite(dt_control) and dt_control > 0.0):
                raise ValueError(f"quadrotor: dt_control={dt_control!r} must be finite and > 0")
            n = max(math.ceil(dt_control * self._rate_hz - 1e-9), 1)
            offsets = np.arange(2 * n + 1) * (0.5 * dt_control / n)
            lag = np.exp(-offsets / self._params.vehicle.motor_time_constant_s)[:, None]
            simpson = np.full(2 * n + 1, 2.0)
            simpson[1::2] = 4.0
            simpson[[0, -1]] = 1.0
            self._schedules[dt_control] = (n, offsets, lag, simpson / (6.0 * n))
        return self._schedules[dt_control]


class Quadrotor:
    """The simulated quadrotor as a :class:`~specfuse.core.interfaces.Plant`: one state, stepped in the wind."""

    def __init__(self, params: QuadrotorParams, rate_hz: float = 200.0) -> None:
        self.dynamics = QuadrotorDynamics(params, rate_hz)
        self._x = self.dynamics.hover_state(np.zeros(3))

    @property
    def vehicle(self) -> VehicleModel:
        return self.dynamics.params.vehicle

    @property
    def state_vector(self) -> np.ndarray:
        """The full state (18,) (layout in the module docstring), a copy."""
        return self._x.copy()

    @property
    def body(self) -> RigidBodyState:
        return rigid_body_state(self._x)

    def reset(self, position_m: np.ndarray, velocity_mps: np.ndarray, yaw_rad: float, battery_soc: float = 1.0) -> None:
        """Level at ``position_m`` heading ``yaw_rad``, moving at ``velocity_mps``, motors at hover thrust."""
        self._x = self.dynamics.hover_state(position_m, yaw_rad=yaw_rad, soc=battery_soc)
        self._x[VELOCITY] = np.asarray(velocity_mps, dtype=float)

    def step(self, motor_thrusts_n: np.ndarray, dt_s: float, wind: WindModel, t_s: float) -> None:
        self._x = self.dynamics.step(self._x, motor_thrusts_n, dt_s, wind, t_s)

    def specific_force_body(self, wind_mps: np.ndarray) -> np.ndarray:
        return self.dynamics.specific_force_body(self._x, wind_mps)

    def battery_voltage_v(self) -> float:
        return self.dynamics.battery_voltage_v(self._x)
