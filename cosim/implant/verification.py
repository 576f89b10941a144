"""Geometry verification cases (``cosim verify``)."""

import tempfile
from pathlib import Path

import numpy as np
import trimesh

from cosim.core.frames import Side, inverse_transform, mirror_z, pose_matrix, transform_points
from cosim.core.verification import CaseResult, check
from cosim.implant.design import DEFAULT_DESIGN, DESIGNS
from cosim.implant.export import export_stl
from cosim.implant.fitting import fit_circle
from cosim.implant.landmarks import FemoralOrigin, fit_femoral_frame
from cosim.implant.loading import FrameSource, LengthUnit, load_implant, read_mesh
from cosim.implant.mesh_femur import MeshFemur
from cosim.implant.parametric import build_implant, build_insert, compartment_height, dwell_points
from cosim.implant.slab import flat_slab

__all__ = ["CASES"]


def slab_volume_area_thickness() -> list[CaseResult]:
    """A 40 × 8 × 60 mm slab: enclosed volume, articular area and thickness are exact."""
    slab = flat_slab(0.04, 0.06, 0.008, 0.002)
    return [
        check("slab: enclosed volume", "volume [mm^3]", 40 * 60 * 8,
              slab.enclosed_volume * 1e9, 1e-9),
        check("slab: articular area = sum node areas", "area [mm^2]", 40 * 60,
              slab.node_areas.sum() * 1e6, 1e-9),
        check("slab: thickness by ray cast", "min thickness [mm]", 8.0,
              float(np.min(slab.thickness)) * 1e3, 1e-9),
    ]


def parametric_min_thickness() -> list[CaseResult]:
    """The built insert's minimum local thickness equals ``min_thickness`` (±1 %), 6-14 mm."""
    rows = []
    for t in (0.006, 0.010, 0.014):
        design = DEFAULT_DESIGN.with_(min_thickness=t, posterior_slope=np.radians(5.0))
        insert = build_insert(design, 1e-3)
        rows.append(check(f"parametric insert: min thickness {t * 1e3:.0f} mm (5 deg slope)",
                          "min thickness [mm]", t * 1e3, insert.thickness.min() * 1e3, 0.01))
    return rows


def _section_nodes(design, insert, medial: bool, sagittal: bool):
    """Articular nodes on the compartment's sagittal (z = z_c) or coronal (x = dwell) line that
    lie on its circular part (below the cap, inside the wall-angle limit, not the other dish)."""
    p = insert.node_positions
    half = design.condylar_spacing / 2
    z_c = -half if medial else half
    comp = design.medial if medial else design.lateral
    own = compartment_height(design, comp, z_c, p[:, 0], p[:, 2])
    radius = (design.tibial_sagittal_radius(comp) if sagittal
              else design.tibial_coronal_radius(comp))
    u = p[:, 0] - design.dwell_ap if sagittal else p[:, 2] - z_c
    on_line = np.isclose(p[:, 2], z_c, atol=1e-12) if sagittal else np.isclose(
        p[:, 0], design.dwell_ap, atol=1e-12)
    keep = (on_line & np.isclose(p[:, 1], own, atol=1e-12)
            & (p[:, 1] < design.min_thickness + design.max_rise - 1e-9)
            & (np.abs(u) < 0.95 * np.sin(design.max_wall_angle) * radius))
    return p[keep], radius


def parametric_radii() -> list[CaseResult]:
    """Circle fits to the generated sections recover the tibial radii R_d / c_sag, R_c / c_cor.

    Sagittal sections at z = z_c (with a 5 deg posterior slope, a rotated circle), coronal
    sections at x = dwell_ap (no slope), both compartments of the medial-pivot design."""
    rows = []
    for sloped in (True, False):
        design = DESIGNS["medial_pivot"].with_(posterior_slope=np.radians(5.0) if sloped else 0.0)
        insert = build_insert(design, 1e-3)
        for medial in (True, False):
            label = "medial" if medial else "lateral"
            if sloped:
                pts, radius = _section_nodes(design, insert, medial, sagittal=True)
                fitted = fit_circle(pts[:, 0], pts[:, 1])[2]
                rows.append(check(f"medial pivot {label}: sagittal radius (5 deg slope)",
                                  "radius [mm]", radius * 1e3, fitted * 1e3, 0.01))
            else:
                pts, radius = _section_nodes(design, insert, medial, sagittal=False)
                fitted = fit_circle(pts[:, 2], pts[:, 1])[2]
                rows.append(check(f"medial pivot {label}: coronal radius", "radius [mm]",
                                  radius * 1e3, fitted * 1e3, 0.01))
    return rows


def area_convergence() -> CaseResult:
    """Articular area under halving element size (2, 1, 0.5 mm) converges at the rate of a
    piecewise-linear interpolant of a smooth surface: observed order
    log2(|A_2 - A_1| / |A_1 - A_0.5|) = 2 (±10 %). The conforming CR design without its height
    cap (``max_rise`` = 50 mm), whose only crease (the ridge, z = 0) is a grid line."""
    design = DESIGNS["cr_conforming"].with_(max_rise=0.05)
    areas = [build_insert(design, h).articular_area for h in (2e-3, 1e-3, 5e-4)]
    order = np.log2(abs(areas[0] - areas[1]) / abs(areas[1] - areas[2]))
    return check("cr_conforming: articular area convergence order", "order [-]", 2.0,
                 float(order), 0.1, note=f"areas {np.round(np.array(areas) * 1e6, 3)} mm^2")


def mirror_symmetry() -> list[CaseResult]:
    """Mirroring the right medial-pivot implant gives the left one: insert vertices reflected,
    volume and thickness unchanged, femoral signed distance invariant under the reflection."""
    right = build_implant(DESIGNS["medial_pivot"], 2e-3)
    left_insert = right.insert.mirrored()
    left_femur = right.femoral.mirrored()
    rng = np.random.default_rng(7)
    pts = rng.uniform(right.femoral.bounds[0], right.femoral.bounds[1], (2000, 3))
    d_right, _ = right.femoral.signed_distance(pts)
    d_left, _ = left_femur.signed_distance(mirror_z(pts))
    return [
        check("mirror: insert vertices", "max |v_left - mirror(v_right)| [mm]", 0.0,
              np.abs(left_insert.vertices - mirror_z(right.insert.vertices)).max() * 1e3, 1e-12,
              scale=1.0),
        check("mirror: enclosed volume", "volume [mm^3]", right.insert.enclosed_volume * 1e9,
              left_insert.enclosed_volume * 1e9, 1e-12),
        check("mirror: thickness", "max |dt| [mm]", 0.0,
              np.abs(left_insert.thickness - right.insert.thickness).max() * 1e3, 1e-9,
              scale=1.0),
        check("mirror: femoral signed distance", "max |dd| [mm]", 0.0,
              np.abs(d_left - d_right).max() * 1e3, 1e-12, scale=1.0),
    ]


def femoral_radii() -> list[CaseResult]:
    """Circle fits recover R_d, R_p (crest line z = z_c, each arc) and R_c (coronal section
    through the distal point) of the default design from surface points found by the signed
    distance: query points 5 mm outside are projected with ``p - d n``."""
    design = DEFAULT_DESIGN
    femur = build_implant(design, 2e-3).femoral
    z_c = femur.condyle_z[0]

    def project(points):
        d, n = femur.signed_distance(points)
        return points - d[:, None] * n

    def crest_points(phi, centre, radius):
        r = radius + 0.005
        return project(np.c_[centre[0] - r * np.sin(phi), centre[1] - r * np.cos(phi),
                             np.full_like(phi, z_c)])

    distal = crest_points(np.linspace(-design.anterior_angle, design.transition_angle, 40),
                          femur.arc_centers[0], design.distal_radius)
    posterior = crest_points(np.linspace(design.transition_angle, design.posterior_angle, 40),
                             femur.arc_centers[1], design.posterior_radius)
    psi = np.linspace(-1.0, 0.3, 40)  # the medial condyle's outer side (the lateral one is
    centre_y = -(design.distal_radius - design.coronal_radius)  # nearer on the inner side)
    r = design.coronal_radius + 0.005
    coronal = project(np.c_[np.zeros_like(psi), centre_y - r * np.cos(psi),
                            z_c + r * np.sin(psi)])
    return [
        check("femur: distal sagittal radius", "radius [mm]", design.distal_radius * 1e3,
              fit_circle(distal[:, 0], distal[:, 1])[2] * 1e3, 1e-9),
        check("femur: posterior sagittal radius", "radius [mm]", design.posterior_radius * 1e3,
              fit_circle(posterior[:, 0], posterior[:, 1])[2] * 1e3, 1e-9),
        check("femur: coronal radius", "radius [mm]", design.coronal_radius * 1e3,
              fit_circle(coronal[:, 2], coronal[:, 1])[2] * 1e3, 1e-9),
    ]


def neutral_pose_contact() -> list[CaseResult]:
    """At the neutral pose the femur touches both dwell points and penetrates nowhere, for the
    analytic femur and for its 1 mm triangle mesh (MeshFemur, the AABB tree's signed distance)."""
    rows = []
    for name in ("cr_conforming", "medial_pivot"):
        implant = build_implant(DESIGNS[name], 1e-3)
        femur_M_insert = np.linalg.inv(pose_matrix(implant.neutral_pose))
        dwell = transform_points(femur_M_insert, dwell_points(implant.design))
        nodes = transform_points(femur_M_insert, implant.insert.node_positions)
        mesh = implant.femoral.to_mesh(1e-3)
        for label, femur in (("analytic", implant.femoral),
                             ("mesh", MeshFemur(mesh.vertices, mesh.faces))):
            # the mesh's chords lie inside the curved surface: allow its sagitta (h^2 / 8R)
            allow = 0.0 if label == "analytic" else 1e-3 ** 2 / (8 * 0.02)
            gap = float(np.abs(femur.signed_distance(dwell)[0]).max())
            pen = float(max(0.0, -femur.signed_distance(nodes)[0].min() - allow))
            rows.append(check(f"{name}: {label} femur gap at dwell points", "gap [um]", 0.0,
                              gap * 1e6, 1.0 if label == "analytic" else 10.0, scale=1.0))
            rows.append(check(f"{name}: {label} femur penetration at neutral pose",
                              "penetration [um]", 0.0, pen * 1e6, 1.0, scale=1.0))
    return rows


def _exported_pair(folder: Path, placement: np.ndarray):
    """The cr_conforming pair written to STL (mm) in a common file frame ``placement`` (4 x 4,
    file_M_design), as a CAD user would bring it."""
    implant = build_implant(DESIGNS["cr_conforming"], 1e-3)
    femur = implant.femoral.to_mesh(0.5e-3)
    femur = trimesh.Trimesh(transform_points(placement, femur.vertices), femur.faces,
                            process=False)
    insert = trimesh.Trimesh(transform_points(placement, implant.insert.vertices),
                             implant.insert.faces, process=False)
    paths = (export_stl(femur, folder / "femur.stl", LengthUnit.MM),
             export_stl(insert, folder / "insert.stl", LengthUnit.MM))
    return implant, paths


# a file frame as the Grand Challenge files have it (x posterior, z to the left), shifted
_PLACEMENT = pose_matrix([0.0, 0.0, np.pi, 0.003, -0.012, 0.002])


def fitted_flexion_axis() -> list[CaseResult]:
    """The parametric femur exported to STL in another file frame: the flexion axis fitted to its
    posterior condyles is the analytic one, the line through the posterior arc centres
    ``(R_d - R_p) u(transition)`` of both condyles, within 0.1 mm and 0.1 deg."""
    with tempfile.TemporaryDirectory() as folder:
        implant, (femur_path, _) = _exported_pair(Path(folder), _PLACEMENT)
        marks = fit_femoral_frame(*read_mesh(femur_path, LengthUnit.MM), str(femur_path))
    centres = transform_points(inverse_transform(_PLACEMENT), marks.condyle_centres)
    expected = implant.femoral.arc_centers[1]
    axis = centres[1] - centres[0]
    angle = float(np.degrees(np.arccos(abs(axis[2]) / np.linalg.norm(axis))))
    offset = float(np.linalg.norm(centres[:, :2] - expected, axis=1).max())
    return [check("fitted flexion axis of the exported parametric femur: position",
                  "largest centre offset [mm]", 0.0, offset * 1e3, 0.1, scale=1.0),
            check("fitted flexion axis of the exported parametric femur: direction",
                  "angle to the analytic axis [deg]", 0.0, angle, 0.1, scale=1.0)]


def fitted_distal_arc_origin() -> list[CaseResult]:
    """The exported parametric femur fitted with ``FemoralOrigin.DISTAL_ARC``: the frame's origin
    is the analytic femur's, the distal arc centres (0, 0) (within 0.1 mm; the posterior-condyle
    origin lies |R_d - R_p| = 22 mm away), and the distal radius R_d = 42 mm (0.1 %)."""
    with tempfile.TemporaryDirectory() as folder:
        implant, (femur_path, _) = _exported_pair(Path(folder), _PLACEMENT)
        marks = fit_femoral_frame(*read_mesh(femur_path, LengthUnit.MM), str(femur_path),
                                  FemoralOrigin.DISTAL_ARC)
    origin = transform_points(marks.femoral_M_file @ _PLACEMENT, np.zeros((1, 3)))[0]
    radius = implant.femoral.arc_radii[0]
    return [check("fitted distal-arc origin of the exported parametric femur",
                  "offset from the analytic origin [mm]", 0.0,
                  float(np.linalg.norm(origin)) * 1e3, 0.1, scale=1.0),
            check("fitted distal radius of the exported parametric femur", "radius [mm]",
                  radius * 1e3, float(marks.distal_radii.mean()) * 1e3, 1e-3)]


def exported_pair_contact() -> list[CaseResult]:
    """Contact of the exported parametric pair (STL, fitted frames, grid distance) equals the
    analytic pair's within 1 % in force and contact area, 0.15 mm below the neutral pose."""
    with tempfile.TemporaryDirectory() as folder:
        implant, (femur_path, insert_path) = _exported_pair(Path(folder), _PLACEMENT)
        loaded = load_implant(femur_path, insert_path, units=LengthUnit.MM, side=Side.RIGHT,
                              frames=FrameSource.FITTED)
    rows = []
    from cosim.contact.evaluate import evaluate_contact  # the contact stage checks this pair

    results = []
    for imp in (implant, loaded):
        pose = np.array(imp.neutral_pose)
        pose[4] -= 1.5e-4
        results.append(evaluate_contact(imp, pose))
    analytic, cad = results
    rows.append(check("exported parametric pair: contact force", "force [N]",
                      analytic.force_total_N, cad.force_total_N, 0.01))
    rows.append(check("exported parametric pair: contact area", "area [mm^2]",
                      analytic.contact_area_m2 * 1e6, cad.contact_area_m2 * 1e6, 0.01))
    return rows


def exported_femur_grid_distance() -> CaseResult:
    """The parametric femur's 0.5 mm triangle mesh as a mesh femur with the distance grid
    (h = 0.4 mm, the default tolerance): at 3000 points in the band (half within 0.1 mm of
    the surface, half within 2 mm, on random faces) the grid is within 5 µm of the exact
    point-triangle distance (issue #16's accuracy)."""
    mesh = build_implant(DESIGNS["cr_conforming"], 1e-3).femoral.to_mesh(0.5e-3)
    femur = MeshFemur(np.asarray(mesh.vertices), np.asarray(mesh.faces), grid_spacing=0.4e-3)
    exact = femur.proximity
    rng = np.random.default_rng(0)
    n = 3000
    weights = rng.dirichlet([1.0, 1.0, 1.0], n)
    base = np.einsum("ij,ijk->ik", weights,
                     exact.vertices[exact.faces[rng.integers(0, len(exact.faces), n)]])
    _, normal = exact.signed_distance(base)
    offset = np.concatenate([rng.uniform(-1e-4, 1e-4, n // 2), rng.uniform(-2e-3, 2e-3, n // 2)])
    p = base + offset[:, None] * normal
    d, _ = femur.signed_distance(p)
    truth, _ = exact.signed_distance(p)
    band = np.abs(truth) <= femur.grid.band
    return check("mesh femur: grid distance in the band", "largest error [um]", 0.0,
                 float(np.abs(d - truth)[band].max()) * 1e6, 5.0, scale=1.0)


CASES = [slab_volume_area_thickness, parametric_min_thickness, parametric_radii,
         femoral_radii, area_convergence, mirror_symmetry, neutral_pose_contact,
         fitted_flexion_axis, fitted_distal_arc_origin, exported_pair_contact,
         exported_femur_grid_distance]
