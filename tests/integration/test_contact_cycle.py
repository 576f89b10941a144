"""Whole cycles on parametric implants (and the JW implant when the reference data is there)."""

import numpy as np
import pytest

from cosim.contact import (
    ContactSettings,
    Iso14243_3Options,
    evaluate_contact,
    iso14243_1_loading,
    iso14243_3_loading,
    solve_cycle,
)
from cosim.contact.evaluate import node_clusters
from cosim.core.stage_data import KneeLoading
from cosim.implant import DESIGNS, build_implant


@pytest.fixture(scope="module")
def implant():
    return build_implant(DESIGNS["cr_conforming"])


@pytest.fixture(scope="module")
def iso1(implant):
    load = iso14243_1_loading(implant)
    return load, *solve_cycle(implant, load)


def test_iso1_cycle_balances_the_axial_load(iso1):
    load, cycle, history = iso1
    assert cycle.converged.mean() >= 0.95
    assert np.all(np.isfinite(cycle.pose)) and np.all(np.isfinite(history.pressure_Pa))
    ok = cycle.converged
    tol = ContactSettings().force_tolerance_N
    # superior DOF: contact balances the applied axial force (no spring acts on it)
    np.testing.assert_allclose(cycle.force_total_N[ok], -load.generalised_force[ok, 4],
                               atol=tol * 1.01)
    assert cycle.force_total_N.max() == pytest.approx(2600.0, rel=1e-3)
    np.testing.assert_allclose(cycle.force_medial_N + cycle.force_lateral_N, cycle.force_total_N)


def test_iso1_medial_offset_loads_the_medial_side(iso1):
    _, cycle, _ = iso1
    peak = np.argmax(cycle.force_total_N)
    assert cycle.force_medial_N[peak] / cycle.force_total_N[peak] > 0.55


def test_history_shapes_and_physics(iso1, implant):
    _, cycle, history = iso1
    n, k = 101, implant.insert.n_nodes
    assert history.pressure_Pa.shape == (n, k) and history.slip_m.shape == (n, k, 3)
    assert np.all(history.pressure_Pa >= 0)
    assert 1e6 < history.peak_pressure_Pa.max() < 1e8  # MPa range of TKR contact
    # slip lies in the insert's tangent plane
    normal_part = np.einsum("fki,ki->fk", history.slip_m, implant.insert.node_normals)
    assert np.abs(normal_part).max() < 1e-12
    sliding = np.linalg.norm(history.slip_m, axis=2).sum(axis=0)
    loaded = history.pressure_Pa.max(axis=0) > 0
    assert sliding[loaded].max() > 1e-3  # mm-scale sliding over the cycle
    a = history.contact_area_m2
    normal = history.mean_pressure_Pa[a > 0] * a[a > 0]  # Σ p A >= its y component
    assert np.all(normal >= cycle.force_total_N[a > 0] * (1 - 1e-9))
    assert np.all(normal <= 1.3 * cycle.force_total_N[a > 0])


def test_centred_load_on_symmetric_design_splits_evenly(implant):
    load = iso14243_3_loading(implant, Iso14243_3Options(n_frames=11, medial_fraction=0.5))
    cycle, _ = solve_cycle(implant, load)
    loaded = cycle.converged & (cycle.force_total_N > 1000)
    assert loaded.sum() >= 3
    share = cycle.force_medial_N[loaded] / cycle.force_total_N[loaded]
    np.testing.assert_allclose(share, 0.5, atol=0.01)


def test_uniformly_worn_insert_lowers_the_femur(implant):
    """Lowering every articular node by w moves the solved femur down by w (thickness changes
    by w/h, so the load carried at the same penetration changes only slightly)."""
    load = iso14243_3_loading(implant, Iso14243_3Options(n_frames=5))
    wear = 5e-5
    ins = implant.insert
    worn = implant.with_insert(ins.with_node_positions(ins.node_positions - [0, wear, 0]))
    a, _ = solve_cycle(implant, load)
    b, _ = solve_cycle(worn, load)
    ok = a.converged & b.converged
    np.testing.assert_allclose(a.pose[ok, 4] - b.pose[ok, 4], wear, atol=5e-6)


def test_unloaded_cycle_is_defined(implant):
    base = iso14243_3_loading(implant, Iso14243_3Options(n_frames=5))
    load = KneeLoading(base.time_s, base.pose, base.prescribed,
                       np.zeros_like(base.generalised_force), source="unloaded")
    cycle, history = solve_cycle(implant, load)
    assert np.all(np.isfinite(cycle.pose)) and np.all(np.isfinite(cycle.residual))
    assert np.all(cycle.force_total_N >= 0)


def test_jw_mesh_femur_contact(shared_file):
    """The JW Grand Challenge implant (STL): both compartments load when pressed, and the exact
    cluster culling changes nothing."""
    implant_module = pytest.importorskip("cosim.implant")
    if not hasattr(implant_module, "load_implant"):
        pytest.skip("cosim.implant.load_implant is not available yet")
    load_implant = implant_module.load_implant
    root = shared_file("kneeloads/JW/implant/Tibial Insert.stl").parent
    implant = load_implant(root / "Femoral Component.stl", root / "Tibial Insert.stl",
                           articular_paths=[root / "Tibial Insert_Medial_Cut_Ver2_Meshmixer.stl",
                                            root / "Tibial Insert_Lateral_Cut_Ver2_Meshmixer.stl"])
    pose = np.array(implant.neutral_pose)
    pose[4] -= 1e-4
    plain = evaluate_contact(implant, pose)
    culled = evaluate_contact(implant, pose,
                              clusters=node_clusters(implant.insert.node_positions))
    assert plain.force_medial_N > 100 and plain.force_lateral_N > 100
    np.testing.assert_array_equal(plain.pressure_Pa, culled.pressure_Pa)
