"""Grid signed distance of a mesh femur against the exact point-triangle distance."""

import numpy as np
import pytest

from cosim.core.frames import pose_matrix, transform_points
from cosim.implant import DESIGNS, build_implant, load_implant
from cosim.implant.distance_grid import (
    _FAR,
    _KINK,
    _KINK_BAND,
    _KINK_NEAR,
    _SMOOTH,
    _SMOOTH_BAND,
    _SMOOTH_NEAR,
    DEFAULT_TOLERANCE,
    SUB,
    DistanceGrid,
    _catmull_rom,
    _tricubic_jets,
    signed_distance_naive,
)
from cosim.implant.grid_kernels import hermite_corners, lipschitz_bounds, tricubic_rows
from cosim.implant.mesh_femur import MeshFemur
from cosim.implant.proximity import MeshProximity

TOL = 5e-6  # [m] the grid's accuracy target inside the band
COARSE_TOL = 45e-6  # [m] a tolerance that leaves most cells of the 1 mm mesh smooth


@pytest.fixture(scope="module")
def femur():
    mesh = build_implant(DESIGNS["cr_conforming"], element_size=1e-3).femoral.to_mesh(1e-3)
    return MeshProximity(np.asarray(mesh.vertices), np.asarray(mesh.faces))


@pytest.fixture(scope="module")
def patch(femur):
    """The distal third of the parametric femur's mesh: an open surface patch, like the DM
    femur's contact surface, whose signed distance flips sign behind its rim."""
    centroid = femur.vertices[femur.faces].mean(axis=1)
    keep = centroid[:, 1] < np.quantile(centroid[:, 1], 0.35)
    used, faces = np.unique(femur.faces[keep], return_inverse=True)
    return MeshProximity(femur.vertices[used], faces.reshape(-1, 3))


def _near_points(proximity, n, spread, seed=0):
    """Points within ``spread`` of random vertices of the bearing surface (not its rims)."""
    rng = np.random.default_rng(seed)
    v = proximity.vertices
    inner = np.abs(np.abs(v[:, 2]) - 0.0225) < 0.012
    base = v[rng.choice(np.flatnonzero(inner), n)]
    return base + rng.uniform(-spread, spread, (n, 3))


def _keys_naive(t):
    """Keys' cubic convolution weights (a = -1/2) and derivatives for the nodes -1, 0, 1, 2 at
    offsets t (n,) in [0, 1), written from their definition."""
    x = t[:, None] - np.arange(-1, 3)
    a = np.abs(x)
    w = np.where(a <= 1, 1.5 * a**3 - 2.5 * a**2 + 1, -0.5 * a**3 + 2.5 * a**2 - 4 * a + 2)
    dw = np.where(a <= 1, 4.5 * a**2 - 5 * a, -1.5 * a**2 + 5 * a - 4) * np.sign(x)
    return w, dw


def _cell_coefficients(v):
    coef = v
    for axis in (1, 2, 3):
        coef = _catmull_rom(coef, axis)
    return np.ascontiguousarray(coef.transpose(0, 3, 2, 1).reshape(-1, 64))


def _tricubic(coef, t):
    """Value and gradient of the (n, 64) polynomials at their (n, 3) offsets."""
    return tricubic_rows(coef, np.arange(len(coef)), t, False)


def test_cell_polynomial_is_the_cubic_convolution_and_reproduces_quadratics():
    """The stored per-cell tricubic polynomial equals the triple Keys sum Σ w w w D over the 64
    nodes (value and gradient, to roundoff), and for nodes sampled from a quadratic field it
    returns that field and its gradient exactly (cubic convolution reproduces quadratics)."""
    rng = np.random.default_rng(5)
    v = rng.normal(size=(300, 4, 4, 4))
    t = rng.random((300, 3))
    d, grad = _tricubic(_cell_coefficients(v), t)
    (wx, dx), (wy, dy), (wz, dz) = (_keys_naive(t[:, i]) for i in range(3))
    sum3 = "nijk,ni,nj,nk->n"
    assert np.abs(d - np.einsum(sum3, v, wx, wy, wz)).max() < 1e-12
    naive = np.stack([np.einsum(sum3, v, dx, wy, wz), np.einsum(sum3, v, wx, dy, wz),
                      np.einsum(sum3, v, wx, wy, dz)], axis=1)
    assert np.abs(grad - naive).max() < 1e-12
    a, b, c = rng.normal(size=(3, 3)), rng.normal(size=3), 0.3

    def field(x):  # x (..., 3): x·A x + b·x + c, and its gradient
        return np.einsum("...i,ij,...j->...", x, a, x) + x @ b + c, x @ (a + a.T) + b

    nodes = np.stack(np.meshgrid(*[np.arange(-1.0, 3.0)] * 3, indexing="ij"), axis=-1)
    shift = rng.normal(size=(300, 1, 1, 1, 3))  # a different cell of the field per point
    d, grad = _tricubic(_cell_coefficients(field(nodes[None] + shift)[0]), t)
    exact, exact_grad = field(t + shift[:, 0, 0, 0])
    assert np.abs(d - exact).max() < 1e-11
    assert np.abs(grad - exact_grad).max() < 1e-11


def test_grid_matches_the_naive_exact_distance_in_the_band(femur):
    """|grid - exact| <= 5 µm within 1 mm of a 1 mm mesh of the parametric condyles, against
    the brute-force distance over every face."""
    grid = DistanceGrid(femur, spacing=0.5e-3)
    p = _near_points(femur, 32, 1e-3)
    d, _ = grid.signed_distance(p)
    exact = signed_distance_naive(femur, p)
    assert np.abs(d - exact).max() < TOL


def test_normal_is_the_gradient_of_the_interpolated_distance(femur):
    """The returned normal is ∇d/|∇d| of the C1 interpolant: it matches central differences of
    the returned values (step 1 µm) to 1e-4, and |∇d| = 1 to 1 %."""
    grid = DistanceGrid(femur, spacing=0.5e-3)
    p = _near_points(femur, 200, 0.8e-3, seed=1)
    d, n = grid.signed_distance(p)
    step = 1e-6
    fd = np.stack([(grid.signed_distance(p + step * e)[0] - grid.signed_distance(p - step * e)[0])
                   / (2 * step) for e in np.eye(3)], axis=1)
    assert np.abs(np.linalg.norm(fd, axis=1) - 1.0).max() < 1e-2
    unit = fd / np.linalg.norm(fd, axis=1)[:, None]
    assert np.abs(unit - n).max() < 1e-4


def test_far_points_get_a_bound_and_values_do_not_depend_on_query_order(femur):
    """Beyond the band the value is a lower bound of the distance outside (upper inside), and
    the lazily filled grid gives identical results whatever the query order."""
    p = _near_points(femur, 400, 6e-3, seed=2)
    exact, _ = femur.signed_distance(p)
    a, b = DistanceGrid(femur), DistanceGrid(femur)
    da, _ = a.signed_distance(p)
    order = np.random.default_rng(3).permutation(len(p))
    db = np.empty(len(p))
    for chunk in np.array_split(order, 7):
        db[chunk] = b.signed_distance(p[chunk])[0]
    assert np.array_equal(da, db)
    close = np.abs(da - exact) < TOL  # interpolated ...
    outside, inside = exact > a.band, exact < -a.band
    assert (close | (da <= exact))[outside].all()  # ... or a lower bound outside the band
    assert (close | (da >= exact))[inside].all()  # ... or an upper bound inside
    assert (~close[outside]).mean() > 0.3  # many far points are decided by the bounds alone
    near = np.abs(exact) < 1e-3
    assert close[near].all()


def test_classified_cells_take_the_short_paths_with_the_general_paths_values(femur):
    """Points near the whole component (rims included): queried again once their cells are
    classified, those in smooth in-band cells are interpolated and those in kink cells with
    in-band corners go straight to their sub-grids; every value and normal is bit for bit
    what the general path (box, far field, classification, sub-grid) gives."""
    rng = np.random.default_rng(4)
    v = femur.vertices
    p = v[rng.choice(len(v), 600)] + rng.uniform(-1e-3, 1e-3, (600, 3))
    grid = DistanceGrid(femur, spacing=0.5e-3, tolerance=COARSE_TOL)
    grid.signed_distance(p)  # fills and classifies the cells
    d, n = grid.signed_distance(p)
    g = (p - grid.origin) / grid.spacing
    cell = np.floor(g).astype(np.int64)
    in_grid = np.all((cell >= 1) & (cell <= grid.shape - 3), axis=1)
    cells = np.where(in_grid, cell @ grid._strides, 0)
    state = grid._cell_state.ravel()[cells]
    # both short paths are used
    assert (state == _KINK_BAND).sum() >= 5 and (state == _SMOOTH_BAND).sum() >= 100
    d_general, n_general = grid._general(p, g, cell, in_grid, cells)
    assert np.array_equal(d, d_general) and np.array_equal(n, n_general)
    kink = state == _KINK_BAND
    assert np.abs(d[kink] - signed_distance_naive(femur, p[kink])).max() < TOL


def test_mesh_femur_uses_the_grid_and_mirrors_it(femur):
    mf = MeshFemur(femur.vertices, femur.faces, grid_spacing=0.5e-3)
    p = _near_points(femur, 50, 1e-3, seed=4)
    d, _ = mf.signed_distance(p)
    assert mf.grid.n_filled_blocks > 0
    assert np.abs(d - femur.signed_distance(p)[0]).max() < TOL
    mirrored = mf.mirrored()
    assert mirrored.grid_spacing == mf.grid_spacing
    dm, _ = mirrored.signed_distance(p * [1.0, 1.0, -1.0])
    assert dm == pytest.approx(d, abs=TOL)


@pytest.mark.slow
def test_jw_femur_grid_within_5_um_at_the_insert_nodes(shared_file):
    """At the insert nodes within 1.5 mm of the JW femur over a flexion sweep, the grid is within
    5 µm of the exact distance."""
    root = shared_file("kneeloads/JW/implant/Femoral Component.stl").parent
    cuts = [root / f"Tibial Insert_{s}_Cut_Ver2_Meshmixer.stl" for s in ("Medial", "Lateral")]
    imp = load_implant(root / "Femoral Component.stl", root / "Tibial Insert.stl", side=None,
                       frames="fitted", articular_paths=cuts)
    femoral = imp.femoral
    points = []
    for flexion in np.radians([0.0, 30.0, 60.0]):
        q = np.array(imp.neutral_pose)
        q[0], q[4] = flexion, q[4] - 2e-4
        points.append(transform_points(np.linalg.inv(pose_matrix(q)),
                                       imp.insert.node_positions))
    p = np.concatenate(points)
    exact, _ = femoral.proximity.signed_distance(p)
    near = np.abs(exact) < 1.5e-3
    d, _ = femoral.signed_distance(p[near])
    assert near.sum() > 500
    assert np.abs(d - exact[near]).max() < TOL


_CAD_FEMURS = {"JW": "kneeloads/JW/implant/Femoral Component.stl",
               "DM": "kneeloads/DM/Geometry/Femoral Component contact.stl"}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(_CAD_FEMURS))
@pytest.mark.parametrize("tolerance, bound", [(DEFAULT_TOLERANCE, TOL), (45e-6, 45e-6)])
def test_cad_femur_grid_within_its_tolerance_in_the_band(shared_file, name, tolerance, bound):
    """At random points within the band of the whole JW and DM femoral components (rims,
    flanges and the open DM patch's edge included), the grid is within ``bound`` of the
    exact distance (the AABB tree's, itself checked against the brute force): 5 µm with the
    default tolerance, a coarse tolerance's own value with it."""
    from cosim.implant.loading import read_mesh

    v, f = read_mesh(shared_file(_CAD_FEMURS[name]), "m")
    prox = MeshProximity(v, f)
    rng = np.random.default_rng(0)
    n = 6000
    w = rng.dirichlet([1, 1, 1], n)
    base = np.einsum("ij,ijk->ik", w, v[f[rng.integers(0, len(f), n)]])
    _, normal = prox.signed_distance(base)
    offset = np.concatenate([rng.uniform(-2.5e-3, 2.5e-3, n // 2), rng.uniform(-1e-4, 1e-4,
                                                                                n // 2)])
    p = base + offset[:, None] * normal + rng.normal(size=(n, 3)) * 1e-5
    grid = DistanceGrid(prox, 0.4e-3, tolerance=tolerance)
    d, _ = grid.signed_distance(p)
    exact, _ = prox.signed_distance(p)
    assert np.array_equal(exact[:40], signed_distance_naive(prox, p[:40]))
    band = np.abs(exact) <= grid.band
    assert band.sum() > 0.8 * n
    assert np.abs(d - exact)[band].max() < bound


def _path_of(grid, p):
    """Per point: its cell's state and, in a kink cell, whether its sub-cell is evaluated
    exactly (a sub-cell that failed the kink test)."""
    g = (p - grid.origin) / grid.spacing
    cell = np.floor(g).astype(np.int64)
    flat = cell @ grid._strides
    state = grid._cell_state.ravel()[flat]
    kink = np.isin(state, (_KINK, _KINK_BAND, _KINK_NEAR))
    exact = np.zeros(len(p), dtype=bool)
    sub = np.minimum(np.floor((g - cell)[kink] * SUB).astype(np.int64), SUB - 1)
    sub_grid = grid._kink_cells[grid._slot.ravel()[flat[kink]] - 1, 2]
    key = sub_grid * SUB**3 + sub @ [SUB * SUB, SUB, 1]
    exact[kink] = (sub_grid >= 0) & (grid._sub_slot.ravel()[np.maximum(key, 0)] < 0)
    return state, kink, exact


def test_kink_cells_behind_an_open_patch_use_their_sub_grid_or_the_exact_distance(patch):
    """Behind the rim of an open patch the signed distance flips sign, so the cells there are
    kinks. A query in one is the Hermite interpolant of its sub-cell (spacing h / SUB) where
    the sub-cell passes the kink test, within 5 µm of the exact
    distance over every face; in a sub-cell that fails it, it is the exact distance bit for
    bit (values and normals). The values do not depend on the order of the queries."""
    rng = np.random.default_rng(8)
    p = patch.vertices[rng.choice(len(patch.vertices), 800)] + rng.uniform(-1.5e-3, 1.5e-3,
                                                                           (800, 3))
    grid = DistanceGrid(patch, spacing=0.5e-3)
    grid.signed_distance(p)  # fills and classifies the cells
    d, n = grid.signed_distance(p)
    state, kink, exact = _path_of(grid, p)
    band = kink & (state == _KINK_BAND)
    assert band.sum() >= 30 and (d[band] < -0.5e-3).any() and (d[band] > 0.5e-3).any()
    assert np.abs(d[band] - signed_distance_naive(patch, p[band])).max() < TOL
    assert exact.sum() >= 3 and (kink & ~exact).sum() >= 10  # both kinds of sub-cell are met
    d_tree, n_tree = patch.signed_distance(p[exact])
    assert np.array_equal(d[exact], d_tree) and np.array_equal(n[exact], n_tree)
    other = DistanceGrid(patch, spacing=0.5e-3)
    d_other = np.empty(len(p))
    for chunk in np.array_split(rng.permutation(len(p)), 9):
        d_other[chunk] = other.signed_distance(p[chunk])[0]
    assert np.array_equal(d_other, d)


def test_kink_cells_meet_the_exact_distance_at_their_sub_nodes(femur):
    """At a sub-node that only kink cells hold, the refined field is the exact distance and
    its normal the exact normal (to roundoff: the Hermite interpolant takes the exact value
    and gradient there); at one on a face shared with another cell, it is the grid's
    interpolant T, value and normal (the kink cell's own polynomial)."""
    grid = DistanceGrid(femur, spacing=0.5e-3, tolerance=6e-6)
    p = _near_points(femur, 300, 0.6e-3, seed=21)
    grid.signed_distance(p)
    rows = np.flatnonzero((grid._sub_slot[:grid._n_sub] != 0).any(axis=1))
    corner = np.stack(np.unravel_index(grid._kink_cells[grid._sub_owner[rows], 1],
                                       tuple(grid.shape)), 1)
    beside = grid._cell_state.ravel()[(corner[:, None] + np.vstack([np.eye(3, dtype=int),
                                                                   -np.eye(3, dtype=int)]))
                                      @ grid._strides]
    smooth_beside = np.isin(beside, (_SMOOTH, _SMOOTH_BAND, _SMOOTH_NEAR)).any(axis=1)
    corner = np.concatenate([corner[smooth_beside][:30], corner[~smooth_beside][:10]])
    local = np.stack(np.meshgrid(*[np.arange(SUB + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
    index = (corner[:, None, :] * SUB + local[None]).reshape(-1, 3)  # sub-nodes of those cells
    q = grid.origin + index * (grid.spacing / SUB)
    d, n = grid.signed_distance(q)
    state, kink, exact = _path_of(grid, q)
    truth, n_truth = femur.signed_distance(q)
    held_by_kinks = np.ones(len(index), dtype=bool)  # every cell holding the sub-node a kink
    for offset in np.ndindex(2, 2, 2):
        on_face = index % SUB == 0
        cell = index // SUB - np.where(on_face, offset, 0)
        held = grid._cell_state.ravel()[cell @ grid._strides]
        held_by_kinks &= np.isin(held, (_KINK, _KINK_BAND, _KINK_NEAR))
    inner = kink & ~exact & held_by_kinks
    assert inner.sum() >= 200
    assert np.abs(d[inner] - truth[inner]).max() < 1e-12
    assert np.abs(n[inner] - n_truth[inner]).max() < 1e-9
    step = 1e-7 * n_truth[inner]  # the slope along the normal: |∇d| = 1, not only its direction
    slope = (grid.signed_distance(q[inner] + step)[0]
             - grid.signed_distance(q[inner] - step)[0]) / 2e-7
    assert np.abs(slope - 1).max() < 1e-3
    boundary = kink & ~exact & ~held_by_kinks
    assert boundary.sum() >= 20
    g = (q[boundary] - grid.origin) / grid.spacing
    cell = np.floor(g).astype(np.int64)
    coarse_row = grid._kink_cells[grid._slot.ravel()[cell @ grid._strides] - 1, 0]
    coarse, n_coarse = grid._interpolate_rows(coarse_row, g - cell)  # the kink cell's own T
    assert np.abs(d[boundary] - coarse).max() < 1e-12
    assert np.abs(n[boundary] - n_coarse).max() < 1e-9


def test_the_distance_is_continuous_where_kink_cells_meet_smooth_ones(patch):
    """Across every face where a kink cell meets a smooth one, at points 0.1 nm either side
    of it all over the face (its edges and corners included, whose sub-nodes the cells across
    them share), the distance differs by no more than |∇d| times the 0.2 nm apart (the step
    less the normal's share of it), and the normal hardly turns: no step, which a contact
    solver would meet as a force step, and no kink in the field (sub-cells
    evaluated exactly, at the rim's sign flip, left out: there the step is the sub-grid's
    interpolation error)."""
    grid = DistanceGrid(patch, spacing=0.5e-3, tolerance=10e-6)
    rng = np.random.default_rng(22)
    grid.signed_distance(patch.vertices[rng.choice(len(patch.vertices), 400)]
                         + rng.uniform(-0.5e-3, 0.5e-3, (400, 3)))
    kinks = grid._kink_cells[:grid._n_kink, 1]
    corner = np.stack(np.unravel_index(kinks, tuple(grid.shape)), axis=1)
    smooth = (_SMOOTH, _SMOOTH_BAND, _SMOOTH_NEAR)
    along = np.r_[0.0, 0.004, 0.06, 0.125, 0.13, rng.random(6), 0.87, 0.875, 0.94, 0.996]
    worst, turn, faces, points = 0.0, 0.0, 0, 0
    for c in corner[rng.permutation(len(corner))]:
        for axis in range(3):
            for side in (0, 1):
                e = np.eye(3, dtype=int)[axis] * (1 if side else -1)
                if grid._cell_state.ravel()[(c + e) @ grid._strides] not in smooth:
                    continue
                u, v = np.meshgrid(along, along, indexing="ij")
                t = np.zeros((u.size, 3))
                t[:, [i for i in range(3) if i != axis]] = np.c_[u.ravel(), v.ravel()]
                t[:, axis] = side
                on = grid.origin + (c + t) * grid.spacing
                gap = np.eye(3)[axis] * 1e-10
                inner, outer = on - gap * (1 if side else -1), on + gap * (1 if side else -1)
                d_in, n_in = grid.signed_distance(inner)
                d_out, n_out = grid.signed_distance(outer)
                keep = ~(_path_of(grid, inner)[2] | _path_of(grid, outer)[2])
                if keep.sum() == 0:
                    continue
                # the step less the gradient's share over the 0.2 nm: ~1e-12 m for a C1 field
                step = d_out - d_in - np.einsum("ij,ij->i", n_in, outer - inner)
                worst = max(worst, float(np.abs(step)[keep].max()))
                turn = max(turn, float(np.abs(n_in - n_out)[keep].max()))
                faces += 1
                points += int(keep.sum())
        if faces >= 40:
            break
    assert faces >= 40 and points >= 5000
    assert worst < 2e-11  # measured 1.2e-12 (|∇d| is 1 only to about 1e-3); a step was 1e-7 m
    assert turn < 5e-6  # C1: measured 3e-7; a kink of the field at a face turns it by 1e-4


def _shell_points(proximity, n, seed):
    """Points from 1 to 4 mm off random vertices along their pseudo-normals, both sides: the
    band's edge (2 mm), where the bounds decide some points and not others."""
    rng = np.random.default_rng(seed)
    i = rng.choice(len(proximity.vertices), n)
    offset = rng.uniform(1e-3, 4e-3, n) * rng.choice([-1.0, 1.0], n)
    return proximity.vertices[i] + offset[:, None] * proximity._vertex_normals[i]


def _cell_points(grid, flat, per_cell, rng):
    """``per_cell`` random points in each cell (flat lower-corner indices)."""
    node = np.stack(np.unravel_index(flat, tuple(grid.shape)), axis=1)
    t = rng.random((len(flat), per_cell, 3))
    return (grid.origin + (node[:, None] + t) * grid.spacing).reshape(-1, 3)


def test_promoted_cells_keep_the_general_paths_values(femur):
    """Near the band's edge, once the general path has seen a cell's points, a smooth cell
    that the bounds cannot put beyond the band becomes _SMOOTH_NEAR (interpolated with no
    far-field test), such a kink cell _KINK_NEAR (its sub-grid with no far-field test), and
    an unclassified cell all of whose points were beyond it _FAR (the bounds alone). The
    values stay bit for bit those of a fresh grid's general path, and at random points of
    every _SMOOTH_NEAR and _KINK_NEAR cell the box and coarse bounds decide none (the proof
    behind skipping them)."""
    p = _shell_points(femur, 3000, seed=11)
    grid = DistanceGrid(femur, spacing=0.5e-3, tolerance=COARSE_TOL)
    first, _ = grid.signed_distance(p)
    states = np.bincount(grid._cell_state.ravel(), minlength=8)
    assert states[_SMOOTH_NEAR] >= 50 and states[_FAR] >= 50 and states[_SMOOTH] >= 10
    assert states[_KINK_NEAR] >= 10
    again, _ = grid.signed_distance(p[::-1])
    assert np.array_equal(again[::-1], first)
    fresh = DistanceGrid(femur, spacing=0.5e-3, tolerance=COARSE_TOL)
    order = np.random.default_rng(12).permutation(len(p))
    d_fresh = np.empty(len(p))
    for chunk in np.array_split(order, 5):
        d_fresh[chunk] = fresh.signed_distance(p[chunk])[0]
    assert np.array_equal(d_fresh, first)
    near = np.flatnonzero(np.isin(grid._cell_state.ravel(), (_SMOOTH_NEAR, _KINK_NEAR)))
    q = _cell_points(grid, near, 8, np.random.default_rng(13))
    _, _, decided = grid._bounds(q)
    assert not decided.any()


def test_a_wrong_far_guess_falls_back_to_the_general_path(femur):
    """A cell marked _FAR whose point the bounds do not decide (a guess made from other
    points) gets the general path's value and is classified; the guess is not made again."""
    p = _near_points(femur, 200, 0.5e-3, seed=14)
    d_ref, n_ref = DistanceGrid(femur, spacing=0.5e-3).signed_distance(p)
    grid = DistanceGrid(femur, spacing=0.5e-3)
    flat = np.floor((p - grid.origin) / grid.spacing).astype(np.int64) @ grid._strides
    grid._cell_state.ravel()[flat] = _FAR  # as if only far points had been seen there
    d, n = grid.signed_distance(p)
    assert np.array_equal(d, d_ref) and np.array_equal(n, n_ref)
    assert not (grid._cell_state.ravel()[flat] == _FAR).any()




def test_hermite_data_of_a_tricubic_give_it_back():
    """The jets of a tricubic polynomial at the 8 corners of its cell (value and mixed first
    derivatives, :func:`_tricubic_jets`) are the data of its tricubic Hermite interpolant
    (:func:`~cosim.implant.grid_kernels.hermite_corners`), which reproduces it: the same value
    and gradient inside the cell; the jets' first derivatives are the gradient of the
    polynomial, their mixed ones central differences of it."""
    rng = np.random.default_rng(3)
    coef = rng.normal(size=(20, 64))
    corners = np.array(list(np.ndindex(2, 2, 2)), dtype=float)
    jets = _tricubic_jets(np.repeat(coef, 8, axis=0), np.tile(corners, (20, 1)))
    u = rng.random((20, 3))
    value, grad = hermite_corners(jets, np.arange(160).reshape(20, 8), u, False)
    d, g = _tricubic(coef, u)
    assert np.abs(value - d).max() < 1e-12 and np.abs(grad - g).max() < 1e-12
    t = rng.random((20, 3))
    jets = _tricubic_jets(coef, t)
    value, grad = _tricubic(coef, t)
    assert np.abs(jets[:, 0] - value).max() < 1e-12
    assert np.abs(jets[:, [4, 2, 1]] - grad).max() < 1e-12
    e = 1e-5
    for column, (a, b) in ((6, (0, 1)), (5, (0, 2)), (3, (1, 2))):  # ∂xy, ∂xz, ∂yz
        step = np.zeros(3)
        step[b] = e
        fd = (_tricubic(coef, t + step)[1][:, a]
              - _tricubic(coef, t - step)[1][:, a]) / (2 * e)
        assert np.abs(jets[:, column] - fd).max() < 1e-6
    parts = np.concatenate([_tricubic_jets(coef[i:i + 3], t[i:i + 3]) for i in range(0, 20, 3)])
    assert np.array_equal(parts, jets)  # a shared sub-node's data do not depend on the batch


def test_a_live_view_of_the_grids_storage_survives_its_growth(patch):
    """The grid grows its arrays in place; where a view of one is alive numpy refuses, and the
    grid grows a copy instead: the view keeps its values and the grid's values are those of a
    grid grown without a view."""
    rng = np.random.default_rng(4)
    p = patch.vertices[rng.choice(len(patch.vertices), 600)] + rng.uniform(-1e-3, 1e-3,
                                                                           (600, 3))
    grid = DistanceGrid(patch, spacing=0.5e-3, tolerance=2e-6)
    grid.signed_distance(p[:100])
    view = grid._coef[:grid._n_coef]
    kept = view.copy()
    rows = len(grid._coef)
    d, n = grid.signed_distance(p)
    assert len(grid._coef) > rows and grid._coef.base is not view.base
    assert np.array_equal(view, kept) and np.array_equal(grid._coef[:len(kept)], kept)
    other = DistanceGrid(patch, spacing=0.5e-3, tolerance=2e-6)
    other.signed_distance(p[:100])
    d_other, n_other = other.signed_distance(p)
    assert np.array_equal(d, d_other) and np.array_equal(n, n_other)


def test_compiled_bounds_are_the_corner_lipschitz_bounds():
    """The far field's compiled bounds are ``max_c (d_c - |p - c|)`` and ``min_c (d_c + |p -
    c|)`` over the 8 corners c of the point's cell, written out here in NumPy; they bracket a
    1-Lipschitz field sampled at the corners (the distance to a point)."""
    rng = np.random.default_rng(4)
    side = 1.6e-3
    f = rng.random((500, 3)) * side
    source = rng.normal(size=(500, 3)) * 3e-3
    corners = np.array(list(np.ndindex(2, 2, 2))) * side
    dc = np.linalg.norm(corners[None] - source[:, None], axis=2)  # (500, 8), 1-Lipschitz
    lower, upper = lipschitz_bounds(dc, f, side)
    reach = np.linalg.norm(f[:, None] - corners[None], axis=2)
    assert np.abs(lower - (dc - reach).max(axis=1)).max() < 1e-15
    assert np.abs(upper - (dc + reach).min(axis=1)).max() < 1e-15
    truth = np.linalg.norm(f - source, axis=1)
    assert (lower <= truth + 1e-15).all() and (truth <= upper + 1e-15).all()
