"""Threat prediction: the vessel's deck and fixtures along the deck forecast, as a time-varying map.

The vessel is a rigid body posed at the forecast times (CG in world ENU, roll/pitch/heading ZYX as in
:func:`specfuse.core.geometry.euler_to_matrix`). Its threats are body-fixed shapes (FLU from the CG):
the hull/deck as a box whose top is the deck surface, and fixtures (mast, antenna, railings) as
capsules. :meth:`ThreatMap.clearance` is the signed distance from a point to the nearest threat
*surface minus that threat's inflation*; a point is free when it is ``>= 0``::

    inflation_j(t) = margin_m + sigma_k * sigma_j(t)
    sigma_j(t)     = sqrt(s_trans(t)^2 + (L_j * s_rot(t))^2)

with ``s_trans``/``s_rot`` the largest forecast std of the translations/rotations and ``L_j`` the
largest distance from the CG to a point of threat ``j``: a small-angle bound on the std of any point
of the threat along any direction, so a ``sigma_k``-sigma band is covered whatever the correlation.

Final descent: inside a vertical cylinder of radius ``descent_radius_m`` above the pad the vessel's
inflation fades to zero (linearly over ``descent_blend_m``), so the descent onto the pad is allowed
to come closer than the margin while the rest of the vessel keeps it; the raw geometry still counts.

Poses between forecast samples are interpolated linearly, the rotation matrix entrywise (its
non-orthogonality is of order ``(omega dt)^2 / 8``, sub-millimetre at deck rates and 20-100 ms
spacing, and it costs one gather instead of six trigonometric calls per point). Past the forecast's
end the CG is extrapolated along the last segment, attitude and inflation are held. Everything is
vectorised over query points.

Edges: :meth:`ThreatMap.check_edges` proves straight space-time segments free by conservative
advancement (the clearance is Lipschitz in space, and in time through ``threat_speed_mps``, the
fastest any threat point or inflation moves), refining only the stretches it cannot prove; batches
whose points are all far outside the vessel's bounding sphere are settled by that sphere alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from specfuse.core.config import NonNegative, Positive, config
from specfuse.core.geometry import euler_to_matrix

Vector3 = tuple[float, float, float]


@config
class Capsule:
    """A segment ``start_m``-``end_m`` (body FLU from the CG, m) swept by a sphere of ``radius_m``."""

    name: str
    start_m: Vector3
    end_m: Vector3
    radius_m: NonNegative


def usv55_fixtures(deck_z_m: float = 0.45, beam_m: float = 2.2, length_m: float = 5.5) -> tuple[Capsule, ...]:
    """The default 5.5 m USV's fixtures for a deck surface at body height ``deck_z_m``.

    A 2.5 m mast (r 0.08 m) on the centreline 1.5 m forward of the default pad, a 1.2 m whip antenna
    (r 0.03 m) to port of it, and two low railings (0.4 m above the deck, r 0.03 m) along the sides;
    the transom is open so the pad can be reached from astern.
    """
    z, y_rail, x_end = deck_z_m, 0.5 * beam_m - 0.05, 0.5 * length_m - 0.15
    return (
        Capsule("mast", (0.3, 0.0, z), (0.3, 0.0, z + 2.5), 0.08),
        Capsule("antenna", (1.3, 0.45, z), (1.3, 0.45, z + 1.2), 0.03),
        Capsule("rail_port", (-x_end, y_rail, z + 0.4), (x_end, y_rail, z + 0.4), 0.03),
        Capsule("rail_starboard", (-x_end, -y_rail, z + 0.4), (x_end, -y_rail, z + 0.4), 0.03),
    )


@config
class VesselGeometry:
    """The vessel's solid parts, body FLU from the CG (m).

    The hull/deck is the box (centred on the CG lengthwise: the CG is taken amidships) ``|x| <= length/2``, ``|y| <= beam/2``, ``deck_z - hull_depth <= z <=
    deck_z`` with the deck surface at the pad's height ``deck_z = pad_offset_m[2]``. The defaults are
    the 5.5 m USV of the ``paper-sim`` scenario (``VesselSpec.pad_offset_m = (-1.2, 0, 0.45)``).
    """

    length_m: Positive = 5.5
    beam_m: Positive = 2.2
    hull_depth_m: Positive = 1.2
    pad_offset_m: Vector3 = (-1.2, 0.0, 0.45)
    fixtures: tuple[Capsule, ...] = usv55_fixtures()

    @classmethod
    def usv55(cls, pad_offset_m: Vector3 = (-1.2, 0.0, 0.45)) -> VesselGeometry:
        """The default USV with its deck (and fixtures) at the height of ``pad_offset_m``."""
        pad = tuple(float(v) for v in pad_offset_m)
        return cls(pad_offset_m=pad, fixtures=usv55_fixtures(pad[2]))

    def deck_box(self) -> tuple[np.ndarray, np.ndarray]:
        """Centre and half extents of the hull box, body frame, (3,) each."""
        top = float(self.pad_offset_m[2])
        half = np.array([0.5 * self.length_m, 0.5 * self.beam_m, 0.5 * self.hull_depth_m])
        return np.array([0.0, 0.0, top - half[2]]), half


class ThreatMap:
    """Time-varying signed-distance map of boxes and capsules on a moving rigid body, plus a floor.

    Build with :meth:`from_forecast` (the vessel along a deck forecast) or :meth:`static` (fixed
    world-frame shapes, for tests and planner comparisons); query with :meth:`clearance`.
    """

    def __init__(
        self,
        times_s: np.ndarray,
        cg_m: np.ndarray,
        rotation: np.ndarray,
        inflation_m: np.ndarray,
        box_centre_m: np.ndarray,
        box_half_m: np.ndarray,
        cap_start_m: np.ndarray,
        cap_end_m: np.ndarray,
        cap_radius_m: np.ndarray,
        floor_z_m: float,
        floor_inflation_m: float,
        pad_body_m: np.ndarray | None,
        descent_radius_m: float,
        descent_blend_m: float,
    ) -> None:
        times = np.asarray(times_s, float)
        if times.ndim != 1 or times.size < 1 or not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise ValueError("threat map: times_s must be a non-empty, finite, strictly increasing 1-D array")
        if times.size == 1:  # one pose: a constant map
            times = np.array([times[0], times[0] + 1.0])
            cg_m, rotation, inflation_m = (np.repeat(np.asarray(a, float)[:1], 2, axis=0) for a in (cg_m, rotation, inflation_m))
        m = times.size
        self.times_s = times
        self.box_centre_m = np.asarray(box_centre_m, float).reshape(-1, 3)
        self.box_half_m = np.asarray(box_half_m, float).reshape(-1, 3)
        self.cap_start_m = np.asarray(cap_start_m, float).reshape(-1, 3)
        self.cap_end_m = np.asarray(cap_end_m, float).reshape(-1, 3)
        self.cap_radius_m = np.asarray(cap_radius_m, float).reshape(-1)
        axis = self.cap_end_m - self.cap_start_m
        self._cap_axis = axis
        self._cap_uu = np.einsum("ij,ij->i", axis, axis)
        self._cap_axis_inv = 1.0 / np.maximum(self._cap_uu, 1e-12)
        self._cap_au = np.einsum("ij,ij->i", self.cap_start_m, axis)
        self._cap_aa = np.einsum("ij,ij->i", self.cap_start_m, self.cap_start_m)
        # Column forms for the query-last layout of :meth:`_clearance`.
        self._cap_uu, self._cap_axis_inv = self._cap_uu[:, None], self._cap_axis_inv[:, None]
        self._cap_au, self._cap_aa = self._cap_au[:, None], self._cap_aa[:, None]
        self._cap_r = self.cap_radius_m[:, None]
        self._box_c, self._box_h = self.box_centre_m.T[:, :, None], self.box_half_m.T[:, :, None]
        self.n_threats = self.box_centre_m.shape[0] + self.cap_start_m.shape[0]
        inflation = np.asarray(inflation_m, float).reshape(m, self.n_threats)
        self.floor_z_m = float(floor_z_m)
        self.floor_inflation_m = float(floor_inflation_m)
        self.pad_body_m = None if pad_body_m is None else np.asarray(pad_body_m, float)
        self.descent_radius_m = float(descent_radius_m)
        self.descent_blend_m = float(descent_blend_m)
        # One packed table [cg (3), R row-major (9), inflation (J)] and its slopes: a lookup is one gather.
        self._table = np.hstack([np.asarray(cg_m, float).reshape(m, 3), np.asarray(rotation, float).reshape(m, 9), inflation])
        self._slope = np.vstack([np.diff(self._table, axis=0), np.zeros((1, self._table.shape[1]))])
        self._dt = np.append(np.diff(times), 1.0)
        self._inv_dt = 1.0 / self._dt
        steps = np.diff(times)
        self._uniform_dt = float(steps.mean()) if np.allclose(steps, steps.mean(), rtol=1e-9, atol=1e-12) else 0.0
        self._both_t = np.ascontiguousarray(np.hstack([self._table, self._slope]).T)
        self._infl0 = self._table[0, 12:][:, None]
        self._static = bool(np.all(self._slope == 0.0) and np.allclose(self._table[0, 3:12], np.eye(3).ravel())
                            and np.all(self._table[0, :3] == 0.0))  # fmt: skip
        self._fade = self.pad_body_m is not None and self.descent_radius_m + self.descent_blend_m > 0
        # Bounds for conservative edge checks: how fast any threat point (or inflation) moves, m/s,
        # and the clearance's Lipschitz constant in space (1, more where the descent fade acts).
        key = self._key_points()
        world = self._table[:, None, :3] + np.einsum("kij,pj->kpi", self._table[:, 3:12].reshape(-1, 3, 3), key)
        move = np.linalg.norm(np.diff(world, axis=0), axis=2).max(axis=1, initial=0.0) if key.size else np.zeros(m - 1)
        grow = np.abs(np.diff(inflation, axis=0)).max(axis=1, initial=0.0)
        self.threat_speed_mps = float(((move + grow) / np.diff(times)).max(initial=0.0))
        self.lipschitz = 1.0 + (float(inflation.max(initial=0.0)) / self.descent_blend_m if self._fade else 0.0)
        # Bounding sphere about the CG (fixture radii and the largest inflation included) for far points.
        radii = np.concatenate([np.zeros(8 * self.box_centre_m.shape[0]), self.cap_radius_m, self.cap_radius_m])
        self._bound_radius = float((np.linalg.norm(key, axis=1) + radii).max(initial=0.0) + inflation.max(initial=0.0))
        width = self._table.shape[1]
        self._cg_t = self._both_t[[0, 1, 2, width, width + 1, width + 2]].copy()
        self.far_m = 1.0

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_forecast(
        cls,
        forecast_times: np.ndarray,
        cg: np.ndarray,
        attitude: np.ndarray,
        std: np.ndarray | None,
        geometry: VesselGeometry | None = None,
        margin_m: float = 0.5,
        sigma_k: float = 2.0,
        floor_z_m: float = 0.0,
        descent_radius_m: float = 0.5,
        descent_blend_m: float = 1.0,
    ) -> ThreatMap:
        """The vessel along a forecast: ``forecast_times`` (M,) s, ``cg`` (M, 3) world ENU m,
        ``attitude`` (M, 3) roll, pitch, heading rad, ``std`` (M, 6) the DoF std (or None: no
        uncertainty). ``margin_m`` is the hard safety margin, ``sigma_k`` the number of forecast
        sigmas added to it, ``floor_z_m`` the world height below which is sea (kept ``margin_m`` from).
        """
        geometry = VesselGeometry() if geometry is None else geometry
        times = np.atleast_1d(np.asarray(forecast_times, float))
        m = times.size
        cg = np.asarray(cg, float).reshape(m, 3)
        att = np.asarray(attitude, float).reshape(m, 3)
        if not (np.all(np.isfinite(cg)) and np.all(np.isfinite(att))):
            raise ValueError("threat map: cg/attitude must be finite")
        for name, value in (("margin_m", margin_m), ("sigma_k", sigma_k), ("descent_radius_m", descent_radius_m)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"threat map: {name}={value!r} must be finite and >= 0")
        if not (math.isfinite(descent_blend_m) and descent_blend_m > 0.0):
            raise ValueError(f"threat map: descent_blend_m={descent_blend_m!r} must be finite and > 0")
        centre, half = geometry.deck_box()
        caps = geometry.fixtures
        a = np.array([c.start_m for c in caps], float).reshape(-1, 3)
        b = np.array([c.end_m for c in caps], float).reshape(-1, 3)
        r = np.array([c.radius_m for c in caps], float)
        # L_j: farthest point of each threat from the CG.
        corner = np.abs(centre) + half
        lever = np.concatenate([[np.linalg.norm(corner)], np.maximum(np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)) + r])
        if std is None:
            sig = np.zeros((m, lever.size))
        else:
            s = np.asarray(std, float).reshape(m, 6)
            if not np.all(np.isfinite(s)) or np.any(s < 0):
                raise ValueError("threat map: std must be finite and >= 0")
            s_t, s_r = s[:, :3].max(axis=1), s[:, 3:].max(axis=1)
            sig = np.sqrt(s_t[:, None] ** 2 + (lever[None, :] * s_r[:, None]) ** 2)
        rot = euler_to_matrix(att[:, 0], att[:, 1], att[:, 2])
        return cls(times, cg, rot, margin_m + sigma_k * sig, centre[None], half[None], a, b, r,
                   floor_z_m, margin_m, np.asarray(geometry.pad_offset_m, float), descent_radius_m, descent_blend_m)  # fmt: skip

    @classmethod
    def from_deck_forecast(cls, forecast, geometry: VesselGeometry | None = None, **kwargs) -> ThreatMap:
        """:meth:`from_forecast` on a :class:`~specfuse.predict.deck.DeckForecast`."""
        return cls.from_forecast(forecast.times_s, forecast.cg_mean, forecast.attitude_mean, forecast.dof_std, geometry, **kwargs)

    @classmethod
    def static(
        cls,
        boxes: list[tuple[np.ndarray, np.ndarray]] = (),
        spheres: list[tuple[np.ndarray, float]] = (),
        capsules: list[tuple[np.ndarray, np.ndarray, float]] = (),
        margin_m: float = 0.0,
        floor_z_m: float = -math.inf,
    ) -> ThreatMap:
        """Fixed world-frame shapes: ``boxes`` as (centre, half extents), ``spheres`` as (centre, radius),
        ``capsules`` as (start, end, radius), all inflated by ``margin_m``; times are ignored."""
        bc = np.array([b[0] for b in boxes], float).reshape(-1, 3)
        bh = np.array([b[1] for b in boxes], float).reshape(-1, 3)
        ca = [np.asarray(c[0], float) for c in capsules] + [np.asarray(s[0], float) for s in spheres]
        cb = [np.asarray(c[1], float) for c in capsules] + [np.asarray(s[0], float) for s in spheres]
        cr = [float(c[2]) for c in capsules] + [float(s[1]) for s in spheres]
        if np.any(bh < 0) or np.any(np.array(cr) < 0):
            raise ValueError("threat map: box half extents and radii must be >= 0")
        n = bc.shape[0] + len(cr)
        return cls(np.array([0.0]), np.zeros((1, 3)), np.eye(3)[None], np.full((1, n), float(margin_m)), bc, bh,
                   np.array(ca).reshape(-1, 3), np.array(cb).reshape(-1, 3), np.array(cr), floor_z_m, margin_m,
                   None, 0.0, 1.0)  # fmt: skip

    # -- queries --------------------------------------------------------------------------
    @property
    def t_end_s(self) -> float:
        """Last forecast time, s (poses are extrapolated past it)."""
        return float(self.times_s[-1])

    def _lookup(self, times: np.ndarray) -> np.ndarray:
        """Packed (cg, R, inflation) columns (12 + J, K) at ``times`` (K,), interpolated (cg extrapolated
        past the end). Query-last layout: numpy reduces and broadcasts fastest along a long last axis."""
        ts = self.times_s
        if self._uniform_dt:
            x = (times - ts[0]) * (1.0 / self._uniform_dt)
            i = x.astype(np.intp)
            np.maximum(i, 0, out=i)
            np.minimum(i, ts.size - 1, out=i)
            w = x - i
        else:
            i = ts.searchsorted(times, side="right") - 1
            np.maximum(i, 0, out=i)
            np.minimum(i, ts.size - 1, out=i)
            w = (times - ts[i]) * self._inv_dt[i]
        both = self._both_t[:, i]
        width = self._table.shape[1]
        col = both[:width] + np.minimum(np.maximum(w, 0.0), 1.0) * both[width:]
        if times.size and times.max() > ts[-1]:
            beyond = times > ts[-1]
            last = (self._table[-1, :3] - self._table[-2, :3]) / (ts[-1] - ts[-2])
            col[:3, beyond] += last[:, None] * (times[beyond] - ts[-1])
        return col

    def pose(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """CG (K, 3) and rotation ``R_WB`` (K, 3, 3) at ``times_s``."""
        col = self._lookup(np.atleast_1d(np.asarray(times_s, float)))
        return col[:3].T.copy(), col[3:12].T.reshape(-1, 3, 3).copy()

    def body_to_world(self, offset_body_m: np.ndarray, times_s: np.ndarray) -> np.ndarray:
        """World position (K, 3) of the body point ``offset_body_m`` (3,) at ``times_s`` (K,)."""
        cg, rot = self.pose(times_s)
        return cg + rot @ np.asarray(offset_body_m, float)

    def pad_position(self, times_s: np.ndarray) -> np.ndarray:
        """The pad centre in the world (K, 3) at ``times_s``."""
        if self.pad_body_m is None:
            raise ValueError("threat map: a static map has no pad")
        return self.body_to_world(self.pad_body_m, times_s)

    def clearance(self, points: np.ndarray, times: np.ndarray | float) -> np.ndarray:
        """Signed distance (K,) from ``points`` (K, 3) at ``times`` (K,) to the nearest inflated threat, m."""
        return self._clearance(points, times)[0]

    def _clearance(self, points: np.ndarray, times: np.ndarray | float,
                   bound_ok: bool = False) -> tuple[np.ndarray, np.ndarray | None]:  # fmt: skip
        """Clearance and, where the descent fade exists, each point's horizontal distance outside the fade ring.

        Computed with (n_shapes, K) arrays: numpy broadcasts and reduces several times faster along
        a long last axis than over a trailing axis of 3 or 5. ``bound_ok``: if every point is at least
        ``far_m`` outside the vessel's bounding sphere (inflated by the largest inflation), return that
        distance instead, a lower bound that is 1-Lipschitz in space (``ring`` None), enough for
        :meth:`check_edges` and exact for the deficit (zero there).
        """
        p = np.asarray(points, float).reshape(-1, 3)
        k = p.shape[0]
        ring = None
        pt = np.ascontiguousarray(p.T)
        if self._static:
            q, infl = pt, self._infl0
        else:
            t = np.asarray(times, float)
            if t.ndim == 0 or t.size != k:
                t = np.full(k, float(t.reshape(-1)[0]) if t.size else 0.0)
            if bound_ok:
                x = (t - self.times_s[0]) * (1.0 / self._uniform_dt) if self._uniform_dt else None
                if x is not None:
                    i = x.astype(np.intp)
                    np.maximum(i, 0, out=i)
                    np.minimum(i, self.times_s.size - 1, out=i)
                    cgc = self._cg_t[:, i]
                    d = pt - (cgc[:3] + (x - i) * cgc[3:])  # (extrapolation past the end: see below)
                    far = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) - self._bound_radius
                    floor = p[:, 2] - (self.floor_z_m + self.floor_inflation_m)
                    if t.max() <= self.times_s[-1] and far.min() >= self.far_m:
                        return np.minimum(far, floor), None
            col = self._lookup(t)
            d = pt - col[:3]
            # q = R^T d: q_i = sum_j R_ji d_j, with R row-major in rows 3..11 (summed over j in order).
            q = (col[3:12].reshape(3, 3, k) * d[:, None, :]).sum(axis=0)
            infl = col[12:]
            if self._fade:
                rho = np.hypot(q[0] - self.pad_body_m[0], q[1] - self.pad_body_m[1])
                fade = np.minimum(np.maximum((rho - self.descent_radius_m) * (1.0 / self.descent_blend_m), 0.0), 1.0)
                infl = infl * fade
                ring = rho - (self.descent_radius_m + self.descent_blend_m)
        out = p[:, 2] - (self.floor_z_m + self.floor_inflation_m)
        nb = self.box_centre_m.shape[0]
        if nb:
            e = np.abs(q[:, None, :] - self._box_c) - self._box_h  # (3, boxes, K) distances outside each face pair
            o = np.maximum(e, 0.0)
            sdf = np.sqrt((o * o).sum(axis=0)) + np.minimum(e.max(axis=0), 0.0)
            np.minimum(out, np.minimum.reduce(sdf - infl[:nb], axis=0), out=out)
        if self.cap_start_m.shape[0]:
            # |w - s u|^2 = |w|^2 - 2 s (w.u) + s^2 |u|^2 with w = q - a, s = clip(w.u / |u|^2, 0, 1).
            wu = self._cap_axis @ q - self._cap_au
            s = np.minimum(np.maximum(wu * self._cap_axis_inv, 0.0), 1.0)
            ww = (q * q).sum(axis=0) - 2.0 * (self.cap_start_m @ q) + self._cap_aa
            d2 = np.maximum(ww - s * (2.0 * wu - s * self._cap_uu), 0.0)
            dist = np.sqrt(d2) - self._cap_r - infl[nb:]
            np.minimum(out, np.minimum.reduce(dist, axis=0), out=out)
        return out, ring

    def clearance_gradient(self, points: np.ndarray, times: np.ndarray | float, eps_m: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
        """Clearance (K,) and its spatial gradient (K, 3) by forward differences, in one batched query."""
        p = np.asarray(points, float).reshape(-1, 3)
        k = p.shape[0]
        t = np.broadcast_to(np.asarray(times, float), (k,))
        probe = np.concatenate([p, p + [eps_m, 0, 0], p + [0, eps_m, 0], p + [0, 0, eps_m]])
        c = self.clearance(probe, np.tile(t, 4)).reshape(4, k)
        return c[0], ((c[1:] - c[0]) / eps_m).T

    def sweep(self, p_from: np.ndarray, t_from: np.ndarray, p_to: np.ndarray, t_to: np.ndarray,
              n_samples: int) -> np.ndarray:  # fmt: skip
        """Clearance (E, n + 1) at ``n + 1`` evenly spaced points of each straight space-time edge, ends included.

        ``p_from``/``p_to`` (E, 3) or (3,), ``t_from``/``t_to`` (E,) or scalars.
        """
        return self._sweep(p_from, t_from, p_to, t_to, n_samples)[0]

    def _sweep(self, p_from, t_from, p_to, t_to, n_samples):
        pa, pb = np.atleast_2d(p_from), np.atleast_2d(p_to)
        e = max(pa.shape[0], pb.shape[0])
        ta = np.broadcast_to(np.asarray(t_from, float), (e,))
        tb = np.broadcast_to(np.asarray(t_to, float), (e,))
        s = np.arange(n_samples + 1) / n_samples
        pts = pa[:, None, :] + s[None, :, None] * (pb - pa)[:, None, :]
        tim = ta[:, None] + s[None, :] * (tb - ta)[:, None]
        c, ring = self._clearance(pts.reshape(-1, 3), tim.reshape(-1))
        return c.reshape(e, n_samples + 1), (None if ring is None else ring.reshape(e, n_samples + 1))

    def _pair_need(self, ring_a: np.ndarray | None, ring_b: np.ndarray | None, step: np.ndarray) -> np.ndarray:
        """Smallest ``c_a + c_b`` that proves the stretch between two samples ``step`` of motion apart free."""
        if ring_a is None:
            return step
        return np.where(np.minimum(ring_a, ring_b) < step, self.lipschitz, 1.0) * step

    def check_edges(self, p_from: np.ndarray, t_from: np.ndarray, p_to: np.ndarray, t_to: np.ndarray,
                    spacing_m: float = 1.0, refinements: int = 3, split: int = 4,
                    first_samples: int = 24) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """Whether each straight space-time edge is free, and its first clearance samples (E, k + 1).

        Conservative advancement: between two samples ``dm = |dp| + threat_speed dt`` of relative
        motion apart the clearance changes by at most ``dm`` (``lipschitz dm`` where the pair can reach
        the descent fade ring), so samples all ``>= 0`` whose neighbours satisfy ``c_i + c_{i+1} >= L dm``
        prove the whole edge free, not only the samples. Samples start about ``spacing_m`` of motion
        apart (at most ``first_samples`` + 1 per edge); only the pairs that cannot be proved are split
        ``split`` ways, up to ``refinements`` times; what is still unproved then counts as blocked.
        """
        pa, pb = np.asarray(p_from, float), np.asarray(p_to, float)
        dp = (pb - pa).reshape(-1, 3)
        e = dp.shape[0]
        pa = pa.reshape(-1, 3)
        if pa.shape[0] != e:
            pa = np.repeat(pa, e, axis=0)
        ta = np.asarray(t_from, float).reshape(-1)
        if ta.size != e:
            ta = np.full(e, ta[0])
        dt = np.asarray(t_to, float).reshape(-1) - ta
        if dt.size != e:
            dt = np.full(e, dt[0])
        motion = np.sqrt((dp * dp).sum(axis=1)) + self.threat_speed_mps * np.abs(dt)
        k = int(min(first_samples, max(1, math.ceil(float(motion.max()) / spacing_m))))
        frac = np.arange(k + 1) * (1.0 / k)
        pts = pa[:, None, :] + frac[None, :, None] * dp[:, None, :]
        c, ring = self._clearance(pts.reshape(-1, 3), (ta[:, None] + frac * dt[:, None]).reshape(-1), True)
        c = c.reshape(e, k + 1)
        hit = c.min(axis=1) < 0.0
        ring = None if ring is None else ring.reshape(e, k + 1)
        step = motion / k
        need = self._pair_need(None if ring is None else ring[:, :-1], None if ring is None else ring[:, 1:], step[:, None])
        ei, ji = np.nonzero((c[:, :-1] + c[:, 1:] < need) & ~hit[:, None])
        if ei.size:
            f0, width = ji * (1.0 / k), 1.0 / k
            cl, cr = c[ei, ji], c[ei, ji + 1]
            rl = None if ring is None else ring[ei, ji]
            rr = None if ring is None else ring[ei, ji + 1]
            inner = np.arange(1, split) / split
            for _ in range(refinements):
                width /= split
                fr = f0[:, None] + (inner * split * width)[None, :]
                sub = pa[ei][:, None, :] + fr[:, :, None] * dp[ei][:, None, :]
                cc, rc = self._clearance(sub.reshape(-1, 3), (ta[ei][:, None] + fr * dt[ei][:, None]).reshape(-1), True)
                cc = cc.reshape(ei.size, split - 1)
                hit[ei[cc.min(axis=1) < 0.0]] = True
                full = np.hstack([cl[:, None], cc, cr[:, None]])
                step_w = (motion[ei] * width)[:, None]
                if rl is not None and rc is not None:
                    rfull = np.hstack([rl[:, None], rc.reshape(ei.size, split - 1), rr[:, None]])
                    need = self._pair_need(rfull[:, :-1], rfull[:, 1:], step_w)
                else:  # some values are far-field bounds without ring distances: use the global constant
                    rfull = None
                    need = step_w * (1.0 if (ring is None and rc is None and rl is None) or not self._fade else self.lipschitz)
                pi, si = np.nonzero((full[:, :-1] + full[:, 1:] < need) & ~hit[ei][:, None])
                f0 = f0[pi] + si * width
                cl, cr = full[pi, si], full[pi, si + 1]
                rl, rr = (rfull[pi, si], rfull[pi, si + 1]) if rfull is not None else (None, None)
                ei = ei[pi]
                if not ei.size:
                    break
            hit[ei] = True  # still unproved
        return ~hit, c

    def max_shift_m(self, other: ThreatMap, times_s: np.ndarray) -> float:
        """Largest change between two maps of the same vessel at ``times_s``: the displacement of any
        hull corner or fixture end, plus any change of inflation (m). Used to decide a replan."""
        times = np.atleast_1d(np.asarray(times_s, float))
        if times.size == 0:
            return 0.0
        a, b = self._lookup(times), other._lookup(times)
        if a.shape[0] != b.shape[0]:
            return math.inf
        pts = self._key_points()
        pa = a[:3].T[:, None, :] + np.einsum("kij,pj->kpi", a[3:12].T.reshape(-1, 3, 3), pts)
        pb = b[:3].T[:, None, :] + np.einsum("kij,pj->kpi", b[3:12].T.reshape(-1, 3, 3), pts)
        move = np.linalg.norm(pa - pb, axis=2).max()
        grow = np.abs(a[12:] - b[12:]).max(initial=0.0)
        return float(move + grow)

    def _key_points(self) -> np.ndarray:
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        corners = (self.box_centre_m[:, None, :] + signs[None] * self.box_half_m[:, None, :]).reshape(-1, 3)
        return np.concatenate([corners, self.cap_start_m, self.cap_end_m])
