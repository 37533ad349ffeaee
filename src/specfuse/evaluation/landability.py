"""When a touchdown inside the envelope is physically possible: the deck's attitude against the lean the wind forces.

At contact the UAV moves with the pad, so its thrust ``T u`` must supply ``m (a_pad + g e_z) - D``, the
pad's acceleration and gravity less the air drag ``D`` of the wind relative to the pad: that
direction is the *needed axis*, and its angle from the vertical the *lean*. The envelope
(:class:`~specfuse.sim.touchdown.TouchdownLimits`) asks the body axis within ``attitude_error_rad``
of the deck normal at contact. The best a vehicle can do is the axis inside that cone nearest the
needed one; the rest of the needed force, ``|f| sin(theta - alpha)`` for an angle ``theta`` between
the needed axis and the normal, is unbalanced and drifts the UAV. An instant is *landable* when
that unbalanced acceleration, held for ``unbalanced_s`` (the last moments of the descent, when the
guidance turns the thrust axis toward the deck), drifts it less than ``drift_budget_m``.

This is a property of the world and the vehicle alone, with a perfect forecast and perfect
control: no landing system lands more often than the world offers landable moments within its
flight, so the share of seeds with a landable window after the approach bounds the success a
scenario allows (``docs/decisions/0014-landability-bound.md``). The drag is the plant's body
drag (:mod:`specfuse.vehicle.quadrotor`) at the needed attitude, found by a fixed-point iteration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from specfuse.core.config import NonNegative, Positive, config
from specfuse.core.conventions import GRAVITY_MPS2
from specfuse.predict.quiescence import runs_at_least
from specfuse.sim.touchdown import TouchdownLimits
from specfuse.vehicle.quadrotor import X40, QuadrotorParams
from specfuse.world.build import World
from specfuse.world.vessel import DeckState

__all__ = ["Landability", "LandabilityConfig", "landability", "needed_force", "pad_in_wind", "world_landability"]

_DRAG_ITERATIONS = 4
"""Fixed-point steps of the needed axis through the attitude-dependent body drag (converged to < 0.01 deg)."""


@config
class LandabilityConfig:
    """What a touchdown may spend off its force balance (SI).

    ``drift_budget_m`` 2 cm of the envelope's 5 cm over ``unbalanced_s`` 0.2 s (the guidance's last
    12 cm at 0.6 m/s) allows 1 m/s^2 of unbalanced acceleration, about 6 deg beyond the envelope's
    cone; ``drift_budget_m`` 0 asks the force balance itself. ``min_window_s`` 0.1 s: a landable
    moment shorter than the timing of a touchdown cannot be hit. ``cg_height_m`` is the CG above the
    deck at contact (the X40's gear), where the wind is taken.
    """

    drift_budget_m: NonNegative = 0.02
    unbalanced_s: Positive = 0.2
    min_window_s: NonNegative = 0.1
    cg_height_m: NonNegative = 0.12

    @property
    def unbalanced_max_mps2(self) -> float:
        """The unbalanced acceleration the drift budget allows, m/s^2."""
        return 2.0 * self.drift_budget_m / self.unbalanced_s**2


@dataclass(frozen=True)
class Landability:
    """The landable moments of a stretch of deck motion and wind (times ``t_s``, rad, m/s^2)."""

    t_s: np.ndarray
    lean_rad: np.ndarray
    """(n,): the needed axis from the vertical (how far the UAV must lean to move with the pad)."""
    excess_rad: np.ndarray
    """(n,): the needed axis beyond the envelope's cone about the deck normal (0 inside it)."""
    unbalanced_mps2: np.ndarray
    """(n,): the force per unit mass the best axis inside the cone leaves unbalanced."""
    landable: np.ndarray
    """(n,) bool: a touchdown now stays inside the envelope."""
    windows: np.ndarray
    """(k, 2): start time and length (s) of each run of landable moments at least ``min_window_s`` long."""

    @property
    def fraction(self) -> float:
        """Share of the time that is landable."""
        return float(np.mean(self.landable)) if self.landable.size else 0.0

    def first_window_s(self, after_s: float) -> float:
        """Start of the first window still open at ``after_s`` or opening later, s (NaN: none)."""
        if not len(self.windows):
            return math.nan
        open_later = self.windows[:, 0] + self.windows[:, 1] > after_s
        return float(max(self.windows[open_later, 0][0], after_s)) if open_later.any() else math.nan


def needed_force(deck: DeckState, wind_mps: np.ndarray, params: QuadrotorParams = X40) -> np.ndarray:
    """(n, 3) force per unit mass the thrust must supply to move with the pad in this wind, world ENU, m/s^2.

    ``T u / m = a_pad + g e_z - D / m``, with the body drag ``D`` of the air relative to the pad at the
    attitude that thrust gives (the smallest rotation from the vertical; the X40's drag is the same
    along body x and y, so yaw does not change it).
    """
    c1 = np.asarray(params.drag_linear_nspm, float)
    c2 = np.asarray(params.drag_quadratic_kgpm, float)
    base = deck.acceleration + np.array([0.0, 0.0, GRAVITY_MPS2])
    air = deck.velocity - np.asarray(wind_mps, float)  # the UAV's velocity through the air
    speed = np.linalg.norm(air, axis=1, keepdims=True)
    f = base.copy()
    for _ in range(_DRAG_ITERATIONS):
        u = f / np.linalg.norm(f, axis=1, keepdims=True)
        along = np.sum(air * u, axis=1, keepdims=True)  # body-z part of the airspeed; the rest lies in body x-y
        drag = -(c1[0] + c2[0] * speed) * (air - along * u) - (c1[2] + c2[2] * speed) * along * u
        f = base - drag / params.vehicle.mass_kg
    return f


def landability(deck: DeckState, wind_mps: np.ndarray, params: QuadrotorParams = X40,
                limits: TouchdownLimits = TouchdownLimits(),
                settings: LandabilityConfig = LandabilityConfig()) -> Landability:  # fmt: skip
    """The landable moments of ``deck`` (the pad's kinematics on a uniform grid of two or more times) in ``wind_mps`` (n, 3)."""
    f = needed_force(deck, wind_mps, params)
    size = np.linalg.norm(f, axis=1)
    axis = f / size[:, None]
    theta = np.arccos(np.clip(np.sum(axis * deck.normal, axis=1), -1.0, 1.0))
    excess = np.maximum(theta - limits.attitude_error_rad, 0.0)
    unbalanced = size * np.sin(np.minimum(excess, math.pi / 2))
    ok = unbalanced <= settings.unbalanced_max_mps2 + 1e-12
    return Landability(deck.t, np.arccos(np.clip(axis[:, 2], -1.0, 1.0)), excess, unbalanced, ok,
                       np.array(runs_at_least(deck.t, ok, settings.min_window_s)).reshape(-1, 2))  # fmt: skip


def pad_in_wind(world: World, t_s: np.ndarray, cg_height_m: float = LandabilityConfig().cg_height_m) -> tuple[DeckState, np.ndarray]:
    """A world's pad at times ``t_s`` and the wind (n, 3) at a CG ``cg_height_m`` above it along the deck normal."""
    deck = world.pad(np.asarray(t_s, float))
    return deck, world.wind(deck.t, deck.position + cg_height_m * deck.normal)


def world_landability(world: World, t_s: np.ndarray, params: QuadrotorParams = X40,
                      limits: TouchdownLimits = TouchdownLimits(),
                      settings: LandabilityConfig = LandabilityConfig()) -> Landability:  # fmt: skip
    """:func:`landability` of a world's pad at times ``t_s``, the wind taken at the CG's height above the deck."""
    deck, wind = pad_in_wind(world, t_s, settings.cg_height_m)
    return landability(deck, wind, params, limits, settings)
