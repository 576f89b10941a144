"""Closest points and signed distances to triangle meshes, vectorised with a spatial index.

Algorithm
---------
Closest face: libigl's axis-aligned bounding-box tree (``igl.AABB``, built once per mesh)
returns the exact closest face of every query point (Jacobson et al., libigl,
https://libigl.github.io). The closest point on that face and which of its features (interior,
edge, vertex) holds it come from the region test of Ericson (2005, *Real-Time Collision
Detection*, sec. 5.1.5), evaluated for all points at once.

Sign: the sign of ``(p - c) · N`` with N the angle-weighted pseudo-normal of the closest
feature (Baerentzen & Aanaes 2005, IEEE TVCG 11:243) is positive outside a closed,
outward-oriented mesh, and it is the right local sign near an open surface patch.

Potential pitfalls: the distance is that of the mesh, facets and all: across a facet edge the
normal turns by the dihedral angle, and inside a mesh the closest face jumps across the medial
surface. :func:`closest_points_naive` (all faces) is the reference the tree is tested against.
"""

from dataclasses import dataclass
from functools import cached_property

import igl
import numpy as np
import trimesh
from numpy.typing import ArrayLike, NDArray

from cosim.core.arrays import readonly

__all__ = ["MeshProximity", "closest_on_triangles", "closest_points_naive", "merge_vertices"]

# region codes of closest_on_triangles
_FACE, _VA, _VB, _VC, _EAB, _EBC, _ECA = range(7)


def closest_on_triangles(p: NDArray, a: NDArray, b: NDArray, c: NDArray
                         ) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    """Closest point on triangles (a, b, c) to points p (Ericson's region test), broadcasting.

    Parameters
    ----------
    p, a, b, c : (..., 3) [m].

    Returns
    -------
    closest : (..., 3) closest points [m].
    region : (...,) 0 face interior, 1-3 vertex a/b/c, 4-6 edge ab/bc/ca.
    """
    ab, ac, ap = b - a, c - a, p - a

    def dot(u, v):
        return u[..., 0] * v[..., 0] + u[..., 1] * v[..., 1] + u[..., 2] * v[..., 2]

    d1, d2 = dot(ab, ap), dot(ac, ap)
    bp = ap - ab
    d3, d4 = dot(ab, bp), dot(ac, bp)
    cp = ap - ac
    d5, d6 = dot(ab, cp), dot(ac, cp)
    vc = d1 * d4 - d3 * d2
    vb = d5 * d2 - d1 * d6
    va = d3 * d6 - d5 * d4
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = 1.0 / (va + vb + vc)
        wb, wc = vb * denom, vc * denom
        region = np.zeros(np.shape(d1), dtype=np.int8)
        # assign in reverse priority so that the first matching test of Ericson wins
        for code, test, tb, tc in (
                (_EBC, (va <= 0) & (d4 >= d3) & (d5 >= d6), None, None),
                (_ECA, (vb <= 0) & (d2 >= 0) & (d6 <= 0), 0.0, d2 / (d2 - d6)),
                (_VC, (d6 >= 0) & (d5 <= d6), 0.0, 1.0),
                (_EAB, (vc <= 0) & (d1 >= 0) & (d3 <= 0), d1 / (d1 - d3), 0.0),
                (_VB, (d3 >= 0) & (d4 <= d3), 1.0, 0.0),
                (_VA, (d1 <= 0) & (d2 <= 0), 0.0, 0.0)):
            if tb is None:
                t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
                tb, tc = 1.0 - t, t
            region = np.where(test, code, region)
            wb = np.where(test, tb, wb)
            wc = np.where(test, tc, wc)
    closest = a + wb[..., None] * ab + wc[..., None] * ac
    return closest, region.astype(np.int8)


def merge_vertices(vertices: ArrayLike, faces: ArrayLike, tolerance: float = 1e-9
                   ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Merge coincident vertices (e.g. of an STL triangle soup), keeping first-occurrence order.

    Deterministic: the same file always gives the same vertex numbering.

    Parameters
    ----------
    vertices : (n, 3) [m]; faces : (m, 3) indices; tolerance : merge distance (grid) [m].
    """
    v = np.asarray(vertices, dtype=float)
    key = np.round(v / tolerance).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    return v[first[order]], rank[inverse.ravel()][np.asarray(faces)]


@dataclass(frozen=True, eq=False)
class MeshProximity:
    """Spatial index over a triangle mesh for closest points and signed distances.

    Attributes
    ----------
    vertices : (n, 3) [m] (merged: faces share vertices).
    faces : (m, 3) vertex indices, outward counter-clockwise.
    """

    vertices: NDArray[np.float64]
    faces: NDArray[np.int64]

    def __post_init__(self):
        object.__setattr__(self, "vertices", readonly(self.vertices, np.float64))
        object.__setattr__(self, "faces", readonly(self.faces, np.int64))

    @cached_property
    def _mesh(self) -> trimesh.Trimesh:
        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    @cached_property
    def _face_normals(self) -> NDArray:
        p = self.vertices[self.faces]
        n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        return n / np.maximum(np.linalg.norm(n, axis=1), 1e-300)[:, None]

    def __getstate__(self) -> dict:
        """The instance without its AABB tree (not picklable; rebuilt on first use)."""
        state = self.__dict__.copy()
        state.pop("_tree", None)
        return state

    @cached_property
    def _tree(self) -> igl.AABB:
        """libigl's bounding-box tree over the faces (built on first use)."""
        tree = igl.AABB()
        tree.init(self.vertices, self.faces)
        return tree

    @cached_property
    def _vertex_normals(self) -> NDArray:
        """Angle-weighted vertex pseudo-normals."""
        p = self.vertices[self.faces]
        angles = trimesh.triangles.angles(p)
        acc = np.zeros_like(self.vertices)
        for j in range(3):
            np.add.at(acc, self.faces[:, j], angles[:, j, None] * self._face_normals)
        return acc / np.maximum(np.linalg.norm(acc, axis=1), 1e-300)[:, None]

    @cached_property
    def _edge_normals(self) -> NDArray:
        """(m, 3, 3) pseudo-normal of each face's edges ab, bc, ca: sum of adjacent faces'."""
        mesh = self._mesh
        edge_of_face = mesh.faces_unique_edges  # (m, 3): edges (0-1), (1-2), (2-0)
        acc = np.zeros((len(mesh.edges_unique), 3))
        np.add.at(acc, edge_of_face.ravel(), np.repeat(self._face_normals, 3, axis=0))
        acc /= np.maximum(np.linalg.norm(acc, axis=1), 1e-300)[:, None]
        return acc[edge_of_face]

    def closest_faces(self, points: ArrayLike) -> NDArray[np.int64]:
        """(n,) the closest face of each of the (n, 3) points [m] (exact: the AABB tree)."""
        p = np.ascontiguousarray(np.asarray(points, dtype=float).reshape(-1, 3))
        _, face, _ = self._tree.squared_distance(self.vertices, self.faces, p)
        return face

    def closest(self, points: ArrayLike) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Closest mesh points, distances, signs and faces.

        Parameters
        ----------
        points : (n, 3) [m].

        Returns
        -------
        closest : (n, 3) closest points [m]; distance : (n,) unsigned [m];
        pseudo_normal : (n, 3) unit pseudo-normal of the closest feature; face : (n,) face index.
        """
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        face = self.closest_faces(p)
        tri = self.vertices[self.faces[face]]  # (n, 3, 3)
        closest, reg = closest_on_triangles(p, tri[:, 0], tri[:, 1], tri[:, 2])
        dist2 = np.einsum("ij,ij->i", closest - p, closest - p)
        normal = self._face_normals[face].copy()
        for code, corner in ((_VA, 0), (_VB, 1), (_VC, 2)):
            sel = reg == code
            normal[sel] = self._vertex_normals[self.faces[face[sel], corner]]
        for code, edge in ((_EAB, 0), (_EBC, 1), (_ECA, 2)):
            sel = reg == code
            normal[sel] = self._edge_normals[face[sel], edge]
        return closest, np.sqrt(dist2), normal, face

    def signed_distance(self, points: ArrayLike) -> tuple[NDArray, NDArray]:
        """(n,) signed distance (> 0 on the side the normals point to) [m] and (n, 3) unit
        outward normal at the closest point."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        closest, dist, pseudo, _ = self.closest(p)
        offset = p - closest
        sign = np.where(np.einsum("ij,ij->i", offset, pseudo) < 0, -1.0, 1.0)
        d = sign * dist
        safe = dist > 1e-12
        normal = np.where(safe[:, None], offset / np.where(safe, d, 1.0)[:, None], pseudo)
        return d, normal


def closest_points_naive(vertices: ArrayLike, faces: ArrayLike, points: ArrayLike
                         ) -> tuple[NDArray, NDArray]:
    """Brute-force closest points over all faces: (n, 3) points and (n,) distances [m]."""
    v, f = np.asarray(vertices, float), np.asarray(faces)
    p = np.asarray(points, float).reshape(-1, 3)
    tri = v[f]
    q, _ = closest_on_triangles(p[:, None, :], tri[None, :, 0], tri[None, :, 1], tri[None, :, 2])
    d2 = np.einsum("ijk,ijk->ij", q - p[:, None, :], q - p[:, None, :])
    best = np.argmin(d2, axis=1)
    rows = np.arange(len(p))
    return q[rows, best], np.sqrt(d2[rows, best])
