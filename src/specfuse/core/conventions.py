"""Frames, units and sign conventions used everywhere in SpecFuse (stated once, here).

Units
    SI inside: metres, seconds, radians, rad/s, m/s, N. Degrees and Hz appear only at the
    edges (scenario YAML fields ending in ``_deg``/``_hz``, CLI options, reports).

World frame ``W``
    East-North-Up (ENU), Earth-fixed, origin on the mean free surface, ``z`` up.
    Azimuths (wave heading, wind direction, vessel heading) are measured in the
    horizontal plane counter-clockwise from +x (East), and always name the direction
    something travels *toward* (waves propagate toward, wind blows toward, the bow points
    toward).

Body frames ``B`` (vessel and UAV)
    Forward-Left-Up (FLU). Vessel rotations are the Euler angles roll ``phi`` (about
    +x), pitch ``theta`` (about +y) and yaw ``psi`` (about +z) composed ZYX:
    ``R_WB = Rz(psi_0 + psi) @ Ry(theta) @ Rx(phi)`` where ``psi_0`` is the mean
    heading. Positive roll lowers the starboard side, positive pitch lowers the bow,
    positive yaw turns the bow to port.

Vessel degrees of freedom
    Order ``surge, sway, heave, roll, pitch, yaw`` (indices 0..5). Translations are of the
    centre of gravity in the track frame (mean-heading-aligned, moving with the mean
    forward speed); rotations are about the centre of gravity.

Waves and RAOs
    Time dependence ``exp(+i omega t)``: a wave component of complex amplitude ``a`` has
    elevation ``Re{a exp(i(omega t - k . x))}`` and drives DoF ``j`` as
    ``Re{RAO_j(omega, beta) a exp(i omega_e t)}`` where ``beta`` is the wave heading
    relative to the bow (0 following seas, pi head seas, pi/2 waves travelling toward
    port) and ``omega_e`` the encounter frequency.

Quaternions
    Scalar-first ``(w, x, y, z)``, Hamilton product, rotating body vectors into the world.

NED/FRD appears only at the MAVLink edge.
"""

from __future__ import annotations

GRAVITY_MPS2 = 9.80665
"""Standard gravity, m/s^2."""

SEAWATER_DENSITY_KGPM3 = 1025.0
"""Sea-water density, kg/m^3."""

AIR_DENSITY_KGPM3 = 1.225
"""Sea-level air density, kg/m^3."""

DOF_NAMES = ("surge", "sway", "heave", "roll", "pitch", "yaw")
"""The vessel's six degrees of freedom, in state order."""

TRANSLATIONS = slice(0, 3)
ROTATIONS = slice(3, 6)
