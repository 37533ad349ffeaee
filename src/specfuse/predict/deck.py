"""From the raw deck stream to 6-DoF and landing-pad forecasts, for any SignalPredictor.

Cleaning happens once, here, so every method sees the same input:

* time: samples snap to a uniform clock; duplicate and out-of-order timestamps are dropped,
  missing ticks become NaN ticks (the predictor propagates through them), and a gap longer
  than ``reset_gap_s`` restarts the predictor cold;
* values: NaN/inf channels are missing; a spike whose residual against a quadratic fitted to
  the last six samples exceeds ``gate`` times that residual's running mean absolute value is
  rejected (white noise of sigma gives a residual of ~1.5 sigma, so the default gate of 6
  rejects 10-sigma spikes and almost nothing else); a channel that repeats its value exactly
  for ``frozen_s`` is a stuck sensor (a noisy sensor never does) and is missing until it moves;
* frames: the IMU's attitude and GNSS give the CG position (lever arm removed) and the
  unwrapped heading; the gyro's body rates become Euler rates; the accelerometer's specific
  force becomes the CG's acceleration in the world (``R f - g``, less the lever arm's
  ``alpha x r + w x (w x r)``, ``alpha`` from the gyro's change over one tick);
* trend: an exponentially weighted least-squares line (time constant ``trend_tau_s``) removes
  the forward motion from x and y and the course from the heading, an exponentially weighted
  mean the level of height, roll and pitch; the predictor sees the residual oscillation in
  the track frame (surge, sway, heave, roll, pitch, yaw). Rates and accelerations have zero
  mean in a seaway, so a long running mean removes the gyro's and accelerometer's biases.
  A predictor learns each tick's residual about the trend of that tick, and the trend moves a
  little with the waves it takes in; a forecast therefore adds the trend as it will be at each
  time, given the predicted residuals on the way (``consistent_trend``; ``_Trend.shift``), not
  as it is now.

Confidence ``p_conf`` in [0, 1] is the product of three factors (docs/prediction.md):
freshness ``exp(-max(0, age - 0.1 s) / 2 s)`` of the last accepted sample, innovation
consistency ``exp(-max(0, NIS - 1.5) / 2)`` with NIS the predictor's normalised squared
innovation averaged over 2 s and over heave, roll and pitch, and the share of recent samples
that passed the spike gate. It is 0 until the predictor is ready.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from specfuse.core.conventions import DOF_NAMES, GRAVITY_MPS2
from specfuse.core.geometry import euler_elements, euler_rotation, euler_to_matrix
from specfuse.core.interfaces import SignalPredictor
from specfuse.core.messages import DeckSample
from specfuse.core.params import DeckGeometry
from specfuse.predict.base import NotReadyError

__all__ = ["PLAUSIBLE_LIMITS", "DeckForecast", "DeckPredictor", "MeanPadTrack", "StreamStats"]

_LANDING_CHANNELS = np.array([2, 3, 4])  # heave, roll, pitch: what decides a touchdown
_GATE_TAPS = 6
_tap_times = np.arange(-_GATE_TAPS + 1, 1.0)
_GATE_WEIGHTS = np.array([1.0, 1.0, 1.0]) @ np.linalg.pinv(np.vander(_tap_times, 3, increasing=True))
"""One-step extrapolation of a quadratic least-squares fit to the last ``_GATE_TAPS`` samples."""
_MAX_REJECTS = 10
_NAN_XYZ = (math.nan, math.nan, math.nan)
_GRAVITY_XYZ = (0.0, 0.0, GRAVITY_MPS2)
PLAUSIBLE_LIMITS = (math.pi, math.pi, 2.0 * math.pi, 10.0, 10.0, 10.0, 100.0, 100.0, 100.0, 1e7, 1e7, 1e4)
"""Largest magnitude a deck unit can report per channel (rad, rad/s, m/s^2, m): roll and pitch a half turn,
the heading a full one, body rates 10 rad/s, specific force about 10 g, positions within 10,000 km (1e4 m
up). Anything beyond is a corrupt sample, not motion: the spike gate, which needs a run of clean samples
to judge by, cannot be relied on to catch it."""
_TRENDED = np.array([True, True, False, False, False, True])
"""Channels with a trend (forward motion in x, y; course changes in heading); the others have a level."""
_SHIFT_STEP_S = 0.1  # grid of the trend's expected movement over a forecast (see _Trend.shift)
_SHIFT_HORIZON_S = 10.0  # ... out to here; held beyond


@dataclass(frozen=True)
class DeckForecast:
    """Forecast at absolute times ``times_s`` (m,).

    ``dof_mean``/``dof_std`` (m, 6): surge, sway, heave (m, track frame, about the mean
    track) and roll, pitch, yaw (rad, yaw about the mean heading). ``cg_mean`` (m, 3) and
    ``attitude_mean`` (m, 3): the same with the trend put back, i.e. the CG in world ENU (m)
    and roll, pitch, absolute heading (rad); ``dof_std`` applies to them too.
    ``pad_mean``/``pad_std`` (m, 3): the pad centre in world ENU (m). ``p_conf`` at issue time.
    ``deck_normal`` (m, 3): the deck's unit normal in world ENU, from ``attitude_mean``.
    """

    times_s: np.ndarray
    dof_mean: np.ndarray
    dof_std: np.ndarray
    cg_mean: np.ndarray
    attitude_mean: np.ndarray
    pad_mean: np.ndarray
    pad_std: np.ndarray
    p_conf: float
    deck_normal: np.ndarray

    def to_pandas(self):
        """The forecast as a pandas DataFrame, one row per time: the DoF and the pad with their std, the normal."""
        import pandas as pd

        columns = {"t_s": self.times_s}
        units = ("m", "m", "m", "rad", "rad", "rad")
        for i, (name, unit) in enumerate(zip(DOF_NAMES, units)):
            columns[f"{name}_{unit}"] = self.dof_mean[:, i]
            columns[f"{name}_std_{unit}"] = self.dof_std[:, i]
        for i, axis in enumerate("xyz"):
            columns[f"pad_{axis}_m"] = self.pad_mean[:, i]
            columns[f"pad_{axis}_std_m"] = self.pad_std[:, i]
        for i, axis in enumerate("xyz"):
            columns[f"normal_{axis}"] = self.deck_normal[:, i]
        return pd.DataFrame(columns)


@dataclass
class StreamStats:
    """Counts of what the cleaner did with the stream."""

    samples: int = 0
    accepted: int = 0
    bad_time: int = 0
    duplicate_or_out_of_order: int = 0
    missing_ticks: int = 0
    spikes: int = 0
    frozen: int = 0
    resets: int = 0
    gaps_over_1s: int = 0
    """Silences of the stream longer than 1 s, those that reset the predictor included."""
    longest_gap_s: float = 0.0
    """The longest of those silences (time between the samples on either side), s."""
    out_of_range: int = 0
    """Samples with a channel beyond what a deck unit can report (it is then missing)."""

    def to_dict(self) -> dict:
        return dict(self.__dict__)


class _Trend:
    """Exponentially weighted least-squares line per channel: ``level + slope (t - t0)``.

    Its sums are plain floats, one list per sum over the six channels: it runs every tick on six
    numbers, where numpy's per-call cost was most of the time (the same operations in the same
    order, so the same results).
    """

    def __init__(self, tau_s: float, sloped: np.ndarray) -> None:
        self.tau_s = tau_s
        self.sloped = [bool(v) for v in sloped]  # fit a line (True) or only a level (False)
        self._sloped = np.array(self.sloped)
        self.s = [[0.0] * 6 for _ in range(5)]  # w, wt, wtt, wy, wty
        self.t0: float | None = None
        self._decay: tuple[float, float] = (math.nan, math.nan)  # (dt, exp(-dt / tau)) last used
        self._coef_values: tuple[list[float], list[float]] | None = None  # cache of the solve, as floats
        self._coef: tuple[np.ndarray, np.ndarray] | None = None  # ... and as arrays, made when asked for

    def add(self, t: float, y: list[float], dt: float) -> None:
        if self.t0 is None:
            self.t0 = t
        if self._decay[0] != dt:
            self._decay = (dt, math.exp(-dt / self.tau_s))
        decay = self._decay[1]
        x = t - self.t0
        xx = x * x
        w, wt, wtt, wy, wty = self.s
        for i, v in enumerate(y):
            ok = math.isfinite(v)
            yy = v if ok else 0.0
            w[i] = w[i] * decay + (1.0 if ok else 0.0)
            wt[i] = wt[i] * decay + (x if ok else 0.0)
            wtt[i] = wtt[i] * decay + (xx if ok else 0.0)
            wy[i] = wy[i] * decay + yy
            wty[i] = wty[i] * decay + x * yy
        self._coef_values = self._coef = None

    def _coefficients(self) -> tuple[np.ndarray, np.ndarray]:
        """``(level, slope)`` (6,) each, solved once per sample (a cycle evaluates the trend often)."""
        if self._coef is None:
            level, slope = self._coefficient_values()
            self._coef = (np.array(level), np.array(slope))
        return self._coef

    def _coefficient_values(self) -> tuple[list[float], list[float]]:
        """:meth:`_coefficients` as plain floats (what the per-tick path reads)."""
        if self._coef_values is None:
            level, slope = [], []
            for w, wt, wtt, wy, wty, sloped in zip(*self.s, self.sloped):
                det = w * wtt - wt * wt
                well_posed = det > 1e-9 * max(w * wtt, 1e-300)
                b = (w * wty - wt * wy) / det if well_posed and sloped else 0.0
                slope.append(b)
                level.append((wy - b * wt) / max(w, 1e-300))
            self._coef_values = (level, slope)
        return self._coef_values

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """Trend at times ``t``: ``(len(t), 6)``; a single sample's level until a slope is known."""
        level, slope = self._coefficients()
        x = np.atleast_1d(t)[:, None] - (self.t0 or 0.0)
        return level + slope * x

    def values_at(self, t: float) -> list[float]:
        """The trend at one time ``t``, six floats: ``self(np.array([t]))[0]`` without the arrays."""
        level, slope = self._coefficient_values()
        x = t - (self.t0 or 0.0)
        return [a + b * x for a, b in zip(level, slope)]

    def shift(self, t_last: float, dt: float, ticks: np.ndarray, resid: np.ndarray) -> np.ndarray:
        """How far the trend will have moved at ``t_last + ticks * dt`` once those ticks are in, ``(K + 1, 6)``
        with the present (no movement) first.

        ``ticks`` (K,) are whole ticks ahead on an even grid (``ticks[0]`` its step) and ``resid``
        (K, 6) the residual expected about the present trend there; each grid step stands for
        its ticks at the step's mean residual. A predictor learns the residual about the trend
        of each moment, so its forecast at ``t + h`` is about the trend as it will be then, not as
        it is now: this is the difference (the trend chases the waves a little).
        """
        q = float(ticks[0])
        decay = math.exp(-dt / self.tau_s)
        x = t_last + ticks * dt - (self.t0 or 0.0)
        xc = x[:, None]
        mean_r = np.empty_like(resid)  # each grid step's mean residual: its two ends averaged (the first, its own)
        mean_r[0] = resid[0] + resid[0]
        np.add(resid[:-1], resid[1:], out=mean_r[1:])
        mean_r *= 0.5
        bq = decay ** (-ticks)[:, None] * q  # weights are relative to the last grid point below
        bqx = bq * xc
        # one running sum for all five: the weight, its moments in time, the residual's (column by column)
        sums = np.cumsum(np.hstack([bq, bqx, bq * (x * x)[:, None], bq * mean_r, bqx * mean_r]), axis=0)
        ahead = decay ** ticks[:, None]
        now = np.array(self.s[:3])  # w, wt, wtt (6 each)
        w = ahead * (now[0] + sums[:, 0:1])
        wt = ahead * (now[1] + sums[:, 1:2])
        wtt = ahead * (now[2] + sums[:, 2:3])
        r = ahead * sums[:, 3:9]
        xr = ahead * sums[:, 9:15]
        det = w * wtt - wt * wt
        sloped = self._sloped & (det > 1e-9 * np.maximum(w * wtt, 1e-300))
        db = np.where(sloped, (w * xr - wt * r) / np.where(sloped, det, 1.0), 0.0)
        da = (r - db * wt) / np.maximum(w, 1e-300)
        out = np.zeros((ticks.size + 1, 6))
        np.add(da, db * xc, out=out[1:])
        return out


@dataclass(frozen=True)
class MeanPadTrack:
    """The pad centre on the vessel's mean track, frozen at one instant: callable ``times (K,) -> (K, 3)``.

    Each DoF is ``level + slope (t - t0)`` (the predictor's trend, no waves) and the pad is
    ``pad_offset_m`` rotated by the trend's attitude. A snapshot, so a planning call's goal stays
    where it was when the call began, whatever the predictor takes in meanwhile.
    """

    level: np.ndarray
    slope: np.ndarray
    t0: float
    pad_offset_m: np.ndarray

    def __call__(self, times_s: np.ndarray) -> np.ndarray:
        trend = self.level + self.slope * (np.atleast_1d(np.asarray(times_s, float))[:, None] - self.t0)
        rot = euler_to_matrix(trend[:, 3], trend[:, 4], trend[:, 5])
        return trend[:, :3] + np.einsum("nij,j->ni", rot, self.pad_offset_m)


class DeckPredictor:
    """Raw deck samples in, 6-DoF and pad forecasts out, through any :class:`SignalPredictor`.

    Parameters
    ----------
    make_method : factory ``dt_s -> SignalPredictor`` (called again after a reset).
    geometry : pad and sensor lever arms.
    rate_hz : the clock samples snap to (the deck IMU rate).
    """

    def __init__(
        self,
        make_method,
        geometry: DeckGeometry,
        rate_hz: float = 50.0,
        trend_tau_s: float = 120.0,
        gate: float = 6.0,
        reset_gap_s: float = 60.0,
        frozen_s: float = 0.5,
        consistent_trend: bool = True,
    ) -> None:
        self.make_method = make_method
        self.geometry = geometry
        self._imu_offset = [float(x) for x in geometry.imu_offset_m]
        self._pad_offset = np.asarray(geometry.pad_offset_m, float)
        rx, ry, rz = self._pad_offset.tolist()
        self._pad_skew = np.array([[0.0, -rz, ry], [rz, 0.0, -rx], [-ry, rx, 0.0]])  # [r_pad]x
        self.dt_s = 1.0 / rate_hz
        self.trend_tau_s = trend_tau_s
        self.gate = gate
        self.reset_gap_s = reset_gap_s
        self.consistent_trend = consistent_trend
        self._frozen_ticks = max(2, int(round(frozen_s * rate_hz)))
        self._shift_step = max(1, int(round(_SHIFT_STEP_S / self.dt_s)))  # ticks per trend-shift grid point
        self._shift_grids: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self.stats = StreamStats()
        self._reset()

    def _reset(self) -> None:
        self.method: SignalPredictor = self.make_method(self.dt_s)
        self._trend = _Trend(self.trend_tau_s, _TRENDED)
        self._t0: float | None = None
        self._tick = -1
        self._last_good_t = -np.inf
        self._heading = None
        # The spike gate's state per channel (6 DoF, 3 rates, 3 accelerations); plain lists, as the
        # gate runs every tick on 12 numbers (numpy's per-call cost would dominate).
        self._window = np.full((_GATE_TAPS, 12), np.nan)  # recent values
        self._filled = [0] * 12  # consecutive valid ticks in the window
        self._rejects = [0] * 12
        self._resid_scale = [math.nan] * 12
        self._inertial_mean = [math.nan] * 6  # running means of the rates and accelerations (their biases)
        self._inertial_count = [0] * 6
        self._last_gyro: tuple[float, list[float]] | None = None
        self._last_raw = [math.nan] * 12
        self._repeats = [0] * 12  # ticks each channel has repeated its value exactly
        self._nis = 1.0
        self._spike_rate = 0.0

    # -- input ----------------------------------------------------------------------------
    def update(self, sample: DeckSample) -> None:
        """One deck IMU/GNSS sample, as it arrives; a channel beyond :data:`PLAUSIBLE_LIMITS` is missing."""
        channels = sample.channels()
        if any(not abs(v) <= lim for v, lim in zip(channels, PLAUSIBLE_LIMITS) if v == v):  # NaN is missing already
            self.stats.out_of_range += 1
            channels = [v if abs(v) <= lim else math.nan for v, lim in zip(channels, PLAUSIBLE_LIMITS)]
        self._update_values(sample.t_s, self._observe(sample.t_s, channels))

    def update_dof(self, t: float, dof: np.ndarray, rate: np.ndarray | None = None,
                   accel: np.ndarray | None = None) -> None:  # fmt: skip
        """One sample already in DoF form: CG position x, y, z (world, m), roll, pitch,
        heading (rad, absolute), NaN where absent; ``rate`` roll/pitch/heading rates (rad/s);
        ``accel`` the CG's acceleration, world ENU (m/s^2)."""
        values = np.asarray(dof, float).tolist()
        values += _NAN_XYZ if rate is None else np.asarray(rate, float)[-3:].tolist()
        values += _NAN_XYZ if accel is None else np.asarray(accel, float).tolist()
        self._update_values(t, values)

    def _update_values(self, t: float, values: list[float]) -> None:
        """One sample as twelve plain floats (DoF, Euler rates, world acceleration): the clock, then :meth:`_ingest`."""
        self.stats.samples += 1
        if not math.isfinite(t):
            self.stats.bad_time += 1
            return
        if self._t0 is None:
            self._t0 = t
        tick = int(round((t - self._t0) / self.dt_s))
        if tick <= self._tick:
            self.stats.duplicate_or_out_of_order += 1
            return
        gap = tick - self._tick - 1
        if gap * self.dt_s > 1.0:
            self.stats.gaps_over_1s += 1
            self.stats.longest_gap_s = max(self.stats.longest_gap_s, (gap + 1) * self.dt_s)
        if gap * self.dt_s > self.reset_gap_s:
            self.stats.resets += 1
            self._reset()
            self._t0, tick, gap = t, 0, 0
        if gap:
            self._filled = [0] * 12  # the spike gate's window is no longer contiguous
            nan6 = np.full(6, np.nan)
            for _ in range(gap):
                self.stats.missing_ticks += 1
                self._tick += 1
                self.method.update(nan6, nan6)
        self._tick = tick
        self._ingest(tick, values)

    def _ingest(self, tick: int, values: list[float]) -> None:
        """One tick's twelve values (DoF, Euler rates, world acceleration), its clock already checked:
        the gate, the trend, the biases, then the method."""
        values[5] = self._unwrap_heading(values[5])
        clean = self._gate(values)
        t_tick = self._t0 + tick * self.dt_s
        if any(map(math.isfinite, clean[:6])):
            self._last_good_t = t_tick
            self.stats.accepted += 1
        self._trend.add(t_tick, clean[:6], self.dt_s)
        trend = self._trend.values_at(t_tick)
        y = _to_track([a - b for a, b in zip(clean[:6], trend)], trend[5])
        # The biases: a running mean, the plain mean of all samples until it spans trend_tau_s.
        floor = self.dt_s / self.trend_tau_s
        count, mean, unbiased = self._inertial_count, self._inertial_mean, []
        for i, v in enumerate(clean[6:]):
            if math.isfinite(v):
                count[i] += 1
                start = v if count[i] == 1 else mean[i]
                mean[i] = start + max(floor, 1.0 / count[i]) * (v - start)
            unbiased.append(v - mean[i])
        rates = list(_NAN_XYZ) + unbiased[:3]
        accels = _to_track(unbiased[3:], trend[5]) + list(_NAN_XYZ)
        self.method.update(np.array(y), np.array(rates), np.array(accels))
        seen = [x for x in self.method.innovation()[_LANDING_CHANNELS].tolist() if x == x]  # NaN: not measured
        if seen:
            total = 0.0
            for x in seen:  # left to right, as numpy sums a few numbers (Python 3.12's sum() compensates)
                total += x
            mean_nis = min(total / len(seen), 100.0)
            self._nis += (1.0 - math.exp(-self.dt_s / 2.0)) * (mean_nis - self._nis)

    def update_many(self, t_s: np.ndarray, channels: np.ndarray) -> None:
        """Samples ``(n,)`` times and ``(n, 12)`` channels (the order of :meth:`DeckSample.channels`) in arrival
        order, leaving the state :meth:`update` leaves taking them one by one: a history in one call.

        Runs of clean samples (every channel finite and within :data:`PLAUSIBLE_LIMITS`, on consecutive
        ticks) go through the frame maths as arrays, with the same operations in the same order (so the
        same bits), and the rest of the cleaning tick by tick; any other sample goes through :meth:`update`.
        """
        t = np.asarray(t_s, float).reshape(-1)
        v = np.asarray(channels, float).reshape(t.size, 12)
        clean = np.isfinite(t) & (np.abs(v) <= np.array(PLAUSIBLE_LIMITS)).all(axis=1)
        i, n = 0, t.size
        while i < n:
            run = self._clean_run(t[i:], clean[i:])
            if run == 0:
                self.update(DeckSample.from_channels(float(t[i]), v[i]))
                i += 1
                continue
            self._update_run(t[i : i + run], v[i : i + run])
            i += run

    def _clean_run(self, t: np.ndarray, clean: np.ndarray) -> int:
        """How many of the leading samples are clean and fall on the ticks right after the latest one."""
        n = int(np.argmin(clean)) if not clean.all() else clean.size
        if n == 0:
            return 0
        t0 = t[0] if self._t0 is None else self._t0
        ticks = np.round((t[:n] - t0) / self.dt_s)
        consecutive = ticks == self._tick + 1 + np.arange(n)
        return int(np.argmin(consecutive)) if not consecutive.all() else n

    def _update_run(self, t: np.ndarray, v: np.ndarray) -> None:
        """:meth:`update` of clean samples on consecutive ticks (see :meth:`update_many`)."""
        m = t.size
        if self._t0 is None:
            self._t0 = float(t[0])
        att, gyro, force, gnss = v[:, 0:3], v[:, 3:6], v[:, 6:9], v[:, 9:12]
        r = self._imu_offset
        trig = lambda f, x: np.fromiter(map(f, x.tolist()), float, count=m)  # noqa: E731 (libm, as the per-sample path)
        cos = [trig(math.cos, att[:, k]) for k in range(3)]
        sin = [trig(math.sin, att[:, k]) for k in range(3)]
        e = euler_elements(cos[0], sin[0], cos[1], sin[1], cos[2], sin[2])
        rotate = lambda x, y, z: [e[0] * x + e[1] * y + e[2] * z, e[3] * x + e[4] * y + e[5] * z,  # noqa: E731
                                  e[6] * x + e[7] * y + e[8] * z]  # fmt: skip
        lever_cg = rotate(r[0], r[1], r[2])
        cg = [gnss[:, k] - lever_cg[k] for k in range(3)]
        # alpha from the gyro's change over the last tick, the first against the sample before the run
        last = self._last_gyro
        prev_t = np.concatenate(([math.nan if last is None else last[0]], t[:-1]))
        prev_g = np.vstack([[_NAN_XYZ if last is None else last[1]], gyro[:-1]])
        step = t - prev_t
        near = (step > 0.0) & (step <= 1.5 * self.dt_s)
        alpha = [np.where(near, (gyro[:, k] - prev_g[:, k]) / np.where(near, step, 1.0), math.nan) for k in range(3)]
        g = [gyro[:, k] for k in range(3)]
        wr = _cross(g, r)
        lever = [a + b for a, b in zip(_cross(alpha, r), _cross(g, wr))]
        accel = rotate(*[force[:, k] - lever[k] for k in range(3)])
        accel = [a - b for a, b in zip(accel, _GRAVITY_XYZ)]
        sf, cf, ct = sin[0], cos[0], cos[1]
        tt = trig(math.tan, att[:, 1])
        euler_rate = [g[0] + (g[1] * sf + g[2] * cf) * tt, g[1] * cf - g[2] * sf, (g[1] * sf + g[2] * cf) / ct]
        rows = np.column_stack(cg + [att] + euler_rate + accel)
        self._last_gyro = (float(t[-1]), gyro[-1].tolist())
        self.stats.samples += m
        done = 0
        while done < m:
            done += self._ingest_run(rows[done:])
            if done < m:  # a tick the gate must judge on its own (a spike, a frozen channel)
                self._tick += 1
                self._ingest(self._tick, rows[done].tolist())
                done += 1

    def _ingest_run(self, rows: np.ndarray) -> int:
        """:meth:`_ingest` of the leading ticks of ``rows`` (m, 12) that the gate passes whole, channel by
        channel over time (plain floats, the per-tick operations in their order); returns how many."""
        m = rows.shape[0]
        if m == 0 or any(self._rejects):
            return 0
        heading, unwrapped = self._heading, []
        for h in rows[:, 5].tolist():
            if heading is not None:
                h = heading + (h - heading + math.pi) % (2.0 * math.pi) - math.pi
            heading = h
            unwrapped.append(h)
        values = rows.copy()
        values[:, 5] = unwrapped
        # frozen channels: the tick a channel's repeats would reach frozen_s goes through _gate
        prev = np.vstack([np.array(self._last_raw)[None, :], values[:-1]])
        same = values == prev
        idx = np.arange(m)[:, None]
        last_change = np.maximum.accumulate(np.where(same, -1, idx), axis=0)
        repeats = np.where(last_change >= 0, idx - last_change, np.array(self._repeats)[None, :] + idx + 1)
        judge = (repeats >= self._frozen_ticks).any(axis=1) | ~np.isfinite(values).all(axis=1)  # e.g. alpha after a gap
        n = int(np.argmax(judge)) if judge.any() else m
        # the gate: each tick's quadratic extrapolation from the window as it stands then (no spike: the values)
        window = np.vstack([self._window, values[:n]])
        preds = [(_GATE_WEIGHTS @ window[k : k + _GATE_TAPS]).tolist() for k in range(n)]
        gate, scales, columns = self.gate, [], values[:n].T.tolist()
        for i in range(12):
            sc, filled, path, column = self._resid_scale[i], self._filled[i], [], columns[i]
            for k in range(n):
                resid = abs(column[k] - preds[k][i]) if filled >= _GATE_TAPS else 0.0
                if filled >= _GATE_TAPS:
                    if math.isfinite(sc) and resid > gate * sc:
                        n = k  # a spike: this tick goes through _gate
                        break
                    if not math.isfinite(sc):
                        sc = resid
                    else:
                        cap = gate * sc
                        sc += 0.02 * ((cap if cap != cap or resid > cap else resid) - sc)
                sc = sc if (sc != sc or sc >= 1e-9) else 1e-9
                filled += 1
                path.append(sc)
            scales.append(path)
        if n == 0:
            return 0
        self._heading = unwrapped[n - 1]
        self._repeats = repeats[n - 1].astype(int).tolist()
        self._last_raw = values[n - 1].tolist()
        self._window = window[n : n + _GATE_TAPS].copy()
        self._resid_scale = [path[n - 1] for path in scales]
        self._filled = [f + n for f in self._filled]
        for _ in range(n):
            self._spike_rate += 0.01 * (0.0 - self._spike_rate)
        first = self._tick + 1
        self._tick += n
        self.stats.accepted += n
        self._last_good_t = self._t0 + self._tick * self.dt_s
        self._ingest_values(first, values[:n])
        return n

    def _ingest_values(self, first_tick: int, clean: np.ndarray) -> None:
        """The trend, the biases and the method for gated ticks ``first_tick ..`` with every value finite."""
        n, trend = clean.shape[0], self._trend
        t_ticks = [self._t0 + k * self.dt_s for k in range(first_tick, first_tick + n)]
        if trend.t0 is None:
            trend.t0 = t_ticks[0]
        if trend._decay[0] != self.dt_s:
            trend._decay = (self.dt_s, math.exp(-self.dt_s / trend.tau_s))
        decay = trend._decay[1]
        xs = [t - trend.t0 for t in t_ticks]
        xxs = [x * x for x in xs]
        columns = clean[:, :6].T.tolist()
        terms = ([1.0] * n, xs, xxs, None, None)  # what each sum adds per tick (wy, wty: the channel's own)
        sums = []  # w, wt, wtt, wy, wty after each tick, (n, 6) each
        for which, s in enumerate(trend.s):
            out = []
            for i in range(6):
                acc, path = s[i], []
                add = terms[which] if which < 3 else columns[i] if which == 3 else [x * v for x, v in zip(xs, columns[i])]
                for a in add:
                    acc = acc * decay + a
                    path.append(acc)
                s[i] = acc
                out.append(path)
            sums.append(np.array(out).T)
        w, wt, wtt, wy, wty = sums
        det = w * wtt - wt * wt
        well_posed = (det > 1e-9 * np.maximum(w * wtt, 1e-300)) & np.array(trend.sloped)
        slope = np.where(well_posed, (w * wty - wt * wy) / np.where(well_posed, det, 1.0), 0.0)
        level = (wy - slope * wt) / np.maximum(w, 1e-300)
        trend._coef_values, trend._coef = (level[-1].tolist(), slope[-1].tolist()), None
        at = level + slope * np.array(xs)[:, None]
        c = np.fromiter(map(math.cos, at[:, 5].tolist()), float, count=n)
        s_ = np.fromiter(map(math.sin, at[:, 5].tolist()), float, count=n)
        resid = clean[:, :6] - at
        y = resid.copy()
        y[:, 0] = c * resid[:, 0] + s_ * resid[:, 1]
        y[:, 1] = -s_ * resid[:, 0] + c * resid[:, 1]
        floor = self.dt_s / self.trend_tau_s
        unbiased = np.empty((n, 6))
        for i in range(6):
            count, mean, path = self._inertial_count[i], self._inertial_mean[i], []
            for v in clean[:, 6 + i].tolist():
                count += 1
                start = v if count == 1 else mean
                mean = start + max(floor, 1.0 / count) * (v - start)
                path.append(v - mean)
            self._inertial_count[i], self._inertial_mean[i] = count, mean
            unbiased[:, i] = path
        rates = np.full((n, 6), math.nan)
        rates[:, 3:] = unbiased[:, :3]
        accels = np.full((n, 6), math.nan)
        accels[:, 0] = c * unbiased[:, 3] + s_ * unbiased[:, 4]
        accels[:, 1] = -s_ * unbiased[:, 3] + c * unbiased[:, 4]
        accels[:, 2] = unbiased[:, 5]
        gain = 1.0 - math.exp(-self.dt_s / 2.0)
        for k in range(n):
            self.method.update(y[k].copy(), rates[k].copy(), accels[k].copy())
            seen = [x for x in self.method.innovation()[_LANDING_CHANNELS].tolist() if x == x]
            if seen:
                total = 0.0
                for x in seen:
                    total += x
                self._nis += gain * (min(total / len(seen), 100.0) - self._nis)

    def _observe(self, t: float, v: list[float]) -> list[float]:
        """IMU sample -> twelve floats: CG position, attitude, Euler rates from the gyro's body rates, and
        the CG's world acceleration from the specific force (plain floats: numpy's per-call cost would
        dominate on twelve numbers a tick)."""
        att, gyro, force, gnss = v[0:3], v[3:6], v[6:9], v[9:12]
        r = self._imu_offset
        rotate = euler_rotation(att)
        cg = [a - b for a, b in zip(gnss, rotate(r))]
        # alpha from the gyro's change over the last tick (its bias cancels); unknown after a gap
        alpha = _NAN_XYZ
        last = self._last_gyro
        if last is not None and 0.0 < t - last[0] <= 1.5 * self.dt_s:
            alpha = [(a - b) / (t - last[0]) for a, b in zip(gyro, last[1])]
        if all(map(math.isfinite, gyro)) and math.isfinite(t):
            self._last_gyro = (t, gyro)
        # An inf channel or a missing attitude leaves NaN (missing), as it should.
        lever = [a + b for a, b in zip(_cross(alpha, r), _cross(gyro, _cross(gyro, r)))]
        accel = [a - b for a, b in zip(rotate([f - q for f, q in zip(force, lever)]), _GRAVITY_XYZ)]
        phi, theta = att[0], att[1]
        sf, cf = (math.sin(phi), math.cos(phi)) if math.isfinite(phi) else (math.nan, math.nan)
        tt, ct = (math.tan(theta), math.cos(theta)) if math.isfinite(theta) else (math.nan, math.nan)
        euler_rate = [
            gyro[0] + (gyro[1] * sf + gyro[2] * cf) * tt,
            gyro[1] * cf - gyro[2] * sf,
            (gyro[1] * sf + gyro[2] * cf) / ct,
        ]
        return cg + att + euler_rate + accel

    def _unwrap_heading(self, heading: float) -> float:
        """The heading (rad) made continuous with the last finite one (NaN stays NaN)."""
        if not math.isfinite(heading):
            return heading
        if self._heading is not None:
            heading = self._heading + (heading - self._heading + math.pi) % (2.0 * math.pi) - math.pi
        self._heading = heading
        return heading

    def _gate(self, values: list[float]) -> list[float]:
        """Reject spikes: residual against a quadratic fitted to the last samples of each channel.

        A rejected sample is replaced in the window by its prediction; after
        ``_MAX_REJECTS`` rejections in a row the channel restarts (a real step, not a spike).
        A frozen channel (the same value for ``frozen_s``) is missing first. The residual scale
        is the running mean absolute residual of every judged sample, clipped at the threshold
        (winsorised): spikes cannot inflate it, and rejections cannot shrink it.
        """
        repeats = [n + 1 if a == b else 0 for a, b, n in zip(values, self._last_raw, self._repeats)]
        self._repeats, self._last_raw = repeats, values
        if max(repeats) >= self._frozen_ticks:
            self.stats.frozen += 1
            values = [math.nan if n >= self._frozen_ticks else a for a, n in zip(values, repeats)]
        buf = self._window
        pred = (_GATE_WEIGHTS @ buf).tolist()
        gate, scale, filled, rejects = self.gate, self._resid_scale, self._filled, self._rejects
        row, out, any_spike, dof_spike = [], [], False, False
        for i in range(12):
            x, p, sc = values[i], pred[i], scale[i]
            resid = abs(x - p)
            learn = filled[i] >= _GATE_TAPS and math.isfinite(x)
            spike = learn and math.isfinite(sc) and resid > gate * sc and rejects[i] < _MAX_REJECTS
            if learn:
                if not math.isfinite(sc):
                    sc = resid
                else:
                    cap = gate * sc
                    sc += 0.02 * ((cap if cap != cap or resid > cap else resid) - sc)  # np.minimum: NaN wins
            scale[i] = sc if (sc != sc or sc >= 1e-9) else 1e-9  # np.maximum: NaN wins
            ok = not spike and math.isfinite(x)
            row.append(x if ok else (p if spike else math.nan))
            out.append(math.nan if spike else x)
            filled[i] = 1 if (ok and rejects[i] >= _MAX_REJECTS) else (filled[i] + 1 if (ok or spike) else 0)
            rejects[i] = rejects[i] + 1 if spike else 0
            any_spike |= spike
            dof_spike |= spike and i < 6
        buf[:-1] = buf[1:]
        buf[-1] = row
        self.stats.spikes += int(any_spike)
        self._spike_rate += 0.01 * (float(dof_spike) - self._spike_rate)
        return out

    # -- output ---------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        return self.method.ready

    @property
    def t_last(self) -> float:
        """Time of the latest tick, s."""
        return (self._t0 or 0.0) + self._tick * self.dt_s

    def p_conf(self, now_s: float | None = None) -> float:
        """Confidence in [0, 1] that the forecast can be trusted (see the module docstring).

        ``now_s`` is the caller's clock (default: the latest tick); data that stopped arriving
        ages from there, so a silent sensor lowers confidence even without new samples.
        """
        if not self.ready:
            return 0.0
        age = (self.t_last if now_s is None else max(now_s, self.t_last)) - self._last_good_t
        fresh = np.exp(-max(0.0, age - 0.1) / 2.0)
        consistent = np.exp(-max(0.0, self._nis - 1.5) / 2.0)
        clean = max(0.0, 1.0 - 5.0 * self._spike_rate)
        return float(fresh * consistent * clean)

    def forecast(self, times_s: np.ndarray) -> DeckForecast:
        """Forecast at absolute times (s, not before the latest tick)."""
        if not self.ready:
            raise NotReadyError("the deck predictor has too little history to forecast yet")
        times = np.atleast_1d(np.asarray(times_s, float))
        ahead = np.maximum(times - self.t_last, 0.0)
        step = self._shift_step
        n_grid = math.ceil(min(ahead.max(initial=0.0), _SHIFT_HORIZON_S) / (step * self.dt_s))
        grid, grid_s = self._shift_grid(n_grid)
        both = self.method.forecast(np.concatenate([ahead, grid_s]))
        mean, std = both.mean[: times.size], both.std[: times.size]
        trend = self._trend(times)
        psi = self._trend.values_at(self.t_last)[5]
        c, s = np.cos(psi), np.sin(psi)
        r_track = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        if n_grid and self.consistent_trend:
            resid = both.mean[times.size :].copy()
            resid[:, :3] = resid[:, :3] @ r_track.T  # world frame, as the trend is
            resid = np.nan_to_num(resid) if np.isnan(resid).any() else resid  # nan_to_num's cost, only when needed
            shift = self._trend.shift(self.t_last, self.dt_s, grid, resid)
            u = np.minimum(ahead / (step * self.dt_s), n_grid)  # linear between grid points, held past the last
            lo = np.minimum(u.astype(int), n_grid - 1)
            at_lo = shift.take(lo, axis=0)
            trend = trend + at_lo + (u - lo)[:, None] * (shift.take(lo + 1, axis=0) - at_lo)
        xyz = mean[:, :3]
        missing = np.isnan(xyz)
        if missing.any():  # a log without surge or sway still has heave
            cg = trend[:, :3] + np.nan_to_num(xyz) @ r_track.T
            cg[missing[:, :2].any(axis=1), :2] = np.nan
            cg[missing[:, 2], 2] = np.nan
        else:
            cg = trend[:, :3] + xyz @ r_track.T
        att = trend[:, 3:] + mean[:, 3:]
        rot = euler_to_matrix(att[:, 0], att[:, 1], att[:, 2])
        pad = cg + np.einsum("nij,j->ni", rot, self._pad_offset)
        # Linearised: d pad = R_track d xi - R_track [r_pad]x d theta, DoFs independent.
        jac = np.hstack([r_track, -r_track @ self._pad_skew])
        pad_std = np.sqrt((std**2) @ (jac**2).T)
        return DeckForecast(times, mean, std, cg, att, pad, pad_std, self.p_conf(), rot[:, :, 2])

    def _shift_grid(self, n_grid: int) -> tuple[np.ndarray, np.ndarray]:
        """The trend-shift grid of ``n_grid`` points: whole ticks ahead and their horizons (s), made once per size."""
        if n_grid not in self._shift_grids:
            grid = np.arange(1, n_grid + 1) * self._shift_step
            self._shift_grids[n_grid] = (grid, grid * self.dt_s)
        return self._shift_grids[n_grid]

    def mean_pad(self, times_s: np.ndarray) -> np.ndarray:
        """Pad centre (m, 3) world ENU at ``times_s`` on the vessel's mean track: the trend alone, no waves.

        What an approach aims at from afar; available from the first sample (before ``ready``).
        """
        return self.mean_pad_track()(times_s)

    def mean_pad_track(self) -> MeanPadTrack:
        """:meth:`mean_pad` as it stands now, frozen: later samples do not move it."""
        if self._t0 is None:
            raise NotReadyError("the deck predictor has no sample yet")
        level, slope = self._trend._coefficients()
        return MeanPadTrack(level, slope, self._trend.t0 or 0.0, self._pad_offset)


def _to_track(resid: list[float], psi: float) -> list[float]:
    """World-frame residual (x, y first) -> track frame (surge, sway), for mean heading ``psi``."""
    c, s = math.cos(psi), math.sin(psi)
    return [c * resid[0] + s * resid[1], -s * resid[0] + c * resid[1]] + resid[2:]


def _cross(a: list[float], b: list[float]) -> list[float]:
    """``a x b`` of two 3-vectors as plain floats."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
