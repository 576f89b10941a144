"""Simulator drivers: approximate waveforms, CSV tables, sign conventions, msk cycles."""

import dataclasses

import numpy as np
import pytest

from cosim.contact import (
    SOFT_TISSUE_SEED003,
    Activity,
    ActivityOptions,
    CsvOptions,
    Iso14243_1Options,
    SoftTissue,
    SoftTissueModel,
    activity_loading,
    activity_waveforms,
    axial_load_line,
    iso14243_1_loading,
    iso14243_1_waveforms,
    iso14243_3_loading,
    iso14243_3_waveforms,
    loading_from_csv,
    loading_from_knee_cycle,
    solve_cycle,
)
from cosim.contact.verification import TwoSpheres
from cosim.contact.waveforms import periodic_curve
from cosim.core.errors import InputError
from cosim.core.stage_data import KneeCycle
from cosim.implant import Implant, flat_slab
from cosim.implant.slab import spherical_cups
from cosim.msk.knee_cycle import compartment_centroids, load_line_z

H = 0.008


@pytest.fixture(scope="module")
def implant():
    return Implant(TwoSpheres(0.04, 0.02), flat_slab(0.03, 0.07, H, 1e-3),
                   neutral_pose=(0, 0, 0, 0, H, 0))


def test_iso1_waveform_peaks_and_periodicity():
    w = iso14243_1_waveforms(101)
    assert w.axial_force_N.max() == pytest.approx(2600.0)
    assert w.axial_force_N.min() == pytest.approx(168.0)
    assert np.degrees(w.flexion_rad).max() == pytest.approx(58.0)
    assert np.degrees(w.flexion_rad).min() == pytest.approx(0.0, abs=1e-12)
    for v in (w.flexion_rad, w.axial_force_N, w.ap_force_N, w.ie_torque_Nm):
        assert v[0] == pytest.approx(v[-1])
    assert np.argmax(w.axial_force_N) in (13, 45)
    assert 65 <= np.argmax(w.flexion_rad) <= 78


def test_iso3_displacements():
    w = iso14243_3_waveforms(101)
    assert w.ap_displacement_m.min() == pytest.approx(-5.2e-3)
    assert np.degrees(w.ie_rotation_rad).max() == pytest.approx(5.7)
    assert np.degrees(w.ie_rotation_rad).min() == pytest.approx(-1.9)


@pytest.mark.parametrize("activity", list(Activity))
def test_activity_waveforms_scale_with_body_mass(activity):
    a = activity_waveforms(activity, 51, body_mass_kg=60.0)
    b = activity_waveforms(activity.value, 51, body_mass_kg=90.0)
    if activity is Activity.GAIT:
        np.testing.assert_allclose(a.axial_force_N, b.axial_force_N)
    else:
        np.testing.assert_allclose(b.axial_force_N, 1.5 * a.axial_force_N)
    assert np.all(a.axial_force_N > 0)


def test_unknown_activity_is_an_input_error():
    with pytest.raises(InputError, match="unknown activity"):
        activity_waveforms("jogging")


def test_periodic_curve_is_smooth_and_hits_key_points():
    y = periodic_curve([(0, 1.0), (25, 3.0), (50, -1.0)], 201)
    assert y[0] == pytest.approx(1.0) and y[50] == pytest.approx(3.0)
    assert y[100] == pytest.approx(-1.0) and y[-1] == pytest.approx(1.0)
    assert y.max() == pytest.approx(3.0) and y.min() == pytest.approx(-1.0)


def test_force_control_signs_and_springs(implant):
    load = iso14243_1_loading(implant, Iso14243_1Options(medial_offset_m=0.004))
    w = iso14243_1_waveforms(101)
    assert list(load.prescribed) == [True, False, False, False, False, False]
    np.testing.assert_allclose(load.generalised_force[:, 4], -w.axial_force_N)
    np.testing.assert_allclose(load.generalised_force[:, 3], -w.ap_force_N)
    np.testing.assert_allclose(load.generalised_force[:, 2], w.ie_torque_Nm)  # tibial internal
    np.testing.assert_allclose(load.generalised_force[:, 1], 0.004 * w.axial_force_N)
    assert load.spring_stiffness[3] == pytest.approx(9300.0)
    assert load.spring_stiffness[2] == pytest.approx(0.36 * 180 / np.pi)
    assert load.spring_dead_zone[3] == pytest.approx(2.5e-3)
    assert load.spring_dead_zone[2] == pytest.approx(np.radians(6))


def test_default_offset_is_seven_percent_of_width(implant):
    assert axial_load_line(implant) == pytest.approx(-0.07 * 0.07)
    assert axial_load_line(implant, medial_fraction=0.5) == pytest.approx(0.0, abs=1e-6)
    assert axial_load_line(implant, medial_fraction=0.6) == pytest.approx(-0.2 * 0.02, rel=1e-3)
    with pytest.raises(InputError):
        axial_load_line(implant, medial_offset_m=0.001, medial_fraction=0.6)


def test_displacement_control_prescribes_ap_and_ie(implant):
    load = iso14243_3_loading(implant)
    w = iso14243_3_waveforms(101)
    assert list(load.prescribed) == [True, False, True, True, False, False]
    np.testing.assert_allclose(load.pose[:, 3], -w.ap_displacement_m)
    np.testing.assert_allclose(load.pose[:, 2], w.ie_rotation_rad)  # tibial internal


def test_csv_round_trip(implant, tmp_path):
    w = iso14243_1_waveforms(21)
    path = tmp_path / "iso.csv"
    rows = np.c_[w.gait_percent, np.degrees(w.flexion_rad), w.axial_force_N, w.ap_force_N,
                 w.ie_torque_Nm]
    np.savetxt(path, rows, delimiter=",", comments="",
               header="gait_percent,flexion_deg,axial_force_N,ap_force_N,ie_torque_Nm")
    a = loading_from_csv(implant, CsvOptions(path=path))
    b = iso14243_1_loading(implant, Iso14243_1Options(n_frames=21))
    np.testing.assert_allclose(a.generalised_force, b.generalised_force, atol=1e-9)
    np.testing.assert_allclose(a.pose, b.pose, atol=1e-12)


def test_csv_errors_name_the_file(implant, tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("gait_percent,flexion_deg\n0,0\n50,10\n100,0\n")
    with pytest.raises(InputError, match="bad.csv.*needs columns"):
        loading_from_csv(implant, CsvOptions(path=path))
    with pytest.raises(InputError, match="missing.csv"):
        loading_from_csv(implant, CsvOptions(path=tmp_path / "missing.csv"))


def test_knee_cycle_split_is_reproduced(implant):
    """An msk cycle with a 65:35 split becomes a load whose solve gives the same split."""
    n = 5
    total = np.linspace(800, 2400, n)
    pose = np.tile([0.0, 0.0, 0.0, 0.0, H, 0.0], (n, 1))
    cycle = KneeCycle(np.linspace(0, 1, n), pose, 0.65 * total, 0.35 * total, total,
                      np.zeros(n), source="test")
    load = loading_from_knee_cycle(cycle, implant)
    assert list(load.prescribed) == [True, False, True, True, False, True]
    ticks = []
    out, _ = solve_cycle(implant, load, progress=ticks.append)
    assert out.converged.all() and sum(ticks) == n  # one progress tick per frame
    np.testing.assert_allclose(out.force_total_N, total, rtol=1e-3)
    np.testing.assert_allclose(out.force_medial_N / out.force_total_N, 0.65, atol=0.005)


def _pitted_slab(half_spacing):
    """A 30 x 80 mm slab (1 mm grid) worn by two flat-floored pits 25 mm square, 0.7 mm deep
    medially and 0.6 mm laterally, each centred 2 mm outside ``±half_spacing``: scars that the
    femur's spheres sit in but that are not centred on them."""
    slab = flat_slab(0.03, 0.08, H, 1e-3)
    x = slab.node_positions

    def pit(z_centre, depth):
        return np.where((np.abs(x[:, 0]) < 0.0125) & (np.abs(x[:, 2] - z_centre) < 0.0125),
                        depth, 0.0)

    drop = pit(-half_spacing - 2e-3, 7e-4) + pit(half_spacing + 2e-3, 6e-4)
    return slab, slab.with_node_positions(x - drop[:, None] * [0.0, 1.0, 0.0])


def _resultant_z(out, history):
    """z of the line of action of the contact's compartment forces [m], per frame."""
    z = history.centre_of_pressure_m[:, :, 2]
    return (out.force_medial_N * z[:, 0] + out.force_lateral_N * z[:, 1]) / out.force_total_N


def test_knee_cycle_load_line_is_carried_onto_a_worn_insert():
    """Two spheres (R = 40 mm, z = ±20 mm) in off-centre pits of a worn slab, under a 65:35
    split about the unworn slab's compartment centroids, the msk stage's load line ``z_F``.

    The pit floors are flat (normals +y), so the contact's frontal moment balance is exactly
    ``Σ F_c z_c = F z_F``: carried, the contact's resultant lies on the msk line to the solve's
    tolerance (µm), and its medial share is the split's up to the 0.1-0.2 mm between the
    spheres' contact and the centroids. Probed on the worn insert (a cycle without the line),
    each compartment pressed into its own pit (``compartment_contact_centres``) has its centre
    under its sphere, z = ±d: the line is the split about the spheres' contacts,
    ``0.65 (-d) + 0.35 d = -0.3 d`` (not the centroids' -6.25 mm), which the contact carries
    (resultant within µm, share 0.646: the adduction the solve finds shifts both contacts
    ~0.15 mm)."""
    d = 0.02
    fresh, worn = _pitted_slab(d)
    n = 2
    total = np.array([1000.0, 2400.0])
    fm, fl = 0.65 * total, 0.35 * total
    line = load_line_z(fm, fl, compartment_centroids(fresh))
    pose = np.tile([0.0, 0.0, 0.0, 0.0, H, 0.0], (n, 1))
    implant = Implant(TwoSpheres(0.04, d), worn, neutral_pose=(0, 0, 0, 0, H, 0))
    carried = KneeCycle(np.linspace(0, 1, n), pose, fm, fl, total, np.zeros(n), source="test",
                        load_line_z_m=line)
    out, history = solve_cycle(implant, loading_from_knee_cycle(carried, implant))
    assert out.converged.all()
    np.testing.assert_allclose(_resultant_z(out, history), line, atol=2e-5)
    np.testing.assert_allclose(out.force_medial_N / out.force_total_N, 0.65, atol=0.01)
    probed = dataclasses.replace(carried, load_line_z_m=None)
    out_p, history_p = solve_cycle(implant, loading_from_knee_cycle(probed, implant))
    assert np.all(np.abs(line + 0.3 * d) > 2e-4)
    np.testing.assert_allclose(_resultant_z(out_p, history_p), -0.3 * d, atol=2e-5)
    np.testing.assert_allclose(out_p.force_medial_N / out_p.force_total_N, 0.65, atol=0.01)


def test_knee_cycle_load_line_mirrors_with_the_knee():
    """The same knee mirrored in z (insert reflected, compartment labels kept; pose's
    adduction, internal and lateral negated; the msk line negated): the applied adduction
    moment changes sign, the contact's resultant is the mirrored line and the split is kept."""
    d = 0.02
    _, worn = _pitted_slab(d)
    n = 2
    total = np.array([1000.0, 2400.0])
    pose = np.tile([0.0, 0.0, 0.0, 0.0, H, 0.0], (n, 1))
    pose[:, 5] = 5e-4
    line = np.array([-0.006, -0.004])
    flip = np.array([1.0, -1.0, -1.0, 1.0, 1.0, -1.0])
    results = []
    for insert, sign in ((worn, 1.0), (worn.mirrored(), -1.0)):
        implant = Implant(TwoSpheres(0.04, d), insert, neutral_pose=(0, 0, 0, 0, H, 0))
        cycle = KneeCycle(np.linspace(0, 1, n), pose * (flip if sign < 0 else 1.0),
                          0.65 * total, 0.35 * total, total, np.zeros(n), source="test",
                          load_line_z_m=sign * line)
        load = loading_from_knee_cycle(cycle, implant)
        out, history = solve_cycle(implant, load)
        assert out.converged.all()
        results.append((load.generalised_force[:, 1], _resultant_z(out, history),
                        out.force_medial_N / out.force_total_N))
    (q_r, z_r, share_r), (q_l, z_l, share_l) = results
    np.testing.assert_allclose(q_l, -q_r, rtol=1e-12)
    np.testing.assert_allclose(z_r, line, atol=2e-5)
    np.testing.assert_allclose(z_l, -line, atol=2e-5)
    np.testing.assert_allclose(share_l, share_r, atol=1e-4)


def test_knee_cycle_restraint_settles_femur_into_the_cups():
    """Two spheres (R_f = 30 mm) in two spherical cups (R_c = 60 mm) whose lowest points lie
    a = 4 mm anterior of the cycle's AP, under F = 2000 N. Prescribed AP keeps the femur at 0.
    With an AP spring k = 100 N/mm outside ±w = 1 mm, the femur slides to the x where the cups'
    restoring force balances the spring (the contact force passes through the cup centres,
    L = R_c - R_f from the sphere centres): F (a - x) / sqrt(L² - (a - x)²) = k (x - w),
    x = 2.2013 mm; IE stays at 0 by symmetry."""
    rc, rf, d, a, k, w, force = 0.06, 0.03, 0.02, 0.004, 1.0e5, 1.0e-3, 2000.0
    implant = Implant(TwoSpheres(rf, d), spherical_cups(rc, d, a, H, 1e-3),
                      neutral_pose=(0, 0, 0, 0, H, 0))
    n = 2
    total = np.full(n, force)
    cycle = KneeCycle(np.linspace(0, 1, n), np.tile([0.0, 0.0, 0.0, 0.0, H, 0.0], (n, 1)),
                      total / 2, total / 2, total, np.zeros(n), source="test")
    held, _ = solve_cycle(implant, loading_from_knee_cycle(cycle, implant))
    np.testing.assert_array_equal(held.pose[:, 3], 0.0)
    load = loading_from_knee_cycle(cycle, implant, soft_tissue=SoftTissue(k, w, 50.0, 0.0))
    assert list(load.prescribed) == [True, False, False, False, False, True]
    out, _ = solve_cycle(implant, load)
    length = rc - rf
    exact = 2.2013e-3
    assert force * (a - exact) / np.sqrt(length ** 2 - (a - exact) ** 2) == pytest.approx(
        k * (exact - w), rel=1e-3)
    assert out.converged.all()
    np.testing.assert_allclose(out.pose[:, 3], exact, atol=3e-5)  # 0.3 % of the 2.2 mm
    np.testing.assert_allclose(out.pose[:, 2], 0.0, atol=1e-5)


def test_knee_cycle_restraint_needs_constant_ap_ie(implant):
    n = 3
    pose = np.tile([0.0, 0.0, 0.0, 0.0, H, 0.0], (n, 1))
    pose[:, 3] = [0.0, 1e-3, 0.0]
    total = np.full(n, 1000.0)
    cycle = KneeCycle(np.linspace(0, 1, n), pose, total / 2, total / 2, total, np.zeros(n))
    with pytest.raises(InputError, match="soft_tissue"):
        loading_from_knee_cycle(cycle, implant, soft_tissue=SoftTissueModel.SEED003)


def test_activity_loading_source(implant):
    load = activity_loading(implant, ActivityOptions(activity=Activity.SQUAT, n_frames=11,
                                                     soft_tissue=SOFT_TISSUE_SEED003))
    assert load.source == "squat" and load.n_frames == 11
