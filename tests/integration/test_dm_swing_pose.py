"""A light-load swing frame of the ISO 14243-1 cycle on DM's own implant (Grand Challenge 6).

DM's condyles and compartment floors are flat in the medial-lateral direction, so at 168 N
the femur's medial-lateral place, with superior and adduction balanced, has a plateau some
0.2 mm wide between the eminence's walls where its force barely changes and stays within the
tolerance: the pose solve's Jacobian has a near-null direction there, whose Gauss-Newton step
(tens of caps) the cap shrank together with the internal rotation and AP steps that the frame
needed (``LevenbergMarquardt.truncate_tolerated``).
"""

import dataclasses

import numpy as np
import pytest

import cosim.contact.solver as solver
from cosim.contact import ContactSettings, Iso14243_1Options, evaluate_contact, iso14243_1_loading
from cosim.contact.solver import FrameStatus, Springs, solve_pose, spring_force
from cosim.implant import load_implant

GEOMETRY = "kneeloads/DM/Geometry/"


@pytest.fixture(scope="module")
def dm(shared_file):
    root = shared_file(GEOMETRY + "Femoral Component contact.stl").parent
    return load_implant(root / "Femoral Component contact.stl",
                        root / "Tibial Insert decimated.stl", side=None, frames="fitted",
                        articular_paths=[root / "Tibial Insert contact.stl"])


def _solve(dm, frame, monkeypatch, truncate):
    monkeypatch.setattr(solver, "_LM", dataclasses.replace(solver._LM,
                                                           truncate_tolerated=truncate))
    calls = []
    inner = solver.contact_state

    def counted(*args, **kwargs):
        calls.append(1)
        return inner(*args, **kwargs)

    monkeypatch.setattr(solver, "contact_state", counted)
    loading = iso14243_1_loading(dm, Iso14243_1Options(n_frames=101))
    springs = Springs.of(loading)
    sol = solve_pose(dm, loading.pose[frame], loading.prescribed,
                     loading.generalised_force[frame], ContactSettings(), springs)
    monkeypatch.undo()
    return sol, len(calls), loading, springs


def test_a_swing_frame_on_flat_floors_converges_in_few_evaluations(dm, monkeypatch):
    """Frame 80 (168 N axial, -10 N AP, 0.9 N m IE) from the loading's own pose: converged to
    an equilibrium of the independently recomputed generalised forces (contact + springs +
    loads) within the tolerances, in at most 80 contact evaluations; with the near-null
    direction in the step the same solve ran 220 evaluations and did not converge."""
    sol, n_evaluations, loading, springs = _solve(dm, 80, monkeypatch, truncate=True)
    assert sol.status is FrameStatus.CONVERGED and n_evaluations <= 80
    s = ContactSettings()
    res = evaluate_contact(dm, sol.pose, s)
    total = res.generalised_force + spring_force(sol.pose, springs)[0] + \
        loading.generalised_force[80]
    free = ~loading.prescribed
    tol = np.where([True, True, True, False, False, False], s.moment_tolerance_Nm,
                   s.force_tolerance_N)
    assert np.all(np.abs(total[free]) <= tol[free])
    _, old_evaluations, _, _ = _solve(dm, 80, monkeypatch, truncate=False)
    assert old_evaluations > 2 * n_evaluations
