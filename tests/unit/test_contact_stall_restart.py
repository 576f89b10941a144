"""The frame loop's stall restart and the eliminated LM's early rejection on a CAD-like pair:
the parametric femur exported to STL and loaded back as a mesh femur (distance grid), on the
parametric insert; no reference data."""

import dataclasses

import numpy as np
import pytest

from cosim.contact import ContactSettings, Iso14243_1Options, iso14243_1_loading, solver
from cosim.core.frames import Side
from cosim.implant import DESIGNS, Implant, build_implant, export_stl, load_implant

STALLED = 12  # a stance frame whose first solve is cut short


@pytest.fixture(scope="module")
def mesh_pair(tmp_path_factory):
    parametric = build_implant(DESIGNS["cr_conforming"], element_size=2e-3)
    folder = tmp_path_factory.mktemp("stall")
    export_stl(parametric.femoral, folder / "femur.stl", element_size=1e-3)
    export_stl(parametric.insert, folder / "insert.stl")
    # the coarse grid (45 µm) these solver paths were measured on: with the default 2.5 µm the
    # field follows the 1 mm facets, and the early rejection saves nothing on this cycle (503
    # evaluations against 472 with every trial balanced)
    loaded = load_implant(folder / "femur.stl", folder / "insert.stl", side=Side.RIGHT,
                          grid_tolerance=45e-6)
    return Implant(loaded.femoral, parametric.insert, name="exported femur",
                   neutral_pose=parametric.neutral_pose)


def test_a_frame_stalled_in_the_dish_is_solved_again_from_its_stall(mesh_pair, monkeypatch):
    """ISO 14243-1 stance frame 12 of 21 (about 2300 N): its first solve is cut to one
    iteration (``max_iterations = 1``), which leaves it in contact, inside the dish and not
    converged, as a stall does. The loop solves it once more from exactly the stalled pose with
    the full settings, and it converges there: two solves of that frame, no path following
    (which would add ``n_substeps`` more), and every frame of the cycle converged."""
    loading = iso14243_1_loading(mesh_pair, Iso14243_1Options(n_frames=21))
    settings = ContactSettings()
    inner = solver.solve_pose
    done = [0]  # frames finished (the loop's progress calls)
    calls: list[tuple[int, np.ndarray, object]] = []

    def cut(implant, q0, prescribed, applied, s, *args):
        if done[0] == STALLED and not any(c[0] == STALLED for c in calls):
            s = dataclasses.replace(s, max_iterations=1)
        sol = inner(implant, q0, prescribed, applied, s, *args)
        calls.append((done[0], np.array(q0), sol))
        return sol

    monkeypatch.setattr(solver, "solve_pose", cut)
    sols = solver._solve_frames(mesh_pair, loading, settings, None,
                                progress=lambda n: done.__setitem__(0, done[0] + n))
    tries = [(q0, sol) for frame, q0, sol in calls if frame == STALLED]
    assert len(tries) == 2
    (_, stalled), (restart_from, final) = tries
    assert not stalled.converged and stalled.contact.in_contact
    free = ~loading.prescribed
    assert np.array_equal(restart_from[free], stalled.pose[free])
    assert final.converged and sols[STALLED] is final
    assert all(s.converged for s in sols)


def test_trials_rejected_before_their_balance_leave_the_cycle_as_it_was(mesh_pair, monkeypatch):
    """An eliminated-LM trial whose soft residual, balanced to first order, costs over
    ``_HOPELESS`` (10) times the current point's is rejected without its Newton balance. Over
    21 ISO 14243-1 frames on the mesh pair this saves evaluations and, on this cycle, no trial
    it rejects would have been accepted: every frame converges to the same pose as with every
    trial balanced (to 1 nm and 1e-7 rad). Elsewhere a rejected trial may have been acceptable
    and the frame lands elsewhere within the tolerance (test_contact_driver_rig.py)."""
    loading = iso14243_1_loading(mesh_pair, Iso14243_1Options(n_frames=21))
    inner = solver.contact_state
    runs = {}
    for hopeless in (np.inf, solver._HOPELESS):
        count = [0]

        def counted(*args, _count=count, **kwargs):
            _count[0] += 1
            return inner(*args, **kwargs)

        monkeypatch.setattr(solver, "_HOPELESS", hopeless)
        monkeypatch.setattr(solver, "contact_state", counted)
        sols = solver._solve_frames(mesh_pair, loading, ContactSettings(), None)
        runs[hopeless] = (count[0], np.array([s.pose for s in sols]),
                          all(s.converged for s in sols))
    (n_all, pose_all, ok_all), (n_early, pose_early, ok_early) = runs.values()
    assert ok_all and ok_early and n_early < n_all
    assert np.allclose(pose_early[:, 3:], pose_all[:, 3:], rtol=0, atol=1e-9)
    assert np.allclose(pose_early[:, :3], pose_all[:, :3], rtol=0, atol=1e-7)
