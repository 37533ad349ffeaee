"""Failure forensics: why a trial did not land inside the envelope, read from its own log, with the evidence.

:func:`diagnose` looks at what a trial recorded (its :class:`~specfuse.sim.trial.TrialLog`, the
supervisor's phase changes with their rules, the touchdown) and names one
:class:`FailureClass`, with the numbers and times that show it (world time, s, as the phase
changes'). It never looks at the faults injected: a class is what the log shows, so a trial made
to fail by a gust is classed ``wind_shear`` only if the wind the UAV met passed the limit.

The rules, checked in this order (the first that holds wins; the others that hold are listed in
the evidence's ``also``). Causes come before the symptoms they produce: a gust saturates the
motors and carries the tag out of view, a tilting deck makes the stack wave off, so the gust or
the deck is named, not the saturation or the wave-off.

1. ``battery``: the supervisor acted on the battery (the landing hurried at ``battery_min_v``, or
   a ditch at ``battery_critical_v``). An empty pack ends any flight, whatever the sea did.
2. ``wind_shear``: the true wind at the UAV over ``gust_mps`` (15 m/s) in the final approach;
   without a touchdown, only while the UAV was down in ``descend`` or ``touchdown`` (a gust at
   the hold height, while the stack waited there, did not stop a landing under way).
   It pushes the vehicle itself, so it comes before what it causes (saturation, tag loss, a
   drift off the pad, a touchdown outside the envelope).
3. ``deck_inclination``: the true deck inclination over ``inclination_max_rad`` (35 deg) in the
   final approach: no touchdown is allowed there (the supervisor waves off).
4. ``deck_resonance``: over ``resonance_fraction`` of the power of the pad's vertical acceleration
   above ``resonance_hz`` (3 Hz) in the final approach: motion the wave-frequency forecast
   cannot follow, which spoils the forecast check and the contact.
5. ``position_loss``: the UAV lost position control: a ditch on the geofence or the wind's push
   beyond the vehicle's authority, or a crash (upside down, or its state not finite).
6. ``thrust_saturation``: the motors at a thrust limit for ``saturation_s`` (0.5 s) or more at a
   stretch, starting close to the deck (``descend``, ``touchdown``). Saturation can swing the
   camera off the tag, never the reverse, so it comes before tag loss.
7. ``tag_loss``: the camera saw no tag for ``tag_lost_s`` (1 s) or more at a stretch, starting
   close to the deck.
8. ``confidence_hold`` (no touchdown only): the stack declined to land on a forecast it did not
   trust: ``p_conf`` under its threshold (a hover), the forecast check holding a descent back (a
   logged hold), or the forecast's realised errors over the supervisor's limits for at least
   ``unvouched_fraction`` of the cycles over the pad (``track``, ``descend``), so that it never
   let the descent begin.
9. ``envelope`` (a touchdown only): the touchdown broke the success envelope; the class is written
   ``envelope: deviation+attitude`` with the criteria it broke.
10. ``timeout`` (no touchdown only): the patience ran out with none of the above shown: the
    stack waited (for a calm deck, a settled track, a hold-off that cleared) and the time was up.

The final approach: for a touchdown, the last attempt (from the last entry into ``descend`` that
did not come from ``touchdown``, to the contact); otherwise the flight from its first entry into
the landing phases (``track``) on. A flight that never got over the pad had no final approach: its
wind is not wind shear (a wind that keeps the UAV from the pad is a position loss or a timeout), and
the deck rules read its whole flight.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING

import numpy as np
from scipy import signal

from specfuse.control.supervisor import SupervisorConfig
from specfuse.core.config import Fraction, Positive, PositiveOrInf, config
from specfuse.sim.touchdown import Touchdown

if TYPE_CHECKING:
    from specfuse.sim.trial import TrialLog

__all__ = ["RULES", "Diagnosis", "FailureClass", "ForensicLimits", "diagnose", "resonance_fraction"]


class FailureClass(str, Enum):
    """Why a trial failed (the string values appear in results; the module docstring's rules)."""

    BATTERY = "battery"
    WIND_SHEAR = "wind_shear"
    DECK_INCLINATION = "deck_inclination"
    DECK_RESONANCE = "deck_resonance"
    POSITION_LOSS = "position_loss"
    THRUST_SATURATION = "thrust_saturation"
    TAG_LOSS = "tag_loss"
    CONFIDENCE_HOLD = "confidence_hold"
    ENVELOPE = "envelope"
    TIMEOUT = "timeout"


_SUPERVISOR = SupervisorConfig()


@config
class ForensicLimits:
    """Where each class begins (SI, rad): the paper's figures (15 m/s, 3 Hz) and the supervisor's defaults
    (35 deg, 0.5 s of saturation, 1 s without the tag, ``p_conf`` 0.80)."""

    gust_mps: Positive = 15.0
    inclination_max_rad: Positive = _SUPERVISOR.inclination_max_rad
    resonance_hz: Positive = 3.0
    resonance_fraction: Fraction = 0.5
    resonance_min_s: Positive = 2.0
    """The shortest stretch of log a spectrum is taken over (shorter final approaches use the flight's last this many s)."""
    saturation_s: Positive = _SUPERVISOR.saturation_s
    tag_lost_s: Positive = _SUPERVISOR.tag_lost_s
    p_conf_min: Fraction = _SUPERVISOR.p_conf_min
    forecast_max: tuple[PositiveOrInf, PositiveOrInf, PositiveOrInf] = (
        _SUPERVISOR.forecast_horizontal_max_m, _SUPERVISOR.forecast_vertical_max_m, _SUPERVISOR.forecast_tilt_max_rad)
    """The forecast check's limits on its realised errors: pad horizontal and vertical (m), deck tilt (rad)."""
    unvouched_fraction: Fraction = 0.5


@dataclass(frozen=True)
class Diagnosis:
    """A trial's failure class (None for a success) and its evidence (empty for a success)."""

    failure_class: str | None
    evidence: dict = field(default_factory=dict)


_CLOSE = ("descend", "touchdown")
_LANDING = ("track", "descend", "touchdown")


@dataclass(frozen=True)
class _Flight:
    """What the rules read: the log, the events, the touchdown, and the final approach's first cycle."""

    log: TrialLog
    events: Sequence[dict]
    touchdown: Touchdown | None
    outcome: str
    start: int
    approached: bool
    """Whether there was a final approach (a touchdown, or a cycle in the landing phases)."""

    @property
    def dt(self) -> float:
        """The control period, s (0 for a log of one cycle: nothing in it lasted)."""
        t = self.log.t_s
        return float(np.median(np.diff(t))) if len(t) > 1 else 0.0


def _final_approach_start(phase: np.ndarray, touched: bool) -> int | None:
    """The first cycle of the final approach (the module docstring); None if there was none."""
    if touched:
        prev = np.concatenate([[""], phase[:-1]])
        entries = np.flatnonzero((phase == "descend") & (prev != "descend") & (prev != "touchdown"))
        return int(entries[-1]) if entries.size else 0
    landing = np.flatnonzero(np.isin(phase, _LANDING))
    return int(landing[0]) if landing.size else None


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """The stretches ``[start, stop)`` where ``flags`` is true."""
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist()))


def _t(f: _Flight, i: int) -> float:
    return round(float(f.log.t_s[i]), 3)


def _battery(f: _Flight, lim: ForensicLimits) -> dict | None:
    acted = [e for e in f.events if e["rule"] == "battery"]
    if not acted:
        return None
    v = f.log.battery_v
    i = int(np.argmin(v)) if len(v) else None
    return {"event": acted[-1]["reason"], "t_s": acted[-1]["t_s"],
            "min_battery_v": None if i is None else round(float(v[i]), 2),
            "min_at_t_s": None if i is None else _t(f, i)}  # fmt: skip


def _wind_shear(f: _Flight, lim: ForensicLimits) -> dict | None:
    if not f.approached:
        return None
    speed = np.linalg.norm(f.log.wind_mps[f.start:], axis=1)
    if f.touchdown is None:  # only where a landing was under way
        speed = np.where(np.isin(np.asarray(f.log.phase[f.start:]), _CLOSE), speed, 0.0)
    over = np.flatnonzero(speed > lim.gust_mps)
    if not over.size:
        return None
    peak = int(np.argmax(speed))
    return {"peak_wind_mps": round(float(speed[peak]), 2), "peak_t_s": _t(f, f.start + peak),
            "first_over_t_s": _t(f, f.start + int(over[0])), "seconds_over": round(over.size * f.dt, 2),
            "phase_at_peak": f.log.phase[f.start + peak], "limit_mps": lim.gust_mps}  # fmt: skip


def _inclination(f: _Flight, lim: ForensicLimits) -> dict | None:
    normal_z = np.clip(f.log.deck_normal[f.start:, 2], -1.0, 1.0)
    incl = np.arccos(normal_z)
    if not incl.size or incl.max() <= lim.inclination_max_rad:
        return None
    peak = int(np.argmax(incl))
    over = np.flatnonzero(incl > lim.inclination_max_rad)
    return {"max_inclination_deg": round(math.degrees(float(incl[peak])), 1), "max_at_t_s": _t(f, f.start + peak),
            "first_over_t_s": _t(f, f.start + int(over[0])), "limit_deg": round(math.degrees(lim.inclination_max_rad), 1)}


def resonance_fraction(accel_z_mps2: np.ndarray, dt_s: float, above_hz: float) -> tuple[float, float]:
    """The share of a vertical acceleration's power (its mean removed) above ``above_hz``, and the
    frequency of the largest peak there, Hz. The high part is the signal through a zero-phase
    8th-order Butterworth high-pass (within 0.3 % of full power from 1.5 times the corner), so a
    window shorter than a wave period still splits its power right; the peak is the high part's
    periodogram maximum."""
    x = np.asarray(accel_z_mps2, float) - float(np.mean(accel_z_mps2))
    total = float(np.mean(x * x))
    if total <= 0.0:
        return 0.0, math.nan
    high = signal.sosfiltfilt(signal.butter(8, above_hz, "highpass", fs=1.0 / dt_s, output="sos"), x)
    freq, power = signal.periodogram(high, fs=1.0 / dt_s, window="hann")
    return float(np.mean(high * high)) / total, float(freq[np.argmax(power)])


def _resonance(f: _Flight, lim: ForensicLimits) -> dict | None:
    n = len(f.log.t_s)
    if f.dt <= 0.0 or n < (n_min := int(math.ceil(lim.resonance_min_s / f.dt))):
        return None
    start = min(f.start, n - n_min)
    share, peak_hz = resonance_fraction(f.log.pad_accel_mps2[start:, 2], f.dt, lim.resonance_hz)
    if share <= lim.resonance_fraction:
        return None
    return {"power_fraction_above_hz": round(share, 3), "above_hz": lim.resonance_hz, "peak_hz": round(peak_hz, 2),
            "from_t_s": _t(f, start), "to_t_s": _t(f, n - 1), "limit_fraction": lim.resonance_fraction}  # fmt: skip


def _position_loss(f: _Flight, lim: ForensicLimits) -> dict | None:
    ditch = [e for e in f.events if e["rule"] == "position" and e["to"] == "ditch"]
    if not ditch and f.outcome != "crash":
        return None
    off = np.linalg.norm((f.log.uav_m - f.log.pad_m)[:, :2], axis=1)
    far = int(np.argmax(off)) if off.size else None
    out = {"event": ditch[-1]["reason"] if ditch else "crash", "t_s": ditch[-1]["t_s"] if ditch else _t(f, -1)}
    if far is not None:
        out |= {"max_distance_from_pad_m": round(float(off[far]), 2), "max_at_t_s": _t(f, far)}
    return out


def _longest_close_run(f: _Flight, flags: np.ndarray) -> tuple[int, int] | None:
    """The longest stretch of ``flags`` in the final approach that starts close to the deck."""
    phase = f.log.phase
    runs = [(a + f.start, b + f.start) for a, b in _runs(flags[f.start:]) if phase[a + f.start] in _CLOSE]
    return max(runs, key=lambda r: r[1] - r[0], default=None)


def _saturation(f: _Flight, lim: ForensicLimits) -> dict | None:
    run = _longest_close_run(f, f.log.saturated)
    if run is None or (run[1] - run[0]) * f.dt < lim.saturation_s:
        return None
    return {"longest_s": round((run[1] - run[0]) * f.dt, 2), "from_t_s": _t(f, run[0]), "phase": f.log.phase[run[0]],
            "limit_s": lim.saturation_s}  # fmt: skip


def _tag_loss(f: _Flight, lim: ForensicLimits) -> dict | None:
    run = _longest_close_run(f, ~f.log.tag_seen)
    if run is None or (run[1] - run[0]) * f.dt < lim.tag_lost_s:
        return None
    return {"longest_unseen_s": round((run[1] - run[0]) * f.dt, 2), "from_t_s": _t(f, run[0]),
            "phase": f.log.phase[run[0]], "limit_s": lim.tag_lost_s}  # fmt: skip


def _confidence(f: _Flight, lim: ForensicLimits) -> dict | None:
    if f.touchdown is not None:
        return None
    hovers = [e for e in f.events if e["rule"] == "confidence"]
    checks = [e for e in f.events if e["rule"] == "forecast"]
    over_pad = np.isin(np.asarray(f.log.phase), ("track", "descend"))
    errors = np.asarray(f.log.forecast_errors, float).reshape(-1, 3)[over_pad]
    unvouched = (errors > np.array(lim.forecast_max)).any(axis=1) if errors.size else np.zeros(0, bool)
    never_vouched = unvouched.size > 0 and unvouched.mean() >= lim.unvouched_fraction
    if not hovers and not checks and not never_vouched:
        return None
    p = f.log.p_conf
    low = int(np.argmin(p)) if len(p) else None
    finite = errors[np.isfinite(errors).all(axis=1)]
    median = np.median(finite, axis=0) if finite.size else None
    last = (max(hovers + checks, key=lambda e: e["t_s"])["reason"] if hovers or checks
            else "the forecast's realised errors over the forecast check's limits")  # fmt: skip
    return {"confidence_hovers": len(hovers), "forecast_holds": len(checks), "last": last,
            "seconds_over_the_pad_unvouched": round(float(unvouched.sum()) * f.dt, 2),
            "share_over_the_pad_unvouched": round(float(unvouched.mean()), 3) if unvouched.size else None,
            "median_forecast_errors": None if median is None else
            {"horizontal_m": round(float(median[0]), 4), "vertical_m": round(float(median[1]), 4),
             "tilt_deg": round(math.degrees(float(median[2])), 2)},
            "forecast_limits": {"horizontal_m": lim.forecast_max[0], "vertical_m": lim.forecast_max[1],
                                "tilt_deg": round(math.degrees(lim.forecast_max[2]), 2)},
            "min_p_conf": None if low is None else round(float(p[low]), 3),
            "min_at_t_s": None if low is None else _t(f, low),
            "seconds_under_p_conf_min": round(float(np.sum(p < lim.p_conf_min)) * f.dt, 2),
            "p_conf_min": lim.p_conf_min}  # fmt: skip


def _envelope(f: _Flight, lim: ForensicLimits) -> dict | None:
    td = f.touchdown
    if td is None or td.success:
        return None
    return {"criteria": list(td.failed_on), "t_s": round(td.t_s, 3), "deviation_cm": round(td.deviation_m * 100.0, 2),
            "attitude_error_deg": round(math.degrees(td.attitude_error_rad), 2),
            "normal_speed_mps": round(td.normal_speed_mps, 3)}  # fmt: skip


def _timeout(f: _Flight, lim: ForensicLimits) -> dict | None:
    if f.touchdown is not None:
        return None
    rules: dict[str, int] = {}
    for e in f.events:
        rules[e["rule"]] = rules.get(e["rule"], 0) + 1
    t = f.log.t_s
    return {"outcome": f.outcome, "last_phase": f.log.phase[-1] if len(t) else None,
            "flight_s": round(float(t[-1] - t[0] + f.dt), 2) if len(t) else 0.0, "events_by_rule": rules}  # fmt: skip


RULES = (
    (FailureClass.BATTERY, _battery),
    (FailureClass.WIND_SHEAR, _wind_shear),
    (FailureClass.DECK_INCLINATION, _inclination),
    (FailureClass.DECK_RESONANCE, _resonance),
    (FailureClass.POSITION_LOSS, _position_loss),
    (FailureClass.THRUST_SATURATION, _saturation),
    (FailureClass.TAG_LOSS, _tag_loss),
    (FailureClass.CONFIDENCE_HOLD, _confidence),
    (FailureClass.ENVELOPE, _envelope),
    (FailureClass.TIMEOUT, _timeout),
)
"""The rules in the order they are checked (the module docstring says why this order)."""


def diagnose(log: TrialLog, events: Sequence[dict], touchdown: Touchdown | None, outcome: str,
             limits: ForensicLimits = ForensicLimits()) -> Diagnosis:  # fmt: skip
    """The failure class of a trial from its log, phase changes (with ``rule``), touchdown and outcome
    (the :class:`~specfuse.sim.trial.Outcome` value); ``Diagnosis(None, {})`` for a success."""
    if touchdown is not None and touchdown.success:
        return Diagnosis(None, {})
    start = _final_approach_start(np.asarray(log.phase), touchdown is not None)
    flight = _Flight(log, events, touchdown, outcome, start or 0, start is not None)
    found = [(cls, ev) for cls, rule in RULES if (ev := rule(flight, limits)) is not None]
    cls, evidence = found[0]  # timeout or envelope always holds
    name = cls.value if cls is not FailureClass.ENVELOPE else "envelope: " + "+".join(touchdown.failed_on)
    also = [c.value for c, _ in found[1:] if c not in (FailureClass.ENVELOPE, FailureClass.TIMEOUT)]
    approach_t = _t(flight, flight.start) if flight.approached and len(log.t_s) else None
    return Diagnosis(name, {"class": cls.value, **evidence, "final_approach_from_t_s": approach_t, "also": also})
