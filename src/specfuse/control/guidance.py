"""Landing guidance: from the flight phase and the pad's forecast to the controller's reference.

The reference over the controller's horizon (times ``t + k dt``) is the forecast pad position
plus an offset that each phase moves toward its own target at a limited speed:

    p_ref(tau) = pad_xy(tau) + o_xy(tau) + b(tau) g n_xy(tau),   z_ref(tau) = base_z(tau) + h(tau)

* ``o_xy`` is the horizontal offset from the pad: the start offset shrinking along a straight
  line at ``approach_speed_mps`` during ``approach``, flown level at the start height (never
  below the hold height) so the heaving deck cannot rise into the path; zero afterwards,
  when ``track`` lowers to the hold height (a stack with a planner flies the HPO-RRT* plan
  in ``approach`` instead).
* ``h`` is the height of the CG above ``base_z``: the hold height in ``track`` (``hold_height_m``,
  or higher where the measured heave needs it: :meth:`Guidance.hold_height`),
  ``final_height_m`` in ``descend`` (``stage_height_m`` until the supervisor has a landable window
  forecast at the contact, the ``stage`` of :meth:`Guidance.reference`), below the deck by ``touchdown_overshoot_m`` (so contact
  surely happens) in ``touchdown``, ``hover_height_m`` and ``wave_off_height_m`` in those phases
  (raised with the hold height where the heave needs it).
* ``base_z`` blends the pad's mean height (the trend: no waves) into its forecast height
  while descending, so the UAV follows the heave only close to the deck; the blend weight
  ``b`` also moves at a limited rate.
* ``b g n_xy`` is the aim: success is judged by the CG's foot *along the deck normal* ``n``, and
  at contact the CG is the gear height ``g`` from the deck along ``n``, so a CG vertically above
  the pad would land ``g sin(inclination)`` off it, toward the deck's uphill side (with the
  touchdown timed for a deck rolled toward the UAV's lean into the wind, also the side the wind
  pushes it). With the heave blend the aim moves to the point ``g n`` from the pad (and the
  supervisor's horizontal error is measured from there too).

The velocity and acceleration references follow by differentiating along the horizon.
A calm touchdown moment: the descent from the final height takes ``T_d`` (the reference's
descent plus ``contact_lag_s``, the UAV's measured lag behind it); the window is calm when, at
``t + T_d``, the predicted mismatch (the angle between the deck normal and the thrust axis the
UAV will need then: along ``a_pad - a_ext + g e_z``, the pad's forecast acceleration less the
estimated external acceleration of the wind) and the pad acceleration are both small and no
moment within ``calm_lookahead_s`` after it is clearly calmer. With ``p_conf`` below
``timing_p_conf`` the forecast is not trusted for timing and the current mismatch decides instead.
During the committed descent the supervisor keeps checking the same mismatch, and the
horizontal error, at the predicted contact (``time_to_contact_s``) and holds off when either
has grown. In the last ``align_clearance_m`` the thrust axis
is kept inside a cone about the predicted deck normal that narrows from
``align_start_angle_rad`` to ``align_angle_rad`` at contact, so the UAV meets the deck nearly
square to it while giving up its lean into the wind gradually (the drift that costs is small).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from specfuse.control.supervisor import Phase
from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.config import Positive, config
from specfuse.core.numerics import uniform_gradient


@config
class GuidanceConfig:
    """Heights (CG above the pad surface, m), speeds (m/s) and calm-window thresholds.

    ``contact_lag_s`` 0.145 s: how much later than the reference's descent the gear meets the deck
    (the UAV trails its reference down), the median over the landings of paper-sim seeds 1-200 of
    the time from the final height to contact less the reference's own 0.63 s. The calm window and
    the contact checks look at the deck that much after the reference's contact
    (``docs/decisions/0020-contact-lag.md``).

    ``stage_height_m`` 0.9 m: where a descent waits for a landable window, low enough that the
    lowering on to the final height, the settling and the committed descent (about 1.9 s) stay
    within the forecast's reach of a window (``docs/decisions/0110-quiescent-windows.md``).

    ``hold_heave_sigmas`` 4: the gear at the hold clears the pad's mean height by that many of its
    measured heave standard deviations plus ``deck_margin_m``, so a crest the forecast misses does
    not reach it (Rayleigh crests: one in ``exp(8)`` ~ 3000 exceeds it;
    ``docs/decisions/0003-hold-clears-the-crests.md``).
    """

    hold_height_m: Positive = 1.5
    final_height_m: Positive = 0.50
    hover_height_m: Positive = 2.0
    wave_off_height_m: Positive = 3.5
    approach_speed_mps: Positive = 2.0
    approach_accel_mps2: Positive = 0.8
    descent_speed_mps: Positive = 0.5
    touchdown_speed_mps: Positive = 0.6
    climb_speed_mps: Positive = 1.5
    touchdown_overshoot_m: Positive = 0.10
    blend_time_s: Positive = 1.5
    deck_margin_m: Positive = 0.15
    calm_mismatch_rad: Positive = math.radians(10.0)
    calm_accel_mps2: Positive = 2.0
    calm_lookahead_s: Positive = 0.35
    timing_p_conf: Positive = 0.9
    align_clearance_m: Positive = 0.12
    align_angle_rad: Positive = math.radians(6.0)
    align_start_angle_rad: Positive = math.radians(10.0)
    contact_lag_s: Positive = 0.145
    hold_tolerance_m: Positive = 0.3
    final_tolerance_m: Positive = 0.04
    hold_decel_mps2: Positive = 2.0
    ditch_distance_m: Positive = 10.0
    ditch_descent_mps: Positive = 0.5
    hold_heave_sigmas: Positive = 4.0
    stage_height_m: Positive = 0.9


@dataclass(frozen=True)
class PadOutlook:
    """The pad over the horizon, in the UAV's frame (tag offset applied), at ``times_s`` (M,).

    ``position_m``/``velocity_mps``/``accel_mps2`` (M, 3) world ENU; ``mean_position_m`` (M, 3)
    the mean track; ``normal`` (M, 3) unit deck normal; ``inclination_rad`` (M,);
    ``std_m`` (M, 3); ``heading_rad`` the vessel's heading now; ``p_conf`` the predictor's;
    ``heave_std_m`` the pad's measured heave standard deviation (NaN: not known).
    """

    times_s: np.ndarray
    position_m: np.ndarray
    velocity_mps: np.ndarray
    accel_mps2: np.ndarray
    mean_position_m: np.ndarray
    normal: np.ndarray
    inclination_rad: np.ndarray
    std_m: np.ndarray
    heading_rad: float
    p_conf: float
    heave_std_m: float = math.nan


@dataclass(frozen=True)
class Reference:
    """What the controller tracks: ``state`` (N+1, 6) [p, v], ``accel_mps2`` (N, 3), ``z_min_m`` (N+1,),
    ``yaw_rad``, and an optional thrust-axis limit ``(unit normal, angle rad)``."""

    state: np.ndarray
    accel_mps2: np.ndarray
    z_min_m: np.ndarray
    yaw_rad: float
    thrust_axis_limit: tuple[np.ndarray, float] | None


def _toward(value: np.ndarray, target: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Move ``value`` toward ``target`` by at most ``step`` (along the straight line, vectors last axis)."""
    delta = np.asarray(target, float) - value
    dist = np.linalg.norm(delta, axis=-1, keepdims=True)
    frac = np.minimum(1.0, step[..., None] / np.maximum(dist, 1e-12))
    return value + frac * delta


def _trapezoid_speed(speed: float, dist: float, v_max: float, accel: float, dt: float) -> float:
    """Next speed of a trapezoidal profile: speed up at ``accel`` to ``v_max``, slow down to stop at ``dist``."""
    return max(0.0, min(v_max, speed + accel * dt, math.sqrt(2.0 * accel * max(dist, 0.0))))


def _trapezoid_travel(speed: float, dist: float, v_max: float, accel: float, steps: np.ndarray) -> np.ndarray:
    """Distance covered after each of the ``steps`` (s) along the same profile, starting at 0."""
    out, done = [0.0], 0.0
    for dt in steps.tolist():  # plain floats: a Python loop over numpy scalars costs 3x more
        speed = _trapezoid_speed(speed, dist - done, v_max, accel, dt)
        done = min(done + speed * dt, dist)
        out.append(done)
    return np.array(out)


class Guidance:
    """Stateful reference generator: the offset, height and heave blend carry from cycle to cycle.

    Parameters
    ----------
    config : heights, speeds, thresholds.
    gear_height_m : height of the CG above the landing-gear tips when level, m.
    """

    def __init__(self, config: GuidanceConfig, gear_height_m: float) -> None:
        self.config = config
        self.gear_height_m = float(gear_height_m)
        self._offset_xy: np.ndarray | None = None
        self._height = 0.0
        self._blend = 0.0
        self._t_last: float | None = None
        self._fixed: np.ndarray | None = None  # where a hold or a ditch is flown to, world ENU
        self._fixed_ref: np.ndarray | None = None  # the reference's position now in a ditch

    def start(self, uav_position_m: np.ndarray, pad: PadOutlook) -> None:
        """Begin the approach from where the UAV is now."""
        rel = np.asarray(uav_position_m, float) - pad.mean_position_m[0]
        self._offset_xy = rel[:2].copy()
        self._height = float(rel[2])
        self._start_height = max(self._height, self.hold_height(pad))
        self._blend = 0.0
        self._speed = 0.0
        self._t_last = float(pad.times_s[0])

    def hold_height(self, pad: PadOutlook) -> float:
        """The CG's hold height above the pad's mean, m: ``hold_height_m``, or where the gear clears
        ``hold_heave_sigmas`` heave standard deviations plus ``deck_margin_m`` if that is higher."""
        c = self.config
        crest = c.hold_heave_sigmas * pad.heave_std_m
        if not math.isfinite(crest):
            return c.hold_height_m
        return max(c.hold_height_m, self.gear_height_m + c.deck_margin_m + crest)

    def _targets(self, phase: Phase, pad: PadOutlook, stage: bool = False) -> tuple[float, float, float]:
        """(height target m, height speed m/s, blend target) for a phase (``stage``: a descent waiting for its window)."""
        c = self.config
        if phase is Phase.DESCEND and stage:
            return max(c.stage_height_m, c.final_height_m), c.descent_speed_mps, 1.0
        if phase is Phase.APPROACH:
            return self._start_height, c.approach_speed_mps, 0.0
        if phase is Phase.TRACK:
            return self.hold_height(pad), c.climb_speed_mps, 0.0
        if phase is Phase.DESCEND:
            return c.final_height_m, c.descent_speed_mps, 1.0
        if phase is Phase.TOUCHDOWN:
            return self.gear_height_m - c.touchdown_overshoot_m, c.touchdown_speed_mps, 1.0
        if phase is Phase.HOVER:
            return max(c.hover_height_m, self.hold_height(pad)), c.climb_speed_mps, 0.0
        # wave-off (landed is never asked): as high above the crests as its height is above the fixed hold's
        return self.hold_height(pad) + c.wave_off_height_m - c.hold_height_m, c.climb_speed_mps, 0.0

    def hold(self, position_m: np.ndarray, velocity_mps: np.ndarray) -> None:
        """Hold from now on at the point where braking at ``hold_decel_mps2`` from this state stops."""
        v = np.asarray(velocity_mps, float)
        self._fixed = np.asarray(position_m, float) + v * np.linalg.norm(v) / (2.0 * self.config.hold_decel_mps2)

    def ditch(self, position_m: np.ndarray, pad: PadOutlook) -> None:
        """Ditch from now on: up to the hold height if lower (clear of the heaving deck), out to ``ditch_distance_m``
        from the pad (on the UAV's side of it), then down into the water."""
        p = np.asarray(position_m, float)
        away = p[:2] - pad.mean_position_m[0, :2]
        distance = float(np.linalg.norm(away))
        direction = away / distance if distance > 1e-6 else np.array([math.cos(pad.heading_rad + 0.5 * math.pi),
                                                                       math.sin(pad.heading_rad + 0.5 * math.pi)])  # fmt: skip
        xy = pad.mean_position_m[0, :2] + direction * max(distance, self.config.ditch_distance_m)
        self._fixed = np.array([xy[0], xy[1], max(p[2], float(pad.mean_position_m[0, 2]) + self.hold_height(pad))])
        self._fixed_ref = p.copy()
        self._t_last = float(pad.times_s[0])

    def _fixed_reference(self, phase: Phase, pad: PadOutlook, horizon: int) -> Reference:
        """A hold at its point, or a ditch: to its point at the approach speed, then down at ``ditch_descent_mps``."""
        c = self.config
        t = pad.times_s[: horizon + 1]
        tau = t - t[0]
        if phase is Phase.HOLD:
            ref_p = np.broadcast_to(self._fixed, (t.size, 3))
            z_min = pad.position_m[: t.size, 2] + self.gear_height_m + c.deck_margin_m
        else:
            dt_now = max(float(t[0]) - self._t_last, 0.0)
            self._t_last = float(t[0])
            self._fixed_ref = self._ditch_step(self._fixed_ref, dt_now)
            ref_p = np.array([self._fixed_ref])
            for step in np.diff(tau):
                ref_p = np.vstack([ref_p, self._ditch_step(ref_p[-1], float(step))])
            z_min = np.full(t.size, -np.inf)
        dt = float(t[1] - t[0])
        ref_v = uniform_gradient(np.asarray(ref_p, float), dt)
        return Reference(np.hstack([ref_p, ref_v]), np.zeros((t.size - 1, 3)), z_min, pad.heading_rad, None)

    def _ditch_step(self, p: np.ndarray, dt: float) -> np.ndarray:
        """The ditch reference ``dt`` later: straight up to the ditch point's height, level toward it, then straight down."""
        c = self.config
        target = self._fixed
        clear = float(np.linalg.norm(p[:2] - target[:2])) < c.hold_tolerance_m
        if not clear and p[2] < target[2]:
            return np.array([p[0], p[1], min(p[2] + c.approach_speed_mps * dt, target[2])])
        xy = _toward(p[:2], target[:2], np.array(c.approach_speed_mps * dt))
        clear = float(np.linalg.norm(xy - target[:2])) < c.hold_tolerance_m
        z = p[2] - c.ditch_descent_mps * dt if clear else p[2]
        return np.array([xy[0], xy[1], z])

    def reference(self, phase: Phase, pad: PadOutlook, horizon: int, clearance_m: float = math.inf,
                  stage: bool = False) -> Reference:  # fmt: skip
        """The reference at the first ``horizon + 1`` outlook times, advancing the internal state to ``times_s[0]``.

        ``clearance_m`` is the UAV's estimated gear clearance above the pad now (m): the thrust-axis
        cone of the touchdown acts on the UAV's own height, not on its reference's (which leads it
        down by ~0.2 s). ``stage``: a ``descend`` stops at ``stage_height_m`` (no landable window yet).
        """
        if phase in (Phase.HOLD, Phase.DITCH):
            if self._fixed is None:
                raise ValueError(f"guidance: call {'hold' if phase is Phase.HOLD else 'ditch'}() before a {phase.value} reference")
            return self._fixed_reference(phase, pad, horizon)
        if self._offset_xy is None:
            raise ValueError("guidance: call start() before reference()")
        c = self.config
        t = pad.times_s[: horizon + 1]
        dt_now = max(float(t[0]) - self._t_last, 0.0)
        tau = t - t[0]
        h_target, h_speed, b_target = self._targets(phase, pad, stage)
        if h_target > self._height:
            h_speed = max(h_speed, c.climb_speed_mps)  # a hold-off climbs away from a rising deck at full speed
        v_max = c.approach_speed_mps if phase is Phase.APPROACH else c.climb_speed_mps
        # Advance the carried state to now, then extrapolate it along the horizon by the same rule;
        # the horizontal offset follows a trapezoidal speed profile (approach_accel_mps2, v_max).
        a = c.approach_accel_mps2
        dist = float(np.linalg.norm(self._offset_xy))
        self._speed = _trapezoid_speed(self._speed, dist, v_max, a, dt_now)
        self._offset_xy = _toward(self._offset_xy, np.zeros(2), np.array(self._speed * dt_now))
        self._height = float(_toward(np.array([self._height]), np.array([h_target]), np.array(h_speed * dt_now))[0])
        self._blend += float(np.clip(b_target - self._blend, -dt_now / c.blend_time_s, dt_now / c.blend_time_s))
        self._t_last = float(t[0])
        travel = _trapezoid_travel(self._speed, float(np.linalg.norm(self._offset_xy)), v_max, a, np.diff(tau))
        offset = _toward(np.broadcast_to(self._offset_xy, (t.size, 2)), np.zeros(2), travel)
        height = _toward(np.full((t.size, 1), self._height), np.array([h_target]), h_speed * tau)[:, 0]
        ramp = tau / c.blend_time_s
        if b_target >= self._blend:
            blend = np.minimum(self._blend + ramp, b_target)
        else:
            blend = np.maximum(self._blend - ramp, b_target)
        pos = pad.position_m[: t.size]
        base_z = blend * pos[:, 2] + (1.0 - blend) * pad.mean_position_m[: t.size, 2]
        ref_p = np.column_stack([pos[:, :2] + offset + self._aim_xy(pad.normal[: t.size], blend), base_z + height])
        dt = float(t[1] - t[0])
        ref_v = uniform_gradient(ref_p, dt)
        acc = pad.accel_mps2[: t.size].copy()
        acc[:, 2] *= blend
        z_min = pos[:, 2] + self.gear_height_m + c.deck_margin_m
        if phase is Phase.TOUCHDOWN:
            z_min = np.full(t.size, -np.inf)
        limit = None
        if phase is Phase.TOUCHDOWN and clearance_m < c.align_clearance_m:
            # The cone narrows linearly to align_angle_rad at contact from align_start_angle_rad.
            frac = max(clearance_m, 0.0) / c.align_clearance_m
            limit = (pad.normal[min(2, t.size - 1)], c.align_angle_rad + frac * (c.align_start_angle_rad - c.align_angle_rad))
        return Reference(np.hstack([ref_p, ref_v]), acc[:-1], z_min, pad.heading_rad, limit)

    def _aim_xy(self, normal: np.ndarray, blend: np.ndarray) -> np.ndarray:
        """Horizontal shift (K, 2) of the CG target for deck normals (K, 3) and heave blends (K,) (module docstring)."""
        return (blend * self.gear_height_m)[:, None] * normal[:, :2]

    def aim_offset_xy(self, pad: PadOutlook) -> np.ndarray:
        """Where the CG is aimed now, horizontally from the pad (2,), m: what the horizontal error is measured from."""
        return self._aim_xy(pad.normal[:1], np.array([self._blend]))[0]

    def at_hold_point(self, uav_position_m: np.ndarray, pad: PadOutlook) -> bool:
        """Horizontally within ``hold_tolerance_m`` of the mean pad (the approach is flown level)."""
        offset = np.asarray(uav_position_m)[:2] - pad.mean_position_m[0, :2]
        return bool(np.linalg.norm(offset) <= self.config.hold_tolerance_m)

    def at_final_height(self, uav_position_m: np.ndarray, pad: PadOutlook) -> bool:
        """The reference has reached the final height and the UAV is within ``final_tolerance_m`` of it."""
        c = self.config
        there = abs(self._height - c.final_height_m) < 1e-6
        actual = float(uav_position_m[2] - pad.position_m[0, 2])
        return there and self._blend >= 1.0 - 1e-9 and abs(actual - c.final_height_m) <= c.final_tolerance_m

    def lowering_time_s(self) -> float:
        """Time the reference takes from its height now down to the final height at ``descent_speed_mps``, s."""
        c = self.config
        return max(self._height - c.final_height_m, 0.0) / c.descent_speed_mps

    def descent_time_s(self) -> float:
        """Time the committed descent takes from the final height to contact, s."""
        c = self.config
        return self.time_to_contact_s(c.final_height_m - self.gear_height_m)

    def time_to_contact_s(self, clearance_m: float) -> float:
        """Time to contact from a gear clearance (m) in the committed descent, s."""
        c = self.config
        return max(clearance_m, 0.0) / c.touchdown_speed_mps + c.contact_lag_s

    def mismatch_rad(self, pad: PadOutlook, external_accel_mps2: np.ndarray) -> np.ndarray:
        """Angle (M,) between the deck normal and the thrust axis the UAV needs to move with the pad.

        The needed axis is along ``a_pad - a_ext + g e_z`` (``external_accel_mps2`` world, the wind's
        estimated push): what matters at contact is how the UAV must lean then, not the deck's
        inclination from the vertical alone.
        """
        need = pad.accel_mps2 - np.asarray(external_accel_mps2, float) + np.array([0.0, 0.0, GRAVITY_MPS2])
        need /= np.linalg.norm(need, axis=1, keepdims=True)
        return np.arccos(np.clip(np.sum(pad.normal * need, axis=1), -1.0, 1.0))

    def calm_window(self, pad: PadOutlook, mismatch_rad: np.ndarray) -> bool:
        """Whether starting the committed descent now meets the deck at a calm moment (module docstring).

        ``mismatch_rad`` (M,) is :meth:`mismatch_rad` of this outlook (the caller has it already).
        """
        c = self.config
        mismatch = mismatch_rad
        if pad.p_conf < c.timing_p_conf:
            return bool(mismatch[0] <= c.calm_mismatch_rad)
        tau = pad.times_s - pad.times_s[0]
        t_arrive = self.descent_time_s()
        window = (tau >= t_arrive - 1e-9) & (tau <= t_arrive + c.calm_lookahead_s + 1e-9)
        if not window.any():
            return False
        score = (
            (mismatch / c.calm_mismatch_rad) ** 2
            + (np.linalg.norm(pad.accel_mps2, axis=1) / c.calm_accel_mps2) ** 2
        )
        first = int(np.argmax(window))
        return bool(score[first] <= 1.0 and score[first] <= score[window].min() + 0.3)
