"""Real implants from files: femoral component and insert from STL / OBJ / PLY (trimesh).

Files are read with ``process=False`` (trimesh must not reorder anything); coincident vertices of
a triangle soup (STL) are merged deterministically in file order (:func:`merge_vertices`), so the
same file always gives the same wear-node numbering. Lengths are converted to metres here, at the
edge, from the ``units`` the caller states (the Grand Challenge files are in metres). An optional
4 x 4 rigid transform takes file coordinates into the insert frame (x anterior, y proximal,
z to the right) or the femoral frame; a LEFT knee is then mirrored in z into right-knee form.

Articular surface: either found automatically — the proximal-facing region of the closed insert,
faces whose normal is within ``articular_max_angle`` of +y and whose centroid lies in the upper
part of the insert (above ``articular_min_height`` of its height) — or given as separate surface
files (the JW ``*_Cut_Ver2_Meshmixer.stl`` cuts, the DM ``*contact.stl``): the insert faces whose
centroids lie within ``match_tolerance`` of those surfaces, with a parallel normal.
"""

import logging
import warnings
from collections.abc import Sequence
from enum import Enum
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import trimesh
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import breadth_first_order, connected_components

from cosim.core.errors import ConvergenceError, InputError, MeshError, parse_enum
from cosim.core.frames import Side, mirror_z, pose_matrix, transform_points
from cosim.implant.distance_grid import DEFAULT_TOLERANCE
from cosim.implant.femoral import FemoralSurface
from cosim.implant.implant import Implant
from cosim.implant.insert import MEDIAL, Insert, implausible_thickness
from cosim.implant.landmarks import FemoralOrigin, fit_femoral_frame, fit_insert_frame
from cosim.implant.mesh_femur import MeshFemur
from cosim.implant.proximity import MeshProximity, merge_vertices

__all__ = ["FrameSource", "LengthUnit", "MeshFileWarning", "centred_lateral", "load_implant",
           "load_insert", "read_mesh", "touching_pose"]

logger = logging.getLogger(__name__)

MESH_SUFFIXES = (".stl", ".obj", ".ply", ".off")
DEFAULT_GRID_SPACING = 0.4e-3  # [m] distance grid of loaded femoral components
MIN_INSERT_SIZE, MAX_INSERT_SIZE = 1e-3, 0.5  # [m], largest extent of a plausible insert
CENTRING_HALF_RANGE_M = 2e-3  # medial-lateral scan of centred_lateral, either side of the guess
CENTRING_STEP_M = 0.25e-3
CENTRING_FLAT_M = 10e-6       # superior heights this close to the lowest count as equally low


class MeshFileWarning(UserWarning):
    """A mesh file had a problem that was repaired on reading."""


class LengthUnit(Enum):
    """Length unit of a geometry file; the value is the factor to metres."""

    M = 1.0
    MM = 1e-3

    @classmethod
    def parse(cls, units: "LengthUnit | str", source: str) -> "LengthUnit":
        if isinstance(units, cls):
            return units
        try:
            return cls[str(units).strip().upper()]
        except KeyError:
            raise InputError(f"unknown length unit {units!r}; use 'm' or 'mm'", source) from None


def _check_transform(transform: ArrayLike | None, source: str) -> NDArray | None:
    if transform is None:
        return None
    m = np.asarray(transform, dtype=float)
    if m.shape != (4, 4) or not np.isfinite(m).all():
        raise InputError(f"transform must be a finite 4 x 4 matrix, got shape {m.shape}", source)
    r = m[:3, :3]
    if (not np.allclose(m[3], [0, 0, 0, 1]) or not np.allclose(r.T @ r, np.eye(3), atol=1e-6)
            or np.linalg.det(r) < 0):
        raise InputError("transform must be rigid (rotation + translation, last row 0 0 0 1); "
                         "use side=LEFT for a reflection and units for a scale", source)
    return m


def _check_binary_stl_size(path: Path, source: str) -> None:
    """A binary STL is an 80-byte header, a uint32 triangle count n and 50 bytes per triangle:
    refuse one shorter than 84 + 50 n (a truncated copy) with that cause, before a parser
    falls back to reading it as ASCII. ASCII STL (text starting ``solid``) is left to trimesh."""
    size = path.stat().st_size
    with open(path, "rb") as f:
        head = f.read(1024)
    if head.startswith(b"solid") and b"\0" not in head:
        return  # ASCII
    if size < 84:
        raise MeshError(f"truncated binary STL: {size} bytes, less than the 84-byte header",
                        source)
    n = int(np.frombuffer(head[80:84], dtype="<u4")[0])
    if size < 84 + 50 * n:  # (trailing bytes after the triangles are harmless)
        raise MeshError(f"truncated binary STL: the header declares {n} triangles "
                        f"({84 + 50 * n} bytes) but the file has {size} bytes", source)


def read_mesh(path: str | Path, units: LengthUnit | str = LengthUnit.M,
              transform: ArrayLike | None = None, side: Side = Side.RIGHT
              ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Read a triangle mesh, in metres, in the target frame, in right-knee form.

    Parameters
    ----------
    path : STL, OBJ, PLY or OFF file.
    units : length unit of the file (``'m'`` or ``'mm'``).
    transform : optional (4, 4) rigid transform from file coordinates (after the unit
        conversion, [m]) to the target frame.
    side : LEFT mirrors the result in z (and reverses the faces).

    Returns
    -------
    vertices : (n, 3) merged vertices [m]; faces : (m, 3), zero-area and repeated-index faces,
    second copies of a face and two-sided flaps (a face and its reverse) removed (with a
    :class:`MeshFileWarning`).

    Raises
    ------
    InputError / MeshError naming the file: missing or unreadable file, unknown format or unit,
    no faces, a bad transform.
    """
    path = Path(path)
    source = str(path)
    unit = LengthUnit.parse(units, source)
    m = _check_transform(transform, source)
    if not path.is_file():
        raise InputError("file not found", source)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise InputError(f"unsupported mesh format {path.suffix!r}; use one of "
                         f"{', '.join(MESH_SUFFIXES)}", source)
    if path.suffix.lower() == ".stl":
        _check_binary_stl_size(path, source)
    try:
        loaded = trimesh.load(path, process=False, force="mesh")
    except Exception as exc:  # trimesh raises many types for corrupt files
        raise MeshError(f"cannot read the mesh ({type(exc).__name__}: {exc})", source) from exc
    faces = np.asarray(getattr(loaded, "faces", np.empty((0, 3))), dtype=np.int64)
    vertices = np.asarray(getattr(loaded, "vertices", np.empty((0, 3))), dtype=float)
    if faces.ndim != 2 or len(faces) == 0 or len(vertices) == 0:
        raise MeshError("the file contains no triangles", source)
    if not np.isfinite(vertices).all():
        raise MeshError("vertex coordinates contain NaN or infinity", source)
    vertices = vertices * unit.value
    if m is not None:
        vertices = transform_points(m, vertices)
    extent = float(np.ptp(vertices, axis=0).max())
    vertices, faces = merge_vertices(vertices, faces, tolerance=max(extent, 1e-9) * 1e-9)
    repeated = (faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (
        faces[:, 2] == faces[:, 0])
    p = vertices[faces]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    degenerate = repeated | (area <= (extent * 1e-9) ** 2)
    if degenerate.all():
        raise MeshError("every triangle is degenerate (zero area)", source)
    doubled = _doubled_faces(faces) & ~degenerate
    if degenerate.any():
        warnings.warn(f"{source}: removed {int(degenerate.sum())} degenerate (zero-area) "
                      f"triangles, e.g. face {int(np.flatnonzero(degenerate)[0])}",
                      MeshFileWarning, stacklevel=2)
    if doubled.any():
        warnings.warn(f"{source}: removed {int(doubled.sum())} triangles that repeat the "
                      f"vertices of another (a second copy, or a pair of opposite windings "
                      f"that bounds nothing), e.g. face {int(np.flatnonzero(doubled)[0])}",
                      MeshFileWarning, stacklevel=2)
    if degenerate.any() or doubled.any():
        faces = faces[~(degenerate | doubled)]
        used = np.unique(faces)
        remap = np.full(len(vertices), -1)
        remap[used] = np.arange(len(used))
        vertices, faces = vertices[used], remap[faces]
    if side is Side.LEFT:
        vertices, faces = mirror_z(vertices), faces[:, ::-1].copy()
    return vertices, faces


def _doubled_faces(faces: NDArray[np.int64]) -> NDArray[np.bool_]:
    """(m,) faces to drop among those on the same three vertices: every later copy of a face
    with the first one's winding, and both members of a pair of opposite windings (a
    two-sided flap: its edges' pseudo-normals cancel, so the sign of the distance near it is
    undefined)."""
    _, group, count = np.unique(np.sort(faces, axis=1), axis=0, return_inverse=True,
                                return_counts=True)
    group = group.ravel()
    a, b, c = faces.T  # the winding: whether the cyclic order is that of the sorted indices
    even = ((a < b) & (b < c)) | ((b < c) & (c < a)) | ((c < a) & (a < b))
    drop = np.zeros(len(faces), dtype=bool)
    for g in np.flatnonzero(count > 1):
        members = np.flatnonzero(group == g)
        if even[members].any() and not even[members].all():  # no side is the outside
            drop[members] = True
        else:
            drop[members[1:]] = True
    return drop


def _closed_insert_mesh(vertices: NDArray, faces: NDArray, source: str
                        ) -> tuple[NDArray, NDArray]:
    """Check that the insert is a closed, consistently outward-oriented 2-manifold."""
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    extent = float(np.ptp(vertices, axis=0).max())
    if not MIN_INSERT_SIZE <= extent <= MAX_INSERT_SIZE:
        raise MeshError(f"the insert is {extent:.3g} m across: outside {MIN_INSERT_SIZE}-"
                        f"{MAX_INSERT_SIZE} m — are the units right (m or mm)?", source)
    edges = np.sort(mesh.edges, axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if (counts > 2).any():
        raise MeshError(f"non-manifold: {int((counts > 2).sum())} edges are shared by more "
                        "than two triangles", source)
    if (counts < 2).any():
        raise MeshError(f"open: {int((counts < 2).sum())} boundary edges; a closed insert is "
                        "needed (give the whole insert, and the articular surface separately)",
                        source)
    flip = consistent_winding_flips(faces)
    if flip.any():
        faces = np.where(flip[:, None], faces[:, ::-1], faces)
        warnings.warn(f"{source}: inconsistent face winding repaired ({int(flip.sum())} faces "
                      "reversed)", MeshFileWarning, stacklevel=3)
        mesh = trimesh.Trimesh(vertices, faces, process=False)
    if not mesh.is_winding_consistent:
        raise MeshError("inconsistent face orientation that could not be repaired", source)
    faces = np.asarray(mesh.faces)
    if mesh.volume < 0:
        warnings.warn(f"{source}: faces pointed inward; reversed", MeshFileWarning, stacklevel=3)
        faces = faces[:, ::-1].copy()
    return vertices, faces


def consistent_winding_flips(faces: NDArray) -> NDArray[np.bool_]:
    """(m,) faces to reverse so that every shared edge of a 2-manifold mesh is traversed in
    opposite directions by its two faces (the first face of each connected part keeps its
    orientation).

    Each face's flip bit is the parity of the inconsistent edges on its breadth-first-tree path
    to the root of its part, computed by pointer jumping (no per-face loop).
    """
    m = len(faces)
    a = faces.ravel()
    b = np.roll(faces, -1, axis=1).ravel()
    owner = np.repeat(np.arange(m), 3)
    key = np.minimum(a, b) * (int(faces.max()) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    k = key[order]
    pair = np.flatnonzero(k[1:] == k[:-1])
    i, j = order[pair], order[pair + 1]
    # same direction along the shared edge = inconsistent
    mismatch = (a[i] < b[i]) == (a[j] < b[j])
    fi, fj = owner[i], owner[j]
    graph = sp.coo_matrix((mismatch.astype(float) + 1.0, (fi, fj)), shape=(m, m)).tocsr()
    graph = graph + graph.T
    n_parts, labels = connected_components(graph, directed=False)
    parent = np.arange(m)
    for part in range(n_parts):
        root = int(np.flatnonzero(labels == part)[0])
        _, pred = breadth_first_order(graph, root, directed=False, return_predecessors=True)
        sel = labels == part
        parent[sel] = np.where(pred[sel] < 0, np.flatnonzero(sel), pred[sel])
    # weights were 1 (consistent) or 2 (inconsistent): parity bit of each tree edge
    weight = np.asarray(graph[np.arange(m), parent]).ravel()
    parity = (weight == 2.0).astype(np.int8)
    while True:
        grand = parent[parent]
        if np.array_equal(grand, parent):
            break
        parity ^= np.where(parent != grand, parity[parent], 0).astype(np.int8)
        parent = grand
    return parity.astype(bool)


def _face_normals(vertices: NDArray, faces: NDArray) -> NDArray:
    p = vertices[faces]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return n / np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]


def detect_articular_faces(vertices: NDArray, faces: NDArray,
                           max_angle: float = np.radians(60.0), min_height: float = 0.3,
                           source: str = "insert") -> NDArray[np.bool_]:
    """(m,) proximal-facing faces of a closed insert: normal within ``max_angle`` of +y and
    centroid above ``min_height`` (fraction) of the insert's height range.

    Raises
    ------
    MeshError : naming ``source``, when the side found is flat and the distal side dished: the
        insert is upside down (:func:`_check_not_upside_down`).
    """
    n = _face_normals(vertices, faces)
    y = vertices[faces].mean(axis=1)[:, 1]
    lo, hi = vertices[:, 1].min(), vertices[:, 1].max()
    articular = (n[:, 1] >= np.cos(max_angle)) & (y >= lo + min_height * (hi - lo))
    _check_not_upside_down(vertices, faces, articular, source)
    return articular


def _flat_fraction(vertices: NDArray, faces: NDArray, selected: NDArray[np.bool_],
                  direction: float, max_angle: float = np.radians(2.0)) -> float:
    """Share of the area of the ``selected`` faces whose normal lies within ``max_angle`` of
    ``direction`` · y (+1 up, -1 down) [-]: about 0.85-1 for a flat backside, 0.05-0.2 for a
    dished articular surface (JW, DM, the parametric designs)."""
    p = vertices[faces[selected]]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    flat = direction * _face_normals(vertices, faces[selected])[:, 1] >= np.cos(max_angle)
    return float(area[flat].sum() / max(area.sum(), 1e-300))


def _check_not_upside_down(vertices: NDArray, faces: NDArray, articular: NDArray[np.bool_],
                           source: str) -> None:
    """Raise when the automatically detected articular side is flat and the distally facing
    side is dished: the insert is upside down (its backside would be read as articular)."""
    down = ~articular & (_face_normals(vertices, faces)[:, 1] <= -0.5)
    if not down.any():
        return
    top = _flat_fraction(vertices, faces, articular, 1.0)
    bottom = _flat_fraction(vertices, faces, down, -1.0)
    if top >= 0.5 > bottom:
        raise MeshError(
            f"the insert looks upside down: the proximal-facing side found as articular is flat "
            f"({top:.0%} of its area within 2 deg of +y) and the distal-facing side is dished "
            f"({bottom:.0%}); give an insert_transform that turns the articular side up (+y), "
            f"e.g. 180 deg about x, or articular_paths (the articular surface files)", source)


def match_articular_faces(vertices: NDArray, faces: NDArray,
                          surfaces: Sequence[tuple[NDArray, NDArray]],
                          tolerance: float) -> NDArray[np.bool_]:
    """(m,) faces of the closed insert lying on any of the given surfaces: centroid within
    ``tolerance`` [m] and normal parallel (|cos| > 0.8) to the surface's."""
    c = vertices[faces].mean(axis=1)
    n = _face_normals(vertices, faces)
    on = np.zeros(len(faces), dtype=bool)
    for sv, sf in surfaces:
        _, dist, pseudo, _ = MeshProximity(sv, sf).closest(c)
        on |= (dist <= tolerance) & (np.abs(np.einsum("ij,ij->i", n, pseudo)) > 0.8)
    return on


def load_insert(insert_path: str | Path, units: LengthUnit | str = LengthUnit.M,
                transform: ArrayLike | None = None, side: Side = Side.RIGHT,
                articular_paths: Sequence[str | Path] | None = None,
                match_tolerance: float = 5e-5, articular_max_angle: float = np.radians(60.0),
                articular_min_height: float = 0.3, split_z: float = 0.0,
                name: str | None = None) -> Insert:
    """A closed insert from a file, with its articular (wear) faces and compartment labels.

    Parameters
    ----------
    insert_path : the whole, closed insert (STL / OBJ / PLY / OFF).
    units, transform, side : see :func:`read_mesh` (file -> insert frame, right-knee form).
    articular_paths : optional surface files of the articular region (same units / transform);
        without them the proximal-facing region is detected.
    match_tolerance : largest centroid distance to an articular surface file [m] (0.05 mm).
    articular_max_angle : automatic detection: largest angle of a face normal from +y [rad].
    articular_min_height : automatic detection: fraction of the insert height below which no
        face is articular.
    split_z : articular nodes with z < split_z (after mirroring) are MEDIAL [m].
    name : label; the file stem by default.

    Backside (the surface thickness is measured to): the non-articular faces facing distally
    (normal within 60 deg of -y), or every non-articular face if there are none.
    """
    source = str(insert_path)
    vertices, faces = read_mesh(insert_path, units, transform, side)
    vertices, faces = _closed_insert_mesh(vertices, faces, source)
    if articular_paths:
        surfaces = [read_mesh(p, units, transform, side) for p in articular_paths]
        articular = match_articular_faces(vertices, faces, surfaces, match_tolerance)
        where = ", ".join(str(p) for p in articular_paths)
    else:
        articular = detect_articular_faces(vertices, faces, articular_max_angle,
                                           articular_min_height, source)
        where = "automatic detection"
    if not articular.any():
        hint = ("check that they are surfaces of this insert, in the same units and frame"
                if articular_paths else "give articular_paths (the articular surface files) or "
                "an insert_transform that turns the articular side up (+y)")
        raise MeshError(f"the articular side cannot be found: no articular faces ({where}); "
                        f"{hint}", source)
    normals = _face_normals(vertices, faces)
    backside = ~articular & (normals[:, 1] <= -0.5)
    if not backside.any():
        backside = ~articular
    insert = Insert.from_arrays(vertices, faces, articular, name=name or Path(source).stem,
                                split_z=split_z)
    insert = Insert(insert.vertices, type(insert.topology)(
        insert.topology.faces, insert.topology.articular_faces,
        insert.topology.vertex_compartment, backside), insert.name)
    bad, reasons = implausible_thickness(insert)
    if len(bad):
        warnings.warn(f"{source}: {len(bad)} articular nodes have an implausible thickness, e.g. "
                      f"{reasons[0]} (cosim.implant.implausible_thickness lists them)",
                      MeshFileWarning, stacklevel=2)
    n_med = int((insert.compartment == MEDIAL).sum())
    logger.info("%s: %d articular nodes (%d medial) from %s", source, insert.n_nodes, n_med,
                where)
    if n_med == 0 or n_med == insert.n_nodes:
        warnings.warn(f"{source}: all articular nodes are in one compartment (split_z = "
                      f"{split_z} m); check the transform and side", MeshFileWarning,
                      stacklevel=2)
    return insert


def touching_pose(femoral: FemoralSurface, insert: Insert, flexion: float = 0.0,
                  guess: ArrayLike | None = None, tolerance: float = 1e-7,
                  max_iterations: int = 50) -> tuple[float, ...]:
    """Pose (``POSE_DOFS``) at ``flexion`` in which the femur just touches both compartments.

    Superior translation and adduction are solved so that the smallest signed distance of the
    medial and of the lateral articular nodes are both zero (Newton's method with a
    finite-difference Jacobian, after lowering the femur onto the insert); the other DOFs keep
    their ``guess`` values. A one-compartment insert is solved for the superior DOF only.

    Raises
    ------
    ConvergenceError when the gaps do not reach ``tolerance`` [m].
    """
    nodes = insert.node_positions
    compartment = insert.compartment
    q = np.zeros(6) if guess is None else np.array(guess, dtype=float)
    q[0] = flexion
    if guess is None:  # femur lowest point over the insert's highest articular point
        lo = femoral.bounds[0]
        q[4] = nodes[:, 1].max() - lo[1] + 1e-3

    def distances(pose, points):
        d, _ = femoral.signed_distance(transform_points(np.linalg.inv(pose_matrix(pose)),
                                                        points))
        return d

    for _ in range(200):  # lower without penetrating: the vertical gap >= the distance
        d = distances(q, nodes)
        if d.min() < tolerance:
            break
        q[4] -= d.min()
    # only nodes near the contact can hold the smallest gaps of the small steps below
    near = d < d.min() + 2e-3
    nodes = nodes[near]
    groups = [compartment[near] == c for c in np.unique(compartment[near])]

    def gaps(pose):
        d = distances(pose, nodes)
        return np.array([d[g].min() for g in groups])

    dofs = [4, 1] if len(groups) == 2 else [4]
    for _ in range(max_iterations):
        g = gaps(q)
        if np.abs(g).max() < tolerance:
            return tuple(float(v) for v in q)
        jac = np.empty((len(groups), len(dofs)))
        for j, dof in enumerate(dofs):
            h = 1e-6 if dof >= 3 else 1e-5
            dq = q.copy()
            dq[dof] += h
            jac[:, j] = (gaps(dq) - g) / h
        step = np.linalg.lstsq(jac, -g, rcond=None)[0]
        q[dofs] += np.clip(step, -2e-3, 2e-3)
    raise ConvergenceError(f"touching pose not found: gaps {gaps(q)} m after {max_iterations} "
                           "iterations")


def centred_lateral(femoral: FemoralSurface, insert: Insert, guess: ArrayLike,
                    half_range: float = CENTRING_HALF_RANGE_M, step: float = CENTRING_STEP_M,
                    flat: float = CENTRING_FLAT_M) -> tuple[float, ...]:
    """The touching pose (:func:`touching_pose`) at the medial-lateral place where the femur,
    lowered onto the insert at ``guess``'s flexion, AP and IE, sits lowest; where it sits equally
    low over a range (flat compartment floors and an eminence closely fitting the femoral notch,
    as DM's), the middle of that range, so that neither side of the notch rides on the eminence.

    The lateral DOF is scanned over ``guess ± half_range`` in steps of ``step`` [m]; the range
    is the run of offsets around the lowest whose superior DOF lies within ``flat`` [m] of it
    (a warning says when it reaches the end of the scan). :func:`load_implant` uses it for
    inserts with flat floors (``InsertLandmarks.flat_floors``); a dished insert's dwell points
    fix the place already.
    """
    q0 = np.array(guess, dtype=float)
    offsets = np.arange(-half_range, half_range + 0.5 * step, step)
    heights = np.full(len(offsets), np.inf)
    for i, dz in enumerate(offsets):
        g = q0.copy()
        g[5] += dz
        try:
            heights[i] = touching_pose(femoral, insert, guess=g)[4]
        except ConvergenceError:  # a place where the femur cannot touch both sides
            continue
    if not np.isfinite(heights).any():
        raise ConvergenceError("no touching pose within the medial-lateral scan of "
                               f"±{half_range * 1e3:g} mm")
    low = heights <= heights.min() + flat
    k = int(np.argmin(heights))
    lo, hi = k, k
    while lo > 0 and low[lo - 1]:
        lo -= 1
    while hi < len(offsets) - 1 and low[hi + 1]:
        hi += 1
    if lo == 0 or hi == len(offsets) - 1:
        logger.warning("%s: the femur sits equally low up to the end of the ±%g mm "
                       "medial-lateral scan; its neutral place may not be centred", insert.name,
                       half_range * 1e3)
    q0[5] += 0.5 * (offsets[lo] + offsets[hi])
    return touching_pose(femoral, insert, guess=q0)


class FrameSource(Enum):
    """Where the femoral and insert frames of loaded files come from."""

    FILE = "file"      # the file coordinates (after the optional transforms) are the frames
    FITTED = "fitted"  # fitted to the geometry (cosim.implant.landmarks)

    @classmethod
    def parse(cls, value: "FrameSource | str", source: str) -> "FrameSource":
        return parse_enum(cls, value, source, "frames")


def _fitted_transforms(femoral_path: Path, insert_path: Path, units, side: Side | None,
                       femoral_transform, insert_transform, articular_paths, insert_options,
                       femoral_origin: FemoralOrigin = FemoralOrigin.POSTERIOR_CONDYLES
                       ) -> tuple[NDArray, NDArray, Side, NDArray | None, NDArray | None, bool]:
    """(femoral transform, insert transform, side, femoral distal points, insert dwell points,
    whether the insert's floors are flat), each fitted where not given (the points in those
    frames before any left mirroring; None where the transform was given)."""
    fv, ff = read_mesh(femoral_path, units)
    distal = dwell = None
    flat = False
    femoral_m = _check_transform(femoral_transform, str(femoral_path))
    detected = None
    if femoral_m is None:
        marks = fit_femoral_frame(fv, ff, str(femoral_path), femoral_origin)
        femoral_m, detected, distal = marks.femoral_M_file, marks.side, marks.distal_points
    if side is None:
        side = detected
    if side is None:
        raise InputError("the side cannot be detected from the femoral flanges (no flange, or "
                         "flanges of equal height); give side: right or left",
                         str(femoral_path))
    insert_m = _check_transform(insert_transform, str(insert_path))
    if insert_m is None:
        source = str(insert_path)
        iv, i_f = _closed_insert_mesh(*read_mesh(insert_path, units), source)
        if articular_paths:
            surfaces = [read_mesh(p, units) for p in articular_paths]
            art = match_articular_faces(iv, i_f, surfaces,
                                        insert_options.get("match_tolerance", 5e-5))
        else:
            art = detect_articular_faces(
                iv, i_f, insert_options.get("articular_max_angle", np.radians(60.0)),
                insert_options.get("articular_min_height", 0.3), source)
        marks = fit_insert_frame(iv, i_f, art, femoral_m[:3, :3], source)
        insert_m, dwell, flat = marks.insert_M_file, marks.dwell_points, marks.flat_floors
    return femoral_m, insert_m, side, distal, dwell, flat


def load_implant(femoral_path: str | Path, insert_path: str | Path,
                 units: LengthUnit | str = LengthUnit.M, side: Side | None = Side.RIGHT,
                 femoral_transform: ArrayLike | None = None,
                 insert_transform: ArrayLike | None = None,
                 articular_paths: Sequence[str | Path] | None = None,
                 name: str | None = None, neutral_pose: ArrayLike | None = None,
                 frames: FrameSource | str = FrameSource.FILE,
                 grid_spacing: float | None = DEFAULT_GRID_SPACING,
                 grid_tolerance: float = DEFAULT_TOLERANCE,
                 femoral_origin: FemoralOrigin | str = FemoralOrigin.POSTERIOR_CONDYLES,
                 **insert_options) -> Implant:
    """A real implant: femoral component as a :class:`MeshFemur`, the insert from its file.

    Parameters
    ----------
    femoral_path, insert_path : mesh files (STL / OBJ / PLY / OFF).
    units : length unit of the files (``'m'`` or ``'mm'``).
    side : the patient's side; LEFT geometry is mirrored into right-knee form. With fitted
        frames, None detects it from the femoral flanges.
    femoral_transform, insert_transform : optional rigid (4, 4) transforms from file coordinates
        [m] to the femoral and insert frames (x anterior, y proximal, z to the patient's right);
        with fitted frames each given one replaces its fit.
    articular_paths : optional articular-surface files of the insert (see :func:`load_insert`).
    name : label; the insert file's parent folder name by default.
    neutral_pose : (6,) pose to use; by default :func:`touching_pose` at zero flexion (with
        fitted frames, from the femoral distal points over the insert dwell points; for an
        insert with flat compartment floors, :func:`centred_lateral` from there).
    frames : FILE (the file coordinates, after the transforms) or FITTED (femoral frame on the
        flexion axis fitted to the posterior condyles, insert frame on its base plane below the
        dwell points: :mod:`cosim.implant.landmarks`); the files of both must share one frame.
    grid_spacing : node spacing of the femur's distance grid [m] (:class:`MeshFemur`); None
        evaluates the exact point-triangle distance at every query (slower, kinked normals).
    grid_tolerance : the grid's interpolation error allowed across a kink [m]
        (:class:`MeshFemur`; the default is fast, a few micrometres costs time: docs/implants.md).
    femoral_origin : with fitted frames, the origin of the femoral frame
        (:class:`~cosim.implant.landmarks.FemoralOrigin`): POSTERIOR_CONDYLES (default: on the
        posterior condyles' axis, where a simulator flexes the component) or DISTAL_ARC (the
        distal arc centres, the parametric femur's origin: what the FDK knee's ligament
        attachments are written for; docs/implants.md).
    insert_options : further keywords of :func:`load_insert`.
    """
    guess, flat = None, False
    if FrameSource.parse(frames, "frames") is FrameSource.FITTED:
        femoral_transform, insert_transform, side, distal, dwell, flat = _fitted_transforms(
            Path(femoral_path), Path(insert_path), units, side, femoral_transform,
            insert_transform, articular_paths, insert_options,
            FemoralOrigin.parse(femoral_origin, "femoral_origin"))
        if distal is not None and dwell is not None:  # distal points over the dwell points
            guess = np.zeros(6)
            guess[[3, 5]] = (dwell.mean(axis=0) - distal.mean(axis=0))[[0, 2]]
            if side is Side.LEFT:
                guess[5] *= -1.0
    elif side is None:
        raise InputError("side must be given (right or left) unless frames are fitted",
                         str(femoral_path))
    insert = load_insert(insert_path, units, insert_transform, side, articular_paths,
                         **insert_options)
    fv, ff = read_mesh(femoral_path, units, femoral_transform, side)
    femoral = MeshFemur(fv, ff, name=Path(femoral_path).stem, grid_spacing=grid_spacing,
                        grid_tolerance=grid_tolerance)
    if neutral_pose is None and guess is not None:  # lowered onto the insert from above
        guess[4] = insert.node_positions[:, 1].max() - fv[:, 1].min() + 1e-3
    if neutral_pose is not None:
        pose = neutral_pose
    elif flat and guess is not None:  # flat floors: the dwell points do not fix the ML place
        pose = centred_lateral(femoral, insert, guess)
    else:
        pose = touching_pose(femoral, insert, guess=guess)
    return Implant(femoral=femoral, insert=insert, side=side,
                   name=name or Path(insert_path).parent.name, neutral_pose=tuple(pose))
