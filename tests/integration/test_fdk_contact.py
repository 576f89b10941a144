"""The FDK knee on the contact stage's elastic foundation (cosim.contact.evaluate_contact bound
to a coarse parametric implant): passive sweep, stance frames with muscles, a worn insert."""

import functools
import logging
import re

import numpy as np
import pytest

from cosim.contact import ContactSettings, InsertContact, evaluate_contact, solve_cycle
from cosim.implant import DESIGNS
from cosim.implant.parametric import build_implant
from cosim.msk.fdk import (
    FdkSettings,
    equilibrium_loading,
    fdk_trial,
    joint_line_height,
    passive_flexion,
)
from cosim.msk.knee_cycle import compartment_centroids, knee_cycle
from cosim.msk.model import GRAVITY_MPS2, build_model
from cosim.msk.trials.generic_gait import generic_gait
from cosim.wear.synthetic import scarred_insert


@pytest.fixture(scope="module")
def implant():
    return build_implant(element_size=3e-3)


def _contact(implant):
    return functools.partial(evaluate_contact, implant, settings=ContactSettings())


def _scarred(implant):
    """A smooth 0.3 mm medial wear scar."""
    return implant.with_insert(scarred_insert(implant.insert,
                                              compartment_centroids(implant.insert)[0]))


def test_passive_sweep_on_the_elastic_foundation(implant):
    lm = build_model(neutral_pose=implant.neutral_pose)
    settings = FdkSettings()
    load = 300.0
    res = passive_flexion(lm, _contact(implant), np.radians([0.0, 20.0, 40.0]),
                          joint_line_height(implant), settings, load)
    assert res.converged.all()
    assert np.all(np.abs(res.residual) <= settings.tolerance)
    assert res.regularisation_share.max() < 0.01
    m = sum(lm.description.segments[s].mass_kg for s in ("tibia", "talus", "calcn"))
    # ligament tension only adds compression to the applied load less the shank weight
    assert np.all(res.force_total_N >= load - m * GRAVITY_MPS2 - 1.0)
    assert np.all(res.force_medial_N > 0) and np.all(res.force_lateral_N > 0)


def test_stance_frames_match_the_rigid_knee_load_and_the_contact_stage(implant):
    trial = generic_gait(n_frames=21)
    contact = _contact(implant)
    res = fdk_trial(trial, implant, contact, FdkSettings(), frames=[3, 4])
    assert res.converged.all()
    rigid = knee_cycle(trial, implant)
    # the same muscles balance the same moments: the axial load stays within 20 %
    ratio = res.force_total_N / rigid.force_total_N[[3, 4]]
    assert np.all(np.abs(ratio - 1.0) < 0.2)
    # the secondary DOFs moved off the neutral pose in response to the loads
    assert np.abs(res.pose[:, 1:] - np.asarray(implant.neutral_pose)[1:]).max() > 1e-5
    cycle = res.knee_cycle()
    assert cycle.source == "fdk" and cycle.ligament_forces_N
    # one equilibrium: the FDK's pose is in equilibrium under the loading; the contact stage
    # (warm-started from the previous frame) stays there, within its tolerance-limited
    # precision (0.5 N over a stiffness of about 1e6 N/m: 0.5 um), with the FDK's forces
    loading = equilibrium_loading(res)
    solved, history = solve_cycle(implant, loading, ContactSettings())
    np.testing.assert_allclose(solved.pose, cycle.pose, rtol=0, atol=1e-6)
    for name in ("force_medial_N", "force_lateral_N", "force_total_N"):
        np.testing.assert_allclose(getattr(solved, name), getattr(cycle, name), rtol=0.01)
    # the fixed arm reuses that loading on a worn insert: the femur sinks into the scar under
    # the same axial load (contact tolerance 0.5 N)
    worn, _ = solve_cycle(_scarred(implant), loading, ContactSettings())
    assert worn.converged.all()
    np.testing.assert_allclose(worn.force_total_N, cycle.force_total_N, atol=1.0)
    assert np.all(worn.pose[:, 4] < cycle.pose[:, 4] + 1e-9)


def test_a_worn_insert_changes_the_knee_through_the_same_call(implant):
    """0.3 mm medial scar: the medial condyle sinks, the MCL slackens (seed 000 section 3.1:
    MCL force -19 % after 30 Mc); the converged frames stay in equilibrium."""
    trial = generic_gait(n_frames=21)
    worn = _scarred(implant)
    a = fdk_trial(trial, implant, _contact(implant), FdkSettings(), frames=[3, 4])
    b = fdk_trial(trial, worn, _contact(worn), FdkSettings(), frames=[3, 4])
    assert a.converged.all() and b.converged.all()
    mcl = [k for k, n in enumerate(a.ligament_names) if n.startswith("MCL")]
    assert b.ligament_force_N[:, mcl].sum() < a.ligament_force_N[:, mcl].sum()
    assert np.abs(b.pose - a.pose).max() > 1e-5


def test_analytic_contact_stiffness_finds_the_same_equilibrium(implant):
    """InsertContact hands the FDK the contact's analytic Jacobian (no finite differences of
    the contact): the same frames converge to the same poses, within the precision the
    residual tolerance allows (the issue's 0.1 mm / 0.1 deg), and the same forces (1 %)."""
    trial = generic_gait(n_frames=21)
    fd = fdk_trial(trial, implant, _contact(implant), FdkSettings(), frames=[3, 4, 8])
    analytic = fdk_trial(trial, implant, InsertContact(implant, ContactSettings()),
                         FdkSettings(), frames=[3, 4, 8])
    assert fd.converged.all() and analytic.converged.all()
    diff = np.abs(fd.pose - analytic.pose)
    assert np.degrees(diff[:, :3]).max() < 0.1 and diff[:, 3:].max() < 1e-4
    np.testing.assert_allclose(analytic.force_total_N, fd.force_total_N, rtol=0.01)


def test_a_condyle_lifting_off_does_not_trap_the_solve():
    """Heel strike of the generic cycle (frames 0-1, 2 mm cr_conforming insert): at frame 1 the
    medial condyle is about to load, where the least-squares merit |r|^2 has a local minimum
    that is not a root (the LM alone stalled there with 10 N left on AP, IS and ML). The
    energy-globalised Newton reaches the equilibrium: every residual within its tolerance, the
    medial condyle carrying load."""
    implant = build_implant(DESIGNS["cr_conforming"], element_size=2e-3)
    res = fdk_trial(generic_gait(n_frames=101), implant,
                    InsertContact(implant, ContactSettings()), FdkSettings(), frames=[0, 1])
    assert res.converged.all()
    assert np.all(np.abs(res.residual) <= FdkSettings().tolerance)
    assert res.force_medial_N[1] > 0.0


def test_the_study_source_starts_each_epoch_from_the_previous_poses(caplog):
    """The orchestrator's FDK source hands each solve the previous one's poses: on an unchanged
    insert the second epoch starts at the first one's solution (at most one settling step a
    frame where the pose test, with the Jacobian this solve holds, asks for one; a cold start
    takes about 20 a frame) and ends on it within ten pose tolerances (each of the two is
    settled within about one of the equilibrium; the issue's agreement check is 100 of them)."""
    from cosim.msk.knee_cycle import MskSettings
    from orchestrator.load_sources import MskLoads, MskOptions

    implant = build_implant(element_size=4e-3)
    loads = MskLoads(MskOptions(MskSettings(), FdkSettings()), generic_gait(n_frames=6),
                     ContactSettings())
    _, first = loads(implant)
    assert first.converged.all()
    with caplog.at_level(logging.INFO, logger="cosim.msk.fdk.solver"):
        _, second = loads(implant)
    found = re.search(r"6 frames \(warm-started from given poses\), (\d+) iterations, "
                      r"6 converged", caplog.text)
    assert found is not None and int(found.group(1)) <= 6
    settings = FdkSettings()
    step = np.abs(second.pose - first.pose)
    assert np.all(step[:, 1:3] <= 10 * settings.pose_tolerance_rad)
    assert np.all(step[:, 3:] <= 10 * settings.pose_tolerance_m)


@pytest.mark.parametrize("scheme", ["alternation", "joint"])
def test_a_carried_jacobian_leaves_no_finite_difference(scheme):
    """#15 item 2: a cycle solved cold forms one Jacobian afresh (its first frame's; the
    alternation's analytic, none differenced); the same frames on the scarred insert (the next
    epoch's solve) started from its poses and its carried Newton matrix (``start_jacobian``:
    no contact part, the new insert's is added at the state) form none, and converge to the
    same tolerance."""
    implant = build_implant(DESIGNS["cr_conforming"], element_size=3e-3)
    trial = generic_gait(n_frames=21)
    settings = FdkSettings(scheme=scheme)
    frames = [2, 3, 4, 5]
    cold = fdk_trial(trial, implant, InsertContact(implant, ContactSettings()), settings,
                     frames=frames)
    counts = cold.solver_counts
    assert cold.converged.all()
    assert counts["differenced_jacobians"] + counts["analytic_jacobians"] == 1
    if scheme == "alternation":
        assert counts["differenced_jacobians"] == 0
    worn = _scarred(implant)
    warm = fdk_trial(trial, worn, InsertContact(worn, ContactSettings()), settings,
                     frames=frames, start_pose=cold.pose, start_jacobian=cold.carried_jacobian)
    assert warm.converged.all()
    assert np.all(np.abs(warm.residual) <= settings.tolerance)
    assert warm.solver_counts["differenced_jacobians"] == 0
    assert warm.solver_counts["analytic_jacobians"] == 0


def test_the_study_source_carries_the_free_patella_coordinates(caplog):
    """With a free patella the source hands the next solve the patella's coordinates as well
    as the poses: on an unchanged insert the second epoch starts at the first one's solution
    (at most one settling step a frame, as with the held patella); from the poses alone the
    patella would start on its held track's shift and take iterations on every frame."""
    from cosim.contact import evaluate_patellofemoral
    from cosim.msk.fdk import patellar_geometry
    from cosim.msk.knee_cycle import MskSettings
    from orchestrator.load_sources import MskLoads, MskOptions

    implant = build_implant(element_size=4e-3)
    button, groove = patellar_geometry()
    pf = functools.partial(evaluate_patellofemoral, button, groove, settings=ContactSettings())
    loads = MskLoads(MskOptions(MskSettings(), FdkSettings()), generic_gait(n_frames=3),
                     ContactSettings(), patellofemoral=pf)
    _, first = loads(implant)
    assert first.converged.all() and loads.previous.pose.shape == (3, 11)
    with caplog.at_level(logging.INFO, logger="cosim.msk.fdk.solver"):
        _, second = loads(implant)
    found = re.search(r"3 frames \(warm-started from given poses\), (\d+) iterations, "
                      r"3 converged", caplog.text)
    assert found is not None and int(found.group(1)) <= 3
