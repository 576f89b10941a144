"""The seed-004 simulator in the contact path: component alignment, the Stanmore rig frames and
its four-spring restraint (cosim.contact.drivers, cosim.contact.solver)."""

import dataclasses

import numpy as np
import pytest

from cosim.contact import ContactSettings, evaluate_contact, solve_cycle
from cosim.contact.drivers import (
    SOFT_TISSUE_SEED003,
    Iso14243_1Options,
    SoftTissueModel,
    StanmoreRig,
    four_spring_wrench,
    iso14243_1_loading,
    stanmore_soft_tissue,
)
from cosim.contact.evaluate import dof_axes
from cosim.core.errors import InputError
from cosim.core.frames import inverse_transform, pose_from_matrix, pose_matrices, pose_matrix
from cosim.core.stage_data import KneeLoading
from cosim.implant import DESIGNS, build_implant
from cosim.implant.alignment import placed_implant

N = 11  # frames: enough for the invariances, fast


@pytest.fixture(scope="module")
def implant():
    return build_implant(DESIGNS["cr_conforming"], element_size=0.003)


@pytest.fixture(scope="module")
def settings():
    return ContactSettings()


def _loading(implant, **options) -> KneeLoading:
    return iso14243_1_loading(implant, Iso14243_1Options(n_frames=N, **options))


def _same_loading(a: KneeLoading, b: KneeLoading):
    for f in dataclasses.fields(KneeLoading):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray) or isinstance(vb, np.ndarray):
            assert np.array_equal(va, vb), f.name
        else:
            assert va == vb, f.name


def test_zero_alignment_is_the_unplaced_loading(implant):
    """Zero alignment (as tuples or arrays of zeros) gives exactly today's loading."""
    base = _loading(implant)
    assert not base.placed
    for fa, ia in (((0.0,) * 6, np.zeros(6)), (np.zeros(6), (0.0,) * 6)):
        _same_loading(_loading(implant, femoral_alignment=fa, insert_alignment=ia), base)


def test_identity_placement_reproduces_the_solve(implant, settings):
    """A loading placed by identity transforms goes through the solver's placement path and
    must give the unplaced results (pose, pressures, forces, slip) to round-off."""
    base = _loading(implant, soft_tissue=SoftTissueModel.STANMORE)
    ident = dataclasses.replace(base, tray_M_insert=np.eye(4), carriage_M_femoral=np.eye(4))
    c0, h0 = solve_cycle(implant, base, settings)
    c1, h1 = solve_cycle(implant, ident, settings)
    assert c0.converged.all()
    assert np.allclose(c1.pose, c0.pose, atol=1e-14)
    assert np.allclose(h1.pressure_Pa, h0.pressure_Pa, rtol=1e-12, atol=1e-6)
    assert np.allclose(h1.slip_m, h0.slip_m, atol=1e-15)
    assert np.allclose(c1.force_medial_N, c0.force_medial_N, rtol=1e-12)
    assert np.allclose(h1.centre_of_pressure_m, h0.centre_of_pressure_m, atol=1e-14,
                       equal_nan=True)


def test_femoral_offset_equals_moving_the_femur(implant, settings):
    """A component placed at ``carriage_M_femoral`` in the carriage frame, with the carriage at
    pose q, is the component at ``pose_matrix(q) · carriage_M_femoral``: same contact, and the
    generalised forces are the same wrench taken about the other origin."""
    f_m_c = pose_matrix([0.0, 0.0, 0.0, 0.0005, -0.0005, 0.0])  # FE-axis offset: AP and IS
    placed = placed_implant(implant, np.eye(4), f_m_c)
    q = np.array(placed.neutral_pose)
    q[0], q[4] = 0.2, q[4] - 3e-4  # flexed about the FE axis, pressed in
    q_c = pose_from_matrix(pose_matrix(q) @ f_m_c)  # the equivalent shifted component pose
    r_axis, r_comp = evaluate_contact(placed, q, settings), evaluate_contact(implant, q_c,
                                                                             settings)
    assert r_comp.n_active > 20
    assert np.allclose(r_axis.pressure_Pa, r_comp.pressure_Pa, rtol=1e-9, atol=1e-3)
    assert np.allclose(r_axis.generalised_force[3:], r_comp.generalised_force[3:], rtol=1e-9)
    moment_axis = r_comp.moment_Nm + np.cross(r_comp.moment_point_m - q[3:], r_comp.force_N)
    omega, _ = dof_axes(q)
    assert np.allclose(r_axis.generalised_force[:3], omega @ moment_axis, rtol=1e-8, atol=1e-9)


def _wrench_of(gen: np.ndarray, pose: np.ndarray):
    """(moment about the femoral origin, force) whose generalised force is ``gen``."""
    omega, _ = dof_axes(pose)
    return np.linalg.solve(omega, gen[:3]), gen[3:]


def test_moving_components_and_loads_together_changes_nothing(implant, settings):
    """Carry the insert, the femur and the loads by one rigid motion G (a turn about the tibial
    axis and a shift): the tray frame sees everything moved, yet the contact pressures, forces
    and the component pose in the insert frame are the same. Both are solved to 1 % of the
    default tolerances, so that the two solves of one equilibrium agree far inside the
    comparison below (at the default 0.5 N a swing frame may land apart within the tolerance,
    which moves its peak pressure by more than the comparison allows; docs/implants.md)."""
    soft = dataclasses.replace(SOFT_TISSUE_SEED003, ap_stiffness_N_per_m=0.0)  # IE spring only
    base = _loading(implant, soft_tissue=soft)
    g = pose_matrix([0.0, 0.0, np.radians(4.0), 0.003, -0.002, 0.004])
    m = g @ pose_matrices(base.pose)
    pose_t = np.array([pose_from_matrix(x) for x in m])
    gen_t = np.zeros_like(base.generalised_force)
    for i, (q, qt) in enumerate(zip(base.pose, pose_t, strict=True)):
        moment, force = _wrench_of(base.generalised_force[i], q)
        gen_t[i, :3] = dof_axes(qt)[0] @ (g[:3, :3] @ moment)
        gen_t[i, 3:] = g[:3, :3] @ force
    neutral_t = pose_from_matrix(g @ pose_matrix(base.spring_neutral))
    moved = dataclasses.replace(base, pose=pose_t, generalised_force=gen_t,
                                spring_neutral=neutral_t, tray_M_insert=g)
    tight = dataclasses.replace(settings, force_tolerance_N=5e-3, moment_tolerance_Nm=5e-5)
    c0, h0 = solve_cycle(implant, base, tight)
    c1, h1 = solve_cycle(implant, moved, tight)
    ok = c0.converged & c1.converged  # the same frames (swing, IE spring only) stall in both
    assert np.array_equal(c0.converged, c1.converged) and ok.sum() >= N - 3
    load = h0.force_medial_N + h0.force_lateral_N
    assert np.allclose((h1.force_medial_N + h1.force_lateral_N)[ok], load[ok], rtol=2e-3,
                       atol=2.0)
    assert np.allclose(h1.peak_pressure_Pa[ok], h0.peak_pressure_Pa[ok], rtol=2e-2)
    assert np.allclose(c1.pose[ok, 3:], c0.pose[ok, 3:], atol=2e-5)
    assert np.allclose(c1.pose[ok, :3], c0.pose[ok, :3], atol=2e-3)


def test_four_spring_stiffness_is_the_formula():
    """Central differences of the exact four-spring wrench at the neutral: k_AP = 4 K,
    k_IE = 4 K ΔML², no AP-IE coupling; an axis offset e couples them by 4 K e."""
    k, d, h = 5.21e3, 28.7e-3, 1e-6
    fu = (four_spring_wrench(h, 0.0, k, d)[0] - four_spring_wrench(-h, 0.0, k, d)[0]) / (2 * h)
    mt = (four_spring_wrench(0.0, h, k, d)[1] - four_spring_wrench(0.0, -h, k, d)[1]) / (2 * h)
    ft = (four_spring_wrench(0.0, h, k, d)[0] - four_spring_wrench(0.0, -h, k, d)[0]) / (2 * h)
    mu = (four_spring_wrench(h, 0.0, k, d)[1] - four_spring_wrench(-h, 0.0, k, d)[1]) / (2 * h)
    soft = stanmore_soft_tissue(k, d)
    assert -fu == pytest.approx(soft.ap_stiffness_N_per_m, rel=1e-9) == 4 * k
    assert -mt == pytest.approx(soft.ie_stiffness_Nm_per_rad, rel=1e-8)
    assert soft.ie_stiffness_Nm_per_rad == pytest.approx(4 * k * d * d)
    assert soft.ie_stiffness_Nm_per_rad * np.pi / 180 == pytest.approx(0.300, abs=1e-3)
    assert abs(ft) < 1e-9 and abs(mu) < 1e-9
    e = 0.5e-3
    ft_e = (four_spring_wrench(0.0, h, k, d, e)[0] - four_spring_wrench(0.0, -h, k, d, e)[0]) \
        / (2 * h)
    assert -ft_e == pytest.approx(4 * k * e, rel=1e-6)
    # the diagonal model over the operating range: sin(2θ)/(2θ), 2.1 % softer at 10 degrees
    th = np.radians(10.0)
    assert four_spring_wrench(0.0, th, k, d)[1] / (-4 * k * d * d * th) > 0.975


def test_rig_loading_springs_neutral_and_ap_moment(implant):
    """The rig's loading: springs 4K / 4KΔML² about the nominal placement, a misaligned
    component starts off that neutral, and the AP force through an ML-offset IE axis adds the
    IE moment ω_internal · ((p - t) × f) of a force f = -F_ap e_x at p = (0, t_y, 0)."""
    rig = StanmoreRig(ie_axis_lateral_m=0.01)
    nominal = _loading(implant, rig=rig, soft_tissue=SoftTissueModel.STANMORE)
    assert nominal.placed and nominal.source.endswith("+rig")
    assert nominal.spring_stiffness[3] == pytest.approx(4 * 5.21e3)
    assert nominal.spring_stiffness[2] == pytest.approx(4 * 5.21e3 * 0.0287 ** 2)
    assert np.allclose(nominal.pose[0, 1:], nominal.spring_neutral[1:], atol=1e-15)
    shifted = _loading(implant, rig=rig, soft_tissue=SoftTissueModel.STANMORE,
                       femoral_alignment=(0.0, 0.0, 0.0, 0.001, 0.0, 0.0))
    assert np.allclose(shifted.spring_neutral, nominal.spring_neutral)
    # the component 1 mm anterior on its carriage: the carriage starts 1 mm posterior
    assert shifted.pose[0, 3] == pytest.approx(nominal.pose[0, 3] - 0.001)
    free = _loading(implant)  # no rig: AP force at the femoral origin
    ap_force = -free.generalised_force[:, 3]
    for i in (2, 5):
        q = nominal.pose[i]
        t = q[3:]
        moment = np.cross(np.array([0.0, t[1], 0.0]) - t, [-ap_force[i], 0.0, 0.0])
        extra = dof_axes(q)[0] @ moment
        assert nominal.generalised_force[i, 2] == pytest.approx(
            free.generalised_force[i, 2] + extra[2], rel=1e-12, abs=1e-12)
    assert np.abs(nominal.generalised_force[:, 2] - free.generalised_force[:, 2]).max() > 0.5


def test_rig_solve_reports_in_the_insert_frame(implant, settings):
    """A tilted insert in the rig: KneeCycle.pose is the component in the insert frame, i.e.
    ``tray_M_insert⁻¹ · pose_matrix(q_rig) · carriage_M_femoral`` of the rig pose."""
    loading = _loading(implant, rig=StanmoreRig(), soft_tissue=SoftTissueModel.STANMORE,
                       insert_alignment=(np.radians(1.0), 0.0, 0.0, 0.0, 0.0, 0.0))
    cycle, history = solve_cycle(implant, loading, settings)
    assert cycle.converged.sum() >= N - 1
    rig_pose = np.array([pose_from_matrix(loading.tray_M_insert @ m @
                                          inverse_transform(loading.carriage_M_femoral))
                         for m in history.femur_pose])
    assert np.allclose(rig_pose[:, 0], loading.pose[:, 0], atol=1e-12)  # flexion prescribed
    assert np.allclose(pose_matrices(cycle.pose), history.femur_pose, atol=1e-14)
    # the slip is that of the component over the insert's own nodes
    assert history.slip_m.shape == (N, implant.insert.n_nodes, 3)
    normals = implant.insert.node_normals
    assert np.abs(np.einsum("nki,ki->nk", history.slip_m, normals)).max() < 1e-12


def test_rig_options_are_checked(implant):
    """The rig and restraint as a config gives them (load.driver_options) become the driver's
    typed options, or an error naming the option."""
    from orchestrator.options import options_from

    o = options_from(Iso14243_1Options, {"rig": {"spring_offset_m": 0.03},
                                         "soft_tissue": "Stanmore"}, "load.driver_options")
    assert o.rig == StanmoreRig(spring_offset_m=0.03)
    assert o.soft_tissue is SoftTissueModel.STANMORE
    _same_loading(_loading(implant, rig=StanmoreRig(spring_offset_m=0.03),
                           soft_tissue=SoftTissueModel.STANMORE),
                  iso14243_1_loading(implant, dataclasses.replace(o, n_frames=N)))
    with pytest.raises(InputError, match="load.driver_options.rig.spring_k: unknown setting"):
        options_from(Iso14243_1Options, {"rig": {"spring_k": 1.0}}, "load.driver_options")
    with pytest.raises(InputError, match="positive"):
        StanmoreRig(spring_stiffness_N_per_m=-1.0)
    with pytest.raises(InputError, match="load.driver_options.soft_tissue: 'stanmoor' is not one"):
        options_from(Iso14243_1Options, {"soft_tissue": "stanmoor"}, "load.driver_options")
    with pytest.raises(InputError, match="unknown DOF"):
        _loading(implant, femoral_alignment={"tilt": 0.1})
