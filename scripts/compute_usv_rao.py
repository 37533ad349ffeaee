"""Regenerate the 5.5 m USV motion RAO table with the Capytaine BEM solver.

The hull is a parametric monohull (rounded-box sections, tapered entrance with a raked
stem, flat transom), meshed here without any external mesher. Radiation and
diffraction problems are solved in infinite depth at zero forward speed for headings
0..180 deg; the port/starboard symmetry of the hull gives the headings 195..345 deg.
The output follows the SpecFuse conventions (see ``specfuse.core.conventions`` and
``docs/hydrodynamics.md``): FLU body frame, ``exp(+i omega t)`` time dependence,
motions of the centre of gravity per metre of wave amplitude, phase referenced to the
incident-wave elevation at the body-frame origin.

Requires Capytaine >= 3.0 (its 3.x mesh and symmetry API). Usage::

    pip install -e .[hydro]
    python scripts/compute_usv_rao.py [--output PATH] [--n-omega 48] [--panel-size 0.1]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import capytaine as cpt
import numpy as np

from specfuse.core.conventions import DOF_NAMES, GRAVITY_MPS2, SEAWATER_DENSITY_KGPM3

CPT_DOFS = ("Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw")
"""Capytaine names of the rigid-body DoFs, in SpecFuse order (see ``DOF_NAMES``)."""

MIRROR_SIGNS = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
"""Sign of each DoF under the reflection y -> -y (sway, roll and yaw change sign)."""

DEFAULT_OUTPUT = Path(__file__).resolve().parents[1] / "src/specfuse/world/data/usv55_rao.npz"


@dataclass(frozen=True)
class HullParameters:
    """Principal dimensions and mass properties of the parametric USV hull.

    Lengths in m. Half-beam along the hull is ``beam/2`` over the parallel body,
    reduced quadratically to ``transom_beam_ratio * beam/2`` at the transom over the
    aft ``run_fraction`` of the length, and to zero at the stem over the forward
    ``entrance_fraction``. The keel rises quadratically over the entrance to
    ``(1 - forefoot_rise) * draft`` at the stem. Sections are the lower half of the
    superellipse ``|y/b|^p + |z/t|^p = 1``.
    """

    name: str = "usv55"
    length_m: float = 5.5
    beam_m: float = 2.0
    draft_m: float = 0.35
    transom_beam_ratio: float = 0.85
    run_fraction: float = 0.30
    entrance_fraction: float = 0.35
    forefoot_rise: float = 0.6
    section_exponent: float = 3.0
    cog_height_m: float = 0.10
    kxx_over_beam: float = 0.35
    kyy_over_length: float = 0.25
    kzz_over_length: float = 0.25

    @property
    def cog_m(self) -> np.ndarray:
        """Centre of gravity in the body frame (origin on the waterplane below it), m."""
        return np.array([0.0, 0.0, self.cog_height_m])

    @property
    def radii_of_gyration_m(self) -> np.ndarray:
        """Radii of gyration about the CG, (k_xx, k_yy, k_zz), m."""
        return np.array([self.kxx_over_beam * self.beam_m,
                         self.kyy_over_length * self.length_m,
                         self.kzz_over_length * self.length_m])


def _stations(hull: HullParameters, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-beam and draft (m) of the sections at ``x`` (m from the transom)."""
    length = hull.length_m
    run_end = hull.run_fraction * length
    shrink = 1.0 - (1.0 - hull.transom_beam_ratio) * np.clip(1.0 - x / run_end, 0.0, 1.0) ** 2
    s = np.clip((x - (1.0 - hull.entrance_fraction) * length) / (hull.entrance_fraction * length), 0.0, 1.0)
    return 0.5 * hull.beam_m * shrink * (1.0 - s**2), hull.draft_m * (1.0 - hull.forefoot_rise * s**2)


def _grid_faces(n_rows: int, n_cols: int, offset: int = 0, split: bool = False) -> np.ndarray:
    """Panel connectivity of a structured ``n_rows x n_cols`` vertex grid.

    The normal is ``-(row direction x column direction)``. With ``split`` each quad
    ``(a, b, c, d)`` is cut along ``b-d`` into two triangles, written as degenerate
    quads; this diagonal avoids a zero-thickness triangle in the plane y = 0 between
    the keel and the stem.
    """
    idx = offset + np.arange(n_rows * n_cols).reshape(n_rows, n_cols)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    if split:
        return np.concatenate([np.stack([a, b, d, d], axis=-1).reshape(-1, 4),
                               np.stack([b, c, d, d], axis=-1).reshape(-1, 4)])
    return np.stack([a, b, c, d], axis=-1).reshape(-1, 4)


def build_meshes(hull: HullParameters, panel_size: float) -> tuple[cpt.ReflectionSymmetricMesh,
                                                                    cpt.ReflectionSymmetricMesh]:
    """Mesh the wetted hull and its interior waterplane lid.

    Parameters
    ----------
    hull : HullParameters
        Hull description.
    panel_size : float
        Target panel edge length, m.

    Returns
    -------
    hull_mesh, lid_mesh : ReflectionSymmetricMesh
        Port halves mirrored about y = 0, translated so that the centre of buoyancy is
        at x = 0 (the body-frame origin lies on the waterplane below the CG).
    """
    n_x = int(np.ceil(hull.length_m / panel_size))
    x = np.linspace(0.0, hull.length_m, n_x + 1)
    half_beam, draft = _stations(hull, x)
    n_girth = int(np.ceil((0.5 * hull.beam_m + hull.draft_m) / panel_size))
    theta = np.linspace(0.0, 0.5 * np.pi, 512)
    unit_y = np.sin(theta) ** (2.0 / hull.section_exponent)
    unit_z = -np.cos(theta) ** (2.0 / hull.section_exponent)

    # Hull: stations along x, each resampled at equal arc length from keel to waterline.
    shell = np.empty((n_x + 1, n_girth + 1, 3))
    for i in range(n_x + 1):
        y, z = half_beam[i] * unit_y, draft[i] * unit_z
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(y), np.diff(z)))])
        s = np.linspace(0.0, arc[-1], n_girth + 1)
        shell[i] = np.column_stack([np.full_like(s, x[i]), np.interp(s, arc, y), np.interp(s, arc, z)])

    # Transom (x = 0): each girth point joined horizontally to the centreline.
    n_span = max(1, int(np.ceil(half_beam[0] / panel_size)))
    u = np.linspace(0.0, 1.0, n_span + 1)[:, None]
    transom = np.stack([np.zeros((n_span + 1, n_girth + 1)), u * shell[0, :, 1],
                        np.broadcast_to(shell[0, :, 2], (n_span + 1, n_girth + 1))], axis=-1)
    vertices = np.concatenate([shell.reshape(-1, 3), transom.reshape(-1, 3)])
    faces = np.concatenate([_grid_faces(n_x + 1, n_girth + 1, split=True),
                            _grid_faces(n_span + 1, n_girth + 1, shell.shape[0] * shell.shape[1])])
    # The curved shell is triangulated: warped quads would leave the discrete surface
    # open (sum of n dS != 0, a spurious surge force growing as 1/omega^2) and break
    # the port/starboard mirror exactly. Degenerate quads at the keel and the transom
    # centreline become triangles in Capytaine's automatic cleaning.
    half_hull = cpt.Mesh(vertices, faces, name=f"{hull.name}_half")

    n_lid = int(np.ceil(0.5 * hull.beam_m / panel_size))
    v = np.linspace(0.0, 1.0, n_lid + 1)[None, :]
    lid = np.stack([np.broadcast_to(x[:, None], (n_x + 1, n_lid + 1)), half_beam[:, None] * v,
                    np.zeros((n_x + 1, n_lid + 1))], axis=-1)
    half_lid = cpt.Mesh(lid.reshape(-1, 3), _grid_faces(n_x + 1, n_lid + 1),
                        name=f"{hull.name}_lid_half", auto_check=False)

    hull_mesh = cpt.ReflectionSymmetricMesh(half_hull, plane="xOz", name=hull.name)
    lid_mesh = cpt.ReflectionSymmetricMesh(half_lid, plane="xOz", name=f"{hull.name}_lid")
    x_b = float(hull_mesh.center_of_buoyancy[0])
    return hull_mesh.translated_x(-x_b), lid_mesh.translated_x(-x_b)


def make_body(hull: HullParameters, panel_size: float, rho: float = SEAWATER_DENSITY_KGPM3
              ) -> tuple[cpt.FloatingBody, np.ndarray]:
    """Freely floating rigid body with mass equal to its displacement.

    Parameters
    ----------
    hull : HullParameters
        Hull description.
    panel_size : float
        Target panel edge length, m.
    rho : float
        Water density, kg/m^3.

    Returns
    -------
    body : FloatingBody
        Body with six rigid DoFs about the CG and an irregular-frequency lid.
    mass_matrix : ndarray, shape (6, 6)
        Rigid-body inertia at the CG (kg, kg m^2), SpecFuse DoF order.
    """
    hull_mesh, lid_mesh = build_meshes(hull, panel_size)
    mass = hull_mesh.disp_mass(rho=rho)
    cog = hull.cog_m
    body = cpt.FloatingBody(mesh=hull_mesh, lid_mesh=lid_mesh, name=hull.name,
                            dofs=cpt.rigid_body_dofs(rotation_center=cog),
                            center_of_mass=cog, mass=mass)
    inertia = mass * np.concatenate([np.ones(3), hull.radii_of_gyration_m**2])
    return body, np.diag(inertia)


def hydrostatic_stiffness(body: cpt.FloatingBody, rho: float = SEAWATER_DENSITY_KGPM3,
                          g: float = GRAVITY_MPS2) -> np.ndarray:
    """Hydrostatic and gravity restoring matrix about the CG, (6, 6), SI units."""
    stiffness = body.compute_hydrostatic_stiffness(rho=rho, g=g)
    return stiffness.sel(influenced_dof=list(CPT_DOFS), radiating_dof=list(CPT_DOFS)).values


def natural_frequency(body: cpt.FloatingBody, solver: cpt.BEMSolver, dof: int, mass: float,
                      stiffness: float, rho: float = SEAWATER_DENSITY_KGPM3, g: float = GRAVITY_MPS2,
                      max_iter: int = 12, rtol: float = 1e-3) -> tuple[float, float]:
    """Undamped natural frequency of one DoF, iterating on its frequency-dependent added mass.

    Parameters
    ----------
    body, solver
        Capytaine body and solver.
    dof : int
        DoF index (SpecFuse order).
    mass, stiffness : float
        Diagonal inertia (kg or kg m^2) and restoring (N/m or N m/rad) terms.
    rho, g : float
        Water density (kg/m^3) and gravity (m/s^2).
    max_iter : int
        Maximum number of fixed-point iterations.
    rtol : float
        Relative convergence tolerance on the frequency.

    Returns
    -------
    omega_n : float
        Natural frequency, rad/s.
    added_mass : float
        Diagonal added mass at ``omega_n``, kg or kg m^2.
    """
    omega = np.sqrt(stiffness / mass)
    for _ in range(max_iter):
        problem = cpt.RadiationProblem(body=body, omega=omega, radiating_dof=CPT_DOFS[dof], rho=rho, g=g)
        added = solver.solve(problem, keep_details=False).added_mass[CPT_DOFS[dof]]
        omega_new = np.sqrt(stiffness / (mass + added))
        converged = abs(omega_new - omega) < rtol * omega
        omega = omega_new
        if converged:
            return float(omega), float(added)
    raise RuntimeError(f"natural frequency of {DOF_NAMES[dof]} did not converge")


def viscous_roll_damping(stiffness: np.ndarray, mass: np.ndarray, roll_added_mass: float,
                         ratio: float) -> np.ndarray:
    """Linear roll damping matrix (N m s/rad in entry [3, 3]) of ``ratio`` times critical.

    Critical damping is ``2 sqrt(C44 (I44 + A44(omega_roll)))``.
    """
    damping = np.zeros((6, 6))
    damping[3, 3] = 2.0 * ratio * np.sqrt(stiffness[3, 3] * (mass[3, 3] + roll_added_mass))
    return damping


def frequency_grid(n_omega: int, resonances: np.ndarray, omega_min: float = 0.3,
                   omega_max: float = 7.0) -> np.ndarray:
    """Wave frequencies (rad/s), with 60 % of the points in the band of the resonances.

    The band spans ``0.75 * min(resonances)`` to ``1.25 * max(resonances)``, clipped
    to ``[omega_min, omega_max]``; a quarter of the points lie below it, the rest above.
    """
    low = max(omega_min, 0.75 * float(np.min(resonances)))
    high = min(omega_max, 1.25 * float(np.max(resonances)))
    n_band = round(0.6 * n_omega)
    n_low = round(0.25 * n_omega)
    n_high = n_omega - n_band - n_low
    return np.concatenate([np.linspace(omega_min, low, n_low, endpoint=False),
                           np.linspace(low, high, n_band, endpoint=False),
                           np.linspace(high, omega_max, n_high)])


def solve_bem(body: cpt.FloatingBody, solver: cpt.BEMSolver, omegas: np.ndarray, headings: np.ndarray,
              rho: float = SEAWATER_DENSITY_KGPM3, g: float = GRAVITY_MPS2
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Solve the radiation and diffraction problems in infinite depth.

    Parameters
    ----------
    body, solver
        Capytaine body and solver.
    omegas : ndarray, shape (n_omega,)
        Increasing wave frequencies, rad/s.
    headings : ndarray, shape (n_heading,)
        Increasing wave propagation directions relative to the bow (Capytaine
        ``wave_direction``), rad.
    rho, g : float
        Water density (kg/m^3) and gravity (m/s^2).

    Returns
    -------
    added_mass, radiation_damping : ndarray, shape (n_omega, 6, 6)
        Indexed (omega, influenced DoF, radiating DoF); SI units.
    excitation : ndarray, shape (n_omega, n_heading, 6)
        Froude-Krylov plus diffraction force per metre of wave amplitude, in
        Capytaine's ``exp(-i omega t)`` convention (N/m, N m/m).
    """
    problems = [cpt.RadiationProblem(body=body, omega=w, radiating_dof=d, rho=rho, g=g)
                for w in omegas for d in CPT_DOFS]
    problems += [cpt.DiffractionProblem(body=body, omega=w, wave_direction=b, rho=rho, g=g)
                 for w in omegas for b in headings]
    data = cpt.assemble_dataset(solver.solve_all(problems, progress_bar=False), hydrostatics=False)
    data = data.sel(omega=omegas, wave_direction=headings, method="nearest")
    dofs = {"influenced_dof": list(CPT_DOFS), "radiating_dof": list(CPT_DOFS)}

    def matrix(name: str) -> np.ndarray:
        return data[name].sel(dofs).transpose("omega", "influenced_dof", "radiating_dof").values

    excitation = data["excitation_force"].sel(influenced_dof=list(CPT_DOFS))
    return (matrix("added_mass"), matrix("radiation_damping"),
            excitation.transpose("omega", "wave_direction", "influenced_dof").values)


def motion_rao(omegas: np.ndarray, mass: np.ndarray, added_mass: np.ndarray, damping: np.ndarray,
               stiffness: np.ndarray, excitation: np.ndarray) -> np.ndarray:
    """Motion RAOs in the SpecFuse ``exp(+i omega t)`` convention.

    Solves ``(-omega^2 (M + A) - i omega B + C) X = F`` in Capytaine's
    ``exp(-i omega t)`` convention and returns ``conj(X)``.

    Parameters
    ----------
    omegas : ndarray, shape (n_omega,)
        Wave frequencies, rad/s.
    mass, stiffness : ndarray, shape (6, 6)
        Rigid-body inertia and restoring matrices at the CG.
    added_mass, damping : ndarray, shape (n_omega, 6, 6)
        Added mass and total (radiation + viscous) damping.
    excitation : ndarray, shape (n_omega, n_heading, 6)
        Capytaine excitation force per metre of wave amplitude.

    Returns
    -------
    ndarray, complex, shape (6, n_heading, n_omega)
        m/m for translations, rad/m for rotations.
    """
    w = omegas[:, None, None]
    impedance = -w**2 * (mass + added_mass) - 1j * w * damping + stiffness
    motion = np.linalg.solve(impedance[:, None], excitation[..., None])[..., 0]
    return np.conj(motion).transpose(2, 1, 0)


def mirror_headings(headings: np.ndarray, rao: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Extend RAOs computed for headings in [0, pi] to [0, 2 pi) by port/starboard symmetry.

    ``RAO_j(2 pi - beta) = s_j RAO_j(beta)`` with ``s = MIRROR_SIGNS``.
    """
    keep = (headings > 1e-9) & (headings < np.pi - 1e-9)
    mirrored = 2.0 * np.pi - headings[keep][::-1]
    full = np.concatenate([headings, mirrored])
    extra = MIRROR_SIGNS[:, None, None] * rao[:, keep][:, ::-1]
    return full, np.concatenate([rao, extra], axis=1)


def print_checks(omegas: np.ndarray, headings: np.ndarray, rao: np.ndarray, omega_roll: float,
                 g: float = GRAVITY_MPS2) -> None:
    """Print long-wave and roll-resonance sanity checks of the RAO table."""
    head, beam = int(np.argmin(abs(headings - np.pi))), int(np.argmin(abs(headings - np.pi / 2)))
    k0 = omegas[0] ** 2 / g
    heave, pitch = rao[2, head, 0], rao[4, head, 0]
    print(f"long head waves (omega={omegas[0]:.2f} rad/s, k={k0:.5f} rad/m):")
    print(f"  heave RAO = {heave.real:+.4f}{heave.imag:+.4f}j  (expect ~ 1+0j)")
    print(f"  pitch RAO / k = {(pitch / k0).real:+.4f}{(pitch / k0).imag:+.4f}j  "
          "(expect ~ -1j: bow down as the downslope passes, theta = -d(eta)/dx)")
    roll = rao[3, beam, 0] / k0
    print(f"long beam waves: roll RAO / k = {roll.real:+.4f}{roll.imag:+.4f}j  "
          "(expect ~ -1j: theta_x = d(eta)/dy)")
    roll_beam = abs(rao[3, beam])
    i_peak = int(np.argmax(roll_beam))
    print(f"beam seas (beta=90 deg): |roll| peaks at omega={omegas[i_peak]:.3f} rad/s "
          f"({roll_beam[i_peak]:.3f} rad/m = {roll_beam[i_peak] * g / omegas[i_peak] ** 2:.2f} k); "
          f"roll natural frequency {omega_roll:.3f} rad/s")


def main(argv: list[str] | None = None) -> None:
    """Compute the RAO table and write it as a compressed ``.npz``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=DEFAULT_OUTPUT, help="output .npz path")
    parser.add_argument("--n-omega", type=int, default=48, help="number of wave frequencies")
    parser.add_argument("--panel-size", type=float, default=0.1, help="target panel size, m")
    parser.add_argument("--roll-damping-ratio", type=float, default=0.05,
                        help="added linear roll damping as a fraction of critical")
    args = parser.parse_args(argv)

    start = time.perf_counter()
    hull = HullParameters()
    rho, g = SEAWATER_DENSITY_KGPM3, GRAVITY_MPS2
    body, mass = make_body(hull, args.panel_size, rho)
    stiffness = hydrostatic_stiffness(body, rho, g)
    weight = mass[0, 0] * g
    gm_t, gm_l = stiffness[3, 3] / weight, stiffness[4, 4] / weight
    print(f"{hull.name}: {body.mesh.nb_faces} hull + {body.lid_mesh.nb_faces} lid panels, "
          f"mass {mass[0, 0]:.1f} kg, GM_T {gm_t:.3f} m, GM_L {gm_l:.3f} m")
    if gm_t <= 0.0 or gm_l <= 0.0:
        raise RuntimeError("hull is statically unstable")

    solver = cpt.BEMSolver()
    natural = {name: natural_frequency(body, solver, j, mass[j, j], stiffness[j, j])
               for j, name in ((2, "heave"), (3, "roll"), (4, "pitch"))}
    omega_roll, a44 = natural["roll"]
    damping_visc = viscous_roll_damping(stiffness, mass, a44, args.roll_damping_ratio)
    for name, (w_n, _) in natural.items():
        print(f"  {name}: omega_n {w_n:.3f} rad/s, T_n {2 * np.pi / w_n:.3f} s")
    print(f"  added roll damping B44 = {damping_visc[3, 3]:.0f} N m s/rad "
          f"({args.roll_damping_ratio:.0%} of critical)")

    omegas = frequency_grid(args.n_omega, np.array([w for w, _ in natural.values()]))
    half_headings = np.deg2rad(np.arange(0.0, 181.0, 15.0))
    added, radiation, excitation = solve_bem(body, solver, omegas, half_headings, rho, g)
    rao_half = motion_rao(omegas, mass, added, radiation + damping_visc, stiffness, excitation)
    if not np.all(np.isfinite(rao_half)):
        raise RuntimeError("non-finite RAO: a BEM problem failed")
    headings, rao = mirror_headings(half_headings, rao_half)
    print_checks(omegas, headings, rao, omega_roll, g)

    meta = {
        "hull": hull.name, "length_m": hull.length_m, "beam_m": hull.beam_m, "draft_m": hull.draft_m,
        "mass_kg": round(float(mass[0, 0]), 3), "cog_m": hull.cog_m.tolist(),
        "radii_of_gyration_m": hull.radii_of_gyration_m.tolist(),
        "gm_t_m": round(float(gm_t), 4), "gm_l_m": round(float(gm_l), 4),
        "roll_damping_ratio": args.roll_damping_ratio,
        "natural_periods_s": {k: round(2 * np.pi / w, 4) for k, (w, _) in natural.items()},
        "n_panels": int(body.mesh.nb_faces), "capytaine_version": cpt.__version__,
        "generated_by": "scripts/compute_usv_rao.py",
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.output, omega_rad_s=omegas.astype(np.float64),
                        heading_rad=headings.astype(np.float64), rao=rao.astype(np.complex128),
                        meta_json=np.array(json.dumps(meta)))
    print(f"wrote {args.output} ({args.output.stat().st_size / 1024:.1f} KiB, {rao.shape}) "
          f"in {time.perf_counter() - start:.1f} s")


if __name__ == "__main__":
    main()
