"""Closed prism meshes over a rectangular grid: a height field on top, a flat backside at y = 0.

This is how the parametric inserts are meshed: the articular surface is ``y = h(x, z)`` on a
structured (x, z) grid, the backside is the same grid at y = 0, and vertical side walls join the
two rims, so the mesh is watertight with outward-facing triangles.
"""

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cosim.implant.insert import LATERAL, MEDIAL, NOT_ARTICULAR, Insert, InsertTopology

__all__ = ["graded_axis", "heightfield_prism"]


def graded_axis(breakpoints: ArrayLike, element_size: float) -> NDArray[np.float64]:
    """Grid coordinates through every breakpoint, uniform in each interval, spacing <= size.

    Parameters
    ----------
    breakpoints : increasing coordinates that must be grid lines [m].
    element_size : largest spacing [m].
    """
    b = np.unique(np.asarray(breakpoints, dtype=float))
    parts = [np.linspace(lo, hi, max(int(np.ceil((hi - lo) / element_size - 1e-9)), 1) + 1)[:-1]
             for lo, hi in zip(b[:-1], b[1:], strict=True)]
    return np.r_[np.concatenate(parts), b[-1]]


def heightfield_prism(x: ArrayLike, z: ArrayLike, height: ArrayLike
                      ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
    """Watertight triangle mesh of the solid 0 <= y <= height(x, z) over an (x, z) grid.

    Parameters
    ----------
    x : (nx,) increasing grid coordinates [m].
    z : (nz,) increasing grid coordinates [m].
    height : (nx, nz) top surface y > 0 at the grid nodes [m].

    Returns
    -------
    vertices : (2 nx nz, 3) top nodes first (row-major in x, then z), then the backside nodes [m].
    faces : (m, 3) outward (counter-clockwise seen from outside) triangles.
    top : (m,) True for the faces of the top (height-field) surface.
    """
    x, z, h = np.asarray(x, float), np.asarray(z, float), np.asarray(height, float)
    nx, nz = len(x), len(z)
    if h.shape != (nx, nz):
        raise ValueError(f"height must be (nx, nz) = {(nx, nz)}, got {h.shape}")
    gx, gz = np.meshgrid(x, z, indexing="ij")
    bottom = np.c_[gx.ravel(), np.zeros(gx.size), gz.ravel()]
    top = np.c_[gx.ravel(), h.ravel(), gz.ravel()]
    idx = np.arange(nx * nz).reshape(nx, nz)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    # (d - a) x (c - a) = e_z x (e_x + e_z) = +e_y: the top faces point up
    top_faces = np.r_[np.c_[a, d, c], np.c_[a, c, b]]
    n = nx * nz
    bottom_faces = top_faces[:, ::-1] + n
    ring = np.r_[idx[:, 0], idx[-1, 1:], idx[-2::-1, -1], idx[0, -2:0:-1]]
    r0, r1 = ring, np.roll(ring, -1)
    side_faces = np.r_[np.c_[r0, r1, r1 + n], np.c_[r0, r1 + n, r0 + n]]
    vertices = np.r_[top, bottom]
    p = vertices[side_faces]
    outward = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    centre = np.array([x.mean(), 0.0, z.mean()])
    if np.einsum("ij,ij->", outward, p.mean(axis=1) - centre) < 0:
        side_faces = side_faces[:, ::-1]
    faces = np.r_[top_faces, bottom_faces, side_faces]
    is_top = np.r_[np.ones(len(top_faces), bool), np.zeros(len(faces) - len(top_faces), bool)]
    return vertices, faces, is_top


def heightfield_insert(x: ArrayLike, z: ArrayLike, height: ArrayLike, name: str) -> Insert:
    """Closed insert over an (x, z) grid (:func:`heightfield_prism`): the top nodes are its
    articular surface, MEDIAL where z < 0 and LATERAL elsewhere; the bottom faces at y = 0 are
    its backside.

    Parameters
    ----------
    x, z : (nx,), (nz,) increasing grid coordinates [m].
    height : (nx, nz) articular surface y > 0 at the grid nodes [m].
    name : the insert's name.
    """
    vertices, faces, top = heightfield_prism(x, z, height)
    n_top = len(x) * len(z)
    comp = np.full(len(vertices), NOT_ARTICULAR, dtype=np.int8)
    comp[:n_top] = np.where(vertices[:n_top, 2] < 0, MEDIAL, LATERAL)
    backside = np.all(faces >= n_top, axis=1) & np.all(vertices[faces, 1] == 0.0, axis=1)
    return Insert(vertices, InsertTopology(faces, top, comp, backside), name=name)
