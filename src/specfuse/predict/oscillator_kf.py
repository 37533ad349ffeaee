"""A Kalman filter over a bank of stochastic harmonic oscillators, batched over channels.

Each harmonic component (a *line*) is the paper's oscillator ``v = [x, x']`` with
``x = A sin(Phi)``, ``x' = w A cos(Phi)``, made a model of a random sea: it is lightly damped
(rate ``a = zeta w``) and driven by a random force. With ``order = 1`` the force is white
noise and the line is a Lorentzian, whose tails fall only as ``w^-4``; summed over a bank,
those tails tell the filter that the sea is far rougher (less predictable) than it is.
With ``order = q > 1`` the force is itself the output of a noise-driven oscillator at the
same frequency, ``q`` stages in a chain (``x_s'' + 2 a x_s' + w^2 x_s = w^2 x_{s+1}``), so the
line's spectrum is the Lorentzian to the power ``q``: narrower, with tails falling as
``w^-4q``. Each line's stationary variance is its measured energy. The transition is exact
(closed form in the modal basis of one stage), and so is the stationary covariance.

A slow Ornstein-Uhlenbeck *level* per channel absorbs the offsets that detrending upstream
leaves. The filter measures each channel's value ``sum_lines x + level`` and, optionally,
one derivative of it: the rate ``sum_lines x'`` (a gyro) or the acceleration
``sum_lines x''`` (an accelerometer), with ``x'' = -w^2 x - 2 a x' + w^2 x_2`` from the line's
own dynamics (``x_2`` the next stage's position). Its covariance is never stored: started from the
stationary prior, the Riccati increments ``P_{k+1} - P_k = L_k M_k L_k^T`` keep the rank of
the measurement (the Chandrasekhar recursions; Kailath, Sayed and Hassibi, *Linear
Estimation*, 2000, ch. 11), so with the block-diagonal transition a step costs ``O(n)``
instead of ``O(n^3)``, and the gains are exactly the time-varying Kalman gains. Once the
increments vanish the gain is the steady-state one and is frozen. The forecast variance on
a grid of horizons is accumulated from the same increments, and the grid's products with them
follow by a recursion of their own, so a step never touches the whole grid. The transition is
one sparse matrix over the whole bank. At 6 x 811 states (six channels of 135 three-stage
lines) a filter step (predict and update) costs ~0.1 ms converged and 0.3-0.4 ms while
converging on one core; the banks of a trial do not converge within their minute of life.
"""

from __future__ import annotations

from math import factorial

import numpy as np
import scipy.sparse as sp

_CONVERGED = 1e-10
"""Relative change of the innovation variance in one step below which the gain is frozen.

The slowest lines (the narrowest, most predictable ones) settle last, while the innovation
variance has long stopped moving; a looser tolerance (1e-6) was measured to cost 18 % of
the 1 s accuracy.
"""


def _modal(omega: np.ndarray, zeta_omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pole ``lam = -a + i wd``, ``g = conj(lam) - lam`` and the coupling scale ``c = w^2 / g``.

    In the basis ``V = [[1, 1], [lam, conj(lam)]]`` of one stage the coupling into the
    previous stage is ``C' = c [-1, 1]^T [1, 1]``.
    """
    omega, a = np.broadcast_arrays(np.asarray(omega, float), np.asarray(zeta_omega, float))
    lam = np.asarray(-a + 1j * np.sqrt(np.maximum(omega**2 - a**2, 1e-12)))
    gap = np.asarray(-2j * lam.imag)
    return lam, gap, omega**2 / gap


def _from_modal(x: np.ndarray, lam: np.ndarray, gap: np.ndarray, right_inverse: bool) -> np.ndarray:
    """``V X V^-1`` (``right_inverse``) or ``V X V^H`` for 2 x 2 blocks ``x`` (..., 2, 2), real part."""
    lamc = lam.conj()
    y0 = x[..., 0, :] + x[..., 1, :]
    y1 = lam[..., None] * x[..., 0, :] + lamc[..., None] * x[..., 1, :]
    out = np.empty(x.shape)
    for i, y in enumerate((y0, y1)):
        if right_inverse:
            out[..., i, 0] = ((y[..., 0] * lamc - y[..., 1] * lam) / gap).real
            out[..., i, 1] = ((y[..., 1] - y[..., 0]) / gap).real
        else:
            out[..., i, 0] = (y[..., 0] + y[..., 1]).real
            out[..., i, 1] = (y[..., 0] * lamc + y[..., 1] * lam).real
    return out


def oscillator_transition(
    omega: np.ndarray, zeta_omega: np.ndarray, h: np.ndarray, order: int = 1
) -> np.ndarray:
    """Exact transition ``exp(A h)`` of a chain of ``order`` damped oscillators: ``(..., 2q, 2q)``.

    ``A`` has diagonal blocks ``[[0, 1], [-w^2, -2 a]]`` (``w`` rad/s, ``a = zeta w`` 1/s,
    underdamped) and the coupling ``A[2s + 1, 2s + 2] = w^2``. In the eigenbasis of one
    stage the chain is block bidiagonal, so ``exp(A h)`` is a sum over paths of divided
    differences of ``exp(z h)`` at the two poles ``lam, conj(lam) = -a +/- i wd``.
    """
    omega, zeta_omega, h = np.broadcast_arrays(*(np.asarray(v, float) for v in (omega, zeta_omega, h)))
    lam, gap, c = _modal(omega, zeta_omega)
    e = np.exp(lam * h)
    dd = {}  # dd[m, n]: divided difference of exp(z h) with m nodes at lam and n at conj(lam)
    for k in range(1, order + 1):
        dd[k, 0] = h ** (k - 1) / factorial(k - 1) * e
        dd[0, k] = dd[k, 0].conj()
        for m in range(1, k):
            dd[m, k - m] = (dd[m - 1, k - m] - dd[m, k - m - 1]) / gap
    out = np.zeros(omega.shape + (2 * order, 2 * order))
    for k in range(order):  # block (s, s + k) is the same for every s
        block = np.zeros(omega.shape + (2, 2), complex)
        for path in np.ndindex(*(2,) * (k + 1)):
            sign = (-1.0) ** path[:-1].count(0)
            block[..., path[0], path[-1]] += sign * c**k * dd[path.count(0), path.count(1)]
        block = _from_modal(block, lam, gap, right_inverse=True)
        for s in range(order - k):
            out[..., 2 * s : 2 * s + 2, 2 * (s + k) : 2 * (s + k) + 2] = block
    return out


def stationary_covariance(omega: np.ndarray, zeta_omega: np.ndarray, order: int) -> np.ndarray:
    """Stationary covariance ``(..., 2q, 2q)`` of the chain, scaled to unit variance of ``x``.

    Solves ``A P + P A^T + B B^T = 0`` (white noise into the last stage's velocity) in the
    modal basis, where ``A`` is upper triangular, by back substitution (Bartels-Stewart).
    """
    omega, zeta_omega = np.broadcast_arrays(np.asarray(omega, float), np.asarray(zeta_omega, float))
    lam, gap, c = _modal(omega, zeta_omega)
    d = 2 * order
    mu = [lam if i % 2 == 0 else lam.conj() for i in range(d)]
    b = [np.zeros(()) for _ in range(d - 2)] + [-1.0 / gap, 1.0 / gap]  # V^-1 [0, 1]^T, last stage
    coupling = [-c if i % 2 == 0 else c for i in range(d)]  # J[i, k] for k in the next stage
    p = np.zeros(omega.shape + (d, d), complex)
    for i in range(d - 1, -1, -1):
        for j in range(d - 1, -1, -1):
            acc = b[i] * np.conj(b[j])
            if i + 2 - i % 2 < d:
                nxt = 2 * (i // 2 + 1)
                acc = acc + coupling[i] * (p[..., nxt, j] + p[..., nxt + 1, j])
            if j + 2 - j % 2 < d:
                nxt = 2 * (j // 2 + 1)
                acc = acc + np.conj(coupling[j]) * (p[..., i, nxt] + p[..., i, nxt + 1])
            p[..., i, j] = -acc / (mu[i] + np.conj(mu[j]))
    out = np.empty(omega.shape + (d, d))
    for s in range(order):
        for t in range(order):
            out[..., 2 * s : 2 * s + 2, 2 * t : 2 * t + 2] = _from_modal(
                p[..., 2 * s : 2 * s + 2, 2 * t : 2 * t + 2], lam, gap, right_inverse=False
            )
    return out / out[..., :1, :1]


def _rows_times(grid: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """``grid @ cols`` for (c, k, n) rows and thin (c, n, p) columns, computed as ``(cols^T grid^T)^T``:
    the same products, 25 % faster for p = 2 (the transposed BLAS call streams the large rows once)."""
    return np.swapaxes(np.swapaxes(cols, 1, 2) @ np.swapaxes(grid, 1, 2), 1, 2)


def _block_transition(f: np.ndarray, f_level: np.ndarray) -> sp.csr_matrix:
    """The whole bank's transition as one sparse matrix ``(c n, c n)``: the lines' blocks ``f``
    (c, m, d, d), each channel's level ``f_level`` (c,) last. One sparse product is about twice
    as fast as the stack of 6 x 6 products (one per line) it replaces."""
    c, m, d, _ = f.shape
    n = m * d + 1
    ch, line, i, j = np.nonzero(f)
    rows = np.concatenate([ch * n + line * d + i, np.arange(c) * n + n - 1])
    cols = np.concatenate([ch * n + line * d + j, np.arange(c) * n + n - 1])
    values = np.concatenate([f[ch, line, i, j], f_level])
    return sp.csr_matrix((values, (rows, cols)), shape=(c * n, c * n))


def _inv(a: np.ndarray) -> np.ndarray:
    """Inverse of a stack of 1 x 1 or 2 x 2 matrices ``(..., p, p)``."""
    if a.shape[-1] == 1:
        return 1.0 / a
    det = a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]
    out = np.empty_like(a)
    out[..., 0, 0], out[..., 1, 1] = a[..., 1, 1] / det, a[..., 0, 0] / det
    out[..., 0, 1], out[..., 1, 0] = -a[..., 0, 1] / det, -a[..., 1, 0] / det
    return out


class OscillatorBankKF:
    """Kalman filter for ``c`` channels of ``m`` oscillator lines of ``order`` stages each.

    Parameters
    ----------
    omega, zeta_omega, variance : (c, m) line frequencies (rad/s), damping rates (1/s) and
        stationary variances (units^2; 0 pads a channel).
    order : stages per line, q.
    level_var, level_tau_s : (c,) stationary variance (units^2) and time constant (s) of each
        channel's level, a slow Ornstein-Uhlenbeck offset (what detrending upstream left).
    r : (c, 2) noise variance of a value and of its derivative measurement (``inf``: never measured).
    dt_s : filter step, s.
    horizon_s : the forecast grid spans ``[0, horizon_s]``; beyond it the mean extends the grid
        on demand and the variance is the stationary one.
    restart_after : a channel whose last update is more than this many steps old restarts its
        covariance recursion at its next update (:meth:`update`).
    derivative : (c,) which derivative each channel's second measurement is: 1 the rate, 2 the
        acceleration (default: rates everywhere).

    Notes
    -----
    Filtering needs the forecast grid: call :meth:`extend_grid` (at once, or in pieces to
    spread the work) until :attr:`grid_ready`.
    """

    def __init__(
        self,
        omega: np.ndarray,
        zeta_omega: np.ndarray,
        variance: np.ndarray,
        order: int,
        level_var: np.ndarray,
        level_tau_s: np.ndarray,
        r: np.ndarray,
        dt_s: float,
        horizon_s: float,
        restart_after: int,
        derivative: np.ndarray | None = None,
    ) -> None:
        self.omega, self.zeta_omega = np.asarray(omega, float), np.asarray(zeta_omega, float)
        self.variance, self.order, self.dt_s = np.asarray(variance, float), int(order), float(dt_s)
        self.restart_after = int(restart_after)
        c, m = self.omega.shape
        self.c, self.m, self.d = c, m, 2 * self.order
        self.n = self.d * m + 1  # the lines' states, then the level
        self.horizon_steps = int(np.ceil(horizon_s / self.dt_s)) + 2
        self._f = oscillator_transition(self.omega, self.zeta_omega, dt_s, self.order)
        self._level_tau = np.asarray(level_tau_s, float)
        self._f_level = np.exp(-dt_s / self._level_tau)
        self._f_sparse = _block_transition(self._f, self._f_level)
        level_var = np.asarray(level_var, float)
        r = np.asarray(r, float)
        self._has_derivative = np.isfinite(r[:, 1])
        self.p = 2 if self._has_derivative.any() else 1
        self._h = np.zeros((c, self.p, self.n))  # measurement rows: value, derivative
        self._h[:, 0, 0 : -1 : self.d] = 1.0
        self._h[:, 0, -1] = 1.0
        if self.p == 2:
            order = np.ones(c, dtype=int) if derivative is None else np.asarray(derivative, int)
            if order.shape != (c,) or not np.isin(order, (1, 2)).all():
                raise ValueError("derivative must be (c,) of 1 (rate) or 2 (acceleration)")
            rate, accel = self._has_derivative & (order == 1), self._has_derivative & (order == 2)
            self._h[rate, 1, 1 : -1 : self.d] = 1.0
            self._h[accel, 1, 0 : -1 : self.d] = -self.omega[accel] ** 2
            self._h[accel, 1, 1 : -1 : self.d] = -2.0 * self.zeta_omega[accel]
            if self.order > 1:  # the first stage is driven by the second
                self._h[accel, 1, 2 : -1 : self.d] = self.omega[accel] ** 2
        self._r = np.eye(self.p) * np.where(np.isfinite(r[:, : self.p]), r[:, : self.p], 1.0)[:, None, :]
        self.var_model = self.variance.sum(axis=1) + level_var
        self.x = np.zeros((c, self.n))
        self.steps_since_update = np.zeros(c, dtype=int)
        self.last_nis = np.full(c, np.nan)
        # Forecast grid, (c, k, 2, n): row j is H_value F^j and its time derivative.
        first = np.zeros((c, 1, 2, self.n))
        first[:, 0, 0] = self._h[:, 0]
        first[:, 0, 1, 1 : -1 : self.d] = 1.0
        first[:, 0, 1, -1] = -1.0 / self._level_tau
        self._grid = first
        # Chandrasekhar state: P^- H^T, innovation covariance and inverse, increment L M L^T,
        # and sum_j (g L_j) M_j (g L_j)^T on the grid; ``_prior`` holds their initial values (and,
        # once the grid is built, those of G L and G P H', so a restart before then resets six).
        p_inf = stationary_covariance(self.omega, self.zeta_omega, self.order) * self.variance[..., None, None]
        pht = np.swapaxes(self._h, 1, 2).copy()
        pht[:, :-1] = (p_inf @ pht[:, :-1].reshape(c, m, self.d, self.p)).reshape(c, -1, self.p)
        pht[:, -1] *= level_var[:, None]
        re = self._h @ pht + self._r
        self._prior = (pht, re, _inv(re), self.transition(pht), -_inv(re), np.zeros((c, self.horizon_steps)))
        self._pht, self._re, self._re_inv, self._l, self._mm, self._dvar = (a.copy() for a in self._prior)
        # The grid's value rows times L and times P H' (c, k, p), kept by the recursion once the grid is built.
        self._gl: np.ndarray | None = None
        self._w: np.ndarray | None = None
        self._var: np.ndarray | None = None
        self.converged = np.zeros(c, dtype=bool)
        self._measured = np.zeros(c, dtype=bool)  # a full update happened: the next one advances

    # -- model algebra --------------------------------------------------------------------
    def transition(self, v: np.ndarray) -> np.ndarray:
        """The one-step transition applied to the columns of ``v`` ``(c, n, k)``."""
        return (self._f_sparse @ v.reshape(self.c * self.n, -1)).reshape(v.shape)

    @property
    def grid_ready(self) -> bool:
        """True once the forecast grid spans the horizon."""
        return self._grid.shape[1] >= self.horizon_steps

    def extend_grid(self, size: int | None = None) -> None:
        """Grow the forecast grid to ``size`` filter steps (default: the horizon).

        The mean uses a float32 copy (its rounding, ~1e-7 of a line's amplitude, is far below
        any forecast error, and it halves the memory traffic of a forecast); the variance
        keeps float64 rows, as it is a difference of nearly equal terms.
        """
        size = self.horizon_steps if size is None else size
        have = self._grid.shape[1]
        if size <= have:
            return
        rows = [self._grid[:, -1]]
        for _ in range(size - have):
            last, nxt = rows[-1], np.empty_like(rows[-1])
            lines = last[:, :, :-1].reshape(self.c, 2, self.m, self.d).transpose(0, 2, 1, 3) @ self._f
            nxt[:, :, :-1] = lines.transpose(0, 2, 1, 3).reshape(self.c, 2, -1)
            nxt[:, :, -1] = self._f_level[:, None] * last[:, :, -1]
            rows.append(nxt)
        self._grid = np.concatenate([self._grid, np.stack(rows[1:], axis=1)], axis=1)
        if self.grid_ready:
            self._grid_mean = self._grid.reshape(self.c, -1, self.n).astype(np.float32)
        if self.grid_ready and self._gl is None:
            self._grid_value = np.ascontiguousarray(self._grid[:, : self.horizon_steps, 0])
            self._grid_last = self._grid_value[:, -1:].copy()  # (c, 1, n)
            pht0, l0 = self._prior[0], self._prior[3]
            self._prior += (_rows_times(self._grid_value, l0), _rows_times(self._grid_value, pht0))
            self._gl, self._w = _rows_times(self._grid_value, self._l), _rows_times(self._grid_value, self._pht)

    # -- filtering ------------------------------------------------------------------------
    def value(self) -> np.ndarray:
        """Each channel's current value estimate ``H_value x``, ``(c,)``."""
        return np.einsum("cn,cn->c", self._h[:, 0], self.x)

    def predict(self) -> None:
        """Propagate the state one step."""
        self.x = self.transition(self.x[:, :, None])[:, :, 0]
        self.steps_since_update += 1

    def update(self, y: np.ndarray, derivative: np.ndarray | None = None) -> None:
        """Correct with values ``y`` (c,) and optional ``derivative`` measurements (c,: the rate
        or the acceleration, as the bank was built); NaN entries are not used.

        A channel with every measurement it expects takes the current Kalman gain and advances
        the gain recursion; one with only some uses the exact gain for that subset and leaves
        the recursion as it is. After a gap of a few steps the next gain in the sequence is
        used (exact in steady state, slightly small after a gap). After a gap longer than
        ``restart_after`` steps the recursion restarts from the stationary prior ``P_inf``,
        an upper bound on the true prior ``P_inf - F^k (P_inf - P_post) F^k'``: the filter
        is then conservative and takes large gains, so it re-acquires within seconds; the
        mean carries over. Records the normalised squared innovation of the value.
        """
        z = np.full((self.c, self.p), np.nan)
        z[:, 0] = y
        if self.p == 2 and derivative is not None:
            z[:, 1] = np.where(self._has_derivative, np.asarray(derivative, float), np.nan)
        ok = np.isfinite(z)
        full = ok[:, 0] & (ok[:, 1] | ~self._has_derivative) if self.p == 2 else ok[:, 0]
        stale = full & (self.steps_since_update > self.restart_after)
        late = ok[:, 0] & ~stale & (self.steps_since_update > 1)
        s_late = self._var_at(self.steps_since_update) + self._r[:, 0, 0] if late.any() else None
        self.restart(stale)
        self._advance(full & self._measured & ~self.converged)
        self._measured |= full
        innov = np.where(ok, z - (self._h @ self.x[:, :, None])[:, :, 0], 0.0)
        s_value = self._re[:, 0, 0] if s_late is None else np.where(late, s_late, self._re[:, 0, 0])
        self.last_nis = np.where(ok[:, 0], innov[:, 0] ** 2 / s_value, np.nan)
        diag = np.diagonal(self._re, axis1=1, axis2=2)[:, None, :]
        weights = np.where(full[:, None], (self._re_inv @ innov[:, :, None])[:, :, 0], innov / diag[:, 0])
        self.x += (self._pht @ weights[:, :, None])[:, :, 0]
        self.steps_since_update[ok.any(axis=1)] = 0

    def restart(self, ch: np.ndarray) -> None:
        """Reset the covariance recursion of channels ``ch`` (bool, (c,)) to the stationary prior
        (the mean is kept): the filter re-acquires with large gains, conservatively."""
        if not ch.any():
            return
        for now, prior in zip(self._recursion(), self._prior):
            now[ch] = prior[ch]
        self.converged[ch] = False
        self._measured[ch] = False
        self._var = None

    def _recursion(self) -> tuple[np.ndarray, ...]:
        """The Chandrasekhar state, in the order of ``_prior``."""
        return self._pht, self._re, self._re_inv, self._l, self._mm, self._dvar, self._gl, self._w

    def _advance(self, ch: np.ndarray) -> None:
        """One Chandrasekhar step ``k -> k + 1`` for the channels ``ch``.

        It runs when the next full measurement arrives, so between measurements the recursion
        describes the last posterior. With ``U = H L_k``:
        ``P_{k+1} H' = P_k H' + L M U'``, ``R_e' = R_e + U M U'``,
        ``L_{k+1} = F (L_k - P_{k+1} H' R_e'^-1 U)``, ``M_{k+1} = M + M U' R_e^-1 U M``.
        The grid's products follow without touching the grid (``g_j F = g_{j+1}``):
        ``W = G P H'`` gains ``(G L) M U'``, and ``(G L_{k+1})_j = (G L_k)_{j+1} - W_{j+1} R_e'^-1 U``,
        the last row computed afresh; so a step costs ``O(n)``, not ``O(n k)``.
        """
        if not ch.any():
            return
        u = self._h @ self._l
        mut = self._mm @ np.swapaxes(u, 1, 2)
        step = u @ mut
        pht = self._pht + self._l @ mut
        re = self._re + step
        re_inv = _inv(re)
        gain_u = re_inv @ u
        l_next = self.transition(self._l - pht @ gain_u)
        w = self._w + self._gl @ mut
        gl = np.empty_like(self._gl)
        gl[:, :-1] = self._gl[:, 1:] - w[:, 1:] @ gain_u
        gl[:, -1] = (self._grid_last @ l_next)[:, 0]
        new = (
            pht,
            re,
            re_inv,
            l_next,
            self._mm + mut @ self._re_inv @ (u @ self._mm),
            self._dvar + ((self._gl @ self._mm) * self._gl).sum(axis=2),
            gl,
            w,
        )
        old = self._recursion()
        if not ch.all():
            new = tuple(np.where(ch.reshape((-1,) + (1,) * (a.ndim - 1)), a, b) for a, b in zip(new, old))
        self._pht, self._re, self._re_inv, self._l, self._mm, self._dvar, self._gl, self._w = new
        size = np.abs(np.diagonal(step, axis1=1, axis2=2)) / np.diagonal(re, axis1=1, axis2=2)
        self.converged |= ch & np.all(size < _CONVERGED, axis=1)
        self._var = None

    def _variance_grid(self) -> np.ndarray:
        """Forecast variance ``(c, k)`` at filter steps after the last update:
        ``var_model + g (P_post - P_inf) g'`` with ``P_post - P_inf = sum L M L' - P H' R_e^-1 H P``."""
        if self._var is None:
            quad = np.einsum("chp,cpq,chq->ch", self._w, self._re_inv, self._w)
            self._var = np.maximum(self.var_model[:, None] + self._dvar - quad, 0.0)
        return self._var

    def _var_at(self, steps: np.ndarray) -> np.ndarray:
        """Variance ``(c, ...)`` at ``steps`` (c, ...) filter steps after the last update, linear in
        between; past the grid, the stationary variance (what a forecast tends to, from below)."""
        var = self._variance_grid()
        pos = np.asarray(steps, float)
        lo = np.minimum(pos.astype(int), var.shape[1] - 2)
        f = pos - lo
        rows = np.arange(self.c).reshape((-1,) + (1,) * (pos.ndim - 1))
        inside = (1.0 - f) * var[rows, lo] + f * var[rows, lo + 1]
        return np.where(f <= 1.0, inside, self.var_model.reshape(rows.shape))

    # -- forecasting ----------------------------------------------------------------------
    def forecast_mean(self, horizons_s: np.ndarray) -> np.ndarray:
        """Mean value ``(h, c)`` at ``horizons_s`` (s, >= 0) after the state's time.

        Exact at multiples of the filter step; in between, the cubic Hermite interpolant of
        the exact values and slopes there (relative error below ``(w dt)^4 / 384``, 3e-4 at
        1 Hz and 0.1 s).
        """
        pos = np.asarray(horizons_s, float) / self.dt_s
        lo = pos.astype(int)
        k = int(lo.max(initial=0)) + 2
        self.extend_grid(k)
        grid = (self._grid_mean[:, : 2 * k] @ self.x.astype(np.float32)[:, :, None]).reshape(self.c, k, 2)
        y0, y1 = grid[:, lo, 0].astype(float), grid[:, lo + 1, 0].astype(float)
        d0, d1 = grid[:, lo, 1] * self.dt_s, grid[:, lo + 1, 1] * self.dt_s
        s = (pos - lo)[None, :]
        s2, s3 = s * s, s * s * s
        mean = (2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + s) * d0 + (3 * s2 - 2 * s3) * y1 + (s3 - s2) * d1
        return mean.T

    def forecast_var(self, horizons_s: np.ndarray) -> np.ndarray:
        """Variance ``(h, c)`` of the value at ``horizons_s`` (s, >= 0) after the state's time.

        Exact at filter steps after the last update (``g (P_post - P_inf) g' + var_model``,
        ``g = H_value F^j``), linear in between; the horizon counts from the last update, so
        during a gap the variance grows, and past the grid it is ``var_model``.
        """
        steps = np.asarray(horizons_s, float)[None, :] / self.dt_s + self.steps_since_update[:, None]
        return self._var_at(steps).T

    def amplitudes_phases(self) -> tuple[np.ndarray, np.ndarray]:
        """Amplitude ``A = |v|`` (in the oscillator's metric) and phase ``Phi = atan2(w x, x')`` of
        every line's first stage ``v = [x, x']``; ``(c, m)`` each.

        For light damping the mean forecast is ``sum_i A_i sin(w_i h + Phi_i)`` over a fraction
        of a line's coherence time ``1 / a`` (the paper's conditioned prediction).
        """
        v = self.x[:, :-1].reshape(self.c, self.m, self.d)
        amplitude = np.hypot(v[..., 0], v[..., 1] / np.maximum(self.omega, 1e-12))
        return amplitude, np.arctan2(self.omega * v[..., 0], v[..., 1])
