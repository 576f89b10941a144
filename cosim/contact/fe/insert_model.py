"""The finite-element contact model of an insert under the rigid femur, frame by frame.

Model (Zhang et al., seed 000, contact boundary conditions):

* **insert**: the current (possibly worn) articular surface is sampled as a height field over a
  regular x-z grid of ``element_size_m`` and extruded to the backside plane (the insert's lowest
  vertex), in C3D8I hexahedra graded towards the surface; UHMWPE linear elastic
  (E = 463 MPa, ν = 0.46), optionally elastic-plastic; the backside is fixed;
* **femur**: rigid; its lower surface is found over the same grid by sphere tracing the
  femoral signed distance and meshed as a rigid shell tied to a reference node on the femoral
  origin (the flexion axis);
* **contact**: penalty surface-to-surface, friction μ = 0.04;
* **boundary conditions**: flexion, internal-external rotation, anterior-posterior and
  medial-lateral translation are held at the frame's pose (prescribed from the ``KneeCycle``);
  the superior translation and the adduction rotation are free; the total compressive force
  acts on the reference node and the moment of the medial / lateral split about it,
  ``M_x = Σ_c (z_c - z_ref) F_c``, with ``z_c`` the compartment contact centres
  (``cosim.contact.contact_centres_z``), on the rotation node.

The FE nodal pressure (``FeSettings.pressure_source``: by default the penalty law at the
deformed surface nodes, or CalculiX's ``CPRESS``) is interpolated linearly onto the insert's
articular nodes. The slip handed to the wear stage is the rigid-body slip between
frames at the solved poses (``cosim.core.kinematics.slip_vectors``), the same definition as the
elastic-foundation backend; ``CSLIP`` of a static frame is the slip during the load step, kept
as a diagnostic (``FeFrame.fe_slip_m``).
"""

import logging
import shutil
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.ndimage import binary_dilation
from scipy.spatial.transform import Rotation

from cosim.contact.fe.calculix import run_ccx
from cosim.contact.fe.deck import RigidLoad, contact_deck
from cosim.contact.fe.femur_mesh import (
    faceted_gap,
    lower_surface_heights,
    lumped_penalty_pressure,
    penalty_pressure,
)
from cosim.contact.fe.mesh import HexMesh, hex_layer, refined_axis, rigid_shell
from cosim.contact.fe.results import read_dat, read_frd
from cosim.contact.fe.settings import FeSettings, PressureSource
from cosim.core.errors import InputError, MeshError
from cosim.core.frames import pose_matrix, transform_points
from cosim.core.kinematics import slip_vectors
from cosim.core.stage_data import ContactHistory, KneeCycle
from cosim.implant.implant import Implant
from cosim.implant.insert import LATERAL, MEDIAL

__all__ = ["FeFrame", "InsertGrid", "fe_contact_history", "insert_grid", "solve_fe_frame"]

log = logging.getLogger(__name__)

Array = NDArray[np.float64]
APPROACH_M = 2e-5  # overclosure of the approach step beyond first contact [m]


@dataclass(frozen=True, eq=False)
class InsertGrid:
    """The insert's articular height field on the FE grid and its hexahedral mesh.

    Attributes
    ----------
    x, z : (nx,), (nz,) grid coordinates [m]; top : (nx, nz) articular height, NaN outside.
    backside_y : y of the backside plane [m].
    layer : the hexahedral mesh (insert frame).
    top_triangles : (t, 3) triangles over ``layer.top_nodes`` (indices into that list).
    top_quads : (t/2, 4) the surface quadrilaterals over ``layer.top_nodes``.
    """

    x: Array
    z: Array
    top: Array
    backside_y: float
    layer: HexMesh
    top_triangles: NDArray[np.int64]
    top_quads: NDArray[np.int64]


def _surface_interpolator(points_xz: Array, triangles: NDArray, values: Array):
    # matplotlib's triangle interpolation (no plotting): imported here so that importing the
    # contact stage does not import matplotlib
    from matplotlib.tri import LinearTriInterpolator, Triangulation

    tri = Triangulation(points_xz[:, 0], points_xz[:, 1], triangles)
    return LinearTriInterpolator(tri, values)


def insert_grid(implant: Implant, settings: FeSettings) -> InsertGrid:
    """Sample the (current) articular surface on the FE grid and mesh it (module docstring)."""
    ins = implant.insert
    pos = ins.node_positions
    h = settings.element_size_m
    lo, hi = pos[:, [0, 2]].min(axis=0), pos[:, [0, 2]].max(axis=0)
    x = np.linspace(lo[0], hi[0], max(int(np.ceil((hi[0] - lo[0]) / h)), 1) + 1)
    z = np.linspace(lo[1], hi[1], max(int(np.ceil((hi[1] - lo[1]) / h)), 1) + 1)
    try:
        interp = _surface_interpolator(pos[:, [0, 2]], ins.topology.articular_triangles,
                                       pos[:, 1])
    except (ValueError, RuntimeError) as exc:
        raise MeshError(f"the articular surface is not a height field over x-z: {exc}",
                        ins.name) from exc
    gx, gz = np.meshgrid(x, z, indexing="ij")
    # sample a hair inside the outline so that the rim columns are not lost to round-off
    eps = 1e-9
    gx_in = np.clip(gx, lo[0] + eps, hi[0] - eps)
    gz_in = np.clip(gz, lo[1] + eps, hi[1] - eps)
    top = np.ma.filled(interp(gx_in, gz_in).astype(float), np.nan)
    backside = float(ins.vertices[:, 1].min())
    thickness = top - backside
    if np.nanmin(thickness) <= 0:
        raise MeshError("the articular surface reaches the backside", ins.name)
    n_layers = settings.n_layers or max(4, int(np.ceil(np.nanmedian(thickness) / h)))
    layer = hex_layer(x, z, thickness, n_layers, settings.top_bias)
    layer = replace(layer, nodes=layer.nodes + [0.0, backside, 0.0])
    top_upper = layer.elements[layer.top_elements][:, 4:8]
    local = np.searchsorted(layer.top_nodes, top_upper)
    tris = np.r_[local[:, [0, 1, 2]], local[:, [0, 2, 3]]]
    return InsertGrid(x, z, top, backside, layer, tris, local)


@dataclass(frozen=True)
class FeFrame:
    """One FE contact frame, mapped onto the insert's articular nodes.

    Attributes
    ----------
    pose : (6,) the input pose with the solved superior translation and adduction [rad, m]
        (adduction to first order in the solved rotation).
    femur_pose : (4, 4) exact solved ``insert_M_femur``.
    pressure_Pa : (k,) contact pressure at the articular nodes [Pa].
    fe_slip_m : (k,) magnitude of CalculiX's slip (CSLIP) during the load step [m].
    contact_area_m2, peak_pressure_Pa, mean_pressure_Pa : over the mapped nodes.
    force_medial_N, force_lateral_N : Σ p A per compartment of the mapped pressure [N].
    centre_of_pressure_m : (2, 3) per compartment, NaN when unloaded [m].
    reaction_N : vertical reaction of the FE backside (the applied total force) [N].
    fe_peak_pressure_Pa : largest CalculiX CPRESS on the FE surface [Pa].
    n_nodes : FE nodes; wall_time_s : CalculiX time [s]; work_dir : kept files or None.
    """

    pose: Array
    femur_pose: Array
    pressure_Pa: Array
    fe_slip_m: Array
    contact_area_m2: float
    peak_pressure_Pa: float
    mean_pressure_Pa: float
    force_medial_N: float
    force_lateral_N: float
    centre_of_pressure_m: Array
    reaction_N: float
    fe_peak_pressure_Pa: float
    n_nodes: int
    wall_time_s: float
    work_dir: str | None


def _compartment_summary(implant: Implant, p: Array):
    ins = implant.insert
    area, pos, comp = ins.node_areas, ins.node_positions, ins.compartment
    load = p * area
    forces, cop = np.zeros(2), np.full((2, 3), np.nan)
    for c in (MEDIAL, LATERAL):
        sel = comp == c
        forces[c] = load[sel].sum()
        if forces[c] > 0:
            cop[c] = load[sel] @ pos[sel] / forces[c]
    active = p > 0
    a = float(area[active].sum())
    return forces, cop, a, float(p.max(initial=0.0)), float(load.sum() / a) if a > 0 else 0.0


def solve_fe_frame(implant: Implant, pose: ArrayLike, force_medial_N: float,
                   force_lateral_N: float, settings: FeSettings | None = None,
                   label: str = "frame", grid: InsertGrid | None = None,
                   centres_z: ArrayLike | None = None) -> FeFrame:
    """Solve one contact frame in CalculiX (module docstring).

    Parameters
    ----------
    implant : the implant with its current insert.
    pose : (6,) femur-in-insert pose; superior and adduction are the starting values.
    force_medial_N, force_lateral_N : compressive compartment forces [N] (>= 0, sum > 0).
    settings : FE settings; label : names the frame in messages and the kept work directory.
    grid : a precomputed :func:`insert_grid` (reused across the frames of a cycle).
    centres_z : (2,) z of the medial and lateral contact centres [m]; None computes them with
        ``cosim.contact.contact_centres_z`` at this pose.

    Raises
    ------
    InputError : negative or zero total force; ConvergenceError : CalculiX did not converge
        (the message names ``label`` and the work directory when kept).
    """
    settings = settings or FeSettings()
    q = np.array(pose, dtype=float)
    f_med, f_lat = float(force_medial_N), float(force_lateral_N)
    if f_med < 0 or f_lat < 0 or f_med + f_lat <= 0:
        raise InputError(f"compartment forces must be >= 0 with a positive sum, got "
                         f"{f_med:g} N / {f_lat:g} N", label)
    grid = grid or insert_grid(implant, settings)
    if centres_z is None:
        from cosim.contact.drivers import contact_centres_z

        centres_z = contact_centres_z(implant, q)
    centres_z = np.asarray(centres_z, float)
    m = pose_matrix(q)
    ref = m[:3, 3].copy()
    # femur heights over the grid; only columns close above the insert can come into contact
    start = np.where(np.isfinite(grid.top), grid.top, np.nanmin(grid.top)) - 3e-3
    rise = 3e-3 + settings.femur_window_m + 1e-2
    heights = lower_surface_heights(implant.femoral, m, grid.x, grid.z, start, max_rise=rise)
    gap = heights - grid.top
    if not np.isfinite(gap).any():
        raise InputError("the femur is not above the insert at this pose", label)
    comp_of_col = np.where(grid.z[None, :] < 0.5 * (centres_z[0] + centres_z[1]), MEDIAL,
                           LATERAL)
    comp_of_col = np.broadcast_to(comp_of_col, gap.shape)
    min_gap = [np.nanmin(np.where(comp_of_col == c, gap, np.nan), initial=np.inf)
               for c in (MEDIAL, LATERAL)]
    loaded = [g for g, f in zip(min_gap, (f_med, f_lat), strict=True) if f > 0 and np.isfinite(g)]
    approach = max(max(loaded) if loaded else float(np.nanmin(gap)), 0.0) + APPROACH_M
    near = gap < approach + settings.femur_window_m
    # slave faces: the insert's top faces under the near columns and two cells around them
    cells = binary_dilation(near[:-1, :-1] | near[1:, :-1] | near[:-1, 1:] | near[1:, 1:],
                            iterations=2)
    centre = grid.layer.nodes[grid.layer.elements[grid.layer.top_elements]].mean(axis=1)
    ci = np.clip(np.searchsorted(grid.x, centre[:, 0]) - 1, 0, len(grid.x) - 2)
    ck = np.clip(np.searchsorted(grid.z, centre[:, 2]) - 1, 0, len(grid.z) - 2)
    layer = replace(grid.layer, top_elements=grid.layer.top_elements[cells[ci, ck]])
    # master: the femur over the dilated cells on a grid femur_refinement times finer
    i0, i1 = np.nonzero(cells.any(axis=1))[0][[0, -1]]
    k0, k1 = np.nonzero(cells.any(axis=0))[0][[0, -1]]
    xf = refined_axis(grid.x[i0:i1 + 2], settings.femur_refinement)
    zf = refined_axis(grid.z[k0:k1 + 2], settings.femur_refinement)
    start_f = float(np.nanmin(grid.top)) - 3e-3
    relief = float(np.nanmax(grid.top) - np.nanmin(grid.top))
    shell_y = lower_surface_heights(implant.femoral, m, xf, zf, start_f, max_rise=rise + relief)
    shell = rigid_shell(xf, zf, shell_y, settings.femur_shell_thickness_m)
    force = f_med + f_lat
    moment_x = (centres_z[MEDIAL] - ref[2]) * f_med + (centres_z[LATERAL] - ref[2]) * f_lat
    load = RigidLoad((0.0, -force, 0.0), (moment_x, 0.0, 0.0), (False, True, False),
                     (True, False, False), approach)
    deck = contact_deck(layer, shell, ref, load, settings, title=f"cosim FE {label}")
    keep = settings.keep_files_in
    safe = "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in label)
    work = Path(keep) / safe if keep else Path(tempfile.mkdtemp(prefix="cosim_fe_"))
    try:
        t0 = time.perf_counter()
        run = run_ccx(deck, "frame", work, settings.executable, settings.n_threads,
                      settings.timeout_s)
        wall = time.perf_counter() - t0
        if not run.converged:
            log.error("CalculiX did not converge at %s: %s", label, "; ".join(run.errors))
        run.raise_if_failed(label)
        frd, dat = read_frd(run.frd_path), read_dat(run.dat_path)
    finally:
        if not keep:
            shutil.rmtree(work, ignore_errors=True)
    contact = frd.last("CONTACT")
    top_ids = grid.layer.top_nodes + 1
    u_ref = dat[("displacements (vx,vy,vz)", "NREF")][0, 1:4]
    rot = dat[("displacements (vx,vy,vz)", "NROT")][0, 1:4]
    moved = np.eye(4)
    moved[:3, :3] = Rotation.from_rotvec(rot).as_matrix()
    moved[:3, 3] = ref + u_ref - moved[:3, :3] @ ref
    femur_pose = moved @ m
    p_ccx = contact.on_nodes("CPRESS", top_ids)
    if settings.pressure_source is PressureSource.CPRESS:
        p_fe = p_ccx
    else:
        disp = frd.last("DISP")
        u = np.stack([disp.on_nodes(c, top_ids) for c in disp.components[:3]], axis=1)
        deformed = grid.layer.nodes[grid.layer.top_nodes] + u
        k = settings.penalty_stiffness()
        shell_M_insert = np.linalg.inv(moved)

        def gap(points):
            _, normal = implant.femoral.signed_distance(
                transform_points(np.linalg.inv(femur_pose), points))
            cos_tilt = np.abs(transform_points(femur_pose, normal) - femur_pose[:3, 3])[:, 1]
            return faceted_gap(points, shell_M_insert, xf, zf, shell_y, cos_tilt)

        if settings.pressure_source is PressureSource.NODAL_GAP:
            p_fe = penalty_pressure(implant.femoral, femur_pose, deformed, k, gap)
        else:
            p_fe = lumped_penalty_pressure(implant.femoral, femur_pose, deformed,
                                           grid.top_quads, k, gap=gap)[0]
    slip_fe = np.hypot(contact.on_nodes("CSLIP1", top_ids), contact.on_nodes("CSLIP2", top_ids))
    top_xz = grid.layer.nodes[grid.layer.top_nodes][:, [0, 2]]
    pos = implant.insert.node_positions
    maps = [_surface_interpolator(top_xz, grid.top_triangles, v) for v in (p_fe, slip_fe)]
    p, s = (np.ma.filled(f(pos[:, 0], pos[:, 2]).astype(float), 0.0) for f in maps)
    p = np.maximum(p, 0.0)
    q_out = q.copy()
    q_out[4] += u_ref[1]
    q_out[1] -= rot[0]  # adduction = rotation about -x (cosim.core.frames), first order
    forces, cop, area, peak, mean = _compartment_summary(implant, p)
    reaction = float(dat[("total force (fx,fy,fz)", "NBACK")][1])
    return FeFrame(q_out, femur_pose, p, s, area, peak, mean, float(forces[MEDIAL]),
                   float(forces[LATERAL]), cop, reaction, float(p_ccx.max(initial=0.0)),
                   grid.layer.n_nodes + shell.n_nodes, wall, str(work) if keep else None)


def fe_contact_history(implant: Implant, cycle: KneeCycle, settings: FeSettings | None = None,
                       frames: ArrayLike | None = None, friction: float | None = None
                       ) -> tuple[ContactHistory, list[FeFrame]]:
    """FE contact of a cycle's frames as the ``ContactHistory`` the wear stage consumes.

    Parameters
    ----------
    implant : implant with the current (worn) insert.
    cycle : the tibiofemoral boundary conditions: pose (flexion, IE, AP, ML prescribed;
        superior and adduction starting values) and the medial / lateral forces.
    settings : FE settings.
    frames : indices of the frames to solve (default: all). The history holds these frames
        only, in this order; its slip is the rigid-body slip between them.
    friction : μ recorded in the history (default ``settings.friction``).

    Returns
    -------
    (ContactHistory, list of FeFrame).
    """
    settings = settings or FeSettings()
    idx = np.arange(cycle.n_frames) if frames is None else np.asarray(frames, dtype=int)
    if idx.size == 0 or idx.min() < 0 or idx.max() >= cycle.n_frames:
        raise InputError(f"frame indices must lie in [0, {cycle.n_frames})", "frames")
    grid = insert_grid(implant, settings)
    from cosim.contact.drivers import contact_centres_z

    centres = contact_centres_z(implant)
    out = []
    for i in idx:
        label = f"frame_{i:03d}_t{cycle.time_s[i]:.3f}s"
        out.append(solve_fe_frame(implant, cycle.pose[i], cycle.force_medial_N[i],
                                  cycle.force_lateral_N[i], settings, label, grid, centres))
        log.info("FE %s: %.0f N, peak %.1f MPa, %.1f s", label, out[-1].reaction_N,
                 out[-1].peak_pressure_Pa / 1e6, out[-1].wall_time_s)
    ins = implant.insert
    poses = np.stack([f.femur_pose for f in out])
    slip = slip_vectors(poses, ins.node_positions, ins.node_normals)
    history = ContactHistory(
        time_s=np.asarray(cycle.time_s, float)[idx],
        femur_pose=poses,
        pressure_Pa=np.stack([f.pressure_Pa for f in out]),
        slip_m=slip,
        contact_area_m2=np.array([f.contact_area_m2 for f in out]),
        peak_pressure_Pa=np.array([f.peak_pressure_Pa for f in out]),
        mean_pressure_Pa=np.array([f.mean_pressure_Pa for f in out]),
        force_medial_N=np.array([f.force_medial_N for f in out]),
        force_lateral_N=np.array([f.force_lateral_N for f in out]),
        centre_of_pressure_m=np.stack([f.centre_of_pressure_m for f in out]),
        friction_coefficient=settings.friction if friction is None else friction,
    )
    return history, out
