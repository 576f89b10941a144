"""Signed distance to a triangle mesh from a lazily filled grid: fast, C1 value and gradient.

Grid
----
A regular grid of spacing h over the mesh's bounding box grown by ``pad``. Each node holds the
exact signed point-triangle distance and outward normal of
:class:`~cosim.implant.proximity.MeshProximity`. Nodes are computed in blocks of ``BLOCK``³ the
first time a query needs one of them, so only the region the insert sweeps near the surface is
ever evaluated; every node value is the exact distance of that node, so the results do not
depend on the order of the queries.

Far field: a coarse level of every ``COARSE``-th node, filled lazily in blocks too. In a coarse
cell the 1-Lipschitz distance obeys ``max_c (d_c - |p - c|) <= d <= min_c (d_c + |p - c|)``
(c its corners), and
outside the mesh's box d is at least the distance to that box. Where these bounds prove a point
further than ``band`` from the surface, the bound is returned (outside: a lower bound, inside: an
upper bound) with the coarse gradient direction as normal: enough for contact (out of contact),
Lipschitz culling and gap bounds, which only need d from below there.

Paths: each cell has a state (not classified; smooth or kink, with or without the corners'
proof ``min_c |D_c| + √3 h <= band`` that all its points are in the band; smooth and never
beyond the band by the bounds; beyond the band), and one lookup of the query points' cell
states sends each point down one path: interpolation, a kink cell's sub-grid, the bounds (then
the interpolation or the sub-grid where they do not decide), or the general path (box,
far field, classification) for cells not seen before. After a general query, a smooth cell
whose box the bounds provably cannot put beyond the band (checked against every coarse cell
the box touches, at the distances of its corners from the cell's box) skips the far-field test,
and an unclassified cell all of whose points were beyond the band gets the bounds alone (a
guess, checked per point; a wrong one falls back to the general path). The distances are
those of the general path, bit for bit.

Interpolation
-------------
Cubic convolution (Keys 1981, IEEE Trans ASSP 29:1153, a = -1/2; Catmull-Rom) in each direction:

    d(p) = Σ_ijk w(u - i) w(v - j) w(s - k) D_ijk,
    w(t) = 3/2|t|³ - 5/2|t|² + 1 (|t| <= 1),  -1/2|t|³ + 5/2|t|² - 4|t| + 2 (1 < |t| < 2)

over the 4 x 4 x 4 nodes around p (u, v, s its grid coordinates). It interpolates the node
values, is C1, reproduces quadratics (error O(h³) on smooth fields), and the normal is the
normalised analytic gradient of the same sum. Inside one cell the sum is a tricubic polynomial
``Σ a_ijk x^i y^j z^k`` of the offsets (x, y, z) in [0, 1)³; its 64 coefficients
(``a = (C ⊗ C ⊗ C) D`` with C the 4 x 4 Catmull-Rom basis matrix) are computed once per cell,
the first time a query classifies it, and stored contiguously, so a query gathers one row of 64
values and evaluates the polynomial and its gradient by Horner's rule; a query in a cell
already known to lie in the band and to be smooth takes this path alone, and one in a cell
known to lie in the band with a kink goes straight to that cell's sub-grid (below).

Kinks and the tolerance
-----------------------
Across a kink of angle θ (a facet edge, a sharp edge of the component, the medial axis) the
cubic convolution at spacing h errs by up to ``3/16 θ h`` (the largest error of Catmull-Rom
weights on ``max(0, x - a)`` over the kink's place a, at unit spacing); a kink of angle θ
between two nodes makes a second difference of the exact node normals along a grid line of
about θ (a smooth field of radius R about (h / R)²). So a cell is a kink cell when a second
difference of the normals of its 64 nodes exceeds ``max_normal_kink = tolerance / (3/16 h)``.
The test takes the largest component of the second difference, which a kink oblique to the
grid shows smaller: along a cube diagonal the error per unit of the test is about 0.22 h
instead of 3/16 h, so ``tolerance`` can be exceeded by up to about 18 % across such a kink.

A kink cell is refined on a sub-grid of spacing h / SUB: in each sub-cell the field is the tricubic
Hermite interpolant (value, gradient and mixed derivatives at the 8 corners; cubic Hermite in
``(f(0), f'(0), f(1), f'(1))`` in each direction) of data held at the sub-nodes, evaluated from the
8 corners' data (:func:`~cosim.implant.grid_kernels.hermite_corners`). A sub-node that only kink
cells hold carries the exact distance and gradient (the exact normal) with mixed derivatives 0
(exact where a face is the closest feature; over a vertex or an edge the field is spherical or
cylindrical, an error of a fraction of a micrometre at the default tolerance); one on a face, edge
or corner shared with any other cell carries the value, gradient and mixed derivatives of the grid's
interpolant T there (continuous across cells: T is C1 and its mixed first derivatives ``Σ w'(x)
w'(y) w(z) D`` are continuous too; taken from the lowest holding cell's polynomial). The Hermite
interpolant on a face depends on its 4 corners' data only, and reproduces T where they are T's (a
bicubic on the face, its normal derivative too), so the refined field meets T, value and gradient,
on every face where a kink cell meets a smooth one, and two kink cells share their face's sub-nodes:
C1 across cells, sub-cells and their faces. Across a kink of angle θ the Hermite interpolant errs by
up to ``HERMITE_KINK_ERROR θ h / SUB`` per unit of the sub-cells' kink test below (4/27 ≈ 0.148
along a grid line; up to about 0.178 for a kink plane oblique to the grid that just cuts off a
corner). A kink cell's 26 neighbours are classified before its sub-nodes are filled, so the values
do not depend on the order of the queries. The sub-nodes lie on one global lattice of spacing h /
SUB, stored in pages of PAGE³ allocated when a sub-cell first needs one of them: neighbouring kink
cells share the sub-nodes of their common faces, each evaluated once. The SUB³ sub-cells are
classified as they are reached: a sub-cell is smooth when the exact normals at its 8 corners differ
by at most ``max_sub_kink`` (Euclidean norm, along its 12 edges; ``tolerance / (HERMITE_KINK_ERROR h
/ SUB)``, at most ``MAX_SUB_KINK``), and a query in one that fails (the kink itself, within about h
/ SUB, or the sign flip behind an open patch's rim, sharp edges) gets the exact distance. The field
does step where such a sub-cell meets an interpolated one, by the interpolation error there (at most
about the tolerance; on the JW and DM femurs about 1-4 % of the points in the band lie in such
sub-cells, docs/implants.md).

Potential pitfalls: a faceted mesh has a kink at every edge (θ its dihedral angle), so a small
``tolerance`` refines most cells of a coarse mesh's band and the first queries there pay for
their sub-nodes (docs/implants.md measures it). Several kinks within one stencil add their
errors.
Beyond the band the value is a bound, not the distance. The first queries in a new region pay
for the exact evaluation of its blocks. The coefficients take 512 bytes per classified cell
(tens of MB for a gait cycle's sweep of a femur at h = 0.4 mm), a kink cell 2 kB (its
sub-cells' slots) once queried, a page of sub-nodes 256 bytes and 70 bytes per filled one, a
smooth sub-cell 32 bytes (at the default tolerance about 0.8 GB of arrays after one ISO 14243-1
cycle of the JW femur, growing in each epoch of a study whose worn insert sweeps new sub-cells:
docs/implants.md); the arrays grow in place (their pages remapped, not copied).
"""

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cosim.implant.grid_kernels import hermite_corners, lipschitz_bounds, tricubic_rows
from cosim.implant.proximity import MeshProximity, closest_points_naive

__all__ = ["DEFAULT_TOLERANCE", "DistanceGrid", "signed_distance_naive"]

KINK_ERROR = 3 / 16  # largest Catmull-Rom error across a kink of unit angle, unit spacing
HERMITE_KINK_ERROR = 0.18  # the same of the sub-cells' Hermite interpolation (module docstring)
DEFAULT_TOLERANCE = 2.5e-6  # [m]: the JW and DM femurs within 5 µm in the band (docs/implants.md)
MAX_SUB_KINK = 0.5  # a sub-cell whose normals turn more (a sign flip, a sharp edge) is exact

BLOCK = 4
COARSE = 4  # the far-field level has every COARSE-th node
SUB = 8  # a kink cell is refined SUB times per axis (at its first query)
PAGE = 4  # sub-nodes are stored in pages of PAGE³ on the global sub-grid, allocated when used
_PAGE_STRIDES = np.array([PAGE * PAGE, PAGE, 1])
_SPAN = BLOCK * SUB // PAGE  # pages per axis of a block of cells
_SPAN_STRIDES = np.array([_SPAN * _SPAN, _SPAN, 1])
_STENCIL = np.arange(-1, 3)
_CORNERS = np.array(list(np.ndindex(2, 2, 2)))
_SIGN = np.where(_CORNERS == 1, 1.0, -1.0) / 4  # trilinear gradient at the cell centre x H
_OFFSETS = np.stack(np.meshgrid(_STENCIL, _STENCIL, _STENCIL, indexing="ij"), -1).reshape(-1, 3)
_SUB_CELLS = np.array(list(np.ndindex(SUB, SUB, SUB)))  # a kink cell's sub-cells, row-major
_NEIGHBOURS = np.array([o for o in np.ndindex(3, 3, 3) if o != (1, 1, 1)]) - 1
_EDGES = np.array([(a, b) for a in range(8) for b in range(a + 1, 8)
                   if bin(a ^ b).count("1") == 1])  # the 12 edges of a cell, as _CORNERS pairs
_JET = np.array(list(np.ndindex(2, 2, 2)))  # a sub-node's 8 data: ∂^(a+b+c) / ∂x^a ∂y^b ∂z^c
# per cell: 0 not classified, 1 smooth, 2 kink, + 2 when its corners prove |d| <= band; 5 a
# smooth cell none of whose points the bounds can put beyond the band (interpolated like 3), 7
# such a kink cell (its sub-grid, like 4); 6 an unclassified cell whose points queried so far
# were all beyond the band (checked per point); the points of 1, 2 and 6 get the bounds
# first, then 1 the interpolation, 2 the sub-grid
_UNKNOWN, _SMOOTH, _KINK, _SMOOTH_BAND, _KINK_BAND, _SMOOTH_NEAR, _FAR, _KINK_NEAR = range(8)
_KINKS = np.zeros(8, dtype=bool)  # per state: a kink cell
_KINKS[[_KINK, _KINK_BAND, _KINK_NEAR]] = True
_INTERPOLATE, _IN_KINK, _BOUND, _GENERAL = range(4)
_PATH = np.array([_GENERAL, _BOUND, _BOUND, _INTERPOLATE, _IN_KINK, _INTERPOLATE, _BOUND,
                  _IN_KINK], dtype=np.int8)  # the query path of each cell state
_MARGIN = 1e-9  # [m] a cell is promoted to 5, 6 or 7 only this far clear of the band's edge
Array = NDArray[np.float64]


def _catmull_rom(v: Array, axis: int) -> Array:
    """Power-basis coefficients ``c_m`` (m = 0..3, along ``axis``) of the cubic convolution
    through the nodes at -1, 0, 1, 2 of ``v`` along ``axis`` (length 4):
    ``Σ_m c_m t^m = Σ_i w(t - i) v_i`` for t in [0, 1) (the Catmull-Rom basis matrix)."""
    a, b, c, d = np.moveaxis(v, axis, 0)
    return np.moveaxis(np.stack([b, 0.5 * (c - a), a - 2.5 * b + 2.0 * c - 0.5 * d,
                                 0.5 * (d - a) + 1.5 * (b - c)]), 0, axis)


def _tricubic_jets(coef: Array, t: Array) -> Array:
    """(n, 8) derivatives ``∂^(a+b+c) P / ∂x^a ∂y^b ∂z^c`` (a, b, c in {0, 1}, column
    ``4 a + 2 b + c``; per grid unit) of the tricubic polynomials ``coef`` (n, 64) (rows as in
    :func:`~cosim.implant.grid_kernels.tricubic_rows`) at their (n, 3) cell offsets t."""
    powers = np.arange(4)

    def basis(s):  # (n, 2, 4): the powers s^i and their derivatives i s^(i - 1)
        return np.stack([s[:, None] ** powers,
                         powers * s[:, None] ** np.maximum(powers - 1, 0)], axis=1)

    jets = np.einsum("nkji,nai,nbj,nck->nabc", coef.reshape(-1, 4, 4, 4), basis(t[:, 0]),
                     basis(t[:, 1]), basis(t[:, 2]))
    return jets.reshape(-1, 8)


class DistanceGrid:
    """Signed distance of a triangle mesh by cubic convolution of exact node values.

    A cache: node blocks are filled on first use (see the module docstring); one instance per
    femoral mesh and process.

    Parameters
    ----------
    exact : the mesh's exact signed distance (its vertices and faces define the grid box).
    spacing : h, the node spacing [m].
    pad : growth of the mesh's bounding box on every side [m].
    band : half width of the band around the surface where the distance is interpolated;
        beyond it a bound is returned (see the module docstring) [m].
    tolerance : the interpolation error allowed across one kink, ``3/16 θ h`` (module
        docstring): it sets the kink tests ``max_normal_kink = tolerance / (3/16 h)`` of the
        cells and ``max_sub_kink`` of the sub-cells [m].
    """

    def __init__(self, exact: MeshProximity, spacing: float = 0.4e-3, band: float = 2e-3,
                 pad: float = 5e-3, tolerance: float = DEFAULT_TOLERANCE):
        if spacing <= 0 or band <= 0 or pad < band or tolerance <= 0:
            raise ValueError("spacing, band and tolerance must be positive, pad >= band")
        self.exact = exact
        self.spacing = float(spacing)
        self.tolerance = float(tolerance)
        self.max_normal_kink = tolerance / (KINK_ERROR * spacing)
        self.max_sub_kink = min(MAX_SUB_KINK, tolerance / (HERMITE_KINK_ERROR * spacing / SUB))
        lo = exact.vertices.min(axis=0) - pad - 2 * spacing
        hi = exact.vertices.max(axis=0) + pad + 2 * spacing
        n_blocks = np.ceil((hi - lo) / (spacing * BLOCK)).astype(np.int64)
        self.origin = lo
        self.shape = n_blocks * BLOCK
        self.band = float(band)
        self._values = np.zeros(tuple(self.shape))  # zeros: pages are allocated when filled
        self._normals = np.zeros((*self.shape, 3), dtype=np.float32)
        self._filled = np.zeros(tuple(n_blocks), dtype=bool)
        self._cell_state = np.zeros(tuple(self.shape), dtype=np.int8)  # _UNKNOWN ... _FAR
        self._cell_state.flat[0] = _FAR  # where the points outside the grid look (far by box)
        # per smooth cell: 1 + its row in _coef (the tricubic coefficients); per kink cell:
        # 1 + its row in _kink_cells (its coefficients' row in _coef, its flat index, its
        # sub-grid's row or -1 before its first query there); 0 before
        self._slot = np.zeros(tuple(self.shape), dtype=np.int32)
        self._coef = np.empty((0, 64))
        self._n_coef = 0
        self._kink_cells = np.empty((0, 3), dtype=np.int64)
        self._n_kink = 0
        # per sub-grid (its row; the kink cell's row in _sub_owner): per sub-cell 0 not
        # classified, -1 a kink, else 1 + its row in _sub_corners (its 8 corners' rows in
        # _sub_data and _sub_normals)
        self._sub_owner = np.empty(0, dtype=np.int64)
        self._n_sub = 0
        self._sub_slot = np.empty((0, SUB**3), dtype=np.int32)
        self._sub_corners = np.empty((0, 8), dtype=np.int32)
        self._n_smooth_sub = 0
        # the sub-nodes (spacing h / SUB, one global lattice shared by all kink cells, filled
        # as sub-cells are classified): per page of PAGE³ of them, 1 + its row in _sub_index
        # (0 before its first sub-node is needed), there per sub-node 1 + its row in
        # _sub_data and _sub_normals (0 before it is filled): its 8 Hermite data (_node_data)
        # and the exact normal (for the kink test)
        # (two levels: per block of BLOCK³ cells 1 + its row in _page_table, there 1 + the
        # row in _sub_index of each of its _SPAN³ pages, so that only blocks holding sub-nodes
        # take memory)
        self._page_block = np.zeros(tuple(self.shape // BLOCK), dtype=np.int32)
        self._block_strides = np.array([self.shape[1] * self.shape[2] // BLOCK**2,
                                        self.shape[2] // BLOCK, 1])
        self._page_table = np.empty((0, _SPAN**3), dtype=np.int32)
        self._n_page_blocks = 0
        self._n_pages = 0
        self._sub_index = np.empty((0, PAGE**3), dtype=np.int32)
        self._n_sub_nodes = 0
        self._sub_data = np.empty((0, 8))
        self._sub_normals = np.empty((0, 3), dtype=np.float16)
        # the coarse level: every COARSE-th node, filled in blocks of BLOCK nodes too
        n_coarse_blocks = np.ceil((self.shape // COARSE + 1) / BLOCK).astype(np.int64)
        self._coarse = np.zeros(tuple(n_coarse_blocks * BLOCK))
        self._coarse_filled = np.zeros(tuple(n_coarse_blocks), dtype=bool)
        self._coarse_ready = np.zeros(self._coarse.shape, dtype=bool)  # cell's corners filled
        self._mesh_box = np.stack([exact.vertices.min(axis=0), exact.vertices.max(axis=0)])
        cs = self._coarse.shape
        self._coarse_offsets = (_CORNERS[:, 0] * cs[1] + _CORNERS[:, 1]) * cs[2] + _CORNERS[:, 2]
        self._strides = np.array([self.shape[1] * self.shape[2], self.shape[2], 1])
        self._offsets = _OFFSETS @ self._strides

    @property
    def n_filled_blocks(self) -> int:
        """Blocks evaluated so far."""
        return int(self._filled.sum())

    def _fill(self, blocks: NDArray[np.int64], coarse: bool = False) -> None:
        """Evaluate the (b, 3) blocks of the fine (or coarse) level exactly."""
        local = np.stack(np.meshgrid(*[np.arange(BLOCK)] * 3, indexing="ij"), -1).reshape(-1, 3)
        nodes = (blocks[:, None, :] * BLOCK + local[None]).reshape(-1, 3)
        step = self.spacing * (COARSE if coarse else 1)
        d, n = self.exact.signed_distance(self.origin + nodes * step)
        i, j, k = nodes.T
        if coarse:
            self._coarse[i, j, k] = d
            self._coarse_filled[tuple(blocks.T)] = True
            return
        self._values[i, j, k] = d
        self._normals[i, j, k] = n
        self._filled[tuple(blocks.T)] = True

    def _ensure_filled(self, lo: NDArray[np.int64], hi: NDArray[np.int64], coarse: bool = False
                       ) -> None:
        """Fill the blocks that hold the nodes from (n, 3) ``lo`` to ``hi`` (at most one block
        apart per axis) of the fine or coarse level."""
        filled = self._coarse_filled if coarse else self._filled
        nb = np.array(filled.shape)
        lo, hi = lo // BLOCK, hi // BLOCK
        bx = np.stack([lo[:, 0], hi[:, 0]], 1)[:, :, None, None] * (nb[1] * nb[2])
        by = np.stack([lo[:, 1], hi[:, 1]], 1)[:, None, :, None] * nb[2]
        bz = np.stack([lo[:, 2], hi[:, 2]], 1)[:, None, None, :]
        ids = (bx + by + bz).ravel()
        done = filled.ravel()[ids]
        if not done.all():
            missing = np.unique(ids[~done])
            self._fill(np.stack(np.unravel_index(missing, filled.shape), axis=1), coarse)

    def _far_field(self, p: Array) -> tuple[Array, Array, Array, NDArray[np.bool_]]:
        """Lipschitz bounds of the distance at each point, ``max_c d_c - |p - c|`` and
        ``min_c d_c + |p - c|`` over the 8 corner nodes c of its coarse cell, those corners'
        values d_c, and which points the coarse level covers; (n,), (n,), (n, 8), (n,)."""
        cells = self.shape // COARSE  # coarse cells per axis
        g = (p - self.origin) / (COARSE * self.spacing)
        cell = np.floor(g).astype(np.int64)
        covered = np.all((cell >= 0) & (cell < cells), axis=1)
        cell = np.clip(cell, 0, cells - 1)
        cs = self._coarse.shape
        base = (cell[:, 0] * cs[1] + cell[:, 1]) * cs[2] + cell[:, 2]
        new = ~self._coarse_ready.ravel()[base]
        if new.any():
            self._ensure_filled(cell[new], cell[new] + 1, coarse=True)
            self._coarse_ready.ravel()[base[new]] = True
        dc = self._coarse.ravel()[base[:, None] + self._coarse_offsets[None]]  # (n, 8)
        side = COARSE * self.spacing
        lower, upper = lipschitz_bounds(dc, (g - cell) * side, side)
        return lower, upper, dc, covered

    def _smooth(self, flat: NDArray[np.int64]) -> NDArray[np.bool_]:
        """(n,) whether the interpolation may be used in each cell (flat node index of its
        lower corner; classified once per cell, when its coefficients are stored)."""
        state = self._cell_state.ravel()[flat]
        unknown = state == _UNKNOWN
        if unknown.any():
            new = np.unique(flat[unknown])
            node = new[:, None] + self._offsets[None]
            nrm = self._normals.reshape(-1, 3)[node].reshape(-1, 4, 4, 4, 3)
            kink = np.zeros(len(nrm))
            for axis in (1, 2, 3):
                second = np.diff(nrm, n=2, axis=axis)
                kink = np.maximum(kink, np.abs(second).reshape(len(nrm), -1).max(axis=1))
            values = self._values.ravel()[node].reshape(-1, 4, 4, 4)
            corners = values[:, 1:3, 1:3, 1:3]
            core = np.abs(corners).reshape(len(node), -1).min(axis=1) \
                + np.sqrt(3.0) * self.spacing <= self.band
            smooth = kink <= self.max_normal_kink
            self._cell_state.ravel()[new] = np.where(smooth, 1, 2) + 2 * core
            coef = values
            for axis in (1, 2, 3):
                coef = _catmull_rom(coef, axis)
            rows = self._append_coef(coef.transpose(0, 3, 2, 1).reshape(-1, 64))
            self._slot.ravel()[new[smooth]] = rows[smooth]
            if not smooth.all():
                self._store_kinks(new[~smooth], rows[~smooth] - 1)
            state = self._cell_state.ravel()[flat]
        return (state == _SMOOTH) | (state == _SMOOTH_BAND) | (state == _SMOOTH_NEAR)

    def _grow(self, name: str, end: int, least: int = 4096) -> None:
        """Room for ``end`` rows in the array attribute ``name`` (zero beyond the rows in
        use): grown to at least 9/8 of its length (and ``least`` rows) in place, so that the
        allocator remaps its pages (no copy, no second array at the peak), or into a copy
        where numpy sees another reference to it (a view; a profiler's bound method)."""
        a = self.__dict__.pop(name)
        shape = (max(end, len(a) + len(a) // 8, least), *a.shape[1:])
        try:
            if end > len(a):
                a.resize(shape)
        except ValueError:
            grown = np.zeros(shape, dtype=a.dtype)
            grown[:len(a)] = a
            a = grown
        finally:
            setattr(self, name, a)

    def _append_coef(self, coef: Array) -> NDArray[np.int64]:
        """Append (m, 64) tricubic coefficients to ``_coef``; their rows + 1."""
        end = self._n_coef + len(coef)
        self._grow("_coef", end)
        self._coef[self._n_coef:end] = coef
        rows = np.arange(self._n_coef + 1, end + 1)
        self._n_coef = end
        return rows

    def _store_kinks(self, cells: NDArray[np.int64], coef_rows: NDArray[np.int64]) -> None:
        """Give each of the m kink cells (flat lower-corner node indices) a row: its
        coefficients' row in ``_coef`` (its sub-grid comes with its first query there)."""
        end = self._n_kink + len(cells)
        self._grow("_kink_cells", end)
        self._kink_cells[self._n_kink:end] = np.stack(
            [coef_rows, cells, np.full(len(cells), -1)], axis=1)
        self._slot.ravel()[cells] = np.arange(self._n_kink + 1, end + 1)
        self._n_kink = end

    def _in_grid(self, cell: NDArray[np.int64]) -> NDArray[np.bool_]:
        """(n,) whether each of the (n, 3) cells has its whole 4³ stencil in the grid."""
        return np.all((cell >= 1) & (cell <= self.shape - 3), axis=1)

    def _classify(self, cell: NDArray[np.int64]) -> None:
        """Classify the (n, 3) cells not classified yet (also those guessed beyond the band)
        that have a full stencil in the grid."""
        valid = self._in_grid(cell)
        flat = np.where(valid, cell @ self._strides, -1)
        state = self._cell_state.ravel()[np.maximum(flat, 0)]
        new = valid & ((state == _UNKNOWN) | (state == _FAR))
        if new.any():
            self._cell_state.ravel()[flat[new]] = _UNKNOWN
            self._ensure_filled(cell[new] - 1, cell[new] + 2)
            self._smooth(np.unique(flat[new]))

    def _is_kink(self, cell: NDArray[np.int64]) -> NDArray[np.bool_]:
        """(n,) whether each of the (n, 3) cells is a kink cell of the grid."""
        valid = self._in_grid(cell)
        state = self._cell_state.ravel()[np.where(valid, cell @ self._strides, 0)]
        return valid & _KINKS[state]

    def _node_data(self, index: NDArray[np.int64], d: Array, normal: Array) -> Array:
        """(n, 8) Hermite data (``_JET`` order, per sub-spacing) of the sub-nodes at (n, 3)
        sub-grid indices (spacing h / SUB) with exact distances d and normals: the exact
        value and gradient (the normal; mixed derivatives 0, exact in a face region) where
        every cell holding the sub-node (1 to 8) is a kink cell, else those of the grid's
        interpolant T (its lowest cell's polynomial; T's value, gradient and mixed derivatives
        are continuous across cells), so that the refined field meets T with its value and
        gradient on every face where a kink cell meets another cell."""
        hi = index // SUB  # the cells holding the sub-node: lo or hi per axis
        lo = hi - (index % SUB == 0)
        exact = self._is_kink(hi)
        shared = np.flatnonzero(exact & np.any(lo != hi, axis=1))
        for pick in _CORNERS:
            exact[shared] &= self._is_kink(np.where(pick == 1, hi[shared], lo[shared]))
        data = np.zeros((len(index), 8))
        data[:, 0] = d
        data[:, [4, 2, 1]] = normal * (self.spacing / SUB)
        b = np.flatnonzero(~exact)
        if len(b):
            cell = np.where(lo[b] >= 1, lo[b], hi[b])  # per axis: a cell in the grid
            rows = self._coef_rows(cell @ self._strides)
            jets = _tricubic_jets(self._coef[rows], index[b] / SUB - cell)
            data[b] = jets / float(SUB) ** _JET.sum(axis=1)  # per grid unit -> per sub-spacing
        return data

    def _coef_rows(self, flat: NDArray[np.int64]) -> NDArray[np.int64]:
        """Rows in ``_coef`` of the polynomials of classified cells (flat lower-corner
        indices)."""
        state = self._cell_state.ravel()[flat]
        slot = self._slot.ravel()[flat] - 1
        assert (slot >= 0).all(), "a cell's polynomial is needed before it is classified"
        kink = _KINKS[state]
        return np.where(kink, self._kink_cells[np.where(kink, slot, 0), 0], slot)

    def _sub_rows(self, t: Array, flat: NDArray[np.int64]
                  ) -> tuple[NDArray[np.int64], Array, NDArray[np.bool_]]:
        """For (n, 3) points at offsets t in kink cells (flat lower-corner indices): the
        ``_sub_corners`` row of each one's sub-cell (classified here on first use), its (n, 3)
        offset in that sub-cell, and whether the sub-cell is smooth (else the row is
        meaningless and the point is evaluated exactly)."""
        u = t * SUB
        sub = np.minimum(np.floor(u).astype(np.int64), SUB - 1)
        row = self._slot.ravel()[flat] - 1
        grid_row = self._kink_cells[row, 2]
        if (grid_row < 0).any():
            self._add_sub_grids(np.unique(row[grid_row < 0]))
            grid_row = self._kink_cells[row, 2]
        key = grid_row * SUB**3 + sub @ np.array([SUB * SUB, SUB, 1])
        slot = self._sub_slot.ravel()[key]
        if (slot == 0).any():
            self._classify_sub_cells(np.unique(key[slot == 0]))
            slot = self._sub_slot.ravel()[key]
        return slot - 1, u - sub, slot > 0

    def _sub_nodes(self, index: NDArray[np.int64]) -> NDArray[np.int64]:
        """Rows of ``_sub_index.ravel()`` of the sub-nodes at (..., 3) global sub-grid
        indices, allocating the pages not used before (their sub-nodes not filled)."""
        page = index // PAGE
        block = self._allocated("_page_block", (page // _SPAN) @ self._block_strides,
                                "_page_table", "_n_page_blocks", 64)
        row = self._allocated("_page_table", block * _SPAN**3 + (page % _SPAN) @ _SPAN_STRIDES,
                              "_sub_index", "_n_pages", 256)
        return row * PAGE**3 + (index % PAGE) @ _PAGE_STRIDES

    def _allocated(self, table: str, keys: NDArray[np.int64], rows: str, count: str,
                   least: int) -> NDArray[np.int64]:
        """The rows (from 0) that the flat entries ``keys`` of the array attribute ``table``
        name (1 + row, 0 none yet) in the array attribute ``rows``, those without one given new
        rows (zero) there; ``count`` the attribute counting its rows in use."""
        row = getattr(self, table).ravel()[keys]
        if (row == 0).any():
            new = np.unique(keys[row == 0])
            used = getattr(self, count)
            self._grow(rows, used + len(new), least=least)
            getattr(self, table).ravel()[new] = np.arange(used + 1, used + len(new) + 1)
            setattr(self, count, used + len(new))
            row = getattr(self, table).ravel()[keys]
        return row.astype(np.int64) - 1

    def _add_sub_grids(self, rows: NDArray[np.int64]) -> None:
        """Room for the sub-grids of the kink cells ``rows``, once their 26 neighbours are
        classified (their states decide which data the sub-nodes they share carry)."""
        corner = np.stack(np.unravel_index(self._kink_cells[rows, 1], tuple(self.shape)), 1)
        self._classify((corner[:, None, :] + _NEIGHBOURS[None]).reshape(-1, 3))
        end = self._n_sub + len(rows)
        self._grow("_sub_slot", end, least=64)
        self._grow("_sub_owner", end)
        self._sub_owner[self._n_sub:end] = rows
        self._kink_cells[rows, 2] = np.arange(self._n_sub, end)
        self._n_sub = end

    def _in_kinks(self, p: Array, t: Array, flat: NDArray[np.int64]) -> tuple[Array, Array]:
        """Signed distance and normal at (n, 3) points in kink cells (flat lower-corner
        indices, (n, 3) offsets t in the cell): the Hermite interpolant of the point's sub-cell
        (spacing h / SUB) where it passes the kink test, else the exact distance."""
        rows, t_sub, smooth = self._sub_rows(t, flat)
        d = np.empty(len(p))
        normal = np.empty((len(p), 3))
        s, e = np.flatnonzero(smooth), np.flatnonzero(~smooth)
        if len(s):
            d[s], normal[s] = hermite_corners(self._sub_data, self._sub_corners[rows[s]],
                                              np.ascontiguousarray(t_sub[s]))
        if len(e):
            d[e], normal[e] = self.exact.signed_distance(p[e])
        return d, normal

    def _classify_sub_cells(self, keys: NDArray[np.int64]) -> None:
        """Classify the sub-cells ``row * SUB³ + sub`` of sub-grids: fill their 8 corner
        sub-nodes (the exact normal and the data of :meth:`_node_data`: the same point always
        gets the same values), apply the kink test to the exact normals (the largest
        difference along the 12 edges), and store the corners' rows of the smooth
        ones."""
        row, sub = np.divmod(keys, SUB**3)
        corner = np.stack(np.unravel_index(self._kink_cells[self._sub_owner[row], 1],
                                           tuple(self.shape)), 1)
        index = (corner * SUB + _SUB_CELLS[sub])[:, None, :] + _CORNERS[None]  # (m, 8, 3)
        slot = self._sub_nodes(index)  # into _sub_index.ravel()
        node = self._sub_index.ravel()[slot] - 1  # into _sub_data, -1 not filled
        empty = node < 0
        need, first = np.unique(slot[empty], return_index=True)
        if len(need):
            index = index[empty][first]  # on the sub-grid: one value per point
            d, n = self.exact.signed_distance(self.origin + index * (self.spacing / SUB))
            end = self._n_sub_nodes + len(need)
            self._grow("_sub_data", end, least=16384)
            self._grow("_sub_normals", end, least=16384)
            self._sub_data[self._n_sub_nodes:end] = self._node_data(index, d, n)
            self._sub_normals[self._n_sub_nodes:end] = n
            self._sub_index.ravel()[need] = np.arange(self._n_sub_nodes + 1, end + 1)
            self._n_sub_nodes = end
            node = self._sub_index.ravel()[slot] - 1
        nrm = self._sub_normals[node].astype(np.float64)  # (m, 8, 3)
        turn = nrm[:, _EDGES[:, 0]] - nrm[:, _EDGES[:, 1]]
        smooth = np.sqrt((turn * turn).sum(axis=2)).max(axis=1) <= self.max_sub_kink
        slot = np.full(len(keys), -1, dtype=np.int32)
        end = self._n_smooth_sub + int(smooth.sum())
        self._grow("_sub_corners", end, least=16384)
        self._sub_corners[self._n_smooth_sub:end] = node[smooth]
        slot[smooth] = np.arange(self._n_smooth_sub + 1, end + 1)
        self._n_smooth_sub = end
        self._sub_slot.ravel()[keys] = slot

    def signed_distance(self, points: ArrayLike) -> tuple[Array, Array]:
        """(n,) signed distance [m] (> 0 outside) and (n, 3) unit outward normal (the normalised
        gradient of the interpolant) at (n, 3) points [m]; where the coarse level proves a point
        further than ``band`` from the surface, a lower (outside) or upper (inside) bound of
        the distance instead (see the module docstring). One lookup of the points' cell
        states sends each point down one path (interpolation, a kink cell's sub-grid, the
        bounds, or :meth:`_general`)."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        g = (p - self.origin) / self.spacing
        cell = np.floor(g).astype(np.int64)
        in_grid = self._in_grid(cell)
        cells = np.where(in_grid, cell @ self._strides, 0)  # cell 0 is _FAR
        path = _PATH[self._cell_state.ravel()[cells]]
        ready = path == _INTERPOLATE
        if ready.all():
            return self._interpolate(cells, g - cell)
        d = np.empty(len(p))
        normal = np.empty((len(p), 3))
        t = g - cell
        rows = self._slot.ravel()[cells] - 1
        interpolated = ready.copy()
        kink = path == _IN_KINK  # a kink whose corners prove |d| <= band: what _general gives
        rest = path == _GENERAL
        bound = np.flatnonzero(path == _BOUND)
        if len(bound):
            d[bound], normal[bound], decided = self._bounds(p[bound])
            undecided = bound[~decided]
            if len(undecided):  # as _general: interpolated in a smooth cell, sub-grid in a kink
                state = self._cell_state.ravel()[cells[undecided]]
                interpolated[undecided[state == _SMOOTH]] = True
                kink[undecided[state == _KINK]] = True
                wrong = undecided[state == _FAR]  # the guess of a _FAR cell was wrong there
                self._cell_state.ravel()[cells[wrong[in_grid[wrong]]]] = _UNKNOWN
                rest[wrong] = True
        i = np.flatnonzero(interpolated)
        if len(i):
            d[i], normal[i] = self._interpolate_rows(rows[i], t[i])
        k = np.flatnonzero(kink)
        if len(k):
            d[k], normal[k] = self._in_kinks(p[k], t[k], cells[k])
        rest = np.flatnonzero(rest)
        if len(rest):
            d[rest], normal[rest] = self._general(p[rest], g[rest], cell[rest], in_grid[rest],
                                                  cells[rest])
        return d, normal

    def _bounds(self, p: Array, skip: NDArray[np.bool_] | None = None
                ) -> tuple[Array, Array, NDArray[np.bool_]]:
        """The bounds of the distance at (n, 3) points beyond the band (module docstring): the
        distance to the mesh's box where that exceeds ``band``, else the coarse level's
        Lipschitz bound where it proves ``|d| > band`` (not tried at the points ``skip``), with
        their normals, and which points they decide (the others' values are meaningless)."""
        d = np.empty(len(p))
        normal = np.empty((len(p), 3))
        gap = np.maximum(self._mesh_box[0] - p, 0) + np.minimum(self._mesh_box[1] - p, 0)
        box = np.linalg.norm(gap, axis=1)  # distance to the mesh's box: a lower bound
        far = box > self.band
        normal[far] = -gap[far] / box[far, None]
        d[far] = box[far]
        rest = np.flatnonzero(~far if skip is None else ~far & ~skip)
        if len(rest):
            lower, upper, dc, covered = self._far_field(p[rest])
            decided = covered & ((lower > self.band) | (upper < -self.band))
            sel = rest[decided]
            d[sel] = np.where(lower[decided] > self.band, lower[decided], upper[decided])
            grad = dc[decided] @ _SIGN  # the trilinear gradient at the coarse cell's centre
            normal[sel] = grad / np.maximum(np.linalg.norm(grad, axis=1), 1e-300)[:, None]
            far[sel] = True
        return d, normal, far

    def _general(self, p: Array, g: Array, cell: NDArray[np.int64], in_grid: NDArray[np.bool_],
                 cells: NDArray[np.int64]) -> tuple[Array, Array]:
        """:meth:`signed_distance` of points outside the cells known to be smooth and in the
        band: box and far-field bounds, classification, interpolation or the exact distance;
        then the cells are promoted where the bounds decide all their points alike
        (:meth:`_promote`)."""
        state = self._cell_state.ravel()[cells]
        # a cell whose corners prove |d| <= band needs no far-field test (it cannot decide)
        d, normal, far = self._bounds(p, in_grid & ((state == _SMOOTH_BAND) |
                                                    (state == _KINK_BAND)))
        inside = ~far & in_grid
        idx = np.flatnonzero(inside)
        if len(idx):
            c = cell[idx]
            flat = cells[idx]
            new = self._cell_state.ravel()[flat] == _UNKNOWN  # a classified cell is filled
            if new.any():
                self._ensure_filled(c[new] - 1, c[new] + 2)
            smooth = self._smooth(flat)
            s = idx[smooth]
            d[s], normal[s] = self._interpolate(flat[smooth], g[s] - c[smooth])
            inside[idx[~smooth]] = False
        exact = ~(far | inside)
        kink = exact & in_grid
        if kink.any():
            d[kink], normal[kink] = self._in_kinks(p[kink], g[kink] - cell[kink],
                                                   cells[kink])
        exact &= ~kink
        if exact.any():
            d[exact], normal[exact] = self.exact.signed_distance(p[exact])
        self._promote(cells[in_grid], far[in_grid])
        return d, normal

    def _promote(self, flat: NDArray[np.int64], far: NDArray[np.bool_]) -> None:
        """Give cells a state that sends their next queries down one path, from the general
        path's points (flat lower-corner indices of their cells, in the grid) and which of
        them the bounds decided (``far``): an unclassified cell all of whose points were
        beyond the band becomes _FAR (a guess checked per point: a wrong one costs a general
        query, and the cell is then classified), a smooth or kink cell none of whose points
        the bounds can put beyond the band _SMOOTH_NEAR or _KINK_NEAR (proven, below, so that
        its points get the interpolation or the sub-grid the general path gives them).

        Proof for _SMOOTH_NEAR and _KINK_NEAR: a point of the cell lies in the cell's box B
        (up to rounding, covered by ``_MARGIN``) and in a coarse cell C, one of the at most 2
        per axis that B touches; then ``lower <= max_c (d_c - dist(c, B))`` and
        ``upper >= min_c (d_c + dist(c, B))`` over C's corners c, and the box distance is at
        most its largest value at B's corners (it is convex)."""
        cells, mixed = np.unique(flat, return_inverse=True)
        n_near = np.bincount(mixed.ravel(), ~far, minlength=len(cells))
        state = self._cell_state.ravel()[cells]
        guess = cells[(state == _UNKNOWN) & (n_near == 0)]
        self._cell_state.ravel()[guess] = _FAR
        classified = (state == _SMOOTH) | (state == _KINK)
        kink = state[classified] == _KINK
        cells = cells[classified]
        if len(cells) == 0:
            return
        n = np.stack(np.unravel_index(cells, tuple(self.shape)), axis=1)  # (m, 3) fine index
        h, band = self.spacing, self.band
        corner = self.origin + (n[:, None, :] + _CORNERS[None]) * h  # (m, 8, 3) B's corners
        gap = np.maximum(self._mesh_box[0] - corner, 0) + np.minimum(self._mesh_box[1] - corner,
                                                                    0)
        near = np.sqrt((gap * gap).sum(axis=2)).max(axis=1) <= band - _MARGIN
        cs = np.array(self._coarse.shape)
        ready = self._coarse_ready.ravel()
        lo = (n - (n % COARSE == 0)) // COARSE  # the coarse cells B can touch, per axis
        hi = (n + 1) // COARSE
        for pick in _CORNERS:
            cc = np.where(pick == 1, hi, lo)  # (m, 3) one candidate coarse cell C
            inside = np.all((cc >= 0) & (cc < self.shape // COARSE), axis=1)
            base = (cc[:, 0] * cs[1] + cc[:, 1]) * cs[2] + cc[:, 2]
            known = inside & ready[np.where(inside, base, 0)]
            dc = self._coarse.ravel()[np.where(known, base, 0)[:, None]
                                      + self._coarse_offsets[None]]  # (m, 8)
            node = (cc[:, None, :] + _CORNERS[None]) * COARSE  # C's corners, fine units
            out = np.maximum(np.maximum(n[:, None, :] - node, node - n[:, None, :] - 1), 0)
            dist = np.sqrt((out * out).sum(axis=2)) * h
            # a candidate outside the coarse level never decides (``covered``)
            near &= ~inside | known & ((dc - dist).max(axis=1) <= band - _MARGIN) \
                & ((dc + dist).min(axis=1) >= -band + _MARGIN)
        self._cell_state.ravel()[cells[near]] = np.where(kink[near], _KINK_NEAR, _SMOOTH_NEAR)

    def _interpolate(self, flat: NDArray[np.int64], t: Array) -> tuple[Array, Array]:
        """Cubic convolution of the 64 nodes around each point (flat lower-corner index of a
        smooth cell, (n, 3) offset in it): the cell's tricubic polynomial and its normalised
        gradient."""
        return self._interpolate_rows(self._slot.ravel()[flat] - 1, t)

    def _interpolate_rows(self, rows: NDArray[np.int64], t: Array) -> tuple[Array, Array]:
        """Value and unit gradient of the tricubic polynomials in ``rows`` of ``_coef`` (of
        cells or sub-cells) at the (n, 3) offsets t in them."""
        return tricubic_rows(self._coef, rows.astype(np.int64, copy=False),
                             np.ascontiguousarray(t))


def signed_distance_naive(exact: MeshProximity, points: ArrayLike, chunk: int = 16) -> Array:
    """(n,) exact signed distance by brute force over every face (the reference of the tests):
    the unsigned distance of :func:`~cosim.implant.proximity.closest_points_naive`, signed by
    the pseudo-normal of the closest feature [m]."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    out = np.empty(len(p))
    for lo in range(0, len(p), chunk):
        q = p[lo:lo + chunk]
        closest, dist = closest_points_naive(exact.vertices, exact.faces, q)
        _, _, pseudo, _ = exact.closest(closest)
        sign = np.where(np.einsum("ij,ij->i", q - closest, pseudo) < 0, -1.0, 1.0)
        out[lo:lo + chunk] = sign * dist
    return out
