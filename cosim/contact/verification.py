"""Contact verification cases (``cosim verify``).

* Rigid sphere (radius R) pressed by δ into a flat layer of thickness h, linear law: with the
  paraboloid gap δ(r) = δ - r²/2R, ``F = π K R δ² / h`` and contact radius ``a = √(2Rδ)``; the
  second pressure moment ``Σ p A r² / Σ p A = a²/3`` gives the contact radius without counting
  nodes.
* Same, log law: ``F = 2π R K h [δ/h + (1 - δ/h) ln(1 - δ/h)]`` (integrate -K ln(1 - u/h) over
  the gap u with r dr = -R du), on a thin layer so that δ/h = 0.3 is far from linear.
* Pose solver on two equal spheres (condyles at z = ±d) resting on a flat layer, adduction and
  superior free: force balance within tolerance, a centred load splits 50:50 and a load offset
  medially by e gives the lever-rule share ``F_m / F = 1/2 + e / (2d)``.
* The same on the symmetric parametric ``cr_conforming`` design: 50:50 under a centred load, and
  the 7 % medial offset shifts load medially.
* Patellar button (:mod:`cosim.contact.patellofemoral`), dome radius R, centre thickness t,
  layer thickness ``h(phi) = R - b / cos(phi)``, ``b = R - t``, linear law:
  - in a concentric rigid spherical cup of radius ``R - delta`` every node is squeezed by
    ``delta``; with ``u = cos(phi)`` the axial force is
    ``F = 2 pi R^2 K delta int_{u_m}^1 u^2 / (R u - b) du
        = 2 pi R^2 K delta [(1 - u_m^2) / 2R + b (1 - u_m) / R^2 + b^2 / R^3 ln(t / (R u_m - b))]``
    (``u_m = cos(phi_max)``), with an observed order of convergence of about 2 (checked >= 1.5)
    from 2 to 0.5 mm nodes (the chordal node areas), and the
    contact force passes through the sphere centre (all normals radial);
  - against a rigid plane moved ``delta`` past the apex the penetration along the normal is
    exactly ``R - (R - delta) / cos(phi)``; the force is the quadrature of
    ``2 pi R^2 K delta(phi) cos(phi) sin(phi) / h(phi)`` over the contact cap, and tends to
    ``pi K R delta^2 / t`` for ``delta << t``;
  - on the groove fitted to the model's held track, the symmetric button in the symmetric
    groove gets no lateral force and the force passes through the dome centre.
* The rigid knee's hand-off (:func:`~cosim.contact.drivers.loading_from_knee_cycle` of a
  ``KneeCycle`` with its load line ``z_F``): two spheres (R = 30 mm, z = ±20 mm) seated in two
  spherical cups (R = 60 mm) of an unworn insert, medial shares 0.6 / 0.7 / 0.8 of 800–2400 N
  about the shared compartment contact centres (:mod:`cosim.implant.contact_centres`: the cups'
  lowest points), ``z_F = s z_m + (1 - s) z_l``; superior and adduction solved:
  - the contact's resultant acts on the line: its moment about the femoral origin's x axis is
    that of the axial force at ``z_F``, ``z_O - M_x / F_y = z_F`` (to the pose solver's
    tolerance, 5e-3 N m / 800 N = 6 µm at worst);
  - the knee mirrored in z (insert reflected, line negated) puts the resultant on the mirrored
    line and keeps the shares;
  - the contact carries the split's medial share (the split centres are where each
    compartment's resultant acts), up to the tilt of the conforming cups' forces under the
    solved adduction (a physical deviation, not a convergence one).
"""

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cosim.contact.drivers import (
    four_spring_wrench,
    loading_from_knee_cycle,
    stanmore_soft_tissue,
)
from cosim.contact.evaluate import evaluate_contact
from cosim.contact.fe.verification import FE_CASES
from cosim.contact.patellofemoral import evaluate_patellofemoral
from cosim.contact.settings import ContactLaw, ContactSettings
from cosim.contact.solver import FrameStatus, solve_cycle, solve_pose
from cosim.core.frames import pose_from_matrix, pose_matrix
from cosim.core.stage_data import KneeCycle
from cosim.core.verification import CaseResult, check
from cosim.implant.alignment import placed_implant
from cosim.implant.contact_centres import compartment_contact_centres
from cosim.implant.femoral import Sphere
from cosim.implant.implant import Implant
from cosim.implant.patella import PatellarButton, fit_trochlea, held_track_centres
from cosim.implant.slab import flat_slab, spherical_cups

__all__ = ["CASES", "TwoSpheres", "button_cup_force", "contact_radius", "sphere_force_linear",
           "sphere_force_log", "sphere_on_slab"]


@dataclass(frozen=True)
class TwoSpheres:
    """Two equal spheres centred at (0, R, ±d) of the femoral frame: an analytic two-condyle
    femur (the union of the two solids; signed distance = the smaller of the two)."""

    radius: float
    half_spacing: float

    @property
    def _spheres(self) -> tuple[Sphere, Sphere]:
        r, d = self.radius, self.half_spacing
        return Sphere((0.0, r, -d), r), Sphere((0.0, r, d), r)

    @property
    def bounds(self) -> NDArray[np.float64]:
        a, b = self._spheres
        return np.stack([np.minimum(a.bounds[0], b.bounds[0]), np.maximum(a.bounds[1],
                                                                           b.bounds[1])])

    def signed_distance(self, points: ArrayLike) -> tuple[NDArray, NDArray]:
        (da, na), (db, nb) = (s.signed_distance(points) for s in self._spheres)
        first = da <= db
        return np.where(first, da, db), np.where(first[:, None], na, nb)

    def to_mesh(self, element_size: float):
        import trimesh

        return trimesh.util.concatenate([s.to_mesh(element_size) for s in self._spheres])


def sphere_force_linear(radius: float, depth: float, thickness: float, modulus: float) -> float:
    """F = π K R δ² / h [N]."""
    return np.pi * modulus * radius * depth**2 / thickness


def sphere_force_log(radius: float, depth: float, thickness: float, modulus: float) -> float:
    """F = 2π R K h [δ/h + (1 - δ/h) ln(1 - δ/h)] [N]."""
    e = depth / thickness
    return 2 * np.pi * radius * modulus * thickness * (e + (1 - e) * np.log1p(-e))


def sphere_on_slab(radius: float, depth: float, thickness: float, element_size: float,
                   settings: ContactSettings, half_size: float | None = None):
    """Contact of a sphere pressed ``depth`` into a flat slab centred under it."""
    half = half_size or 2.0 * np.sqrt(2 * radius * depth)
    slab = flat_slab(2 * half, 2 * half, thickness, element_size)
    implant = Implant(Sphere((0.0, radius, 0.0), radius), slab, name="sphere-on-slab")
    pose = np.array([0, 0, 0, 0, thickness - depth, 0.0])
    return implant, evaluate_contact(implant, pose, settings)


def contact_radius(implant: Implant, pressure: NDArray[np.float64]) -> float:
    """Contact radius from the second pressure moment, a = √(3 Σ p A r² / Σ p A) [m] (linear law
    on a paraboloid gap: p ∝ a² - r²)."""
    x, area = implant.insert.node_positions, implant.insert.node_areas
    r2 = x[:, 0] ** 2 + x[:, 2] ** 2
    w = pressure * area
    return float(np.sqrt(3 * (w @ r2) / w.sum()))


R, DEPTH, H = 0.04, 1e-4, 0.008


def sphere_linear_convergence() -> list[CaseResult]:
    """Sphere R = 40 mm, δ = 0.1 mm, h = 8 mm, linear law at 1, 0.5 and 0.25 mm elements."""
    s = ContactSettings()
    expected = sphere_force_linear(R, DEPTH, H, s.aggregate_modulus_Pa)
    rows, errors = [], []
    for size, tol_ in ((1e-3, 0.05), (5e-4, 0.02), (2.5e-4, 0.02)):
        implant, res = sphere_on_slab(R, DEPTH, H, size, s)
        rows.append(check(f"sphere/linear layer, {size * 1e3:g} mm", "force [N]", expected,
                          res.force_total_N, tol_))
        errors.append(rows[-1].rel_error)
        if size == 5e-4:
            rows.append(check("sphere/linear layer, 0.5 mm", "contact radius [mm]",
                              np.sqrt(2 * R * DEPTH) * 1e3,
                              contact_radius(implant, res.pressure_Pa) * 1e3, 0.02))
    rows.append(check("sphere/linear layer, refinement", "error(0.25 mm)/error(1 mm)", 0.0,
                      errors[-1] / errors[0], 1.0, scale=1.0,
                      note="passes when the finest error is below the coarsest"))
    return rows


def sphere_log_law() -> list[CaseResult]:
    """Sphere R = 40 mm pressed 0.3 mm into a 1 mm layer (δ/h = 0.3), log law, 0.5 mm and
    0.25 mm elements, against the closed form."""
    s = ContactSettings(law=ContactLaw.LOG)
    depth, h = 3e-4, 1e-3
    expected = sphere_force_log(R, depth, h, s.aggregate_modulus_Pa)
    rows = []
    for size in (5e-4, 2.5e-4):
        _, res = sphere_on_slab(R, depth, h, size, s)
        rows.append(check(f"sphere/log layer, {size * 1e3:g} mm", "force [N]", expected,
                          res.force_total_N, 0.02))
    linear = sphere_force_linear(R, depth, h, s.aggregate_modulus_Pa)
    rows.append(check("sphere/log layer is stiffer", "F_log / F_linear - 1 > 0", 0.0,
                      float(expected / linear - 1 < 0), 0.0, scale=1.0))
    return rows


def _two_spheres(offset: float, settings: ContactSettings):
    d, h = 0.02, 0.008
    implant = Implant(TwoSpheres(0.04, d), flat_slab(0.03, 0.07, h, 1e-3), name="two-spheres")
    force = 2600.0
    applied = np.array([0.0, offset * force, 0.0, 0.0, -force, 0.0])
    prescribed = np.array([True, False, True, True, False, True])
    sol = solve_pose(implant, np.array([0, 0, 0, 0, h, 0.0]), prescribed, applied, settings)
    return sol, force, d


def pose_solver_balance() -> list[CaseResult]:
    """Two spheres on a flat layer: residual below tolerance, 50:50 split under a centred load,
    lever-rule split under a 5 mm medial offset."""
    s = ContactSettings()
    sol, force, d = _two_spheres(0.0, s)
    rows = [
        check("pose solver: force balance", "max |residual| / tol", 0.0,
              float(np.max(np.abs(sol.residual[[1, 4]]) /
                           [s.moment_tolerance_Nm, s.force_tolerance_N])), 1.0, scale=1.0),
        check("pose solver: converged", "status", 1.0,
              float(sol.status is FrameStatus.CONVERGED), 0.0),
        check("symmetric design, centred load", "medial share", 0.5,
              sol.contact.force_medial_N / sol.contact.force_total_N, 0.01),
    ]
    offset = 0.005
    sol, force, d = _two_spheres(offset, s)
    rows.append(check("medial offset 5 mm (lever rule)", "medial share", 0.5 + offset / (2 * d),
                      sol.contact.force_medial_N / sol.contact.force_total_N, 0.01))
    return rows


def parametric_design_split() -> list[CaseResult]:
    """Parametric ``cr_conforming`` (symmetric in z) at extension, 2000 N axial, adduction,
    superior and ML free: a load through the femoral origin splits 50:50; 7 % of the insert
    width medially loads the medial side more."""
    from cosim.contact.drivers import axial_load_line
    from cosim.implant import DESIGNS, build_implant

    implant = build_implant(DESIGNS["cr_conforming"])
    s = ContactSettings()
    tols = [s.moment_tolerance_Nm, s.force_tolerance_N, s.force_tolerance_N]
    prescribed = np.array([True, False, True, True, False, False])
    rows = []
    for label, z_line in (("centred", implant.neutral_pose[5]),
                          ("7 % medial offset", axial_load_line(implant))):
        r_z = z_line - implant.neutral_pose[5]
        applied = np.array([0.0, -r_z * 2000.0, 0.0, 0.0, -2000.0, 0.0])  # ω_add·(r × f)
        sol = solve_pose(implant, np.array(implant.neutral_pose), prescribed, applied, s)
        share = sol.contact.force_medial_N / sol.contact.force_total_N
        if label == "centred":
            rows.append(check("cr_conforming, centred load", "medial share", 0.5, share, 0.01))
        else:
            rows.append(check("cr_conforming, 7 % medial offset", "medial share > 0.5", 1.0,
                              float(share > 0.5), 0.0, note=f"share {share:.3f}"))
        rows.append(check(f"cr_conforming, {label}: balance", "max |residual| / tol", 0.0,
                          float(np.max(np.abs(sol.residual[[1, 4, 5]]) / tols)), 1.0,
                          scale=1.0))
    return rows


@dataclass(frozen=True)
class _Cup:
    """Rigid concave sphere (the femoral solid outside a ball of ``radius`` about ``centre``):
    d = radius - |p - c| (> 0 inside the ball), outward normal -(p - c)/|p - c|."""

    centre: tuple[float, float, float]
    radius: float

    @property
    def bounds(self) -> NDArray[np.float64]:
        c = np.asarray(self.centre, dtype=float)
        return np.stack([c - self.radius, c + self.radius])

    def signed_distance(self, points):
        r = np.asarray(points, dtype=float) - np.asarray(self.centre, dtype=float)
        length = np.linalg.norm(r, axis=1)
        return self.radius - length, -r / length[:, None]


@dataclass(frozen=True)
class _Plane:
    """Rigid half-space x < ``x0`` (femoral solid); d = x - x0, outward normal +x."""

    x0: float
    half_size: float = 0.1

    @property
    def bounds(self) -> NDArray[np.float64]:
        h = self.half_size
        return np.array([[self.x0 - h, -h, -h], [self.x0 + h, h, h]])

    def signed_distance(self, points):
        p = np.asarray(points, dtype=float)
        return p[:, 0] - self.x0, np.tile([1.0, 0.0, 0.0], (len(p), 1))


def button_cup_force(button: PatellarButton, depth: float, modulus: float) -> float:
    """Closed-form axial force of the dome uniformly squeezed by ``depth`` (module docstring)."""
    r, t = button.dome_radius_m, button.thickness_m
    b, um = r - t, np.cos(button.max_polar_angle)
    return float(2 * np.pi * r * r * modulus * depth * (
        (1 - um * um) / (2 * r) + b * (1 - um) / r**2 + b * b / r**3 * np.log(t / (r * um - b))))


def _button_frame(button: PatellarButton) -> NDArray[np.float64]:
    """femur_M_patella placing the dome's sphere centre at the femoral origin, axes aligned."""
    m = np.eye(4)
    m[:3, 3] = -button.sphere_centre_m
    return m


def button_in_cup() -> list[CaseResult]:
    """Dome (R 25 mm, t 9 mm, D 35 mm) in a concentric cup, delta = 0.05 mm, linear law, at
    2, 1 and 0.5 mm node spacing, against the closed form; moment about the sphere centre."""
    s = ContactSettings()
    depth = 5e-5
    rows, errors = [], []
    for size, tol_ in ((2e-3, 0.02), (1e-3, 0.01), (5e-4, 0.005)):
        b = PatellarButton(element_size_m=size)
        expected = button_cup_force(b, depth, s.aggregate_modulus_Pa)
        res = evaluate_patellofemoral(b, _Cup((0.0, 0.0, 0.0), b.dome_radius_m - depth),
                                      _button_frame(b), s)
        rows.append(check(f"button/cup, {size * 1e3:g} mm", "axial force [N]", expected,
                          float(res.force_N[0]), tol_))
        errors.append(rows[-1].rel_error)
        if size == 1e-3:
            # moment about the sphere centre (the femoral origin here) must vanish
            m_c = res.moment_Nm + np.cross(_button_frame(b)[:3, 3], res.force_N)
            rows.append(check("button/cup: force through the dome centre", "|M_c| / (|F| R)",
                              0.0, float(np.linalg.norm(m_c) / (res.force_total_N
                                                                 * b.dome_radius_m)),
                              1e-10, scale=1.0))
    order = np.log2(errors[0] / max(errors[-1], 1e-300)) / 2.0
    rows.append(check("button/cup, observed order of convergence", "order >= 1.5", 1.0,
                      float(order >= 1.5), 0.0, note=f"order {order:.2f}"))
    return rows


def button_on_plane() -> list[CaseResult]:
    """Dome pressed 0.1 mm into a rigid plane, linear law, 0.5 mm nodes: force vs the
    quadrature of the exact penetration, and the small-depth limit pi K R delta^2 / t."""
    from scipy.integrate import quad

    s = ContactSettings()
    b = PatellarButton(element_size_m=5e-4)
    r, depth, k = b.dome_radius_m, 1e-4, s.aggregate_modulus_Pa
    phi_c = np.arccos((r - depth) / r)

    def integrand(phi):
        delta = r - (r - depth) / np.cos(phi)
        return 2 * np.pi * r * r * k * delta / b.layer_thickness(phi) * np.cos(phi) * np.sin(phi)

    expected = quad(integrand, 0.0, phi_c, epsabs=0.0, epsrel=1e-12)[0]
    res = evaluate_patellofemoral(b, _Plane(-(r - depth)), _button_frame(b), s)
    return [
        check("button/plane, 0.5 mm", "axial force [N]", expected, float(res.force_N[0]), 0.03),
        check("button/plane: small-depth limit", "force [N]", np.pi * k * r * depth**2
              / b.thickness_m, expected, 0.02),
    ]


def button_in_fitted_groove() -> list[CaseResult]:
    """Button on the groove fitted to the generic model's held track, 0.2 mm interference, at
    30 deg of knee flexion: no lateral force, force through the dome centre."""
    b = PatellarButton()
    pole, ratio = np.array([0.04, 0.0, 0.0]), 0.7
    groove = fit_trochlea(b, pole, ratio, interference_m=2e-4)
    th = np.radians(30.0)
    m = np.eye(4)
    c, s_ = np.cos(-ratio * th), np.sin(-ratio * th)
    m[:3, :3] = [[c, -s_, 0], [s_, c, 0], [0, 0, 1]]
    m[:3, 3] = held_track_centres(b, pole, ratio, [th])[0] - m[:3, :3] @ b.sphere_centre_m
    res = evaluate_patellofemoral(b, groove, m, ContactSettings())
    centre = m[:3, :3] @ b.sphere_centre_m + m[:3, 3]
    m_c = res.moment_Nm + np.cross(m[:3, 3] - centre, res.force_N)
    return [
        check("button/groove: in contact", "contact force > 0", 1.0,
              float(res.force_total_N > 0), 0.0, note=f"{res.force_total_N:.0f} N"),
        check("button/groove: symmetric", "|F_z| / |F|", 0.0,
              abs(res.force_N[2]) / max(res.force_total_N, 1e-300), 1e-9, scale=1.0),
        check("button/groove: force through the dome centre", "|M_c| / (|F| R)", 0.0,
              float(np.linalg.norm(m_c) / (max(res.force_total_N, 1e-300) * b.dome_radius_m)),
              1e-10, scale=1.0),
    ]


def stanmore_spring_stiffness() -> list[CaseResult]:
    """Seed-004 four-spring rig: central differences of the exact spring wrench (fixation
    points moving by ``u + z sin θ``) at the neutral equal the diagonal restraint of the
    drivers, k_AP = 4 K and k_IE = 4 K ΔML² (K = 5.21 N/mm, ΔML = 28.7 mm)."""
    k, d, h = 5.21e3, 28.7e-3, 1e-6
    soft = stanmore_soft_tissue(k, d)
    k_ap = -(four_spring_wrench(h, 0.0, k, d)[0] - four_spring_wrench(-h, 0.0, k, d)[0]) / (2 * h)
    k_ie = -(four_spring_wrench(0.0, h, k, d)[1] - four_spring_wrench(0.0, -h, k, d)[1]) / (2 * h)
    return [
        check("four-spring AP stiffness", "k_AP [N/m] = 4 K", soft.ap_stiffness_N_per_m,
              float(k_ap), 1e-8),
        check("four-spring IE stiffness", "k_IE [N m/rad] = 4 K dML^2",
              soft.ie_stiffness_Nm_per_rad, float(k_ie), 1e-8),
    ]


def femoral_axis_offset() -> list[CaseResult]:
    """A femoral component placed off the simulator's FE axis (0.5 mm AP and IS) and flexed
    about that axis is the component at ``pose_matrix(q) · carriage_M_femoral``: the same
    pressures and the same contact force (a rigid-motion invariance of the placement)."""
    from cosim.implant import DESIGNS, build_implant

    implant = build_implant(DESIGNS["cr_conforming"], element_size=3e-3)
    f_m_c = pose_matrix([0.0, 0.0, 0.0, 5e-4, -5e-4, 0.0])
    placed = placed_implant(implant, np.eye(4), f_m_c)
    q = np.array(placed.neutral_pose)
    q[0], q[4] = 0.2, q[4] - 3e-4  # flexed about the FE axis, pressed in
    settings = ContactSettings()
    on_axis = evaluate_contact(placed, q, settings)
    moved = evaluate_contact(implant, pose_from_matrix(pose_matrix(q) @ f_m_c), settings)
    scale = float(moved.pressure_Pa.max())
    return [
        check("FE-axis offset: pressures", "max |p_axis - p_component| / max p", 0.0,
              float(np.abs(on_axis.pressure_Pa - moved.pressure_Pa).max()), 1e-9, scale=scale,
              note=f"{moved.n_active} nodes in contact"),
        check("FE-axis offset: contact force", "|F| [N]", float(np.linalg.norm(moved.force_N)),
              float(np.linalg.norm(on_axis.force_N)), 1e-9),
    ]


_SPLIT_SHARES = (0.6, 0.7, 0.8)  # the msk split's medial shares of the hand-off's frames


def _carried_load_line(mirrored: bool):
    """The hand-off of a three-frame cycle with its load line on the two-cup insert (module
    docstring): (line z_F (3,), resultant z (3,), contact medial share (3,), converged)."""
    d = 0.02
    insert = spherical_cups(0.06, d, 0.0, H, 1e-3)
    implant = Implant(TwoSpheres(0.03, d), insert.mirrored() if mirrored else insert,
                      neutral_pose=(0.0, 0.0, 0.0, 0.0, H, 0.0), name="two-cups")
    z_m, z_l = compartment_contact_centres(implant)[:, 2]
    share = np.array(_SPLIT_SHARES)
    total = np.array([800.0, 2000.0, 2400.0])
    line = share * z_m + (1.0 - share) * z_l
    n = len(total)
    cycle = KneeCycle(np.linspace(0.0, 1.0, n), np.tile(implant.neutral_pose, (n, 1)),
                      share * total, (1.0 - share) * total, total, np.zeros(n),
                      source="verification", load_line_z_m=line)
    out, _ = solve_cycle(implant, loading_from_knee_cycle(cycle, implant))
    resultant = []
    for q in out.pose:
        c = evaluate_contact(implant, q, ContactSettings())  # moment about the origin q[3:]
        resultant.append(q[5] - c.moment_Nm[0] / c.force_N[1])
    return line, np.array(resultant), out.force_medial_N / out.force_total_N, \
        bool(out.converged.all())


def load_line_hand_off() -> list[CaseResult]:
    """The rigid knee's load line carried by the contact stage on two cups (module docstring)."""
    s = ContactSettings()
    line, z, share, converged = _carried_load_line(False)
    _, z_l, share_l, converged_l = _carried_load_line(True)
    bound = s.moment_tolerance_Nm / 800.0  # the solve's stopping bound on the line [m]
    on_line = check("load line: contact resultant on it (two cups)", "max |z_res - z_F| [m]",
                    0.0, float(np.abs(z - line).max()), 10 * bound, scale=1.0)
    return [
        check("load line: frames converged", "all converged (right, left)", 1.0,
              float(converged and converged_l), 0.0),
        replace(on_line, note=f"margin {on_line.margin:.3f}: tolerance 10x the pose solve's "
                              f"stopping bound {bound:.2e} m"),
        check("load line: mirrored knee", "max |z_res(L) + z_res(R)| [m]", 0.0,
              float(np.abs(z_l + z).max()), 1e-9, scale=1.0),
        check("load line: mirrored knee keeps the shares", "max |share_L - share_R|", 0.0,
              float(np.abs(share_l - share).max()), 1e-9, scale=1.0),
        check("split centres: contact share = split share (two cups)",
              "max |share_contact - share_split|", 0.0,
              float(np.abs(share - _SPLIT_SHARES).max()), 0.01, scale=1.0,
              note="physical, not convergence: the cups' forces tilt with the solved "
                   "adduction (0.4-2.4 mrad)"),
    ]


CASES = [sphere_linear_convergence, sphere_log_law, pose_solver_balance, parametric_design_split,
         button_in_cup, button_on_plane, button_in_fitted_groove, stanmore_spring_stiffness,
         femoral_axis_offset, load_line_hand_off, *FE_CASES]
