"""The Wiener predictor: the finite-memory optimal linear predictor, learnt from the stream itself.

:mod:`specfuse.predict.bound` solves the normal equations of the best linear predictor of the
deck's motion from the true spectrum; this predictor solves the same equations from the
stream's own second moments, refreshed as the sea changes. Its information set is the
bound's: the six detrended values, the gyro's rates and the accelerometer's accelerations
(any channel that carries data), each as bin means over a geometric lag layout
(:func:`~specfuse.predict.lagged.geometric_layout`): a DoF whose rate or acceleration is measured
keeps one bin per octave of its values (0.1 .. 3.2 s wide, 6.3 s of memory), since the
derivative's bins (two per octave, 0.1 .. 1.6 s, 6.2 s) carry the recent detail; a DoF without
one keeps three per octave (19 s). The choice is made once, when the first row is taken in.

Per DoF and per horizon knot ``h_j = j * bin_s`` (``j = 0 .. max_horizon_s / bin_s``, at least
ten knots) the predictor is ``x(t + h_j) ~ beta_j' f(t)``, with ``f(t)`` the features aligned to
the last tick and a constant. The normal equations are the features' exponentially weighted
second moments ``G = E[f f']`` and their cross moments with the future value ``c_j = E[f x(t +
h_j)]`` (forgetting time ``memory_tau_s``, never fewer than ten rows per feature), one row every
``bin_s``, taken in once all its targets have arrived so that every knot is fitted on the same
rows; the target is the mean of the ``bin_s`` of ticks centred on ``t + h_j`` (at 50 Hz its
noise is a fifth of one tick's and its curvature bias under 1 mm). Every ``refit_every_s`` the
equations are solved on the channels that carried data over the last memory (correlation form,
ridge ``r * p / n`` (``r`` a candidate of ``ridges``) for ``p`` features and ``n`` rows), one Cholesky factor for every knot
and DoF, spread over ticks of their own. They are solved once per candidate of ``ridges``, and
each knot and DoF forecasts with the candidate whose own forecasts have had the smallest
measured error: a clean, well-sampled sea takes the lightest ridge, a noisy record whose lagged
features are nearly collinear a heavier one, chosen from the stream itself.

A forecast forms the features at the last tick and evaluates every knot (one matrix-vector
product), interpolating between knots (cubic) and, past the last knot, tapering the mean to
zero and the variance to the signal's over ``taper_s``. Its variance is the model's own error
covariance as the stream has measured it: each knot's forecast is stored and, when its target
arrives, its squared error enters a running mean (forgetting time ``error_tau_s``); the white
noise of the target (estimated from the scatter of ticks about a local quadratic, where the
clock is fast enough to see it) is taken out, so the variance is of the error against the
true value. The normalised innovation is the latest knot-``innovation_horizon_s`` error over
that variance: about 1 while the model fits, large when the sea has changed faster than the
model adapts, which is what lowers ``p_conf`` (:mod:`specfuse.predict.deck`). Averaged over
``nis_tau_s``, above ``nis_trigger`` it discounts the old moments by ``discount`` and refits.

Missing data: a sample missing from a channel already seen is bridged (a value by the model's
own forecast one tick ahead, a derivative by its last sample), so every bin stays a mean of
ticks; lagged features are nearly collinear, and a hole read as 0 would be an extreme leverage
point. Rows whose features span a gap as long as a bin stay out of the moments, and a channel
that carried data on under ``active_fraction`` of the recent ticks is left out of the next solve.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg

from specfuse.predict.base import NotReadyError, SignalForecast, check_horizons
from specfuse.predict.lagged import TickHistory, geometric_layout

_N_DOF = 6
_N_CHANNELS = 18  # six values, six first derivatives, six second derivatives
_NOISE_TAPS = 9  # ticks of the local quadratic the sensor noise is estimated from
_NOISE_MAX_SPAN_S = 0.2  # ... only if they span at most this (faster sea motion would pass as noise)
_MIN_ERRORS = 40  # scored forecasts at every knot before ``ready``
_MIN_KNOTS = 10  # a slow clock still forecasts ten of its steps ahead
_SOLVE_CHUNKS = 3  # a fit's solve is spread over this many ticks between learning steps
_ROWS_PER_FEATURE = 3  # rows of history per feature before the first solve
_MEMORY_ROWS_PER_FEATURE = 10  # the forgetting never keeps fewer rows than this per feature


@dataclass(frozen=True)
class WienerConfig:
    """Parameters of :class:`WienerPredictor` (seconds unless named otherwise).

    Lag layout: ``*_per_octave`` bins at each width ``*_first_width_s * 2^o``, ``o < *_octaves``,
    for the values and for the derivative channels. Knots every ``bin_s`` up to
    ``max_horizon_s``.
    """

    bin_s: float = 0.1
    value_first_width_s: float = 0.1
    value_per_octave: int = 1
    value_octaves: int = 6
    value_alone_per_octave: int = 3
    derivative_first_width_s: float = 0.1
    derivative_per_octave: int = 2
    derivative_octaves: int = 5
    max_horizon_s: float = 5.0
    taper_s: float = 2.0
    memory_tau_s: float = 120.0
    ridges: tuple[float, ...] = (1e-4,)
    refit_every_s: float = 2.0
    min_history_s: float = 45.0
    error_tau_s: float = 20.0
    innovation_horizon_s: float = 0.5
    active_fraction: float = 0.5
    nis_tau_s: float = 5.0
    nis_trigger: float = 4.0
    discount: float = 0.25
    refractory_s: float = 15.0
    fast_error_tau_s: float = 10.0

    def __post_init__(self) -> None:
        positive = ("bin_s", "value_first_width_s", "derivative_first_width_s", "max_horizon_s", "memory_tau_s",
                    "refit_every_s", "min_history_s", "error_tau_s", "nis_tau_s", "nis_trigger", "discount",
                    "refractory_s", "fast_error_tau_s")  # fmt: skip
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"WienerConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if not (self.ridges and all(r >= 0.0 for r in self.ridges) and self.taper_s >= 0.0
                and 0.0 < self.active_fraction <= 1.0 and self.discount <= 1.0):  # fmt: skip
            raise ValueError("WienerConfig: need at least one ridge, each >= 0, taper_s >= 0, 0 < active_fraction <= 1 "
                             "and discount <= 1")  # fmt: skip
        if min(self.value_per_octave, self.value_alone_per_octave, self.value_octaves, self.derivative_per_octave,
               self.derivative_octaves) < 1:  # fmt: skip
            raise ValueError("WienerConfig: every layout needs at least one bin")
        if not 0.0 <= self.innovation_horizon_s <= self.max_horizon_s:
            raise ValueError("WienerConfig.innovation_horizon_s must be in [0, max_horizon_s]")


class WienerPredictor:
    """Streaming optimal linear predictor from the stream's own moments (see the module docstring).

    Parameters
    ----------
    dt_s : float
        Tick period, s.
    n_channels : int
        Number of DoF channels; must be 6 (values, with their rates and accelerations).
    config : WienerConfig
    """

    def __init__(self, dt_s: float, n_channels: int = _N_DOF, config: WienerConfig | None = None) -> None:
        if not (np.isfinite(dt_s) and dt_s > 0.0) or n_channels != _N_DOF:
            raise ValueError(f"need dt_s > 0 and n_channels == 6; got {dt_s}, {n_channels}")
        cfg = config or WienerConfig()
        self.dt_s, self.n_channels, self.config = float(dt_s), n_channels, cfg
        self._k = k = max(1, int(round(cfg.bin_s / dt_s)))  # ticks per knot and per learning step
        self._w = k if k % 2 else k + 1  # the target window, odd so that it is centred on a tick
        self._n_knots = max(int(np.ceil(cfg.max_horizon_s / (k * dt_s) - 1e-9)), _MIN_KNOTS) + 1  # knots 0 .. J
        lv = geometric_layout(dt_s, cfg.value_first_width_s, cfg.value_per_octave, cfg.value_octaves)
        lf = geometric_layout(dt_s, cfg.value_first_width_s, cfg.value_alone_per_octave, cfg.value_octaves)
        ld = geometric_layout(dt_s, cfg.derivative_first_width_s, cfg.derivative_per_octave, cfg.derivative_octaves)
        self._span = max(lv.span, lf.span, ld.span)
        self._hist = TickHistory(_N_CHANNELS, self._span + self._w + 2)
        # The full feature vector: a constant, then each value channel's bins in the layout for a DoF
        # with a measured derivative, then in the finer one for a DoF without, then each derivative
        # channel's (channel 6 + c is DoF c's rate, 12 + c its acceleration). Each value channel uses
        # one of its two blocks (see _choose_value_layouts).
        blocks = [(lv, np.arange(6), 0), (lf, np.arange(6), 1), (ld, np.arange(6, 18), 2)]
        self._chan_of = np.concatenate([[-1]] + [np.repeat(ch, lay.size) for lay, ch, _ in blocks])
        self._block_of = np.concatenate([[-1]] + [np.full(ch.size * lay.size, b) for lay, ch, b in blocks])
        self._n_full = self._chan_of.size
        self._f_start = np.concatenate([np.tile(lay.starts, ch.size) for lay, ch, _ in blocks])
        self._f_width = np.concatenate([np.tile(lay.widths, ch.size) for lay, ch, _ in blocks])
        self._f_chan = self._chan_of[1:]
        self._value_block = np.ones(_N_DOF, dtype=int)  # 0: with a derivative, 1: alone
        self._spans = (lv.span, lf.span, ld.span)
        self._chan_span = np.array([lf.span] * 6 + [ld.span] * 12)  # ticks each channel's features reach back
        self._memory_rows = cfg.memory_tau_s / (k * dt_s)
        self._lam = float(np.exp(-1.0 / self._memory_rows))
        self._n_min_bins = int(round(cfg.min_history_s / (k * dt_s)))
        self._refit_bins = max(1, int(round(cfg.refit_every_s / (k * dt_s))))
        self._innov_knot = int(round(cfg.innovation_horizon_s / (k * dt_s)))
        self._err_floor_w = min(1.0, k * dt_s / cfg.error_tau_s)
        self._fast_err_w = min(1.0, k * dt_s / cfg.fast_error_tau_s)
        self._nis_w = min(1.0, k * dt_s / cfg.nis_tau_s)
        self._nis = 1.0  # running mean of the normalised innovation over the observed value channels
        self._last_discount = -np.inf  # step of the last discount of old moments
        self._fast_until = -1  # step until which the error variances adapt fast
        self._noise_ok = (_NOISE_TAPS - 1) * dt_s <= _NOISE_MAX_SPAN_S
        taps = np.arange(_NOISE_TAPS) - (_NOISE_TAPS - 1) / 2.0
        vander = np.vander(taps, 3, increasing=True)
        self._resid_op = np.eye(_NOISE_TAPS) - vander @ np.linalg.pinv(vander)  # residual about a quadratic
        self._raw = np.full((max(_NOISE_TAPS, self._w), _N_DOF), np.nan)  # the last observed ticks of the values
        self._seen = np.zeros(_N_CHANNELS, dtype=bool)
        self._uf = np.array([0])  # universe: indices into the full feature vector with statistics
        j1 = self._n_knots
        self._G = np.zeros((1, 1))
        self._C = np.zeros((j1, 1, _N_DOF))
        self._wf = np.zeros(1)  # weight of the rows in which each feature was observed
        self._n = 0.0  # weight of all rows
        self._syy = np.zeros(_N_DOF)
        self._live = np.zeros(_N_DOF)  # running share of steps with a valid target, per value channel
        # ring of the last J + 1 learning steps: features (full), their counts > 0, forecasts made there
        self._xr = np.zeros((j1, self._n_full))
        self._or = np.zeros((j1, self._n_full), dtype=bool)
        n_ridge = len(cfg.ridges)
        self._pr = np.full((j1, n_ridge, j1, _N_DOF), np.nan)  # per slot and ridge candidate
        self._yr = np.zeros((j1, _N_DOF))  # the targets of those steps, and whether observed
        self._vr = np.zeros((j1, _N_DOF), dtype=bool)
        self._step = -1  # learning steps taken
        self._tick = -1
        self._coef: np.ndarray | None = None  # (p_active, R (J + 1) 6): candidate r, knot j, DoF d in column (J + 1) 6 r + 6 j + d
        self._coef_chosen: np.ndarray | None = None  # (p_active, (J + 1) 6): each column from its chosen candidate
        self._chosen = np.zeros((j1, _N_DOF), dtype=int)  # the candidate each knot and DoF forecasts with
        self._active = np.zeros(0, dtype=int)  # indices into the full feature vector used by _coef
        self._active_bins = (self._f_start[:0], self._f_width[:0], self._f_chan[:0])  # their bins, bar the constant
        self._mse = np.zeros((n_ridge, j1, _N_DOF))  # measured squared error against the target, per candidate and knot
        self._mse_chosen = self._mse[0]  # the chosen candidates' (one candidate: its own)
        self._choice_mse = np.zeros((n_ridge, j1, _N_DOF))  # ... over the memory: what the candidate is chosen by
        self._choice_w = min(1.0, k * dt_s / cfg.memory_tau_s)
        self._n_err = np.zeros((j1, _N_DOF))
        self._noise_var = np.zeros(_N_DOF)  # one tick's white noise, per value channel
        self._n_noise = 0
        self._innov = np.full(_N_DOF, np.nan)
        self._var_signal = np.zeros(_N_DOF)
        self._ready = False
        self._fit_due = False
        self._job: dict | None = None  # a fit being solved over several ticks
        self._scale = 1.0  # the moments are kept times this (1 / the product of the forgetting factors)
        self._nan6 = np.full(_N_DOF, np.nan)
        self._last_z = np.zeros(_N_CHANNELS)  # the last sample of each channel
        self._filled_tick = np.full(_N_CHANNELS, -(10**9))  # the last tick a gap as long as a bin was bridged
        self._gap_ticks = np.zeros(_N_CHANNELS, dtype=int)  # ticks each channel has been missing for
        self._min_width = int(min(lv.widths.min(), lf.widths.min(), ld.widths.min()))
        self._obs_frac = np.zeros(_N_CHANNELS)  # running share of ticks each channel had a sample
        self._frac_w = 1.0 / max(1.0, self._span)
        self._cr = np.zeros(j1, dtype=bool)  # whether the features stored in each slot span no bridged tick
        self._work: tuple[np.ndarray, np.ndarray] | None = None  # scratch for _accumulate

    # -- input ----------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        """True once fitted and every knot of every observed value channel has enough scored forecasts."""
        return self._ready

    def _check_ready(self) -> None:
        seen = self._seen[:_N_DOF]
        self._ready = bool(self._coef is not None and seen.any() and (self._n_err[:, seen] >= _MIN_ERRORS).all())

    def update(self, y: np.ndarray, rate: np.ndarray | None = None, accel: np.ndarray | None = None) -> None:
        """Ingest one tick: ``y`` (6,), optional measured ``rate`` and ``accel`` (6,), NaN where missing."""
        y = np.asarray(y, dtype=float)
        if y.shape != (_N_DOF,):
            raise ValueError(f"y must have shape (6,), got {y.shape}")
        nan6 = self._nan6
        z = np.concatenate((y, nan6 if rate is None else np.asarray(rate, float), nan6 if accel is None else np.asarray(accel, float)))
        finite = np.isfinite(z)
        if (finite > self._seen).any():  # a channel seen for the first time
            self._grow(finite & ~self._seen)
        self._obs_frac += self._frac_w * (finite - self._obs_frac)
        gap = self._seen & ~finite
        if gap.any():
            z = self._bridge(z, gap)
            self._hist.push(z)
        else:
            if self._gap_ticks.any():
                self._gap_ticks[:] = 0
            self._hist.push(z, finite)
        self._last_z = np.where(finite, z, self._last_z)
        self._raw[:-1] = self._raw[1:]
        self._raw[-1] = y
        self._tick += 1
        learn = (self._tick + 1) % self._k == 0 and self._tick >= self._span + self._w
        if (self._fit_due or self._job is not None) and (not learn or self._k == 1):
            # the solve on ticks of their own where there are some (it is the longest step), a few
            # knots a tick; on a one-tick clock all at once
            if self._fit_due:
                self._fit_due = False
                self._fit()
            while self._job is not None:
                self._fit_step()
                if self._k > 1:
                    break
            self._check_ready()
        if learn:
            self._learn()

    def _bridge(self, z: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """A missing sample of a channel already seen, filled so that every bin stays a mean of ticks.

        A value channel takes the model's forecast one tick ahead once there is a model, its last
        sample before; a derivative channel its last sample. A bin with a hole in it would otherwise
        hold a 0 (or a mean of fewer ticks), which in lagged features that are nearly collinear is
        an extreme leverage point; rows whose features span a filled tick stay out of the moments.
        """
        z = z.copy()
        fill = self._last_z.copy()
        if self._ready:
            knots = self._knots_now()
            f = 1.0 / self._k  # one tick is this fraction of the first knot step
            ahead = (1.0 - f) * knots[0] + f * knots[1]
            fill[:_N_DOF] = np.where(np.isfinite(ahead), ahead, fill[:_N_DOF])
        z[gap] = fill[gap]
        self._gap_ticks = np.where(gap, self._gap_ticks + 1, 0)
        long = gap & (self._gap_ticks >= self._min_width)  # as long as a bin: it would have been empty
        self._filled_tick[long] = self._tick + 1
        return z

    def _grow(self, new: np.ndarray) -> None:
        """Add the features of newly seen channels to the moments (their entries start empty)."""
        self._seen |= new
        self._set_universe()

    def _choose_value_layouts(self) -> None:
        """Before the first row enters the moments: the coarse value layout for a DoF whose rate or
        acceleration is measured (the derivative carries the recent detail), the fine one otherwise."""
        with_derivative = self._seen[6:12] | self._seen[12:18]
        self._value_block = np.where(with_derivative, 0, 1)
        self._chan_span[:6] = np.where(with_derivative, self._spans[0], self._spans[1])
        self._set_universe()

    def _set_universe(self) -> None:
        chan, block = self._chan_of, self._block_of
        seen = self._seen[np.maximum(chan, 0)]
        used = (block == 2) | (block == self._value_block[np.clip(chan, 0, 5)])
        uf = np.flatnonzero((chan < 0) | (seen & used))
        keep = np.isin(self._uf, uf)
        old = self._uf[keep]
        pos = np.searchsorted(uf, old)
        if not keep.all():  # only before any row is in (a layout choice), so nothing is lost
            self._G = self._G[np.ix_(keep, keep)]
            self._C, self._wf = self._C[:, keep], self._wf[keep]
        p, j1 = uf.size, self._n_knots
        grown = [np.zeros((p, p)), np.zeros((j1, p, _N_DOF)), np.zeros(p)]
        grown[0][np.ix_(pos, pos)] = self._G
        grown[1][:, pos] = self._C
        grown[2][pos] = self._wf
        self._G, self._C, self._wf = grown
        self._uf = uf

    def _features(self, at_tick: int) -> tuple[np.ndarray, np.ndarray]:
        """The full feature vector aligned at ``at_tick`` and which of its entries were observed."""
        m, n = self._hist.gather(at_tick, self._f_start, self._f_width, self._f_chan)
        return np.concatenate(([1.0], m)), np.concatenate(([True], n > 0))

    def _learn(self) -> None:
        """One learning step: the target centred ``(w - 1) / 2`` ticks back meets the features stored before it."""
        c = self._tick - (self._w - 1) // 2
        window = self._raw[-self._w :]  # the observed values only: a bridged tick is no target
        count = np.isfinite(window).sum(axis=0)
        valid = count >= (self._w + 1) // 2
        y = np.where(valid, np.where(np.isnan(window), 0.0, window).sum(axis=0) / np.maximum(count, 1), 0.0)  # nansum
        self._step += 1
        if self._step == 0:
            self._choose_value_layouts()
        j1, slot = self._n_knots, self._step % self._n_knots
        x, o = self._features(c)
        n_ridge = self._mse.shape[0]
        now = self._all_knots(x, o) if self._coef is not None else np.full((n_ridge, j1, _N_DOF), np.nan)
        # the forecasts of this target made j steps back are in slots (step - j) mod (J + 1); knot 0's is now
        back = (self._step - np.arange(j1)) % j1
        made = self._pr[back, :, np.arange(j1)].transpose(1, 0, 2)  # (R, J + 1, 6), NaN where none was made
        made[:, 0] = now[:, 0]
        err = y - made
        ok = np.isfinite(err[0]) & valid  # every candidate is installed at once: the same forecasts are missing
        ji, chosen = self._innov_knot, self._chosen[self._innov_knot]
        e_ji, mse_ji = err[chosen, ji, np.arange(_N_DOF)], self._mse[chosen, ji, np.arange(_N_DOF)]
        self._innov = np.where(ok[ji] & (self._n_err[ji] > 0), e_ji**2 / np.maximum(mse_ji, 1e-300), np.nan)
        self._n_err += ok
        floor = self._fast_err_w if self._step <= self._fast_until else self._err_floor_w
        wgt = np.where(ok, np.maximum(1.0 / np.maximum(self._n_err, 1.0), floor), 0.0)
        sq = np.where(ok, err, 0.0) ** 2
        self._mse += wgt * (sq - self._mse)
        if n_ridge > 1:
            self._choice_mse += np.where(ok, np.maximum(1.0 / np.maximum(self._n_err, 1.0), self._choice_w), 0.0) * (sq - self._choice_mse)
            self._choose()
        else:
            self._mse_chosen = self._mse[0]  # bound again each step: a copy of the predictor keeps it current
        self._watch()
        self._update_noise()
        self._xr[slot], self._or[slot], self._pr[slot] = x, o, now
        self._yr[slot], self._vr[slot] = y, valid
        alive = self._seen & (self._obs_frac >= self.config.active_fraction)
        self._cr[slot] = bool(np.all((self._filled_tick <= c - self._chan_span)[alive]))
        self._live += self._err_floor_w * (valid - self._live)
        if self._step >= j1 - 1:
            self._accumulate((self._step + 1) % j1)
        due = self._step % self._refit_bins == 0 or self._step == self._last_discount + 1
        rows = self._n / self._scale
        if due and self._step >= self._n_min_bins and rows >= _ROWS_PER_FEATURE * self._uf.size:
            self._fit_due = True
        self._check_ready()

    def _watch(self) -> None:
        """Discount the old moments when the innovation says the sea has changed faster than they forget.

        The normalised innovation, averaged over ``nis_tau_s`` and the observed value channels, is
        about 1 while the model fits; above ``nis_trigger`` the moments are scaled by ``discount``
        (at most once per ``refractory_s``), the model is solved again from them at the next step,
        and for ``refractory_s`` the error variances forget over ``fast_error_tau_s``.
        """
        seen = self._innov[np.isfinite(self._innov)]
        if not self.ready or seen.size == 0:
            return
        self._nis += self._nis_w * (min(float(seen.mean()), 100.0) - self._nis)
        cfg, step_s = self.config, self._k * self.dt_s
        if self._nis > cfg.nis_trigger and (self._step - self._last_discount) * step_s >= cfg.refractory_s:
            for a in (self._G, self._C, self._wf, self._syy):
                a *= cfg.discount
            self._n *= cfg.discount
            self._last_discount = self._step
            self._fast_until = self._step + int(round(cfg.refractory_s / step_s))
            self._nis = 1.0

    def _accumulate(self, oldest: int) -> None:
        """Add the row stored ``J`` steps back to the moments, with its targets at every knot (all arrived).

        Every row enters the moments of every knot at once, so each knot's equations are over the
        same rows (a row whose later targets were still missing would pull the fit toward zero
        just where the next forecast's features are). A row is left out if its features span a
        bridged tick of a live channel or a live channel's target is missing at any knot; a feature
        of a channel that never had data enters as 0, so the moments stay a sum of outer products.
        """
        lam = max(self._lam, float(np.exp(-1.0 / (_MEMORY_ROWS_PER_FEATURE * self._uf.size))))
        uf, j1 = self._uf, self._n_knots
        later = (oldest + np.arange(j1)) % j1  # the steps after it, in order: knot j's target
        y, v = self._yr[later], self._vr[later]
        live = self._live > 0.5
        if not (self._cr[oldest] and v[:, live].all()):
            return
        self._scale /= lam  # forgetting: each new row weighs 1 / lam more than the last
        if self._scale > 1e100:
            for a in (self._G, self._C, self._wf, self._syy):
                a /= self._scale
            self._n /= self._scale
            self._scale = 1.0
        o = self._or[oldest][uf]
        xo = np.where(o, self._xr[oldest][uf], 0.0)
        y = np.where(v, y, 0.0)
        xs = self._scale * xo
        # the products into scratch arrays kept between rows: a fresh temporary this large is a fresh mapping
        scratch_g, scratch_c = self._scratch(xs.size)
        self._G += np.outer(xs, xo, out=scratch_g)
        self._C += np.multiply(xs[None, :, None], y[:, None, :], out=scratch_c)
        self._wf += self._scale * o
        self._n += self._scale
        self._syy += self._scale * y[0] * y[0]

    def _scratch(self, p: int) -> tuple[np.ndarray, np.ndarray]:
        """Work arrays ``(p, p)`` and ``(J + 1, p, 6)`` for one row's outer products."""
        if self._work is None or self._work[0].shape[0] != p:
            self._work = (np.empty((p, p)), np.empty((self._n_knots, p, _N_DOF)))
        return self._work

    def _update_noise(self) -> None:
        """One tick's white-noise variance per value channel, from the residual about a local quadratic."""
        if not self._noise_ok:
            return
        raw = self._raw[-_NOISE_TAPS:]
        if not np.isfinite(raw).all(axis=0).any():
            return
        resid = self._resid_op @ np.where(np.isfinite(raw), raw, 0.0)
        ok = np.isfinite(raw).all(axis=0)
        var = (resid**2).sum(axis=0) / (_NOISE_TAPS - 3)
        self._n_noise += 1
        wgt = max(1.0 / self._n_noise, self._err_floor_w)
        self._noise_var = np.where(ok, self._noise_var + wgt * (var - self._noise_var), self._noise_var)

    def _fit(self) -> None:
        """Solve the normal equations of every knot and DoF on the channels active over the last memory."""
        alive = self._seen & (self._obs_frac >= self.config.active_fraction)
        chan = self._chan_of[self._uf]
        keep = ((chan < 0) | alive[np.maximum(chan, 0)]) & (self._wf > 0.5 * self._n)
        idx = np.flatnonzero(keep)
        n, rows = self._n, self._n / self._scale
        if idx.size < 2:
            return
        g = self._G[np.ix_(idx, idx)] / n
        d = np.sqrt(np.maximum(np.diag(g), 1e-300))
        r = g / np.outer(d, d)
        rhs = (self._C[:, idx, :] / (n * d[None, :, None])).transpose(1, 0, 2).reshape(idx.size, -1)
        chunks = max(1, min(self._k - 1, _SOLVE_CHUNKS))
        self._job = {"r": r, "scale": idx.size / rows, "rhs": rhs, "d": d, "factor": None, "ridge": 0,
                     "coef": np.empty((idx.size, len(self.config.ridges) * rhs.shape[1])), "done": 0,
                     "cols": -(-rhs.shape[1] // chunks), "active": self._uf[idx], "var": self._syy / n}  # fmt: skip
        self._factor_next()  # the first candidate's factor on this tick, its columns from this tick on

    def _factor_next(self) -> None:
        """Factor the pending fit's next candidate (its ridge on the diagonal); drop the fit if it is not positive definite."""
        job = self._job
        r = job["r"].copy()
        r[np.diag_indices_from(r)] += self.config.ridges[job["ridge"]] * job["scale"] + 1e-10
        try:
            job["factor"] = linalg.cho_factor(r, lower=True, check_finite=False, overwrite_a=True)
        except linalg.LinAlgError:
            self._job = None

    def _fit_step(self) -> None:
        """The next piece of the pending fit: a candidate's factor, or its next columns solved; install the
        model when every candidate's are (one piece a tick keeps each tick's cost to one factor or chunk)."""
        job = self._job
        if job["factor"] is None:
            self._factor_next()
            if self._k > 1 or self._job is None:
                return
        width = job["rhs"].shape[1]
        a, b = job["done"], min(job["done"] + job["cols"], width)
        at = job["ridge"] * width
        job["coef"][:, at + a : at + b] = linalg.cho_solve(job["factor"], job["rhs"][:, a:b], check_finite=False) / job["d"][:, None]
        job["done"] = b
        if b < width:
            return
        job["ridge"], job["done"], job["factor"] = job["ridge"] + 1, 0, None
        if job["ridge"] == len(self.config.ridges):
            self._coef, self._active, self._var_signal = job["coef"], job["active"], job["var"]
            bins = self._active[1:] - 1  # the constant is always active and first (its weight is the rows')
            self._active_bins = (self._f_start[bins], self._f_width[bins], self._f_chan[bins])
            self._coef_chosen = None
            self._choose()
            self._job = None

    def _choose(self) -> None:
        """Each knot and DoF forecasts with the candidate of the smallest error measured over the memory (the
        lightest ridge on a tie); the chosen columns are gathered into one matrix when the choice changes."""
        if self._mse.shape[0] == 1:  # one candidate: nothing to choose
            self._coef_chosen = self._coef
            return
        chosen = self._choice_mse.argmin(axis=0)
        self._mse_chosen = np.take_along_axis(self._mse, chosen[None], axis=0)[0]
        if self._coef is not None and (self._coef_chosen is None or not np.array_equal(chosen, self._chosen)):
            width = self._n_knots * _N_DOF
            self._coef_chosen = self._coef.take(chosen.reshape(-1) * width + np.arange(width), axis=1)
        self._chosen = chosen

    def _all_knots(self, x: np.ndarray, o: np.ndarray) -> np.ndarray:
        """Every candidate's forecast at every knot ``(R, J + 1, 6)`` from a full feature vector (missing entries as 0)."""
        return self._unseen_nan((np.where(o, x, 0.0).take(self._active) @ self._coef).reshape(-1, self._n_knots, _N_DOF))

    def _knots_now(self) -> np.ndarray:
        """Every knot's forecast ``(J + 1, 6)`` at the latest tick with its chosen candidate, gathering only the
        active features (a bin with no sample is already 0): the forecast's path."""
        means, _ = self._hist.gather(self._tick, *self._active_bins)
        return self._knots_from(np.concatenate(([1.0], means)))

    def _knots_from(self, xa: np.ndarray) -> np.ndarray:
        """Every knot's forecast ``(J + 1, 6)`` from the active features ``xa`` with each one's chosen candidate;
        NaN for a DoF never seen."""
        return self._unseen_nan((xa @ self._coef_chosen).reshape(self._n_knots, _N_DOF))

    def _unseen_nan(self, knots: np.ndarray) -> np.ndarray:
        """``knots`` (..., 6) with NaN in the DoFs never seen."""
        if not self._seen[:_N_DOF].all():
            knots[..., ~self._seen[:_N_DOF]] = np.nan
        return knots

    # -- output ---------------------------------------------------------------------------
    def forecast(self, horizons_s: np.ndarray) -> SignalForecast:
        """Mean and std (``(m, 6)``) at ``horizons_s`` (s, >= 0) after the last tick."""
        if not self.ready:
            raise NotReadyError("WienerPredictor needs min_history_s of data and scored forecasts before forecasting")
        h = check_horizons(horizons_s)
        knots = self._knots_now()
        var = self._error_var()
        step = self._k * self.dt_s
        last = self._n_knots - 1
        u = h / step
        lo = np.minimum(np.maximum(np.floor(u).astype(int), 0), last)  # np.clip's own overhead is most of its cost
        f = np.minimum(np.maximum(u - lo, 0.0), 1.0)[:, None]
        # cubic (Catmull-Rom) between knots where four neighbours exist, linear at the ends
        km1, k1, k2 = np.maximum(lo - 1, 0), np.minimum(lo + 1, last), np.minimum(lo + 2, last)
        p0, p1, p2, p3 = (knots.take(k, axis=0) for k in (km1, lo, k1, k2))  # take: a fraction of indexing's cost
        cubic = p1 + 0.5 * f * (p2 - p0 + f * (2 * p0 - 5 * p1 + 4 * p2 - p3 + f * (3 * (p1 - p2) + p3 - p0)))
        linear = (1.0 - f) * p1 + f * p2
        interior = ((lo >= 1) & (lo + 2 <= last))[:, None]
        mean = np.where(interior, cubic, linear)
        v = (1.0 - f) * var.take(lo, axis=0) + f * var.take(k1, axis=0)
        if h.size and h.max() > last * step:
            beyond = h > last * step
            taper = self.config.taper_s
            g = np.clip((h[beyond] - last * step) / taper, 0.0, 1.0) if taper > 0 else np.ones(beyond.sum())
            mean[beyond] = knots[last] * (1.0 - g)[:, None]
            vs = np.maximum(self._var_signal, var[last])
            v[beyond] = var[last] + (vs - var[last]) * (1.0 - (1.0 - g) ** 2)[:, None]
        return SignalForecast(horizons_s=h, mean=mean, std=np.sqrt(v))

    def _error_var(self) -> np.ndarray:
        """Each knot's error variance against the true value ``(J + 1, 6)``: measured, less the target's noise."""
        noise = self._noise_var / self._w
        mse = self._mse_chosen
        return np.maximum(mse - noise, 0.1 * mse)

    def innovation(self) -> np.ndarray:
        """The last knot-``innovation_horizon_s`` error squared over its measured variance, ``(6,)`` (NaN if none)."""
        return self._innov.copy()
