"""A femoral component given as a triangle mesh (e.g. an STL of a real implant)."""

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from cosim.core.arrays import readonly
from cosim.core.frames import mirror_z
from cosim.implant.distance_grid import DEFAULT_TOLERANCE, DistanceGrid
from cosim.implant.proximity import MeshProximity

__all__ = ["MeshFemur"]


@dataclass(frozen=True, eq=False)
class MeshFemur:
    """Rigid femoral surface from a triangle mesh, femoral frame [m]; a ``FemoralSurface``.

    The signed distance is the exact point-triangle distance to the closest face of an AABB tree
    (:class:`cosim.implant.proximity.MeshProximity`), signed with angle-weighted
    pseudo-normals: positive on the side the face normals point to (outside the component);
    with ``grid_spacing`` it is the C1 cubic interpolation of those exact values on a lazily
    filled grid (:class:`cosim.implant.distance_grid.DistanceGrid`: faster, timings in
    docs/implants.md; within a few micrometres, and smooth normals).

    Attributes
    ----------
    vertices : (n, 3) merged vertices [m].
    faces : (m, 3) outward counter-clockwise triangles.
    name : label (usually the file name).
    grid_spacing : node spacing of the distance grid [m], or None for the exact distance.
    grid_tolerance : the grid's interpolation error allowed across a kink (a facet edge) [m]
        (:class:`~cosim.implant.distance_grid.DistanceGrid`; docs/implants.md measures the
        accuracy and the cost of its values).
    """

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]
    name: str = "femoral component"
    grid_spacing: float | None = None
    grid_tolerance: float = DEFAULT_TOLERANCE

    def __post_init__(self):
        object.__setattr__(self, "vertices", readonly(self.vertices, np.float64))
        object.__setattr__(self, "faces", readonly(self.faces, np.int64))

    @cached_property
    def proximity(self) -> MeshProximity:
        """The spatial index (its AABB tree is built on first use)."""
        return MeshProximity(self.vertices, self.faces)

    @cached_property
    def grid(self) -> DistanceGrid | None:
        """The distance grid (None without ``grid_spacing``); filled as queries reach it."""
        if self.grid_spacing is None:
            return None
        return DistanceGrid(self.proximity, self.grid_spacing, tolerance=self.grid_tolerance)

    @cached_property
    def bounds(self) -> NDArray[np.float64]:
        """(2, 3) axis-aligned box of the mesh [m]."""
        return readonly(np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)]))

    def signed_distance(self, points: ArrayLike) -> tuple[NDArray, NDArray]:
        """(n,) signed distance [m] (> 0 outside) and (n, 3) outward unit normal of (n, 3)
        femoral-frame points."""
        if self.grid is None:
            return self.proximity.signed_distance(points)
        return self.grid.signed_distance(points)

    def to_mesh(self, element_size: float | None = None) -> trimesh.Trimesh:
        """The mesh itself (``element_size`` is ignored: the file's resolution is kept)."""
        return trimesh.Trimesh(np.array(self.vertices), np.array(self.faces), process=False)

    def mirrored(self) -> "MeshFemur":
        """Reflected in z = 0 (right <-> left), faces reversed to keep outward normals."""
        return MeshFemur(mirror_z(self.vertices), self.faces[:, ::-1], self.name,
                         self.grid_spacing, self.grid_tolerance)
