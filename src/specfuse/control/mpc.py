"""Receding-horizon position controller: a sparse linear MPC on the 3-D double integrator, solved by OSQP.

Model
    State ``x = [p, v]`` (6,) in world ENU, input ``u`` = world acceleration excluding gravity
    (3,), m/s^2; the attitude controller adds gravity and cancels the estimated disturbance.
    ``p' = v, v' = u`` discretised exactly (zero-order hold) at ``dt_s``:
    ``x_{k+1} = A x_k + B u_k`` with ``A = [[I, dt I], [0, I]]``, ``B = [[dt^2/2 I], [dt I]]``.

Cost (``r_k`` the reference, ``du_k = u_k - u_{k-1}``, ``u_{-1}`` the input applied last cycle)
    ``sum_{k<N} |x_k - r_k|^2_Q + r_input |u_k - u_ref,k|^2 + |du_k|^2_R`` plus the terminal
    ``|[x_N - r_N; u_{N-1} - u_ref,N-1]|^2_P``, where ``P`` (9, 9) is the Riccati cost-to-go of the
    same stage cost on the system augmented with the held input (state ``[x; u_prev]``, input
    ``du``). With no constraint active and a constant reference the plan therefore equals the
    infinite-horizon LQR of that cost, whatever ``N`` (the tests check it).

Constraints
    Hard: ``accel_min <= u_k <= accel_max`` and ``|du_k| <= accel_step_max``. Soft, with L1 slacks of
    weight ``slack_penalty``: ``|v_k| <= speed_max`` per axis and ``z_k >= z_min,k`` for ``k = 1..N``
    (the current state is fixed, so ``z_min[0]`` cannot matter). Softening the states keeps every
    QP feasible: a point inside the input box always satisfies the hard rows.

Solving
    The QP (variables ``x_0..x_N, u_0..u_{N-1}``, the slacks) is built once as scipy CSC matrices and
    set up once; each cycle only ``q``, ``l`` and ``u`` change (``OSQP.update``), and the solver is
    warm-started from the previous primal and dual solution shifted along the horizon by the time
    between solves (``solve_period_s``, linear interpolation between prediction steps). A solve
    that ends other than solved / solved-inaccurate, or any non-finite input, gives the previous
    plan shifted (or ``accel_prev`` held), made to satisfy the hard bounds, with status
    ``"fallback"``: :meth:`TrackingMpc.solve` never raises for numerical trouble and never
    returns NaN.

When the MPC is re-solved faster than its prediction step (``solve_period_s < dt_s``, e.g. every
0.02 s with 0.05 s steps), ``du_0 = u_0 - accel_prev`` is the change over one control period while
``du_k`` (k >= 1) are changes over one prediction step; both share ``accel_step_max_mps2``, so the
applied command may change up to ``dt_s / solve_period_s`` times faster than the plan assumes: the
plan stays conservative, and the realised jerk keeps up with the plan (a first bound scaled down to
the control period would make it lag; ``docs/decisions/0036-mpc-solver-settings.md``).

Cost of a solve (one core, N = 30, 396 variables, 696 constraints): about 0.3 ms median and
0.6 ms p99 when tracking, 20 iterations warm; 0.5 ms cold. While a speed bound is active the
ADMM needs hundreds to a couple of thousand iterations (2-15 ms), hard bound or soft alike: feed
references the vehicle can follow so that the speed bound is a safety net, not the usual regime.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Annotated

import numpy as np
import osqp
import scipy.linalg
import scipy.sparse as sp
from pydantic import Field, StrictBool

from specfuse.core.config import NonNegative, NonNegativeInt, Positive, PositiveInt, config

__all__ = ["MpcConfig", "MpcSolution", "TrackingMpc", "double_integrator", "terminal_weight"]

NonPositive = Annotated[float, Field(le=0)]

NX = 6
"""State size ``[p, v]``."""
NU = 3
"""Input size (world acceleration)."""

_INF = np.inf
_SLACK_COST = 100.0
"""Cost coefficient of a stored slack variable, which is ``slack_penalty / _SLACK_COST`` times the slack.

The scaling matters to OSQP only (its relative dual tolerance contains ``|q|``, and its Ruiz scaling
sees the slack columns): scaled to 100, neither the first input's accuracy nor the solves for
references tens of metres away suffer (``docs/decisions/0036-mpc-solver-settings.md``).
"""
_TINY = 1e-30
"""Warm-start entries below this magnitude are set to zero (see :func:`_shifted`)."""
_RHO = 0.1
"""OSQP's initial ADMM step size (its default), restored by :meth:`TrackingMpc.reset`."""


@config
class MpcConfig:
    """Horizon, weights, limits and solver settings of :class:`TrackingMpc`.

    The default position weights (1000 horizontally, 400 vertically, against 2-3 on the velocity
    error) make the reference's position what the MPC follows above all; ``r_increment`` weights
    ``du`` per 0.05 s step (a jerk cost) and is what makes the acceleration command smooth;
    ``r_input`` is a light pull toward the feed-forward acceleration that keeps the problem well
    conditioned when the reference is consistent with it (``docs/decisions/0034-mpc-weights.md``).

    Attributes
    ----------
    dt_s : float
        Prediction step, s.
    horizon : int
        Number of prediction steps ``N`` (the plan covers ``N dt_s`` seconds).
    q_position : tuple of float
        Stage weights on the position error ``(x, y, z)``, 1/m^2 (per unit of cost).
    q_velocity : tuple of float
        Stage weights on the velocity error, (s/m)^2.
    r_increment : tuple of float
        Weights on the input increment ``du_k = u_k - u_{k-1}`` (``R`` in the paper), (s^2/m)^2; > 0.
    r_input : float
        Weight on ``u_k - u_ref,k`` (regularisation toward the reference acceleration), (s^2/m)^2.
    terminal_from_riccati : bool
        Terminal weight from the discrete algebraic Riccati equation of the input-augmented system
        (on ``[x_N, u_{N-1}]``, see the module docstring); if False, ``Q`` on ``x_N``.
    accel_min_mps2, accel_max_mps2 : tuple of float
        Hard bounds on ``u``, world acceleration excluding gravity, m/s^2: 4 horizontally (about
        22 deg of tilt at constant altitude), 3 down, 6 up, since close above the deck the UAV
        follows heave accelerations of ~3 m/s^2 under downdrafts of ~2 m/s^2
        (``docs/decisions/0035-mpc-acceleration-bounds.md``).
    accel_step_max_mps2 : tuple of float
        Hard bound on ``|du|`` per prediction step, m/s^2 (20 m/s^3 horizontally, about 2 rad/s of
        tilt rate; 30 m/s^3 vertically).
    speed_max_mps : tuple of float
        Soft bounds on ``|v|`` per axis, m/s.
    slack_penalty : float
        L1 weight of the speed and altitude-floor slacks (per m/s or m, per step). The bound is
        exact while its multiplier stays below this, so a large enough position error can buy speed
        beyond a speed bound: the bounds are a safety net for references the vehicle can follow.
    eps_abs, eps_rel : float
        OSQP tolerances (1e-4, tight enough for the first input, the one that is flown).
    max_iter : int
        OSQP iteration limit; reaching it gives the fallback.
    check_termination : int
        OSQP checks convergence every this many iterations (10: few iterations run past
        convergence, and few checks).
    solve_period_s : float or None
        Time between successive solves (the control period), s: the warm start (and the fallback)
        shifts the previous plan by this much. None means ``dt_s``.
    """

    dt_s: Positive = 0.05
    horizon: Annotated[int, Field(ge=2)] = 30
    q_position: tuple[Positive, Positive, Positive] = (1000.0, 1000.0, 400.0)
    q_velocity: tuple[NonNegative, NonNegative, NonNegative] = (2.0, 2.0, 3.0)
    r_increment: tuple[Positive, Positive, Positive] = (0.5, 0.5, 0.5)
    r_input: NonNegative = 0.05
    terminal_from_riccati: StrictBool = True
    accel_min_mps2: tuple[NonPositive, NonPositive, NonPositive] = (-4.0, -4.0, -3.0)
    accel_max_mps2: tuple[float, float, float] = (4.0, 4.0, 6.0)
    accel_step_max_mps2: tuple[Positive, Positive, Positive] = (1.0, 1.0, 1.5)
    speed_max_mps: tuple[Positive, Positive, Positive] = (8.0, 8.0, 3.0)
    slack_penalty: Positive = 1e3
    eps_abs: Positive = 1e-4
    eps_rel: NonNegative = 1e-4
    max_iter: PositiveInt = 4000
    check_termination: NonNegativeInt = 10
    solve_period_s: Positive | None = 0.02

    def __post_init__(self) -> None:
        if any(hi <= lo for lo, hi in zip(self.accel_min_mps2, self.accel_max_mps2)):
            raise ValueError(f"accel_max_mps2={self.accel_max_mps2!r} is invalid; it must be > "
                             f"accel_min_mps2={self.accel_min_mps2!r} on every axis")  # fmt: skip
        if self.solve_period_s is not None and self.solve_period_s > self.dt_s:
            raise ValueError(f"solve_period_s={self.solve_period_s!r} is invalid; it must be None or in (0, dt_s]")

    @property
    def period_s(self) -> float:
        """Time between solves, s (``solve_period_s``, or ``dt_s`` when that is None)."""
        return self.dt_s if self.solve_period_s is None else float(self.solve_period_s)


@dataclass(frozen=True)
class MpcSolution:
    """One MPC solve: the input to apply now, the plan behind it, and how the solver fared.

    Attributes
    ----------
    accel_mps2 : ndarray, shape (3,)
        First input ``u_0``, world acceleration excluding gravity, m/s^2; always finite and within
        the hard bounds.
    accel_plan_mps2 : ndarray, shape (N, 3)
        Planned inputs ``u_0..u_{N-1}``, m/s^2.
    state_plan : ndarray, shape (N + 1, 6)
        Predicted ``[p, v]`` at steps ``0..N``.
    status : str
        ``"solved"``, ``"solved_inaccurate"`` or ``"fallback"``.
    iterations : int
        OSQP iterations (0 when no solve was attempted).
    solve_ms : float
        Wall time of the whole :meth:`TrackingMpc.solve` call, ms.
    osqp_status : str
        OSQP's own status text (e.g. ``"maximum iterations reached"``), or why no solve was tried.
    """

    accel_mps2: np.ndarray
    accel_plan_mps2: np.ndarray
    state_plan: np.ndarray
    status: str
    iterations: int
    solve_ms: float
    osqp_status: str = ""


def double_integrator(dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(A (6, 6), B (6, 3))`` of ``p' = v, v' = u`` at ``dt_s``."""
    eye = np.eye(3)
    a = np.block([[eye, dt_s * eye], [np.zeros((3, 3)), eye]])
    b = np.vstack((0.5 * dt_s * dt_s * eye, dt_s * eye))
    return a, b


def terminal_weight(config: MpcConfig) -> np.ndarray:
    """Terminal weight (9, 9) on ``[x_N - r_N, u_{N-1} - u_ref]`` used by :class:`TrackingMpc`.

    With ``terminal_from_riccati`` the stabilising solution of the discrete algebraic Riccati
    equation of the system with state ``[x; u_prev]`` and input ``du``, stage cost
    ``|x|^2_Q + r_input |u_prev + du|^2 + |du|^2_R`` (a cross term); otherwise ``Q`` on ``x`` only.
    """
    q = np.diag(np.concatenate((config.q_position, config.q_velocity)))
    if not config.terminal_from_riccati:
        out = np.zeros((NX + NU, NX + NU))
        out[:NX, :NX] = q
        return out
    a, b = double_integrator(config.dt_s)
    a_aug = np.block([[a, b], [np.zeros((NU, NX)), np.eye(NU)]])
    b_aug = np.vstack((b, np.eye(NU)))
    r_in = config.r_input * np.eye(NU)
    q_aug = scipy.linalg.block_diag(q, r_in)
    r_aug = np.diag(config.r_increment) + r_in
    s_aug = np.vstack((np.zeros((NX, NU)), r_in))
    p = scipy.linalg.solve_discrete_are(a_aug, b_aug, q_aug, r_aug, s=s_aug)
    return 0.5 * (p + p.T)


class TrackingMpc:
    """Receding-horizon tracker of a ``[p, v]`` reference; one OSQP problem, updated and warm-started.

    Parameters
    ----------
    config : MpcConfig
        Horizon, weights, bounds and solver settings (validated by :class:`MpcConfig`).
    """

    def __init__(self, config: MpcConfig) -> None:
        if not isinstance(config, MpcConfig):
            raise TypeError(f"mpc: config={config!r} is invalid; it must be an MpcConfig")
        self._cfg = cfg = config
        n = self._n = config.horizon
        self._shift = config.period_s / config.dt_s
        a, b = double_integrator(config.dt_s)
        self._a, self._b = a, b
        # Variable layout: x_0..x_N, u_0..u_{N-1}, speed slacks (steps 1..N), altitude slacks (1..N).
        self._ix, self._iu = 0, NX * (n + 1)
        self._isv = self._iu + NU * n
        self._isz = self._isv + NU * n
        nvar = self._isz + n
        q_stage = np.tile(np.concatenate((cfg.q_position, cfg.q_velocity)), (n, 1))  # (n, 6)
        r_inc = np.asarray(cfg.r_increment, dtype=float)
        self._q_stage, self._r_inc = q_stage, r_inc
        self._p_term = terminal_weight(cfg)

        # Hessian H of J = z'Hz + f'z (OSQP takes P = 2H). The increments are L u - [u_prev, 0..] with
        # L = I - (shift by one step), so their weight is kron(L'L, R); the terminal weight couples
        # x_N with u_{N-1}.
        ixn, iul = self._ix + NX * n, self._iu + NU * (n - 1)
        term_idx = np.r_[ixn : ixn + NX, iul : iul + NU]
        self._term_idx = term_idx
        diff = sp.identity(n) - sp.eye(n, k=-1)
        h_x = sp.block_diag((sp.diags(q_stage.ravel()), sp.csr_matrix((NX, NX))))
        h_u = sp.kron(diff.T @ diff, sp.diags(r_inc)) + cfg.r_input * sp.identity(NU * n)
        select = sp.csr_matrix((np.ones(NX + NU), (np.arange(NX + NU), term_idx)), shape=(NX + NU, nvar))
        hess = sp.block_diag((h_x, h_u, sp.csr_matrix((nvar - self._isv, nvar - self._isv))))
        hess = hess + select.T @ sp.csr_matrix(self._p_term) @ select
        p_osqp = sp.triu(2.0 * hess, format="csc")

        # Constraints over the columns [x, u, speed slacks, altitude slacks], in row blocks:
        # dynamics (x_0 = state, x_{k+1} = A x_k + B u_k), u box, du box, v - s <= vmax, v + s >= -vmax,
        # s >= 0, z + s_z >= z_min, s_z >= 0.
        dyn_x = sp.identity(NX * (n + 1)) - sp.kron(sp.eye(n + 1, k=-1), a)
        dyn_u = -sp.kron(sp.eye(n + 1, n, k=-1), b)
        pick_v = sp.kron(sp.eye(n, n + 1, k=1), sp.hstack((sp.csr_matrix((NU, NU)), sp.identity(NU))))  # v_1..v_N
        pick_z = sp.kron(sp.eye(n, n + 1, k=1), sp.csr_matrix(([1.0], ([0], [2])), shape=(1, NX)))  # z_1..z_N
        # Slacks are stored scaled (see _SLACK_COST).
        unit = _SLACK_COST / cfg.slack_penalty
        i_u, i_s, i_z = sp.identity(NU * n), unit * sp.identity(NU * n), unit * sp.identity(n)
        a_osqp = sp.bmat(
            [
                [dyn_x, dyn_u, None, None],
                [None, i_u, None, None],
                [None, sp.kron(diff, sp.identity(NU)), None, None],
                [pick_v, None, -i_s, None],
                [pick_v, None, i_s, None],
                [None, None, sp.identity(NU * n), None],
                [pick_z, None, None, i_z],
                [None, None, None, sp.identity(n)],
            ],
            format="csc",
        )
        self._r_dyn, self._r_u = 0, NX * (n + 1)
        self._r_du = self._r_u + NU * n
        self._r_vhi = self._r_du + NU * n
        self._r_vlo = self._r_vhi + NU * n
        self._r_sv = self._r_vlo + NU * n
        self._r_z = self._r_sv + NU * n
        self._r_sz = self._r_z + n
        ncon = self._r_sz + n

        self._u_min = np.asarray(cfg.accel_min_mps2, dtype=float)
        self._u_max = np.asarray(cfg.accel_max_mps2, dtype=float)
        self._du_max = np.asarray(cfg.accel_step_max_mps2, dtype=float)
        vmax = np.tile(np.asarray(cfg.speed_max_mps, dtype=float), n)
        lo, hi = np.zeros(ncon), np.zeros(ncon)
        lo[self._r_u : self._r_du], hi[self._r_u : self._r_du] = np.tile(self._u_min, n), np.tile(self._u_max, n)
        lo[self._r_du : self._r_vhi] = np.tile(-self._du_max, n)
        hi[self._r_du : self._r_vhi] = np.tile(self._du_max, n)
        lo[self._r_vhi : self._r_vlo], hi[self._r_vhi : self._r_vlo] = -_INF, vmax
        lo[self._r_vlo : self._r_sv], hi[self._r_vlo : self._r_sv] = -vmax, _INF
        lo[self._r_sv : self._r_z], hi[self._r_sv : self._r_z] = 0.0, _INF
        lo[self._r_z : self._r_sz], hi[self._r_z : self._r_sz] = -_INF, _INF
        lo[self._r_sz :], hi[self._r_sz :] = 0.0, _INF
        self._l0, self._u0 = lo, hi
        f = np.zeros(nvar)
        f[self._isv :] = _SLACK_COST
        self._f0 = f
        self._nvar, self._ncon = nvar, ncon

        self._solver = osqp.OSQP()
        self._solver.setup(
            p_osqp, f.copy(), a_osqp, lo.copy(), hi.copy(),
            eps_abs=cfg.eps_abs, eps_rel=cfg.eps_rel, max_iter=int(cfg.max_iter),
            check_termination=int(cfg.check_termination), polishing=False, warm_starting=True,
            rho=_RHO, verbose=False,
        )  # fmt: skip
        self._shift_x = _shift_indices(self._primal_blocks(), self._shift, nvar)
        self._shift_y = _shift_indices(self._dual_blocks(), self._shift, ncon)
        self._z_prev: np.ndarray | None = None
        self._y_prev: np.ndarray | None = None
        self._plan_prev: np.ndarray | None = None

    @property
    def config(self) -> MpcConfig:
        """The configuration."""
        return self._cfg

    @property
    def problem_size(self) -> tuple[int, int]:
        """``(variables, constraints)`` of the QP."""
        return self._nvar, self._ncon

    def reset(self) -> None:
        """Forget the previous solution and OSQP's adapted step size (the next solve starts cold)."""
        self._z_prev = self._y_prev = self._plan_prev = None
        self._solver.update_settings(rho=_RHO)

    def _primal_blocks(self) -> list[tuple[int, int, int]]:
        """``(start, steps, size)`` of each time-indexed run of variables."""
        n = self._n
        return [(self._ix, n + 1, NX), (self._iu, n, NU), (self._isv, n, NU), (self._isz, n, 1)]

    def _dual_blocks(self) -> list[tuple[int, int, int]]:
        """``(start, steps, size)`` of each time-indexed run of constraint rows."""
        n = self._n
        return [(self._r_dyn, n + 1, NX)] + [
            (r, n, NU) for r in (self._r_u, self._r_du, self._r_vhi, self._r_vlo, self._r_sv)
        ] + [(self._r_z, n, 1), (self._r_sz, n, 1)]  # fmt: skip

    def solve(
        self,
        state: np.ndarray,
        accel_prev: np.ndarray,
        reference: np.ndarray,
        accel_reference: np.ndarray | None = None,
        z_min: np.ndarray | None = None,
    ) -> MpcSolution:
        """Plan from ``state`` (6,) ``[p, v]`` after ``accel_prev`` (3,) was applied, to follow ``reference``.

        ``reference`` (N + 1, 6) is the desired ``[p, v]`` at steps ``0..N`` (times now + k dt_s);
        ``accel_reference`` (N, 3) the feed-forward acceleration (zeros if None); ``z_min`` (N + 1,)
        or a scalar, an optional soft floor on the altitude (non-finite entries mean no floor).
        Wrong shapes raise ``ValueError``; numerical trouble gives a ``"fallback"`` solution.
        """
        t0 = time.perf_counter()
        n, cfg = self._n, self._cfg
        x0 = np.asarray(state, dtype=float).reshape(NX)
        u_prev = np.asarray(accel_prev, dtype=float).reshape(NU)
        ref = np.asarray(reference, dtype=float)
        if ref.shape != (n + 1, NX):
            raise ValueError(f"mpc: reference must be ({n + 1}, {NX}), got {ref.shape}")
        if accel_reference is None:
            uref = np.zeros((n, NU))
        else:
            uref = np.asarray(accel_reference, dtype=float)
            if uref.shape != (n, NU):
                raise ValueError(f"mpc: accel_reference must be ({n}, {NU}), got {uref.shape}")
        if z_min is None:
            zfloor = None
        else:
            zfloor = np.broadcast_to(np.asarray(z_min, dtype=float), (n + 1,))
            zfloor = np.where(np.isfinite(zfloor), zfloor, -_INF)
        if not all(np.isfinite(a).all() for a in (x0, u_prev, ref, uref)):
            return self._fallback(x0, u_prev, t0, 0, "non-finite input")
        u_prev = np.minimum(np.maximum(u_prev, self._u_min), self._u_max)  # keeps the first-step box non-empty

        # Linear cost f = -2 H z_ref, plus the pull of u_prev on du_0.
        r_inc = self._r_inc
        f = self._f0.copy()
        f[self._ix : self._ix + NX * n] = (-2.0 * self._q_stage * ref[:n]).ravel()
        term_ref = np.concatenate((ref[n], uref[n - 1]))
        f[self._term_idx] = -2.0 * self._p_term @ term_ref
        fu = -2.0 * cfg.r_input * uref
        fu[0] -= 2.0 * r_inc * u_prev
        f[self._iu : self._isv] += fu.ravel()
        lo, hi = self._l0.copy(), self._u0.copy()
        lo[0:NX] = hi[0:NX] = x0
        d0 = self._du_max
        lo[self._r_du : self._r_du + NU] = u_prev - d0
        hi[self._r_du : self._r_du + NU] = u_prev + d0
        if zfloor is not None:
            lo[self._r_z : self._r_sz] = zfloor[1:]
        self._solver.update(q=f, l=lo, u=hi)

        xw, yw = self._warm_start(x0)
        self._solver.warm_start(x=xw, y=yw)
        res = self._solver.solve(raise_error=False)
        status_val = res.info.status_val
        iters = int(res.info.iter)
        if status_val == osqp.SolverStatus.OSQP_SOLVED:
            status = "solved"
        elif status_val == osqp.SolverStatus.OSQP_SOLVED_INACCURATE:
            status = "solved_inaccurate"
        else:
            return self._fallback(x0, u_prev, t0, iters, str(res.info.status))
        z = res.x
        if z is None or not np.isfinite(z).all():
            return self._fallback(x0, u_prev, t0, iters, f"{res.info.status} (non-finite solution)")
        plan = np.minimum(np.maximum(z[self._iu : self._isv].reshape(n, NU), self._u_min), self._u_max)
        plan[0] = np.minimum(np.maximum(plan[0], u_prev - d0), u_prev + d0)
        self._z_prev, self._y_prev, self._plan_prev = z, res.y, plan.copy()
        states = z[: NX * (n + 1)].reshape(n + 1, NX).copy()
        ms = 1e3 * (time.perf_counter() - t0)
        return MpcSolution(plan[0].copy(), plan, states, status, iters, ms, str(res.info.status))

    def _warm_start(self, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Primal and dual starting points: the previous solution shifted by one solve period (zeros at first)."""
        if self._z_prev is None:
            return np.zeros(self._nvar), np.zeros(self._ncon)
        xw = _shifted(self._z_prev, self._shift_x)
        xw[0:NX] = x0
        return xw, _shifted(self._y_prev, self._shift_y)

    def _fallback(self, x0: np.ndarray, u_prev: np.ndarray, t0: float, iters: int, why: str) -> MpcSolution:
        """The previous plan shifted (or ``u_prev`` held) made to meet the hard bounds, and its prediction."""
        n = self._n
        u_prev = np.nan_to_num(np.minimum(np.maximum(u_prev, self._u_min), self._u_max), nan=0.0)
        if self._plan_prev is not None:
            lo_i, hi_i, w = _shift_indices([(0, n, NU)], self._shift, NU * n)
            flat = self._plan_prev.ravel()
            plan = _shifted(flat, (lo_i, hi_i, w)).reshape(n, NU)
        else:
            plan = np.tile(u_prev, (n, 1))
        prev, d = u_prev, self._du_max
        for k in range(n):  # enforce |du| and the box step by step
            step = np.minimum(np.maximum(plan[k], prev - d), prev + d)
            plan[k] = prev = np.minimum(np.maximum(step, self._u_min), self._u_max)
        x = np.nan_to_num(x0, nan=0.0, posinf=0.0, neginf=0.0)
        states = np.empty((n + 1, NX))
        states[0] = x
        for k in range(n):
            x = self._a @ x + self._b @ plan[k]
            states[k + 1] = x
        self._plan_prev = plan.copy()
        self._z_prev = np.zeros(self._nvar)
        self._z_prev[: NX * (n + 1)] = states.ravel()
        self._z_prev[self._iu : self._isv] = plan.ravel()
        self._y_prev = np.zeros(self._ncon)
        ms = 1e3 * (time.perf_counter() - t0)
        return MpcSolution(plan[0].copy(), plan, states, "fallback", iters, ms, why)


def _shifted(values: np.ndarray, shift: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
    """``values`` moved along the horizon by :func:`_shift_indices` output, with tiny entries set to zero.

    Flushing matters: held still (a hover with a constant reference), the duals of inactive rows
    decay geometrically from solve to solve into subnormal numbers, on which OSQP's iterations run
    about ten times slower.
    """
    lo, hi, w = shift
    out = values[lo] * w + values[hi] * (1.0 - w)
    out[np.abs(out) < _TINY] = 0.0
    return out


def _shift_indices(
    blocks: list[tuple[int, int, int]], shift: float, size: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Index pairs and weights that move each time-indexed block ``shift`` steps earlier.

    Entry ``j`` of step ``k`` becomes ``w v[lo] + (1 - w) v[hi]``: linear interpolation of the
    same entry at fractional step ``k + shift``, held at the last step. Entries outside the blocks
    map to themselves.
    """
    lo = np.arange(size)
    hi = np.arange(size)
    w = np.ones(size)
    for start, steps, width in blocks:
        pos = np.minimum(np.arange(steps) + shift, steps - 1)
        k0 = np.floor(pos).astype(int)
        k1 = np.minimum(k0 + 1, steps - 1)
        frac = pos - k0
        for j in range(width):
            idx = start + np.arange(steps) * width + j
            lo[idx] = start + k0 * width + j
            hi[idx] = start + k1 * width + j
            w[idx] = 1.0 - frac
    return lo, hi, w
