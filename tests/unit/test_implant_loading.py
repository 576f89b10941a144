"""Reading implants from mesh files: units, transforms, articular detection and bad input."""

import numpy as np
import pytest
import trimesh

from cosim.core.errors import InputError, MeshError
from cosim.core.frames import Side, pose_matrix, transform_points
from cosim.implant import DEFAULT_DESIGN, LATERAL, MEDIAL, build_implant
from cosim.implant.loading import (
    LengthUnit,
    MeshFileWarning,
    load_implant,
    load_insert,
    read_mesh,
    touching_pose,
)
from cosim.implant.mesh_femur import MeshFemur
from cosim.implant.proximity import MeshProximity, closest_points_naive, merge_vertices


@pytest.fixture(scope="module")
def parametric():
    return build_implant(DEFAULT_DESIGN, 2e-3)


@pytest.fixture(scope="module")
def files(parametric, tmp_path_factory):
    """The parametric insert and femur written as STL in millimetres."""
    folder = tmp_path_factory.mktemp("implant")
    ins = parametric.insert
    trimesh.Trimesh(ins.vertices * 1e3, ins.faces, process=False).export(folder / "insert.stl")
    trimesh.Trimesh(ins.vertices * 1e3, ins.faces[ins.topology.articular_faces],
                    process=False).export(folder / "articular.stl")
    fem = parametric.femoral.to_mesh(2e-3)
    trimesh.Trimesh(fem.vertices * 1e3, fem.faces, process=False).export(folder / "femur.stl")
    return folder


def test_mm_file_round_trips_the_parametric_insert(files, parametric):
    insert = load_insert(files / "insert.stl", units="mm")
    ref = parametric.insert
    assert insert.mesh.is_watertight
    # STL stores float32: relative errors ~1e-7
    assert insert.enclosed_volume == pytest.approx(ref.enclosed_volume, rel=1e-6)
    assert insert.articular_area == pytest.approx(ref.articular_area, rel=1e-6)
    assert insert.n_nodes == ref.n_nodes
    np.testing.assert_allclose(np.sort(insert.thickness), np.sort(ref.thickness), atol=1e-8)
    z = insert.node_positions[:, 2]
    assert set(insert.compartment[z < 0]) == {MEDIAL} and set(insert.compartment[z >= 0]) == {
        LATERAL}


def test_articular_surface_file_selects_the_same_faces(files, parametric):
    insert = load_insert(files / "insert.stl", units=LengthUnit.MM,
                         articular_paths=[files / "articular.stl"])
    assert insert.articular_area == pytest.approx(parametric.insert.articular_area, rel=1e-6)


def test_transform_and_left_side(files, parametric):
    shift = np.eye(4)
    shift[:3, 3] = [0.001, 0.0, 0.002]
    moved = load_insert(files / "insert.stl", units="mm", transform=shift)
    np.testing.assert_allclose(moved.vertices.min(axis=0),
                               parametric.insert.vertices.min(axis=0) + [0.001, 0, 0.002],
                               atol=1e-8)
    left = load_insert(files / "insert.stl", units="mm", side=Side.LEFT)
    assert left.enclosed_volume == pytest.approx(parametric.insert.enclosed_volume, rel=1e-6)
    np.testing.assert_allclose(np.sort(left.node_positions[:, 2]),
                               np.sort(-parametric.insert.node_positions[:, 2]), atol=1e-8)


def test_mesh_femur_matches_naive_and_the_analytic_surface(files, parametric):
    fv, ff = read_mesh(files / "femur.stl", units="mm")
    femur = MeshFemur(fv, ff)
    rng = np.random.default_rng(11)
    # points within 1 mm of the meshed patch, away from its edges (phi, psi well inside)
    condyle = rng.integers(0, 2, 300)
    s = np.where(condyle[:, None] == 0,
                 parametric.femoral.surface_points(rng.uniform(-0.6, 2.2, 300),
                                                   rng.uniform(-0.9, 0.9, 300), 0),
                 parametric.femoral.surface_points(rng.uniform(-0.6, 2.2, 300),
                                                   rng.uniform(-0.9, 0.9, 300), 1))
    pts = s + rng.normal(0, 5e-4, (300, 3))
    d, n = femur.signed_distance(pts)
    _, d_naive = closest_points_naive(fv, ff, pts[:50])
    np.testing.assert_allclose(np.abs(d[:50]), d_naive, atol=1e-12)
    d_exact, n_exact = parametric.femoral.signed_distance(pts)
    # a 2 mm faceted surface: chord error ~ h^2 / (8 R) below 0.05 mm; same sign away from it
    far = np.abs(d_exact) > 5e-5
    assert np.abs(d - d_exact).max() < 5e-5
    assert (np.sign(d[far]) == np.sign(d_exact[far])).all()
    assert (np.einsum("ij,ij->i", n, n_exact)[far] > 0.95).all()


def test_proximity_is_the_brute_force_distance_near_and_far(files):
    """The AABB tree's closest face gives the brute-force distance over every face (to
    roundoff) at points from the surface out to 20 mm, where a sampled lookup would miss."""
    fv, ff = read_mesh(files / "femur.stl", units="mm")
    prox = MeshProximity(fv, ff)
    rng = np.random.default_rng(4)
    centre = fv.mean(axis=0)
    direction = rng.normal(size=(200, 3))
    pts = centre + direction / np.linalg.norm(direction, axis=1)[:, None] \
        * rng.uniform(0.0, 0.06, (200, 1))
    closest, dist, _, _ = prox.closest(pts)
    naive_closest, naive_dist = closest_points_naive(fv, ff, pts)
    np.testing.assert_allclose(dist, naive_dist, atol=1e-12)
    np.testing.assert_allclose(closest, naive_closest, atol=1e-9)


def test_a_queried_mesh_femur_pickles_and_deep_copies(files):
    """A femur that has answered queries (its AABB tree and grid built) survives pickle and
    deepcopy (a sweep's worker may receive one) and gives the same distances after."""
    import copy
    import pickle

    fv, ff = read_mesh(files / "femur.stl", units="mm")
    femur = MeshFemur(fv, ff, grid_spacing=0.5e-3)
    pts = fv[::97] + 2e-4
    d, n = femur.signed_distance(pts)
    for twin in (pickle.loads(pickle.dumps(femur)), copy.deepcopy(femur)):
        d2, n2 = twin.signed_distance(pts)
        assert np.array_equal(d, d2) and np.array_equal(n, n2)
        assert np.array_equal(twin.proximity.signed_distance(pts)[0],
                              femur.proximity.signed_distance(pts)[0])


def test_proximity_signs_inside_and_outside_a_closed_box():
    box = trimesh.creation.box(extents=(0.02, 0.01, 0.03))
    v, f = merge_vertices(box.vertices, box.faces)
    prox = MeshProximity(v, f)
    pts = np.array([[0, 0, 0], [0.011, 0, 0], [0.0, 0.0049, 0.0], [0.02, 0.02, 0.02]])
    d, n = prox.signed_distance(pts)
    np.testing.assert_allclose(d, [-0.005, 0.001, -0.0001, np.linalg.norm([0.01, 0.015, 0.005])],
                               atol=1e-12)
    np.testing.assert_allclose(n[1], [1, 0, 0], atol=1e-12)


def test_load_implant_finds_the_touching_pose(files, parametric):
    imp = load_implant(files / "femur.stl", files / "insert.stl", units="mm")
    assert isinstance(imp.femoral, MeshFemur)
    d, _ = imp.femoral.signed_distance(transform_points(np.linalg.inv(pose_matrix(
        imp.neutral_pose)), imp.insert.node_positions))
    for c in (MEDIAL, LATERAL):
        assert abs(d[imp.insert.compartment == c].min()) < 1e-6
    # same as the analytic neutral pose, up to the faceting of the femur mesh (< 0.05 mm)
    np.testing.assert_allclose(imp.neutral_pose, parametric.neutral_pose, atol=5e-5)


def test_touching_pose_of_the_analytic_femur(parametric):
    pose = touching_pose(parametric.femoral, parametric.insert,
                         guess=(0, 0.01, 0, 0, 0.06, 0))
    np.testing.assert_allclose(pose, parametric.neutral_pose, atol=1e-6)


# --- bad input ------------------------------------------------------------------------------
def test_missing_unreadable_and_empty_files(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        read_mesh(tmp_path / "nope.stl")
    bad = tmp_path / "garbage.stl"
    bad.write_bytes(b"solid x\n this is not an stl\n")
    with pytest.raises(MeshError, match="garbage.stl"):
        read_mesh(bad)
    (tmp_path / "m.txt").write_text("1 2 3")
    with pytest.raises(InputError, match="unsupported mesh format"):
        read_mesh(tmp_path / "m.txt")
    empty = tmp_path / "empty.obj"
    empty.write_text("v 0 0 0\nv 1 0 0\n")
    with pytest.raises(MeshError, match="no triangles"):
        read_mesh(empty)


def test_bad_units_and_transform(files):
    with pytest.raises(InputError, match="unknown length unit"):
        read_mesh(files / "insert.stl", units="inch")
    with pytest.raises(InputError, match="rigid"):
        read_mesh(files / "insert.stl", units="mm", transform=np.diag([2.0, 2, 2, 1]))


def test_wrong_units_make_an_implausible_insert(files):
    with pytest.raises(MeshError, match="units"):
        load_insert(files / "insert.stl", units="m")  # a mm file read as metres: 75 m wide


def test_open_and_non_manifold_inserts(tmp_path, parametric):
    ins = parametric.insert
    open_path = tmp_path / "open.stl"
    trimesh.Trimesh(ins.vertices, ins.faces[:-4], process=False).export(open_path)
    with pytest.raises(MeshError, match="open"):
        load_insert(open_path)
    nm_path = tmp_path / "nonmanifold.stl"  # a fin: a third triangle on one edge
    a, b, c = ins.faces[0]
    normal = np.cross(ins.vertices[b] - ins.vertices[a], ins.vertices[c] - ins.vertices[a])
    tip = 0.5 * (ins.vertices[a] + ins.vertices[b]) + 0.005 * normal / np.linalg.norm(normal)
    fin = np.r_[ins.vertices, [tip]]
    trimesh.Trimesh(fin, np.r_[ins.faces, [[a, b, len(ins.vertices)]]],
                    process=False).export(nm_path)
    with pytest.raises(MeshError, match="non-manifold"):
        load_insert(nm_path)


def test_inverted_insert_is_repaired_with_a_warning(tmp_path, parametric):
    ins = parametric.insert
    path = tmp_path / "inverted.stl"
    trimesh.Trimesh(ins.vertices, ins.faces[:, ::-1], process=False).export(path)
    with pytest.warns(MeshFileWarning, match="reversed"):
        insert = load_insert(path)
    assert insert.enclosed_volume == pytest.approx(ins.enclosed_volume, rel=1e-6)


def test_degenerate_triangles_are_removed_with_a_warning(tmp_path, parametric):
    ins = parametric.insert
    v = np.r_[ins.vertices, ins.vertices[:1]]
    faces = np.r_[ins.faces, [[0, 1, 1]]]
    path = tmp_path / "degenerate.obj"
    trimesh.Trimesh(v, faces, process=False).export(path)
    with pytest.warns(MeshFileWarning, match="degenerate"):
        vv, ff = read_mesh(path)
    assert len(ff) == len(ins.faces)


def test_repeated_triangles_and_two_sided_flaps_are_removed(tmp_path):
    """A closed box with a second copy of one face and a two-sided flap (a triangle and its
    reverse hung on one edge) reads back as the box: the copy and both flap faces go, with a
    warning, and a point just above the flap's edge is outside (the flap's edge pseudo-normals
    cancelled, which left its sign to chance)."""
    box = trimesh.creation.box(extents=(0.02, 0.01, 0.03))
    v, f = merge_vertices(box.vertices, box.faces)
    top = int(np.argmax(v[:, 1] + v[:, 0] + v[:, 2]))  # a corner on the +x +y +z side
    a, b = top, int(np.flatnonzero((np.abs(v - v[top]) < 1e-12).sum(axis=1) == 2)[0])
    tip = len(v)
    flap = [[a, b, tip], [b, a, tip]]
    v2 = np.r_[v, [v[a] + [0.005, 0.005, 0.0]]]
    f2 = np.r_[f, f[:1], flap]
    path = tmp_path / "flap.obj"
    trimesh.Trimesh(v2, f2, process=False).export(path)
    with pytest.warns(MeshFileWarning, match="repeat the vertices"):
        vv, ff = read_mesh(path)
    assert len(ff) == len(f) and len(vv) == len(v)
    prox = MeshProximity(vv, ff)
    edge = 0.5 * (v[a] + v[b]) + 1e-4 * np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    d, _ = prox.signed_distance(edge[None])
    assert d[0] > 0


# --- the Grand Challenge implants (skip without the reference data) -------------------------
JW = "kneeloads/JW/implant/"


def test_upside_down_insert_is_refused_and_turned_by_its_transform(tmp_path, files,
                                                                   parametric):
    """The parametric insert turned 180 deg about x (backside up): automatic detection would
    read the flat backside as articular; one error names the file and what to pass, and the
    transform it suggests loads the insert as before (same nodes, area, thickness)."""
    turn = np.diag([1.0, -1.0, -1.0, 1.0])  # 180 deg about x
    ins = parametric.insert
    trimesh.Trimesh(transform_points(turn, ins.vertices) * 1e3, ins.faces,
                    process=False).export(tmp_path / "flipped.stl")
    with pytest.raises(MeshError, match=r"flipped\.stl: the insert looks upside down.*"
                                        r"insert_transform.*articular_paths"):
        load_insert(tmp_path / "flipped.stl", units="mm")
    with pytest.raises(MeshError, match=r"flipped\.stl: the insert looks upside down"):
        load_implant(files / "femur.stl", tmp_path / "flipped.stl", units="mm",
                     frames="fitted", side=Side.RIGHT)
    turned = load_insert(tmp_path / "flipped.stl", units="mm", transform=turn)
    assert turned.n_nodes == ins.n_nodes
    assert turned.articular_area == pytest.approx(ins.articular_area, rel=1e-6)
    np.testing.assert_allclose(np.sort(turned.thickness), np.sort(ins.thickness), atol=1e-8)


def test_jw_implant_loads_with_cut_surfaces(shared_file):
    femur = shared_file(JW + "Femoral Component.stl")
    insert = shared_file(JW + "Tibial Insert.stl")
    cuts = [shared_file(JW + f"Tibial Insert_{s}_Cut_Ver2_Meshmixer.stl")
            for s in ("Lateral", "Medial")]
    auto = load_implant(femur, insert, units="m", side=Side.LEFT)
    cut = load_implant(femur, insert, units="m", side=Side.LEFT, articular_paths=cuts)
    for imp in (auto, cut):
        ins = imp.insert
        # 50.8 x 76.2 mm outline, 12 mm tall, two compartments of similar size
        np.testing.assert_allclose(np.ptp(ins.vertices, axis=0), [0.0508, 0.012, 0.0762],
                                   atol=3e-4)
        n_med = (ins.compartment == MEDIAL).sum()
        assert 0.4 < n_med / ins.n_nodes < 0.6
        # the JW medial cut lies at file z > 0 (a left knee): medial at z < 0 once mirrored
        d, _ = imp.femoral.signed_distance(transform_points(np.linalg.inv(pose_matrix(
            imp.neutral_pose)), ins.node_positions))
        assert abs(d[ins.compartment == MEDIAL].min()) < 1e-6
        assert abs(d[ins.compartment == LATERAL].min()) < 1e-6
    assert cut.insert.articular_area == pytest.approx(auto.insert.articular_area, rel=0.05)
    medial_cut = read_mesh(cuts[1], side=Side.LEFT)[0]
    assert (medial_cut[:, 2] <= 1e-9).all()


def test_dm_insert_with_contact_surface(shared_file):
    geometry = "kneeloads/DM/Geometry/"
    insert = load_insert(shared_file(geometry + "Tibial Insert decimated.stl"),
                         articular_paths=[shared_file(geometry + "Tibial Insert contact.stl")])
    assert insert.mesh.is_watertight
    assert 2e-3 < insert.articular_area < 4e-3  # two compartments of ~15 cm^2
    assert np.median(insert.thickness) > 4e-3


def test_tiny_insert_from_wrong_units(tmp_path, parametric):
    path = tmp_path / "metres.stl"
    trimesh.Trimesh(parametric.insert.vertices, parametric.insert.faces,
                    process=False).export(path)
    with pytest.raises(MeshError, match="units"):
        load_insert(path, units="mm")  # a metre file read as millimetres: 75 µm wide


def test_partly_flipped_winding_is_repaired(tmp_path, parametric):
    ins = parametric.insert
    faces = np.array(ins.faces)
    faces[::7] = faces[::7, ::-1]
    path = tmp_path / "flipped.ply"
    trimesh.Trimesh(ins.vertices, faces, process=False).export(path)
    with pytest.warns(MeshFileWarning, match="winding"):
        insert = load_insert(path)
    assert insert.enclosed_volume == pytest.approx(ins.enclosed_volume, rel=1e-6)
    assert insert.mesh.is_winding_consistent


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply", ".off"])
def test_every_format_gives_the_same_insert(tmp_path, parametric, suffix):
    ins = parametric.insert
    path = tmp_path / f"insert{suffix}"
    trimesh.Trimesh(ins.vertices, ins.faces, process=False).export(path)
    insert = load_insert(path)
    assert insert.n_nodes == ins.n_nodes
    assert insert.enclosed_volume == pytest.approx(ins.enclosed_volume, rel=1e-6)
