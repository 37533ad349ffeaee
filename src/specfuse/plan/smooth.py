"""Low-cost path optimiser: coarse (shortcutting), fine (smooth fit), then SQP refinement.

Coarse
    Greedy shortcutting of the tree's path: from each kept waypoint jump to the farthest later one
    whose straight space-time edge is free (all candidates checked in one batch). Times stay those
    of the tree, so the speed limit still holds (a chord is never longer than the arc it replaces).
Fine
    A point mass with state ``[p, v, a]`` driven by constant jerk on ``n_segments`` equal segments
    over the path's duration (time allocation: the tree's own arrival time), from the UAV's state to
    the goal centre with the goal's velocity and zero acceleration, minimising
    ``sum_k h w_k (a_k' Q a_k + v_k' R v_k) + eps h |j_k|^2 + track_weight |p_k - path(t_k)|^2``
    (trapezoid weights ``w_k``). Without inequalities the axes decouple: one (n+3) KKT solve.
SQP
    The same cost without the tracking term (``integral u'Qu + v'Rv`` with ``u = a``, plus the small
    jerk regulariser and ``gamma`` times the soft-band deficit of :mod:`specfuse.plan.cost`) subject to
    the dynamics and: clearance >= 0 (the map's hard margin is 0.5 m, plus ``clearance_buffer_m``)
    linearised at knots and two interior points per segment, outside the final ``final_descent_s``
    (an L1-penalised slack keeps every QP feasible; the verification below is what is binding);
    tilt <= ``max_tilt_rad`` (an inscribed octagon of the cone ``|a_xy| <= tan(tilt) (g + a_z)``,
    which bounds roll and pitch as ``cos tilt = cos roll cos pitch``) and per-motor thrust by
    flatness (``a_z <= a_thrust cos(tilt) - g`` inside that cone), both left out when the
    acceleration box already implies them (it does for the defaults); the acceleration and speed
    boxes per axis; and a trust region on the positions. Each iterate is one OSQP solve on a fixed
    sparsity pattern (set up once per optimiser, updated and warm-started), and the jerks are then
    re-integrated from the start state so the knots obey the dynamics exactly. A few such
    iterations take milliseconds, several times less than a dense SQP solver on the same problem
    (``docs/decisions/0044-sqp-by-osqp.md``).
    Every iterate is verified on a dense grid against the exact constraints; the best verified one
    is returned, else the fine trajectory if it verifies; if neither does, the plan is stretched in
    time and tried again (see :meth:`TrajectoryOptimizer.optimize`), else nothing is returned.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Annotated

import numpy as np
import osqp
import scipy.sparse as sp
from pydantic import Field

from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.core.config import NonNegative, NonNegativeInt, Positive, PositiveInt, config
from specfuse.plan.cost import CostWeights, PathCost
from specfuse.plan.goal import Goal
from specfuse.plan.trajectory import FlightLimits, Trajectory, motor_thrust_n, tilt_rad

_OCT = np.array([[math.cos(a), math.sin(a)] for a in np.arange(8) * math.pi / 4.0])
"""Outward normals of the octagons inscribed in the tilt cone and the speed disc."""
_INNER = math.cos(math.pi / 8.0)
"""Apothem of an octagon whose vertices are on the unit circle."""
_TAUS = (0.0, 1.0 / 3.0, 2.0 / 3.0)
"""Fractions of each segment where clearance is linearised."""


@config
class SmoothConfig:
    """Smoother parameters (module docstring).

    ``n_segments`` 16 (a 10 s plan at 0.6 s: the QP stays near 300 variables); ``q_accel`` 1 and
    ``r_velocity`` 0.05 (s^4/m^2, s^2/m^2): acceleration dominates, the velocity term only stops
    wasted motion; ``jerk_weight`` 0.01 keeps the jerk bounded; ``track_weight`` 2 keeps the fine
    fit near the free path without forcing the tree's corners; one SQP iteration (more cost time
    and gain nothing in cost or verification: ``docs/decisions/0043-rrt-step-and-sqp-iterations.md``)
    with a 2 m trust region and a 5 cm clearance buffer (the linearisation is checked at three
    points per segment, the verification every ``verify_step_s`` 50 ms); ``hard_penalty`` 1000 on
    the hard-margin slack;
    at most three 1.25x time stretches up to 2x; OSQP to 1e-3 within 400 iterations.
    """

    n_segments: Annotated[int, Field(ge=2)] = 16
    q_accel: Positive = 1.0
    r_velocity: Positive = 0.05
    jerk_weight: Positive = 0.01
    track_weight: Positive = 2.0
    sqp_iterations: NonNegativeInt = 1
    trust_radius_m: Positive = 2.0
    clearance_buffer_m: NonNegative = 0.05
    final_descent_s: NonNegative = 0.0
    verify_step_s: Positive = 0.05
    speed_tolerance: NonNegative = 0.05
    check_spacing_m: Positive = 1.0
    hard_penalty: Positive = 1000.0
    max_stretch: Annotated[float, Field(ge=1)] = 2.0
    stretch_steps: NonNegativeInt = 3
    stretch_factor: Annotated[float, Field(gt=1)] = 1.25
    osqp_eps: Positive = 1e-3
    osqp_max_iter: PositiveInt = 400



@dataclass(frozen=True)
class Feasibility:
    """Worst values of a trajectory on a dense grid (speed and acceleration per axis, as the QP bounds
    them; the tree bounds the speed's norm), whether all are within the limits, and (if asked) the
    cost ``C`` from the same samples."""

    min_clearance_m: float
    max_tilt_rad: float
    max_motor_thrust_n: float
    max_axis_speed_mps: float
    max_accel_mps2: float
    ok: bool
    cost: PathCost | None = None

    def to_dict(self) -> dict:
        out = dict(self.__dict__)
        out["cost"] = None if self.cost is None else self.cost.to_dict()
        return out


@dataclass(frozen=True)
class SmoothResult:
    """The optimiser's output: ``trajectory`` (None if nothing verified), the ``fine`` fit, the
    ``pruned`` path (m, 4), the SQP iterations run, whether the SQP result (not the fine fallback) is
    the one returned, and the verification of the returned trajectory."""

    trajectory: Trajectory | None
    fine: Trajectory
    pruned: np.ndarray
    sqp_iterations: int
    sqp_used: bool
    feasibility: Feasibility | None


def shortcut(path: np.ndarray, threats, spacing_m: float = 1.0) -> np.ndarray:
    """Greedy shortcutting of a space-time path (m, 4) ``(t, x, y, z)`` against the map (module docstring)."""
    path = np.asarray(path, float)
    m = path.shape[0]
    if m <= 2:
        return path.copy()
    keep, i = [0], 0
    while i < m - 1:
        js = np.arange(m - 1, i, -1)
        if js.size > 1:
            ok, _ = threats.check_edges(path[i, 1:], path[i, 0], path[js, 1:], path[js, 0], spacing_m)
            ok[-1] = True  # the tree's own edge was admitted already
            j = int(js[int(np.argmax(ok))])
        else:
            j = int(js[0])
        keep.append(j)
        i = j
    return path[keep]


def check_trajectory(traj: Trajectory, threats, limits: FlightLimits, t_from: float | None = None,
                     exempt_after_s: float = math.inf, step_s: float = 0.05, speed_tolerance: float = 0.05,
                     weights: CostWeights | None = None) -> Feasibility:  # fmt: skip
    """Verify ``traj`` from ``t_from`` (default its start) to its end on a ``step_s`` grid; clearance is
    not required at or after ``exempt_after_s`` (the final descent). With ``weights``, also the
    path's cost ``C`` from the same samples."""
    t0 = traj.t_start_s if t_from is None else max(float(t_from), traj.t_start_s)
    t1 = traj.t_end_s
    n = max(2, int(math.ceil((t1 - t0) / step_s)) + 1)
    t = np.linspace(t0, t1, n) if t1 > t0 else np.array([t1])
    p, v, a = traj.kinematics(t)
    c = threats.clearance(p, t)
    checked = t < exempt_after_s
    min_c = float(c[checked].min()) if checked.any() else math.inf
    tilt = float(tilt_rad(a).max())
    thrust = float(motor_thrust_n(a, limits).max())
    vmax = float(np.abs(v).max())
    amax = float(np.abs(a).max())
    vlim = limits.max_speed_mps * (1.0 + speed_tolerance)
    ok = (min_c >= 0.0 and tilt <= limits.max_tilt_rad + 1e-6 and thrust <= limits.motor_thrust_max_n + 1e-6
          and vmax <= vlim and amax <= limits.max_accel_mps2 * (1.0 + 1e-3) + 1e-6)  # fmt: skip
    cost = None
    if weights is not None and t.size > 1:
        dt = np.diff(t)
        deficit_rate = np.maximum(weights.safe_margin_m - c, 0.0)
        deficit = float(np.sum(0.5 * (deficit_rate[1:] + deficit_rate[:-1]) * dt))
        length = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
        total = weights.alpha_per_s * (t1 - t0) + weights.beta_per_m * length + weights.gamma_per_m_s * deficit
        cost = PathCost(total, t1 - t0, length, deficit)
    return Feasibility(min_c, tilt, thrust, vmax, amax, bool(ok), cost)


class TrajectoryOptimizer:
    """Fine fit and SQP refinement on a fixed number of segments; the OSQP workspace is reused."""

    def __init__(self, config: SmoothConfig | None = None, limits: FlightLimits | None = None,
                 weights: CostWeights | None = None) -> None:  # fmt: skip
        self.config = SmoothConfig() if config is None else config
        self.limits = FlightLimits() if limits is None else limits
        self.weights = CostWeights() if weights is None else weights
        self._build_structure()

    # -- public ---------------------------------------------------------------------------
    def optimize(self, path: np.ndarray, start_accel_mps2: np.ndarray | None, start_velocity_mps: np.ndarray,
                 goal: Goal, threats, yaw_rad: float = 0.0, space_time: bool = True,
                 sqp_iterations: int | None = None, deadline_s: float = math.inf) -> SmoothResult:  # fmt: skip
        """Coarse, fine and SQP stages on a tree path (m, 4) that starts at the UAV's state.

        Time allocation: the tree's arrival time first; if nothing verifies there, the plan is
        stretched by ``stretch_factor`` (the goal moving on with it) up to ``stretch_steps`` times,
        at most to ``max_stretch`` times the tree's duration and within the rendezvous window, and
        not after ``deadline_s`` (a ``time.perf_counter`` instant). The start acceleration is
        clipped into the plan's acceleration box first.
        """
        c = self.config
        pruned = shortcut(path, threats, c.check_spacing_m)
        # The controller may be commanding more than the plan may use (its box is wider): start from
        # the nearest acceleration inside the plan's box, or no time allocation could ever verify.
        amax = self.limits.max_accel_mps2
        a0 = np.zeros(3) if start_accel_mps2 is None else np.clip(np.asarray(start_accel_mps2, float), -amax, amax)
        s0 = np.stack([pruned[0, 1:], np.asarray(start_velocity_mps, float), a0])
        t0, span = float(pruned[0, 0]), float(pruned[-1, 0] - pruned[0, 0])
        t_cap = min(goal.t_latest_s, t0 + c.max_stretch * span) if space_time else t0 + c.max_stretch * span
        scale, iters, first_fine = 1.0, 0, None
        for _ in range(c.stretch_steps + 1):
            t1 = t0 + scale * span
            ref = pruned.copy()
            ref[:, 0] = t0 + scale * (pruned[:, 0] - t0)
            gp, gv = (a[0] for a in goal.state(np.array([t1]))) if space_time else (pruned[-1, 1:], np.zeros(3))
            # The goal moves on while the plan is stretched: shear the reference onto it.
            ref[:, 1:] += np.outer((ref[:, 0] - t0) / max(t1 - t0, 1e-9), gp - pruned[-1, 1:])
            fine = self.fit(t0, t1, s0, gp, gv, ref, yaw_rad)
            first_fine = fine if first_fine is None else first_fine
            exempt = t1 - c.final_descent_s if c.final_descent_s > 0 else math.inf
            best, best_feas = None, None
            current, radius = fine, c.trust_radius_m
            for _ in range(c.sqp_iterations if sqp_iterations is None else sqp_iterations):
                iters += 1
                cand = self._sqp_step(current, s0, gp, gv, threats, exempt, radius)
                if cand is None:
                    radius *= 0.5
                    continue
                feas = self._verify(cand, threats, exempt)
                if feas.ok:
                    best, best_feas = cand, feas
                current = cand
            if best is not None:
                return SmoothResult(best, fine, pruned, iters, True, best_feas)
            feas = self._verify(fine, threats, exempt)
            if feas.ok:
                return SmoothResult(fine, fine, pruned, iters, False, feas)
            if t1 >= t_cap - 1e-9 or time.perf_counter() > deadline_s:
                break
            scale = min(scale * c.stretch_factor, (t_cap - t0) / max(span, 1e-9))
        return SmoothResult(None, first_fine, pruned, iters, False, None)

    def _verify(self, traj: Trajectory, threats, exempt: float) -> Feasibility:
        c = self.config
        return check_trajectory(traj, threats, self.limits, exempt_after_s=exempt, step_s=c.verify_step_s,
                                speed_tolerance=c.speed_tolerance, weights=self.weights)  # fmt: skip

    def fit(self, t0: float, t1: float, s0: np.ndarray, goal_p: np.ndarray, goal_v: np.ndarray,
            ref_path: np.ndarray | None, yaw_rad: float = 0.0) -> Trajectory:  # fmt: skip
        """The fine stage: the smooth fit from state ``s0`` (3, 3) rows p, v, a to the goal state,
        tracking ``ref_path`` (m, 4) (None: no tracking term)."""
        c = self.config
        n = c.n_segments
        h = (t1 - t0) / n
        mp, mv, ma, fp, fv, fa = _condensed(h, n, s0)
        wk = np.full(n + 1, h)
        wk[[0, -1]] *= 0.5
        hess = c.q_accel * (ma.T * wk) @ ma + c.r_velocity * (mv.T * wk) @ mv + c.jerk_weight * h * np.eye(n)
        grad = c.q_accel * (ma.T * wk) @ fa + c.r_velocity * (mv.T * wk) @ fv
        times = t0 + h * np.arange(n + 1)
        if ref_path is not None and c.track_weight > 0:
            ref = np.column_stack([np.interp(times, ref_path[:, 0], ref_path[:, 1 + ax]) for ax in range(3)])
            hess = hess + c.track_weight * mp.T @ mp
            grad = grad + c.track_weight * mp.T @ (fp - ref)
        g = np.vstack([mp[-1], mv[-1], ma[-1]])
        b = np.vstack([goal_p - fp[-1], goal_v - fv[-1], -fa[-1]])
        kkt = np.block([[hess, g.T], [g, np.zeros((3, 3))]])
        sol = np.linalg.solve(kkt, np.vstack([-grad, b]))
        jerk = sol[:n]
        return Trajectory(times, fp + mp @ jerk, fv + mv @ jerk, fa + ma @ jerk, jerk, float(yaw_rad))

    # -- the QP ---------------------------------------------------------------------------
    def _build_structure(self) -> None:
        """Rows and columns of the SQP's constraint matrix (fixed), and the OSQP workspace.

        Variables: knot states ``[p, v, a]`` (9 per knot), jerks (3 per segment), then per clearance
        sample a soft-band slack and a hard-margin slack (both >= 0, L1-penalised).
        """
        n = self.config.n_segments
        lim = self.limits
        # The acceleration box alone may already imply the tilt and thrust limits (it does for the
        # defaults: 3 m/s^2 per axis gives at most 32 deg and 8.1 N per motor); the cone rows are
        # then left out of the QP (the verification still checks both exactly).
        amax = lim.max_accel_mps2
        box_tilt = math.atan2(math.sqrt(2.0) * amax, GRAVITY_MPS2 - amax) if amax < GRAVITY_MPS2 else math.pi
        box_thrust = math.sqrt(2.0 * amax**2 + (GRAVITY_MPS2 + amax) ** 2)
        self._tilt_rows = not (box_tilt <= lim.max_tilt_rad and box_thrust <= lim.max_specific_thrust_mps2)
        ns = 9 * (n + 1)
        m = len(_TAUS) * n + 1
        nv = ns + 3 * n + 2 * m
        rows, cols = [], []

        def sidx(k, d, ax):
            return 9 * k + 3 * d + ax

        def jidx(k, ax):
            return ns + 3 * k + ax

        r = 0
        for i in range(ns):  # box rows on every state entry
            rows.append(r)
            cols.append(i)
            r += 1
        self._row_dyn = r
        for k in range(n):
            for ax in range(3):
                for entries in (
                    [sidx(k + 1, 0, ax), sidx(k, 0, ax), sidx(k, 1, ax), sidx(k, 2, ax), jidx(k, ax)],
                    [sidx(k + 1, 1, ax), sidx(k, 1, ax), sidx(k, 2, ax), jidx(k, ax)],
                    [sidx(k + 1, 2, ax), sidx(k, 2, ax), jidx(k, ax)],
                ):
                    rows += [r] * len(entries)
                    cols += entries
                    r += 1
        self._row_tilt = r
        if self._tilt_rows:
            for k in range(n + 1):
                for _ in range(8):
                    rows += [r] * 3
                    cols += [sidx(k, 2, 0), sidx(k, 2, 1), sidx(k, 2, 2)]
                    r += 1
        self._row_clear = r
        slack0 = ns + 3 * n
        for band in range(2):  # soft band rows, then hard margin rows
            i = 0
            for k in range(n):
                for _tau in _TAUS:
                    entries = [sidx(k, d, ax) for d in range(3) for ax in range(3)] + [jidx(k, ax) for ax in range(3)]
                    entries.append(slack0 + band * m + i)
                    rows += [r] * len(entries)
                    cols += entries
                    r += 1
                    i += 1
            rows += [r] * 4
            cols += [sidx(n, 0, ax) for ax in range(3)] + [slack0 + band * m + i]
            r += 1
        self._row_slack = r
        for i in range(2 * m):
            rows.append(r)
            cols.append(slack0 + i)
            r += 1
        self._n_rows, self._n_vars, self._n_states, self._n_samples = r, nv, ns, m
        rows, cols = np.array(rows), np.array(cols)
        order = sp.coo_matrix((np.arange(1, rows.size + 1, dtype=float), (rows, cols)), shape=(r, nv)).tocsc()
        self._perm = order.data.astype(np.int64) - 1  # CSC slot -> COO entry
        self._a_pattern = order
        # The OSQP workspace, set up once here on placeholder values (about 3 ms) so that no plan pays
        # for it: every solve only updates values on this pattern.
        c = self.config
        a_data = self._a_values(1.0, np.tile([0.0, 0.0, 1.0], (m, 1)))[self._perm]
        a_mat = sp.csc_matrix((a_data, order.indices, order.indptr), shape=order.shape)
        p_mat = sp.csc_matrix((np.ones(nv), np.arange(nv), np.arange(nv + 1)), shape=(nv, nv))
        self._solver = osqp.OSQP()
        self._solver.setup(p_mat, np.zeros(nv), a_mat, np.full(r, -np.inf), np.full(r, np.inf), verbose=False,
                           eps_abs=c.osqp_eps, eps_rel=c.osqp_eps, max_iter=c.osqp_max_iter, polishing=False,
                           warm_starting=True, check_termination=5)  # fmt: skip

    def _a_values(self, h: float, grads: np.ndarray) -> np.ndarray:
        """Constraint-matrix entries in COO order for segment length ``h`` and clearance gradients (m, 3)."""
        n = self.config.n_segments
        kappa = _INNER * math.tan(self.limits.max_tilt_rad)
        vals = [np.ones(9 * (n + 1))]
        dyn = np.array([1.0, -1.0, -h, -h * h / 2.0, -h**3 / 6.0, 1.0, -1.0, -h, -h * h / 2.0, 1.0, -1.0, -h])
        vals.append(np.tile(dyn, 3 * n))
        if self._tilt_rows:
            vals.append(np.tile(np.column_stack([_OCT, np.full(8, -kappa)]).ravel(), n + 1))
        g = grads[:-1].reshape(n, len(_TAUS), 3)
        taus = np.array(_TAUS) * h
        coef = np.stack([np.ones_like(taus), taus, taus**2 / 2.0, taus**3 / 6.0], axis=1)  # p, v, a, j
        clear = (coef[None, :, :, None] * g[:, :, None, :]).reshape(n, len(_TAUS), 12)
        block = np.concatenate([np.hstack([clear.reshape(-1, 12), np.ones((n * len(_TAUS), 1))]).ravel(), grads[-1], [1.0]])
        vals += [block, block]
        vals.append(np.ones(2 * self._n_samples))
        return np.concatenate(vals)

    def _sqp_step(self, cur: Trajectory, s0: np.ndarray, gp: np.ndarray, gv: np.ndarray, threats,
                  exempt: float, radius: float) -> Trajectory | None:  # fmt: skip
        """One QP around ``cur``: linearised clearance (soft band and hard margin, both slacked),
        trust region ``radius``; None if OSQP returns nothing usable."""
        c, lim, wts = self.config, self.limits, self.weights
        n, m, ns = c.n_segments, self._n_samples, self._n_states
        times = cur.times
        h = float(times[1] - times[0])
        taus = np.array(_TAUS) * h
        ts = np.append((times[:-1, None] + taus[None]).reshape(-1), times[-1])
        ps, _, _ = cur.kinematics(ts)
        cl, grad = threats.clearance_gradient(ps, ts)
        a_data = self._a_values(h, grad)[self._perm]
        inf = np.inf
        lo = np.full(self._n_rows, -inf)
        hi = np.full(self._n_rows, inf)
        box_lo, box_hi = np.empty((n + 1, 3, 3)), np.empty((n + 1, 3, 3))
        box_lo[:, 0], box_hi[:, 0] = cur.position - radius, cur.position + radius
        vmax, amax = lim.max_speed_mps, lim.max_accel_mps2
        box_lo[:, 1], box_hi[:, 1] = -vmax, vmax
        box_lo[:, 2], box_hi[:, 2] = -amax, amax
        if self._tilt_rows:
            box_hi[:, 2, 2] = min(amax, lim.max_specific_thrust_mps2 * math.cos(lim.max_tilt_rad) - GRAVITY_MPS2)
        box_lo[0], box_hi[0] = s0, s0
        box_lo[-1] = box_hi[-1] = np.stack([gp, gv, np.zeros(3)])
        lo[:ns], hi[:ns] = box_lo.reshape(-1), box_hi.reshape(-1)
        lo[self._row_dyn : self._row_tilt] = 0.0  # dynamics
        hi[self._row_dyn : self._row_tilt] = 0.0
        hi[self._row_tilt : self._row_clear] = _INNER * math.tan(lim.max_tilt_rad) * GRAVITY_MPS2
        base = np.einsum("ij,ij->i", grad, ps) - cl
        soft = base + wts.safe_margin_m
        hard = base + c.clearance_buffer_m
        hard[ts >= exempt] = -inf
        lo[self._row_clear : self._row_clear + m] = soft
        lo[self._row_clear + m : self._row_slack] = hard
        lo[self._row_slack :] = 0.0
        # Cost: diag P over [p, v, a] per knot and the jerks; linear cost on the slacks.
        wk = np.full(n + 1, h)
        wk[[0, -1]] *= 0.5
        pdiag = np.zeros((n + 1, 3, 3))
        pdiag[:, 1] = 2.0 * c.r_velocity * wk[:, None]
        pdiag[:, 2] = 2.0 * c.q_accel * wk[:, None]
        p_data = np.concatenate([pdiag.reshape(-1), np.full(3 * n, 2.0 * c.jerk_weight * h), np.zeros(2 * m)])
        ws = np.full(m, h / len(_TAUS))
        q = np.concatenate([np.zeros(ns + 3 * n), wts.gamma_per_m_s * ws, c.hard_penalty * ws])
        x0 = np.concatenate([np.stack([cur.position, cur.velocity, cur.acceleration], axis=1).reshape(-1),
                             cur.jerk.reshape(-1), np.maximum(wts.safe_margin_m - cl, 0.0),
                             np.where(ts >= exempt, 0.0, np.maximum(c.clearance_buffer_m - cl, 0.0))])  # fmt: skip
        self._solver.update(q=q, l=lo, u=hi, Px=p_data, Ax=a_data)
        self._solver.warm_start(x=x0)
        res = self._solver.solve(raise_error=False)
        x = res.x
        if x is None or not np.all(np.isfinite(x[: ns + 3 * n])):
            return None
        # Re-integrate the jerks from the start state: the knots then obey the dynamics exactly
        # whatever OSQP's tolerance (the end state moves by about eps, far inside the goal ball).
        jerk = x[ns : ns + 3 * n].reshape(n, 3)
        mp, mv, ma, fp, fv, fa = _condensed(h, n, s0)
        return Trajectory(times.copy(), fp + mp @ jerk, fv + mv @ jerk, fa + ma @ jerk, jerk.copy(), cur.yaw_rad)


def _condensed(h: float, n: int, s0: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per-axis maps from the jerks (n,) to p, v, a at the knots (n+1, n), and the free responses (n+1, 3)."""
    phi = np.array([[1.0, h, h * h / 2.0], [0.0, 1.0, h], [0.0, 0.0, 1.0]])
    free = np.zeros((n + 1, 3, 3))
    free[0] = s0
    for k in range(1, n + 1):
        free[k] = phi @ free[k - 1]
    # Jerk i reaches knot k > i through Phi^(k-1-i) Gamma: one sequence, shifted per column.
    seq = np.zeros((n, 3))
    seq[0] = [h**3 / 6.0, h * h / 2.0, h]
    for i in range(1, n):
        seq[i] = phi @ seq[i - 1]
    m = np.zeros((n + 1, 3, n))
    for i in range(n):
        m[i + 1 :, :, i] = seq[: n - i]
    return m[:, 0], m[:, 1], m[:, 2], free[:, 0], free[:, 1], free[:, 2]
