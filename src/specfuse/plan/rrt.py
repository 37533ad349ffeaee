"""Improved time-based RRT*: a tree in space-time ``(t, x, y, z)`` grown through the threat map.

Nodes carry a time, so an edge is checked against the map *at its own times* (the deck moves while
the UAV flies) and rewiring never shifts a node in time. An edge ``i -> j`` flies the straight
line at the constant velocity ``v_ij = (p_j - p_i) / (t_j - t_i)``; it is admissible when

* ``t_j > t_i`` and ``|v_ij| <= max_speed_mps``;
* the velocity change at ``i`` fits a constant-acceleration blend centred on the node that uses at
  most half of each adjacent edge: ``|v_ij - v_in(i)| <= a_max min(T_in, T_out)``; at the root (the
  UAV's velocity) and at a goal (the goal's velocity) the blend cannot be centred and must fit in
  half of the one edge, ``|dv| <= a_max T / 2``, and the distance it loses, ``|dv|^2 / (2 a_max)``,
  must be recoverable flying faster than the edge up to the top speed over half the edge
  (``<= (v_max - |v_ij|) T / 2``): so the tree's timing stays flyable from the UAV's actual state;
* it is free: :meth:`~specfuse.plan.threats.ThreatMap.check_edges` (samples about
  ``check_spacing_m`` of relative motion apart, conservative between them), batched per step.

Steering samples a point and a speed (``[min_speed_fraction, 1] * max_speed``, so the tree also
explores waiting and slow passes), moves at most ``step_m`` toward the point from the nearest
node, and clips the velocity change to the blend rule, so every added edge is admissible by
construction. The cost is ``C = alpha T + beta L + gamma M`` (:mod:`specfuse.plan.cost`); choose-parent
and rewiring use the ``k = ceil(k_rrt log n)`` best candidates by a lower bound (``k_rrt = e (1 + 1/4)``,
the RRT*-k constant for four dimensions), checked in one batch. Sampling is biased toward the goal:
with probability ``goal_bias`` the sample is drawn in the goal ball at a uniform time of the
rendezvous window, and every new node tries to connect to the goal centre at the earliest arrival
each of three speeds allows, so free-space problems solve in one iteration. The search stops
``improve_iterations`` after the first solution, at ``max_iterations`` or at ``time_budget_s``.

``space_time=False`` is the classic geometric RRT* (no time, no speed or acceleration limits, cost
``beta L + gamma M`` with ``M`` over length) used to compare against OMPL's RRT*.
Results depend only on the Generator's seed when the iteration limits bind before the time budget.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from specfuse.core.config import PositiveOrInf, Fraction, Positive, PositiveInt, Unit, config
from specfuse.plan.cost import CostWeights
from specfuse.plan.goal import Goal
from specfuse.plan.trajectory import FlightLimits

_GOAL_SPEEDS = (1.0, 0.7, 0.4)
"""Fractions of the top speed the goal connection tries (the earliest arrival each allows)."""
_GOAL_GRID_S = 0.1
"""Time step of the rendezvous grid goal connections arrive on, s."""
_BLOCK = 256
"""Samples drawn from the Generator at a time."""


@config
class RrtConfig:
    """Search parameters (module docstring).

    Defaults, sized for a search of a few milliseconds in a ~20 m approach scene: ``step_m`` 5 m
    (long steps find a way around the mast in few iterations,
    ``docs/decisions/0043-rrt-step-and-sqp-iterations.md``); ``goal_bias`` 0.15;
    speeds sampled in ``[0.3, 1] * max_speed``; ``improve_iterations`` 4 after the first solution
    (the shortcutting and SQP that follow do most of the improving); ``max_iterations`` 400 and
    ``time_budget_s`` 8 ms, whichever comes first; edges checked about ``check_spacing_m`` 0.5 m of
    relative motion apart, the ``first_batch`` 4 cheapest parent candidates first; the sampling box
    is the start and the goal over the window padded by 3 m; rendezvous at most ``horizon_s`` 20 s
    ahead. ``rewire=False`` turns the search into plain RRT (nearest node as parent, no rewiring).
    """

    weights: CostWeights = CostWeights()
    step_m: Positive = 5.0
    goal_bias: Fraction = 0.15
    min_speed_fraction: Unit = 0.3
    k_rrt: Positive = math.e * (1.0 + 1.0 / 4.0)
    rewire: bool = True
    max_iterations: PositiveInt = 400
    improve_iterations: PositiveInt = 4
    time_budget_s: PositiveOrInf = 0.008
    check_spacing_m: Positive = 0.5
    first_batch: PositiveInt = 4
    sample_padding_m: float = 3.0
    horizon_s: Positive = 20.0
    max_nodes: PositiveInt = 4000
    space_time: bool = True



@dataclass(frozen=True)
class RrtTree:
    """The search tree: node ``times`` (n,), ``positions`` (n, 3), ``parents`` (n,) (the root is its own),
    ``is_goal`` (n,) bool, and cost-to-come ``costs`` (n,)."""

    times: np.ndarray
    positions: np.ndarray
    parents: np.ndarray
    is_goal: np.ndarray
    costs: np.ndarray


@dataclass(frozen=True)
class RrtResult:
    """``path`` (m, 4) rows ``(t, x, y, z)`` from the start to the goal (empty if unsolved), its ``cost``,
    the iterations run (warm-start seeds count one each), the iteration of the first solution (-1 if
    none), the tree, and the wall time."""

    path: np.ndarray
    cost: float
    solved: bool
    iterations: int
    first_solution_iteration: int
    tree: RrtTree
    elapsed_ms: float


class SpaceTimeRrtStar:
    """Time-based RRT* (module docstring). Stateless between calls except for configuration."""

    def __init__(self, config: RrtConfig | None = None, limits: FlightLimits | None = None) -> None:
        self.config = RrtConfig() if config is None else config
        self.limits = FlightLimits() if limits is None else limits

    def solve(
        self,
        t0: float,
        start_m: np.ndarray,
        start_velocity_mps: np.ndarray,
        threats,
        goal: Goal,
        rng: np.random.Generator,
        seeds: np.ndarray | None = None,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
        improve_iterations: int | None = None,
        time_budget_s: float | None = None,
    ) -> RrtResult:
        """Grow the tree from ``start_m`` at ``t0`` with ``start_velocity_mps`` toward ``goal``.

        ``seeds`` (W, 4) ``(t, x, y, z)`` rows (e.g. the last plan) are tried first as one chain from
        the root, in time order: the warm start. ``bounds`` (lo (3,), hi (3,)) is the sampling box
        (default: start and goal over the window, padded by ``sample_padding_m``).
        """
        t_begin = time.perf_counter()
        p0 = np.asarray(start_m, float).reshape(3)
        v0 = np.asarray(start_velocity_mps, float).reshape(3)
        if not (np.all(np.isfinite(p0)) and np.all(np.isfinite(v0))):
            raise ValueError("rrt: start_m and start_velocity_mps must be finite")
        s = _Search(self, float(t0), p0, v0, threats, goal, seeds, bounds, rng)
        c = self.config
        s.run(c.improve_iterations if improve_iterations is None else improve_iterations,
              c.time_budget_s if time_budget_s is None else time_budget_s, t_begin)  # fmt: skip
        return s.result((time.perf_counter() - t_begin) * 1e3)


class _Search:
    """One search: preallocated node arrays (the first ``n`` rows are live) and the loop."""

    def __init__(self, planner: SpaceTimeRrtStar, t0, p0, v0, threats, goal: Goal, seeds, bounds, rng) -> None:
        c = self.c = planner.config
        lim = planner.limits
        self.st = st = c.space_time
        self.vmax, self.amax = lim.max_speed_mps, lim.max_accel_mps2
        self.w = c.weights
        self.threats = threats
        self.goal_obj = goal
        self.t0 = t0
        # Rendezvous window and the goal on a time grid (lookups without calling goal.position).
        if st:
            self.t_lo = t_lo = max(goal.t_earliest_s, t0)
            self.t_hi = t_hi = min(goal.t_latest_s, t0 + c.horizon_s)
            n_grid = int(math.floor((t_hi - t0) / _GOAL_GRID_S)) + 1 if t_hi >= t_lo else 0
            g_times = t0 + _GOAL_GRID_S * np.arange(max(n_grid, 0))
            g_times = g_times[(g_times >= t_lo - 1e-9) & (g_times > t0)]
        else:
            self.t_lo = self.t_hi = t0
            g_times = np.array([t0])
        if not g_times.size:
            g_pos = g_vel = np.zeros((0, 3))
        elif st:
            g_pos, g_vel = goal.state(g_times)
        else:
            g_pos = goal.at(g_times)
            g_vel = np.zeros_like(g_pos)
        if g_times.size:  # a goal centre inside a threat is no goal
            ok = threats.clearance(g_pos, g_times) >= 0.0
            g_times, g_pos, g_vel = g_times[ok], g_pos[ok], g_vel[ok]
        self.g_times, self.g_pos, self.g_vel = g_times, g_pos, g_vel
        self._goal_speeds = (np.array(_GOAL_SPEEDS) * self.vmax)[:, None]
        if bounds is None:
            pts = np.vstack([p0, g_pos]) if g_pos.size else p0[None]
            lo, hi = pts.min(axis=0) - c.sample_padding_m, pts.max(axis=0) + c.sample_padding_m
        else:
            lo, hi = (np.asarray(b, float).reshape(3) for b in bounds)
        cap = self.cap = c.max_nodes
        self.T, self.P, self.V = np.zeros(cap), np.zeros((cap, 3)), np.zeros((cap, 3))
        self.D = np.full(cap, np.inf)  # incoming edge duration (root: none)
        self.C, self.E = np.zeros(cap), np.zeros(cap)  # cost-to-come, incoming edge cost
        self.parent = np.zeros(cap, dtype=np.int64)
        self.goal = np.zeros(cap, dtype=bool)
        self.T[0], self.P[0], self.V[0] = t0, p0, v0
        self.n = 1
        self.best, self.best_idx, self.first_it, self.iters = math.inf, -1, -1, 0
        seeds = np.zeros((0, 4)) if seeds is None else np.asarray(seeds, float).reshape(-1, 4)
        if st:
            seeds = seeds[np.argsort(seeds[:, 0], kind="stable")]
            seeds = seeds[(seeds[:, 0] > t0 + 1e-3) & (seeds[:, 0] <= self.t_hi)]
        self.seeds = seeds
        # Random draws in blocks of _BLOCK samples, always in the same order: the Generator alone
        # decides the search (blocks keep a long time budget from costing a huge draw up front).
        self.rng, self.lo, self.hi, self.radius = rng, lo, hi, goal.radius_m
        self.samples, self.speeds, self.block_start = np.zeros((0, 3)), np.zeros(0), 0

    def _draw_block(self, r: int) -> None:
        """Samples ``r .. r + _BLOCK - 1``: uniform in the box, or (goal bias) in the goal ball at a
        uniform rendezvous time; and a speed for each."""
        c, rng, m = self.c, self.rng, _BLOCK
        u = rng.random((m, 3))
        ball = rng.standard_normal((m, 3))
        ball *= (self.radius * u[:, 2:3] ** (1.0 / 3.0)) / np.maximum(np.linalg.norm(ball, axis=1, keepdims=True), 1e-12)
        box = self.lo + rng.random((m, 3)) * (self.hi - self.lo)
        self.speeds = self.vmax * (c.min_speed_fraction + (1.0 - c.min_speed_fraction) * rng.random(m))
        g = self.g_pos
        if g.shape[0]:
            to_goal = u[:, 0] < c.goal_bias
            pick = np.minimum((u[:, 1] * g.shape[0]).astype(np.int64), g.shape[0] - 1)
            self.samples = np.where(to_goal[:, None], g[pick] + ball, box)
        else:
            self.samples = box
        self.block_start = r

    # -- the loop -------------------------------------------------------------------------
    def run(self, improve: int, budget: float, t_begin: float) -> None:
        c = self.c
        clock = time.perf_counter
        if not self.g_times.size:  # no reachable, free goal centre in the window: nothing to search for
            return
        self._connect(0, self._goal_edges(0))
        if self.best_idx >= 0:
            self.first_it = 0
        r = 0
        if self.seeds.shape[0]:
            self._add_chain(self.seeds)
        while r < c.max_iterations and self.n < self.cap - 4:
            if self.first_it >= 0 and self.iters - self.first_it >= improve:
                return
            if clock() - t_begin > budget:
                return
            self.iters += 1
            self._sample(r)
            r += 1

    def _add_chain(self, seeds: np.ndarray) -> None:
        """Warm start: the seeds as one chain from the root, checked in one batch (admissibility and
        collision); the admissible prefix joins the tree and tries the goal. Counts one iteration per seed."""
        m = min(seeds.shape[0], self.cap - self.n - 4)
        if m <= 0:
            return
        self.iters += m
        t = np.concatenate([[self.T[0]], seeds[:m, 0]])
        p = np.vstack([self.P[0], seeds[:m, 1:]])
        dur = np.diff(t)
        if self.st:
            ve = np.diff(p, axis=0) / dur[:, None]
            speed = np.sqrt(np.einsum("ij,ij->i", ve, ve))
            vin = np.vstack([self.V[0], ve[:-1]])
            tin = np.concatenate([[np.inf], dur[:-1]])
            jump = ve - vin
            jump2 = np.einsum("ij,ij->i", jump, jump)
            tau = np.minimum(dur, tin)
            tau[0] = 0.5 * dur[0]
            ok = (speed <= self.vmax + 1e-9) & (jump2 <= (self.amax * tau) ** 2 + 1e-9)
            ok[0] &= bool(_lag_ok(float(jump2[0]), 0.0, float(speed[0]), float(dur[0]), self.amax, self.vmax))
        else:
            ve = np.zeros((m, 3))
            ok = np.ones(m, dtype=bool)
        free, deficit = self._edges(p[:-1], t[:-1], p[1:], t[1:])
        ok &= free
        good = m if ok.all() else int(np.argmin(ok))
        w = self.w
        seg = np.sqrt(np.einsum("ij,ij->i", np.diff(p, axis=0), np.diff(p, axis=0)))
        edge = (w.alpha_per_s * dur if self.st else 0.0) + w.beta_per_m * seg + w.gamma_per_m_s * deficit
        par = 0
        for j in range(good):
            par = self._add(float(t[j + 1]), p[j + 1], ve[j], float(dur[j]), par, float(edge[j]), False)
        if good:
            last = par
            if self.st:
                gp, gv = (a[0] for a in self.goal_obj.state(self.T[last : last + 1]))
            else:
                gp, gv = self.goal_obj.at(self.T[last : last + 1])[0], np.zeros(3)
            jump = gv - self.V[last]
            inside = float(np.linalg.norm(self.P[last] - gp)) <= self.goal_obj.radius_m
            if inside and (not self.st or float(jump @ jump) <= (0.5 * self.amax * self.D[last]) ** 2):
                self.goal[last] = True  # the last plan still ends in the goal region: solved as it is
                if self.C[last] < self.best:
                    self.best, self.best_idx = float(self.C[last]), last
            else:
                for i in (last, int(self.parent[last])):
                    self._connect(i, self._goal_edges(i))
            if self.best_idx >= 0 and self.first_it < 0:
                self.first_it = self.iters

    def _sample(self, r: int) -> None:
        """Steer from the nearest node toward sample ``r`` and extend."""
        c, st = self.c, self.st
        n = self.n
        if r - self.block_start >= self.samples.shape[0]:
            self._draw_block(r)
        j = r - self.block_start
        ps = self.samples[j]
        P, T = self.P[:n], self.T[:n]
        dvec = ps - P
        dist = np.sqrt(np.einsum("ij,ij->i", dvec, dvec))
        bad = self.goal[:n]
        if st:
            bad = bad | (T + dist / self.vmax > self.t_hi)
        dist[bad] = np.inf
        i = int(np.argmin(dist))
        d = float(dist[i])
        if not math.isfinite(d) or d < 1e-6:
            return
        step = min(d, c.step_m)
        pn = P[i] + dvec[i] * (step / d)
        if not st:
            self._extend(0.0, pn, i)
            return
        dt = step / self.speeds[j]
        vdes = (pn - P[i]) / dt
        tau = min(dt, self.D[i]) if i else 0.5 * dt
        dv = vdes - self.V[i]
        ndv = math.sqrt(float(dv @ dv))
        if ndv > self.amax * tau:
            vdes = self.V[i] + dv * (self.amax * tau / ndv)
        sp = math.sqrt(float(vdes @ vdes))
        if sp > self.vmax:
            vdes = vdes * (self.vmax / sp)
        tn = T[i] + dt
        if i == 0 and not _lag_ok(float((vdes - self.V[0]) @ (vdes - self.V[0])), 0.0, sp, dt, self.amax, self.vmax):
            return
        if tn <= self.t_hi:
            self._extend(tn, P[i] + vdes * dt, i)

    def _extend(self, tn: float, pn: np.ndarray, nearest: int | None) -> None:
        """Choose the new node's parent among admissible near nodes, add it, rewire and try the goal."""
        c, st, w = self.c, self.st, self.w
        n = self.n
        P, T, C = self.P[:n], self.T[:n], self.C[:n]
        dvec = pn - P
        dist = np.sqrt(np.einsum("ij,ij->i", dvec, dvec))
        ok = ~self.goal[:n]
        if st:
            dur = tn - T
            ok &= dur > 1e-6
            dur = np.where(ok, dur, 1.0)
            ve = dvec / dur[:, None]
            tau = np.minimum(dur, self.D[:n])
            tau[0] = 0.5 * dur[0]
            jump = ve - self.V[:n]
            jump2 = np.einsum("ij,ij->i", jump, jump)
            ok &= (dist <= self.vmax * dur + 1e-9) & (jump2 <= (self.amax * tau) ** 2 + 1e-9)
            ok[0] = ok[0] and _lag_ok(float(jump2[0]), 0.0, float(dist[0] / dur[0]), float(dur[0]), self.amax, self.vmax)
            lb = C + w.alpha_per_s * dur + w.beta_per_m * dist
        else:
            lb = C + w.beta_per_m * dist
        if c.rewire:
            k = int(math.ceil(c.k_rrt * math.log(n + 1)))
            cand = np.flatnonzero(ok)
            if cand.size > k:
                cand = cand[np.argpartition(lb[cand], k - 1)[:k]]
            cand = cand[np.argsort(lb[cand], kind="stable")]
        else:
            k = 0
            if nearest is not None:
                cand = np.array([nearest]) if ok[nearest] else np.zeros(0, np.int64)
            else:
                cand = np.flatnonzero(ok)
                cand = cand[np.argsort(dist[cand], kind="stable")[:1]]
        if not cand.size:
            return
        head = cand[: c.first_batch]
        free, deficit = self._edges(P[head], T[head], pn, tn)
        if not free.any() and cand.size > head.size:
            head = cand[head.size :]
            free, deficit = self._edges(P[head], T[head], pn, tn)
        if not free.any():
            return
        total = np.where(free, lb[head] + w.gamma_per_m_s * deficit, np.inf)
        j = int(np.argmin(total))
        par = int(head[j])
        new = n
        if st:
            self._add(tn, pn, ve[par], dur[par], par, float(total[j] - C[par]), False)
        else:
            self._add(0.0, pn, np.zeros(3), 0.0, par, float(total[j] - C[par]), False)
        # Rewire candidates and goal connections from the new node share one batched check.
        rew = self._rewire_candidates(new, k) if c.rewire and new > 1 else None
        goal_edges = self._goal_edges(new)
        targets = []
        if rew is not None:
            targets.append((self.P[rew[0]], self.T[rew[0]]))
        if goal_edges is not None:
            targets.append((goal_edges[1], goal_edges[0]))
        if targets:
            pb = np.vstack([t[0] for t in targets])
            tb = np.concatenate([t[1] for t in targets])
            free, deficit = self._edges(self.P[new], self.T[new], pb, tb)
            nr = 0 if rew is None else rew[0].size
            if rew is not None and self._rewire(new, rew, free[:nr], deficit[:nr]):
                self._recompute_costs()
            if goal_edges is not None:
                self._connect(new, goal_edges, free[nr:], deficit[nr:])
        if self.best_idx >= 0 and self.first_it < 0:
            self.first_it = self.iters

    def _edges(self, pa, ta, pb, tb) -> tuple[np.ndarray, np.ndarray]:
        """Free flags and deficit integrals (over time, or length when static) of straight edges."""
        free, cl = self.threats.check_edges(pa, ta, pb, tb, self.c.check_spacing_m)
        if self.st:
            span = np.abs(np.asarray(tb, float) - np.asarray(ta, float))
        else:
            diff = np.asarray(pb, float) - np.asarray(pa, float)
            span = np.sqrt((diff * diff).sum(axis=-1))
        deficit = np.maximum(self.w.safe_margin_m - cl, 0.0).mean(axis=1) * span
        return free, np.broadcast_to(deficit, free.shape)

    def _add(self, t, p, v, d, par, edge_cost, is_goal) -> int:
        i = self.n
        self.T[i], self.P[i], self.V[i], self.D[i] = t, p, v, d
        self.parent[i], self.E[i], self.goal[i] = par, edge_cost, is_goal
        self.C[i] = self.C[par] + edge_cost
        self.n += 1
        return i

    # -- goal -----------------------------------------------------------------------------
    def _goal_edges(self, i: int):
        """Admissible goal connections from node ``i`` worth checking: (times, points, velocities, lower bounds)."""
        if not self.g_times.size or self.n >= self.cap - 4:
            return None
        w = self.w
        if not self.st:
            d = float(np.linalg.norm(self.g_pos[0] - self.P[i]))
            lb = self.C[i] + w.beta_per_m * d
            if lb >= self.best:
                return None
            return np.array([0.0]), self.g_pos[:1], np.zeros((1, 3)), np.array([lb])
        later = self.g_times > self.T[i] + 1e-6
        if not later.any():
            return None
        first = int(np.argmax(later))
        gt, gp, gv = self.g_times[first:], self.g_pos[first:], self.g_vel[first:]
        rel = gp - self.P[i]
        dist = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        dur = gt - self.T[i]
        reach = dist <= self._goal_speeds * dur  # (speeds, G): the earliest arrival each speed allows
        first_reach = reach.argmax(axis=1)[reach.any(axis=1)]
        if not first_reach.size:
            return None
        cand = np.unique(first_reach)
        ve = rel[cand] / dur[cand, None]
        tau = np.minimum(dur[cand], self.D[i]) if i else 0.5 * dur[cand]
        jump_in = ve - self.V[i]
        jump_out = gv[cand] - ve
        a2 = (0.5 * self.amax * dur[cand]) ** 2
        in2, out2 = np.einsum("ij,ij->i", jump_in, jump_in), np.einsum("ij,ij->i", jump_out, jump_out)
        ok = (in2 <= (self.amax * tau) ** 2 + 1e-9) & (out2 <= a2 + 1e-9)
        ok &= _lag_ok(in2 if i == 0 else 0.0, out2, dist[cand] / dur[cand], dur[cand], self.amax, self.vmax)
        lb = self.C[i] + w.alpha_per_s * dur[cand] + w.beta_per_m * dist[cand]
        ok &= lb < self.best
        if not ok.any():
            return None
        cand = cand[ok]
        return gt[cand], gp[cand], ve[ok], lb[ok], dur[cand]

    def _connect(self, i: int, edges, free=None, deficit=None) -> None:
        """Add the cheapest free goal connection from node ``i``."""
        if edges is None:
            return
        gt, gp, ve, lb = edges[:4]
        if free is None:
            free, deficit = self._edges(self.P[i], self.T[i], gp, gt)
        if not free.any():
            return
        total = np.where(free, lb + self.w.gamma_per_m_s * deficit, np.inf)
        j = int(np.argmin(total))
        dur = edges[4][j] if self.st else 0.0
        g = self._add(float(gt[j]), gp[j], ve[j], dur, i, float(total[j] - self.C[i]), True)
        if self.C[g] < self.best:
            self.best, self.best_idx = float(self.C[g]), g

    # -- rewiring -------------------------------------------------------------------------
    def _rewire_candidates(self, new: int, k: int):
        """Nodes the new node could be a cheaper admissible parent of: (indices, edge velocities, durations, lower bounds)."""
        w = self.w
        m = new  # nodes before the new one
        P, T, C = self.P[:m], self.T[:m], self.C[:m]
        dvec = P - self.P[new]
        dist = np.sqrt(np.einsum("ij,ij->i", dvec, dvec))
        ok = ~self.goal[:m]
        ok[0] = False
        if self.st:
            dur = T - self.T[new]
            ok &= dur > 1e-6
            dur = np.where(ok, dur, 1.0)
            ve = dvec / dur[:, None]
            jump = ve - self.V[new]
            tau = np.minimum(dur, self.D[new])
            ok &= (dist <= self.vmax * dur + 1e-9) & (np.einsum("ij,ij->i", jump, jump) <= (self.amax * tau) ** 2 + 1e-9)
            lb = self.C[new] + w.alpha_per_s * dur + w.beta_per_m * dist
        else:
            ve, dur = None, None
            lb = self.C[new] + w.beta_per_m * dist
        ok &= lb < C - 1e-9
        cand = np.flatnonzero(ok)
        if not cand.size:
            return None
        if cand.size > k:
            cand = cand[np.argpartition(lb[cand], k - 1)[:k]]
        if self.st:
            return cand, ve[cand], dur[cand], lb[cand]
        return cand, None, None, lb[cand]

    def _rewire(self, new: int, rew, free: np.ndarray, deficit: np.ndarray) -> bool:
        """Give the candidates the new node as parent where that is free and cheaper (and keeps the
        blends at their children admissible)."""
        cand, ve, dur, lb = rew
        total = lb + self.w.gamma_per_m_s * deficit
        better = np.flatnonzero(free & (total < self.C[cand] - 1e-9))
        changed = False
        n = self.n
        for b in better:
            x = int(cand[b])
            if self.st:
                kids = np.flatnonzero(self.parent[:n] == x)
                kids = kids[kids != x]
                if kids.size:
                    jump = self.V[kids] - ve[b]
                    lim = self.amax * np.minimum(self.D[kids], dur[b])
                    if np.any(np.einsum("ij,ij->i", jump, jump) > lim**2 + 1e-9):
                        continue
                self.V[x], self.D[x] = ve[b], dur[b]
            self.parent[x] = new
            self.E[x] = float(total[b] - self.C[new])
            changed = True
        return changed

    def _recompute_costs(self) -> None:
        """Cost-to-come of every node by pointer jumping (log2(depth) vector steps); the best goal again."""
        n = self.n
        acc = self.E[:n].copy()
        acc[0] = 0.0
        anc = self.parent[:n].copy()
        while np.any(anc != 0):
            acc += np.where(anc != 0, acc[anc], 0.0)
            anc = anc[anc]
        self.C[:n] = acc
        goals = np.flatnonzero(self.goal[:n])
        if goals.size:
            self.best_idx = int(goals[np.argmin(acc[goals])])
            self.best = float(acc[self.best_idx])

    # -- output ---------------------------------------------------------------------------
    def result(self, elapsed_ms: float) -> RrtResult:
        n = self.n
        tree = RrtTree(self.T[:n].copy(), self.P[:n].copy(), self.parent[:n].copy(), self.goal[:n].copy(), self.C[:n].copy())
        if self.best_idx < 0:
            return RrtResult(np.zeros((0, 4)), math.inf, False, self.iters, -1, tree, elapsed_ms)
        chain = [self.best_idx]
        while chain[-1] != 0:
            chain.append(int(self.parent[chain[-1]]))
        chain = np.array(chain[::-1])
        times = self.T[chain] if self.st else _arc_times(self.t0, self.P[chain], self.vmax)
        return RrtResult(np.column_stack([times, self.P[chain]]), float(self.C[self.best_idx]), True, self.iters,
                         self.first_it, tree, elapsed_ms)  # fmt: skip


def _lag_ok(start_jump2, end_jump2, speed, duration, amax: float, vmax: float):
    """Whether the lag of blends that cannot be centred (at the start and at a goal), ``|dv|^2 / (2 a)``
    each, can be made up by flying faster than the edge's speed, up to the limit, over half the edge."""
    lag = (start_jump2 + end_jump2) / (2.0 * amax)
    return lag <= 0.5 * (vmax - speed) * duration + 1e-9


def _arc_times(t0: float, points: np.ndarray, speed: float) -> np.ndarray:
    """Times along a time-free path flown at ``speed``."""
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    return t0 + np.concatenate([[0.0], np.cumsum(seg)]) / speed
