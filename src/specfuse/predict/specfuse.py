"""The SpecFuse deck-motion predictor: period detection + DFT + oscillator-bank Kalman filter.

Every channel is averaged into bins of ``filter_dt_s`` (0.1 s, five 50 Hz ticks: the sea has
no content above ~1 Hz, and the mean of five ticks has a fifth of their noise variance; a
bin with missing ticks is the mean of those it has, its noise not re-weighted). The filter
treats a bin's mean as a sample at the bin's centre, so a forecast made ``j`` ticks after a
bin closed looks ``(ticks_per_bin - 1) / 2 + j`` ticks further. The last ``history_s`` of
bins are kept; a bin with no valid tick stores the filter's prediction and a flag.

A decomposition follows the paper's three steps, per channel:

1. similarity-based period detection picks the lag whose segment best matches the last
   ``template_s`` (:mod:`~specfuse.predict.similarity`); the window ``[T, t]`` is the
   longest whole number of those periods within ``[min_window_s, max_window_s]`` that leaves
   the history room for ``welch_segments`` half-overlapping windows;
2. the window's DFT bins become the lines; each line's energy is the Welch average of that
   window length's Hann-tapered periodogram over the history; lines under
   ``amplitude_cut`` of the largest amplitude are dropped and their energy is treated as
   extra white measurement noise (:mod:`~specfuse.predict.spectral`);
3. a Kalman filter over a bank of stochastic oscillators, one per line, each a chain of
   ``line_order`` stages damped at ``pi * line_width_bins * bin``, refines the lines'
   amplitudes and phases with every bin of the value and, where ``rate_noise_std`` is
   finite, of the gyro rate, or where ``accel_noise_std`` is, of the accelerometer's
   acceleration (:mod:`~specfuse.predict.oscillator_kf`).

Each channel also has a slow level state (an Ornstein-Uhlenbeck offset of ``level_fraction``
of its variance and time constant ``level_tau_s``) for what detrending upstream leaves, e.g.
after a stuck sensor. The forecast is the filtered bank propagated over the horizon; its
variance is the bank's exact forecast variance plus the energy of the dropped lines.

Decompositions repeat every ``redecompose_s``. When a channel's normalised innovation,
averaged over ``nis_tau_s``, exceeds ``nis_trigger`` (the sea has changed, or a fault hit
the sensor), that channel's filter re-acquires from the stationary prior at once and its
spectrum is re-estimated from the last ``min_window_s`` on (see ``_sea_changed``). The work
is spread over ticks: each tick that closes no bin runs one chunk of the pending
decomposition (the longest chunks, period detection and the spectra, take about 2 ms, once
every ``redecompose_s``). A new bank starts from the stationary prior, replays the last
``replay_s`` of stored bins, ``replay_steps_per_tick`` per tick, and then takes over; the
predictor is ready once the first has (about 35 s after the first tick).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from specfuse.core.config import PositiveOrInf, config
from specfuse.predict.base import NotReadyError, SignalForecast
from specfuse.predict.oscillator_kf import OscillatorBankKF
from specfuse.predict.similarity import detect_period, whole_period_window
from specfuse.predict.spectral import Lines, spectral_lines


@config
class SpecFuseConfig:
    """Parameters of the SpecFuse predictor (seconds, Hz and each channel's SI units).

    The defaults were chosen on paper-sim-like seas (see the notes after each group).

    Attributes
    ----------
    filter_dt_s : bin width of the filter clock, s (a filter at the 50 Hz input rate had a
        10 % larger 1 s error, and costs a filter step every tick).
    template_s, min_lag_s, max_lag_s : similarity template length and the lags searched, s.
    min_window_s, max_window_s : bounds of the whole-period window, s; longer windows resolve
        the spectrum finer (at 1 s, 60 s windows were 17 % worse than 120 s).
    welch_segments : half-overlapping windows the history must hold (fewer, at longer
        windows, left the spectrum too noisy).
    history_s : bins kept for period detection, spectra and replay, s.
    amplitude_cut : the paper's cut, as a fraction of the largest amplitude. 0.02 drops
        lines whose absence makes the filter overconfident (at 1 s, 20 % worse and
        coverage 0.59 on paper-sim); 0.003 keeps them.
    max_lines : at most this many lines per channel (the largest).
    line_order, line_width_bins : stages per line and damping rate in DFT bins (with the
        true spectrum, one stage, the Lorentzian, was 30 % worse at 1 s than two; three
        beat two by 8 %).
    level_fraction, level_tau_s : the level's variance (fraction of the lines') and time
        constant, s (on clean, zero-mean input it costs 2 % at 1 s).
    redecompose_s, replay_s, replay_steps_per_tick : decomposition period, replay length (s)
        and replay speed (a replay of 120 s was no better than 30 s).
    horizon_s : horizon of the exact forecast-variance grid, s (beyond it: the stationary
        variance).
    gap_restart_s : after a gap longer than this the filter's covariance restarts from the
        stationary prior (with the steady-state gain, a 1.5 s gap was not recovered from
        within 20 s).
    nis_tau_s, nis_trigger : averaging time (s) and threshold of the sea-change detector.
    noise_std, rate_noise_std, accel_noise_std : per channel, the noise std of one tick's
        value, rate and acceleration (SI units; ``inf``: not measured or not used; an empty
        ``accel_noise_std``: no accelerations). A channel takes at most one derivative (the
        filter's measurement has rank two).
    """

    filter_dt_s: float = 0.1
    template_s: float = 5.0
    min_lag_s: float = 3.0
    max_lag_s: float = 25.0
    min_window_s: float = 30.0
    max_window_s: float = 120.0
    welch_segments: int = 4
    history_s: float = 300.0
    amplitude_cut: float = 0.003
    max_lines: int = 160
    line_order: int = 3
    line_width_bins: float = 1.25
    level_fraction: float = 1e-4
    level_tau_s: float = 120.0
    redecompose_s: float = 30.0
    replay_s: float = 30.0
    replay_steps_per_tick: int = 2
    horizon_s: float = 5.0
    gap_restart_s: float = 0.5
    nis_tau_s: float = 5.0
    nis_trigger: float = 6.0
    noise_std: tuple[PositiveOrInf, ...] = (0.02, 0.02, 0.03, 8.7e-4, 8.7e-4, 8.7e-4)
    rate_noise_std: tuple[PositiveOrInf, ...] = (np.inf, np.inf, np.inf, 1.7e-3, 1.7e-3, 1.7e-3)
    accel_noise_std: tuple[PositiveOrInf, ...] = ()

    def __post_init__(self) -> None:
        if not 0 < self.filter_dt_s <= 1.0:
            raise ValueError(f"filter_dt_s must be in (0, 1] s, got {self.filter_dt_s}")
        if not self.min_lag_s < self.max_lag_s:
            raise ValueError(f"min_lag_s ({self.min_lag_s}) must be below max_lag_s ({self.max_lag_s})")
        if not self.min_window_s <= self.max_window_s <= self.history_s:
            raise ValueError("need min_window_s <= max_window_s <= history_s")
        if self.max_lag_s + self.template_s > self.history_s:
            raise ValueError("history_s must hold max_lag_s + template_s")
        if min(self.line_order, self.welch_segments, self.replay_steps_per_tick, self.max_lines) < 1:
            raise ValueError("line_order, welch_segments, replay_steps_per_tick and max_lines must be >= 1")
        if not (0.0 <= self.amplitude_cut < 1.0 and self.line_width_bins > 0.0 and self.horizon_s > 0.0):
            raise ValueError("need 0 <= amplitude_cut < 1, line_width_bins > 0 and horizon_s > 0")
        if self.accel_noise_std and len(self.rate_noise_std) != len(self.accel_noise_std):
            raise ValueError("rate_noise_std and accel_noise_std need one entry per channel each")
        if self.accel_noise_std and np.any(np.isfinite(self.rate_noise_std) & np.isfinite(self.accel_noise_std)):
            raise ValueError("a channel can take a rate or an acceleration, not both")


_GRID_ROWS_PER_TICK = 8
"""Forecast-grid rows a new bank builds per tick (about 0.5 ms at 900 states)."""


class SpecFusePredictor:
    """Streaming SpecFuse predictor for ``n_channels`` on an input clock of ``dt_s``.

    Implements :class:`~specfuse.predict.base.SignalPredictor`.
    """

    def __init__(self, dt_s: float, n_channels: int = 6, config: SpecFuseConfig | None = None) -> None:
        self.dt_s = float(dt_s)
        self.config = cfg = config or SpecFuseConfig()
        if len(cfg.noise_std) != n_channels or len(cfg.rate_noise_std) != n_channels:
            raise ValueError(f"noise_std, rate_noise_std and accel_noise_std need {n_channels} entries")
        self.c = n_channels
        self.ticks_per_step = max(1, int(round(cfg.filter_dt_s / self.dt_s)))
        self.step_s = self.ticks_per_step * self.dt_s
        self._r = np.asarray(cfg.noise_std, float) ** 2
        rate_var = np.asarray(cfg.rate_noise_std, float) ** 2
        accel_var = np.asarray(cfg.accel_noise_std or (np.inf,) * n_channels, float) ** 2
        self._derivative = np.where(np.isfinite(accel_var), 2, 1)  # what each channel's second measurement is
        self._r_derivative = np.where(self._derivative == 2, accel_var, rate_var)
        self._derivative_used = np.isfinite(self._r_derivative).tolist()
        self._accel_channel = (self._derivative == 2).tolist()
        self._nan = [math.nan] * n_channels
        self._n_hist = int(round(cfg.history_s / self.step_s))
        self._hist = np.zeros((2, self.c, self._n_hist))  # value (prior if missing), derivative; at step mod n
        self._valid = np.zeros((2, self.c, self._n_hist), dtype=bool)
        self._steps = 0  # bins closed so far
        self._acc = [[0.0] * self.c, [0.0] * self.c]  # this bin's sums of values and derivatives
        self._cnt = [[0] * self.c, [0] * self.c]
        self._tick_in_step = 0
        self._bank: OscillatorBankKF | None = None
        self._unmodelled = np.zeros(self.c)  # variance the bank leaves out
        self._job: Iterator[None] | None = None
        self._last_decomposition = -(10**9)  # step of the last decomposition's start
        self._fresh_from = np.full(self.c, -(10**9))  # first step of the current sea, per channel
        self._nis_ema = np.ones(self.c)
        self._last_nis = np.full(self.c, np.nan)
        self._nis_alpha = 1.0 - np.exp(-self.step_s / cfg.nis_tau_s)

    # -- SignalPredictor ------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        return self._bank is not None

    def update(self, y: np.ndarray, rate: np.ndarray | None = None, accel: np.ndarray | None = None) -> None:
        y = np.asarray(y, float)
        for name, v in (("y", y), ("rate", rate), ("accel", accel)):
            if v is not None and np.shape(v) != (self.c,):
                raise ValueError(f"{name} must have shape ({self.c},)")
        # The bin's sums in plain floats (a few numbers a tick); a missing entry adds 0.0, as a masked sum would.
        rate = self._nan if rate is None else np.asarray(rate, float).tolist()
        accel = self._nan if accel is None else np.asarray(accel, float).tolist()
        (acc, acc_d), (cnt, cnt_d) = self._acc, self._cnt
        for i, v in enumerate(y.tolist()):
            ok = math.isfinite(v)
            acc[i] += v if ok else 0.0
            cnt[i] += ok
            d = accel[i] if self._accel_channel[i] else rate[i]
            ok = self._derivative_used[i] and math.isfinite(d)
            acc_d[i] += d if ok else 0.0
            cnt_d[i] += ok
        self._tick_in_step += 1
        closing = self._tick_in_step == self.ticks_per_step
        if closing:
            self._close_step()
        if self._job is not None and (not closing or self.ticks_per_step == 1):
            try:
                next(self._job)
            except StopIteration:
                self._job = None

    def forecast(self, horizons_s: np.ndarray) -> SignalForecast:
        if self._bank is None:
            needed = self._history_needed_s()
            raise NotReadyError(f"SpecFuse needs about {needed:.0f} s of history before it can forecast")
        h = np.asarray(horizons_s, float)
        if not np.all(np.isfinite(h) & (h >= 0.0)):
            raise ValueError("horizons_s must be finite and >= 0")
        # The bank's state sits at the centre of the last closed bin.
        ahead = h + (self._tick_in_step + 0.5 * (self.ticks_per_step - 1)) * self.dt_s
        mean = self._bank.forecast_mean(ahead)
        var = self._bank.forecast_var(ahead) + self._unmodelled
        return SignalForecast(h, mean, np.sqrt(var))

    def innovation(self) -> np.ndarray:
        return self._last_nis.copy()

    # -- filtering ------------------------------------------------------------------------
    def _history_needed_s(self) -> float:
        cfg = self.config
        return max(cfg.max_lag_s + cfg.template_s, cfg.min_window_s)

    def _close_step(self) -> None:
        acc, cnt = np.array(self._acc), np.array(self._cnt, float)
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.where(cnt > 0, acc / cnt, np.nan)
        self._acc = [[0.0] * self.c, [0.0] * self.c]
        self._cnt = [[0] * self.c, [0] * self.c]
        self._tick_in_step = 0
        value, derivative = mean
        if self._bank is not None:
            self._bank.predict()
            prior = self._bank.value()
            self._bank.update(value, derivative)
            self._last_nis = self._bank.last_nis
            seen = np.isfinite(self._last_nis)
            self._nis_ema[seen] += self._nis_alpha * (np.minimum(self._last_nis[seen], 100.0) - self._nis_ema[seen])
        else:
            prior = np.zeros(self.c)
        j = self._steps % self._n_hist
        self._hist[0, :, j] = np.where(np.isfinite(value), value, prior)
        self._hist[1, :, j] = derivative
        self._valid[:, :, j] = np.isfinite(mean)
        self._steps += 1
        self._maybe_decompose()

    def _recent(self, n: int) -> np.ndarray:
        """The last ``n`` steps' indices into the history ring, oldest first."""
        return (self._steps - n + np.arange(n)) % self._n_hist

    # -- decomposition --------------------------------------------------------------------
    def _maybe_decompose(self) -> None:
        cfg = self.config
        if self._steps * self.step_s < self._history_needed_s():
            return
        changed = self._nis_ema > cfg.nis_trigger
        if changed.any() and self._bank is not None:
            self._sea_changed(changed)
        due = self._steps - self._last_decomposition >= int(round(cfg.redecompose_s / self.step_s))
        if self._job is None and (due or changed.any()):
            self._last_decomposition = self._steps
            self._job = self._decompose()

    def _sea_changed(self, changed: np.ndarray) -> None:
        """Channels whose innovations stopped fitting: re-acquire now, and re-estimate their spectra
        from the last ``min_window_s`` on. That start moves at most once per two windows, so a
        transient fault (the innovations stay large for a few seconds after it) is not taken
        into the new sea's first window."""
        self._bank.restart(changed)
        self._nis_ema[changed] = 1.0
        window = int(round(self.config.min_window_s / self.step_s))
        moved = changed & (self._steps - self._fresh_from >= 2 * window)
        self._fresh_from[moved] = self._steps - window

    def _decompose(self) -> Iterator[None]:
        """The decomposition as a job: each ``yield`` ends one tick's share of the work."""
        cfg, dt = self.config, self.step_s
        n = min(self._steps, self._n_hist)
        recent = self._recent(n)
        values, valid = self._hist[0][:, recent], self._valid[0][:, recent]
        derivatives, derivative_valid = np.nan_to_num(self._hist[1][:, recent]), self._valid[1][:, recent]
        k = int(round(cfg.template_s / dt))
        periods = detect_period(values, k, int(round(cfg.min_lag_s / dt)), int(round(cfg.max_lag_s / dt)))
        yield
        lines = []
        # A derivative the sensor does not deliver (most of the window missing) is left out of
        # the bank: waiting for it would keep the filter's gains at their first, prior values.
        latest = min(n, int(round(cfg.min_window_s / dt)))
        delivered = np.isfinite(self._r_derivative) & (derivative_valid[:, -latest:].mean(axis=1) > 0.5)
        for ch in range(self.c):
            usable = min(n, self._steps - self._fresh_from[ch])
            window = self._window(int(periods[ch]), usable)
            noise = self._r[ch] / self.ticks_per_step
            derivative = None
            if delivered[ch]:
                noise_d = self._r_derivative[ch] / self.ticks_per_step
                derivative = (derivatives[ch, -usable:], derivative_valid[ch, -usable:], noise_d)
            args = (window, dt, noise, cfg.amplitude_cut, cfg.max_lines, derivative)
            lines.append(spectral_lines(values[ch, -usable:], valid[ch, -usable:], *args))
        yield
        bank, unmodelled = self._new_bank(lines, delivered)
        yield
        for size in range(_GRID_ROWS_PER_TICK, bank.horizon_steps + _GRID_ROWS_PER_TICK, _GRID_ROWS_PER_TICK):
            bank.extend_grid(min(size, bank.horizon_steps))
            yield
        cursor = self._steps - min(int(round(cfg.replay_s / dt)), n)
        while True:
            for _ in range(cfg.replay_steps_per_tick):
                if cursor >= self._steps:
                    self._bank, self._unmodelled = bank, unmodelled
                    return
                j = cursor % self._n_hist
                z = np.where(self._valid[:, :, j], self._hist[:, :, j], np.nan)
                bank.predict()
                bank.update(z[0], z[1])
                cursor += 1
            yield

    def _window(self, period: int, available: int) -> int:
        """Whole-period window (bins) for a detected ``period`` from ``available`` bins of history:
        at most ``max_window_s`` and short enough for ``welch_segments`` half-overlapping
        windows, at least ``min_window_s`` (or all there is)."""
        cfg = self.config
        shortest = min(int(round(cfg.min_window_s / self.step_s)), available)
        room = 2 * available // (cfg.welch_segments + 1)
        longest = max(min(int(round(cfg.max_window_s / self.step_s)), room), shortest)
        return int(whole_period_window(np.array([period]), shortest, longest)[0])

    def _new_bank(self, lines: list[Lines], derivative_used: np.ndarray) -> tuple[OscillatorBankKF, np.ndarray]:
        """The bank for ``lines`` (padded to a common count), measuring the derivative where
        ``derivative_used``, and each channel's unmodelled variance."""
        cfg = self.config
        m = max(1, max(ln.freq_hz.size for ln in lines))
        omega = np.full((self.c, m), 1.0)
        damping = np.full((self.c, m), 0.1)
        variance = np.zeros((self.c, m))
        r = np.empty((self.c, 2))
        for ch, ln in enumerate(lines):
            k = ln.freq_hz.size
            omega[ch, :k] = 2.0 * np.pi * ln.freq_hz
            damping[ch, :k] = np.minimum(np.pi * cfg.line_width_bins * ln.bin_hz, 0.5 * omega[ch, :k])
            variance[ch, :k] = ln.variance
            r[ch, 0] = self._r[ch] / self.ticks_per_step + ln.residual
            r[ch, 1] = self._r_derivative[ch] / self.ticks_per_step + ln.residual_derivative if derivative_used[ch] else np.inf
        level_var = cfg.level_fraction * variance.sum(axis=1)
        restart = int(round(cfg.gap_restart_s / self.step_s))
        bank = OscillatorBankKF(
            omega, damping, variance, cfg.line_order, level_var, np.full(self.c, cfg.level_tau_s),
            r, self.step_s, cfg.horizon_s, restart, self._derivative,
        )  # fmt: skip
        return bank, np.array([ln.residual for ln in lines])
