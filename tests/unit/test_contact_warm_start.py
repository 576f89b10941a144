"""Warm starts of a contact cycle from given poses (``solve_cycle(..., guesses=)``) and the
sub-steps' predictor that lowers the femur by the depth a sub-step removed
(``orchestrator.study._lowered_poses``)."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from cosim.contact import ContactSettings, solve_cycle
from cosim.contact.drivers import Iso14243_1Options, iso14243_1_loading
from cosim.contact.solver import _rig_poses, _solve_frames
from cosim.core.errors import InputError
from cosim.core.frames import (
    POSE_DOFS,
    inverse_transform,
    pose_from_matrices,
    pose_matrices,
    pose_matrix,
)
from cosim.implant import DESIGNS, build_implant
from orchestrator.study import _lowered_poses

N = 11
# tolerances 100x tighter than the defaults, so that two solves of one equilibrium from different
# starts agree far inside the comparison tolerances below
TIGHT = ContactSettings(force_tolerance_N=5e-3, moment_tolerance_Nm=5e-5)


@pytest.fixture(scope="module")
def implant():
    return build_implant(DESIGNS["cr_conforming"], element_size=0.003)


@pytest.fixture(scope="module")
def loading(implant):
    return iso14243_1_loading(implant, Iso14243_1Options(n_frames=N))


@pytest.fixture(scope="module")
def cold(implant, loading):
    return _solve_frames(implant, loading, TIGHT, None)


def test_warm_start_from_the_solution_is_the_same_equilibrium_in_fewer_iterations(
        implant, loading, cold):
    """Started at its own solution, every frame ends at the same equilibrium (compartment
    forces within 0.1 N of the cold start, whose residual tolerance is 5 mN; pose within 1 µm /
    1e-4 rad) in at most half the iterations."""
    warm = _solve_frames(implant, loading, TIGHT, None, guesses=[s.pose for s in cold])
    assert [s.converged for s in warm] == [s.converged for s in cold]
    assert sum(s.converged for s in cold) >= N - 1
    for a, b in zip(cold, warm, strict=True):
        if a.converged:
            assert abs(b.contact.force_medial_N - a.contact.force_medial_N) < 0.1
            assert abs(b.contact.force_lateral_N - a.contact.force_lateral_N) < 0.1
            assert np.allclose(b.pose[3:], a.pose[3:], atol=1e-6)
            assert np.allclose(b.pose[:3], a.pose[:3], atol=1e-4)
    assert sum(s.iterations for s in warm) <= 0.5 * sum(s.iterations for s in cold)


def test_warm_start_from_a_displaced_guess_reaches_the_cold_solution(implant, loading, cold):
    """Guesses 0.05 mm above and 0.2° off the solution (a sub-step's worth of wear), given to
    ``solve_cycle``, converge to the cold-started equilibrium as well."""
    guess = np.array([s.pose for s in cold])
    guess[:, POSE_DOFS.index("superior")] += 5e-5
    guess[:, POSE_DOFS.index("adduction")] += np.radians(0.2)
    c1, h1 = solve_cycle(implant, loading, TIGHT, guesses=guess)
    ok = np.array([s.converged for s in cold]) & c1.converged
    assert ok.sum() >= N - 1
    total0 = np.array([s.contact.force_medial_N + s.contact.force_lateral_N for s in cold])
    assert np.allclose((h1.force_medial_N + h1.force_lateral_N)[ok], total0[ok], atol=0.1)
    assert np.allclose(c1.pose[ok, 3:], np.array([s.pose for s in cold])[ok, 3:], atol=1e-6)


def test_guesses_of_the_wrong_shape_are_refused(implant, loading):
    with pytest.raises(InputError, match="guesses"):
        solve_cycle(implant, loading, guesses=np.zeros((N - 1, 6)))


def test_guesses_of_a_placed_loading_are_mapped_into_the_rig_frames(implant, loading):
    """For a simulator loading placed by ``tray_M_insert`` the guesses are insert-frame poses (a
    KneeCycle's): mapped into the rig frames, the insert-frame image of the loading's own poses
    gives those poses back (exact rigid motions, round-off)."""
    g = pose_matrix([0.0, 0.0, np.radians(4.0), 0.003, -0.002, 0.004])
    f = pose_matrix([np.radians(2.0), 0.0, 0.0, 0.0, 0.001, 0.0])
    placed = dataclasses.replace(loading, tray_M_insert=g, carriage_M_femoral=f)
    insert_frame = pose_from_matrices(inverse_transform(g) @ pose_matrices(placed.pose) @ f)
    assert np.allclose(_rig_poses(placed, insert_frame), placed.pose, atol=1e-12)
    assert _rig_poses(loading, insert_frame) is insert_frame  # unplaced: as given


def test_lowered_poses_follow_the_removed_depth():
    """A frame whose contact sits on nodes that lost d (wear + creep) starts d lower; the
    pressure-weighted mean over unequal depths; a frame without contact is not moved; the other
    DOFs are untouched."""
    pose = np.tile([0.1, 0.01, 0.02, 0.003, 0.03, -0.001], (3, 1))
    areas = np.array([1e-6, 2e-6, 1e-6, 3e-6])
    part = SimpleNamespace(wear_depth_m=np.array([1e-5, 1e-5, 4e-5, 0.0]),
                           creep_depth_m=np.array([2e-5, 2e-5, 0.0, 0.0]))
    pressure = np.array([[5e6, 1e6, 0.0, 0.0],      # both on depth 3e-5
                         [0.0, 1e6, 2e6, 0.0],      # (1e6·2e-6·3e-5 + 2e6·1e-6·4e-5) / 4
                         [0.0, 0.0, 0.0, 0.0]])     # no contact
    out = _lowered_poses(pose, pressure, areas, part)
    sup = POSE_DOFS.index("superior")
    expected = np.array([3e-5, (2.0 * 3e-5 + 2.0 * 4e-5) / 4.0, 0.0])
    assert np.allclose(pose[:, sup] - out[:, sup], expected, rtol=1e-12, atol=0.0)
    others = [i for i in range(6) if i != sup]
    assert np.array_equal(out[:, others], pose[:, others])


def test_frames_are_predicted_by_the_loadings_own_motion(implant, loading, cold):
    """A loading whose free-DOF values are its equilibrium poses (as an FDK cycle's are) starts
    every frame at the previous solution moved by the loading's change between the frames, so
    the cycle needs at most a tenth of the cold start's iterations, to the same equilibrium."""
    solved = dataclasses.replace(loading, pose=np.array([s.pose for s in cold]))
    predicted = _solve_frames(implant, solved, TIGHT, None)
    assert [s.converged for s in predicted] == [s.converged for s in cold]
    for a, b in zip(cold, predicted, strict=True):
        if a.converged:
            assert abs(b.contact.force_medial_N - a.contact.force_medial_N) < 0.1
            assert np.allclose(b.pose[3:], a.pose[3:], atol=1e-6)
    assert sum(s.iterations for s in predicted) <= 0.1 * sum(s.iterations for s in cold)


def test_the_superior_dof_goes_on_by_its_last_change(implant, monkeypatch):
    """With the femoral frame 10 mm posterior of the carriage's flexion axis (a fitted axis off
    the condyles' centre, as DM's), flexion moves the seated femur up and down by up to 1 mm a
    frame over a 101-frame ISO 14243-1 cycle. After two consecutive converged frames in
    contact, a frame's first solve starts its superior DOF at the last solution plus the last
    change, ``y_i = 2 y_(i-1) - y_(i-2)``; every frame converges, and that start is nearer the
    frame's solution than the last frame's y in at least 80 % of the frames that moved by
    more than 20 µm, at less than half the summed distance (measured: docs/contact.md)."""
    from cosim.contact import solver

    loading = iso14243_1_loading(implant, Iso14243_1Options(n_frames=101))
    placed = dataclasses.replace(loading, carriage_M_femoral=pose_matrix(
        [0.0, 0.0, 0.0, -0.01, 0.0, 0.0]))
    rig = solver._rig_implant(implant, placed)
    inner, done, starts = solver.solve_pose, [0], {}

    def recorded(implant_, q0, *args):
        starts.setdefault(done[0], np.array(q0))
        return inner(implant_, q0, *args)

    monkeypatch.setattr(solver, "solve_pose", recorded)
    sols = _solve_frames(rig, placed, ContactSettings(), None,
                         progress=lambda n: done.__setitem__(0, done[0] + n))
    assert all(s.converged for s in sols)
    sup = POSE_DOFS.index("superior")
    y = np.array([s.pose[sup] for s in sols])
    start = np.array([starts[i][sup] for i in range(2, len(y))])
    assert start == pytest.approx(2 * y[1:-1] - y[:-2], abs=1e-15)
    trend, last = np.abs(start - y[2:]), np.abs(y[1:-1] - y[2:])
    moved = last > 2e-5
    assert moved.sum() >= 50
    assert (trend < last)[moved].mean() >= 0.8
    assert trend.sum() < 0.5 * last.sum()


def test_no_superior_trend_from_a_failed_frame(implant, monkeypatch):
    """The superior trend needs the last two frames converged in contact: with frame K of a
    21-frame cycle (femoral frame 10 mm posterior of the flexion axis) reported NOT_CONVERGED,
    frame K+1 starts from frame K-1 moved by the loading alone and frame K+2 from frame K+1
    likewise (no change over a failed frame is extrapolated); frame K+3 carries the trend of
    K+1 -> K+2 again."""
    from cosim.contact import solver

    loading = iso14243_1_loading(implant, Iso14243_1Options(n_frames=21))
    placed = dataclasses.replace(loading, carriage_M_femoral=pose_matrix(
        [0.0, 0.0, 0.0, -0.01, 0.0, 0.0]))
    rig = solver._rig_implant(implant, placed)
    inner, done, starts, failed = solver.solve_pose, [0], {}, 8

    def recorded(implant_, q0, *args):
        starts.setdefault(done[0], np.array(q0))
        sol = inner(implant_, q0, *args)
        if done[0] == failed:
            sol = dataclasses.replace(sol, converged=False,
                                      status=solver.FrameStatus.NOT_CONVERGED)
        return sol

    monkeypatch.setattr(solver, "solve_pose", recorded)
    sols = _solve_frames(rig, placed, ContactSettings(), None,
                         progress=lambda n: done.__setitem__(0, done[0] + n))
    assert not sols[failed].converged
    assert all(sols[i].status is solver.FrameStatus.CONVERGED
               for i in (failed - 2, failed - 1, failed + 1, failed + 2))
    sup = POSE_DOFS.index("superior")
    y, p = np.array([s.pose[sup] for s in sols]), placed.pose[:, sup]
    k = failed
    assert starts[k + 1][sup] == pytest.approx(y[k - 1] + p[k + 1] - p[k - 1], abs=1e-12)
    assert starts[k + 2][sup] == pytest.approx(y[k + 1] + p[k + 2] - p[k + 1], abs=1e-12)
    trend = y[k + 2] - y[k + 1] - (p[k + 2] - p[k + 1])
    assert abs(trend) > 1e-6  # the next start's trend is measurable
    assert starts[k + 3][sup] == pytest.approx(y[k + 2] + trend + p[k + 3] - p[k + 2], abs=1e-12)
