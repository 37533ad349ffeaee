"""LiPo battery (open-circuit voltage, internal resistance, coulomb counting) and rotor power.

The pack is an ideal open-circuit voltage source ``OCV(soc)`` behind a series resistance ``R``:
the terminal voltage is ``V = OCV(soc) - R I`` and the state of charge falls by
``I dt / (3600 C)``. A constant-power load ``P`` draws the current that solves
``P = (OCV - R I) I``, so the voltage sags as the motors work harder and drains as the charge
goes. Rotor power comes from momentum theory with a figure of merit, :func:`rotor_power_w`.

The state is the state of charge ``soc`` alone (a float in ``[0, 1]``, 1 = full), held by the
caller (the quadrotor carries it in its state vector). Relaxation (RC) dynamics, temperature
and ageing are not modelled.
"""

from __future__ import annotations

import math

import numpy as np

from specfuse.core.config import Positive, PositiveInt, config

__all__ = ["LIPO_6S_5000MAH", "LiPoBattery", "rotor_power_w"]


@config
class LiPoBattery:
    """Parameters of a series LiPo pack; the methods are pure functions of ``(soc, current)``.

    Attributes
    ----------
    cells_series : int
        Cells in series (6 for a 6S pack).
    capacity_ah : float
        Rated capacity, A h (the charge between ``soc = 1`` and ``soc = 0``).
    internal_resistance_ohm : float
        DC internal resistance of the whole pack (cells, wiring and connectors), ohm.
    soc_points : tuple of float
        State-of-charge breakpoints of the open-circuit voltage table, strictly increasing from
        0 to 1.
    cell_ocv_v : tuple of float
        Resting (open-circuit) voltage of one cell at each breakpoint, V, strictly increasing;
        the curve between breakpoints is linear.
    """

    cells_series: PositiveInt
    capacity_ah: Positive
    internal_resistance_ohm: Positive
    soc_points: tuple[float, ...]
    cell_ocv_v: tuple[Positive, ...]

    def __post_init__(self) -> None:
        soc, ocv = np.asarray(self.soc_points, float), np.asarray(self.cell_ocv_v, float)
        if soc.shape != ocv.shape or soc.size < 2:
            raise ValueError("soc_points and cell_ocv_v must be two equal-length lists (>= 2 values)")
        if soc[0] != 0.0 or soc[-1] != 1.0 or np.any(np.diff(soc) <= 0.0):
            raise ValueError(f"soc_points={self.soc_points!r} must rise strictly from 0 to 1")
        if np.any(np.diff(ocv) <= 0.0):
            raise ValueError(f"cell_ocv_v={self.cell_ocv_v!r} must rise strictly")

    def open_circuit_voltage(self, soc: float | np.ndarray) -> float | np.ndarray:
        """Pack open-circuit voltage, V, at state of charge ``soc`` (clamped to ``[0, 1]``)."""
        cell = np.interp(soc, self.soc_points, self.cell_ocv_v)
        return self.cells_series * cell

    def terminal_voltage(self, soc: float | np.ndarray, current_a: float | np.ndarray) -> float | np.ndarray:
        """Terminal voltage ``OCV(soc) - R I``, V, while the pack delivers ``current_a`` (A, > 0 discharging)."""
        return self.open_circuit_voltage(soc) - self.internal_resistance_ohm * np.asarray(current_a)

    def step(self, soc: float, current_a: float, dt_s: float) -> float:
        """State of charge after delivering a constant ``current_a`` (A) for ``dt_s`` (s), kept in ``[0, 1]``.

        Coulomb counting: ``soc - I dt / (3600 capacity_ah)``.
        """
        return min(max(soc - current_a * dt_s / (3600.0 * self.capacity_ah), 0.0), 1.0)

    def current_for_power(self, soc: float, power_w: float | np.ndarray) -> float | np.ndarray:
        """Current, A, that delivers electrical power ``power_w`` (W, >= 0) at the terminals.

        Solves ``P = (OCV - R I) I`` for its smaller root,
        ``I = (OCV - sqrt(OCV^2 - 4 R P)) / (2 R)``, written in the cancellation-free form
        ``2 P / (OCV + sqrt(OCV^2 - 4 R P))``. Above the pack's maximum power ``OCV^2 / (4 R)``
        (about 10 kW for a charged 6S pack at 15 mOhm) the current saturates at ``OCV / (2 R)``.
        """
        ocv = self.open_circuit_voltage(soc)
        power = np.asarray(power_w, float)
        disc = np.sqrt(np.maximum(ocv * ocv - 4.0 * self.internal_resistance_ohm * power, 0.0))
        return 2.0 * np.minimum(power, ocv * ocv / (4.0 * self.internal_resistance_ohm)) / (ocv + disc)


def rotor_power_w(
    thrust_n: np.ndarray, disk_area_m2: float, figure_of_merit: float, air_density_kgpm3: float
) -> np.ndarray:
    """Shaft power, W, of rotors in hover producing ``thrust_n`` (N, >= 0, any shape).

    Momentum theory gives the ideal induced power ``T^1.5 / sqrt(2 rho A)``; the figure of merit
    (ideal over actual power, 0.5 to 0.7 for small UAV propellers) adds the profile losses:
    ``P = T^1.5 / (FM sqrt(2 rho A))``. Climb, descent and forward flight are treated as hover.
    """
    thrust = np.maximum(np.asarray(thrust_n, float), 0.0)
    return thrust * np.sqrt(thrust) / (figure_of_merit * math.sqrt(2.0 * air_density_kgpm3 * disk_area_m2))


LIPO_6S_5000MAH = LiPoBattery(
    cells_series=6,
    capacity_ah=5.0,
    internal_resistance_ohm=0.015,
    soc_points=(0.00, 0.05, 0.10, 0.15, 0.20, 0.30, 0.40, 0.50, 0.60, 0.70, 0.80, 0.90, 1.00),
    cell_ocv_v=(3.30, 3.60, 3.69, 3.71, 3.73, 3.77, 3.80, 3.84, 3.87, 3.95, 4.02, 4.11, 4.20),
)
"""A 6S 5000 mAh LiPo pack, the flight battery of the 40 cm quadrotor.

Resting cell voltages follow the usual LiPo discharge table: 4.20 V/cell full (25.2 V), a long
plateau through 3.8 V/cell, the rated nominal 3.70 V/cell (22.2 V) at about 12 % charge, then the
steep knee to 3.30 V/cell (19.8 V) at empty. 15 mOhm per pack is a good 5 Ah, 50 C pack's
2 mOhm per cell plus wiring and connectors. The fail-safe's 21.0 V (3.5 V/cell under load) is
reached at a few per cent charge in hover.
"""
