"""The FDK frame's convergence test (cosim.msk.fdk.convergence, #15): the pose settled as well as
the residual, so that the two schemes give the same states at the default tolerances; the joint
scheme's hand-over to the alternation; a free patella's warm start from a previous solve's
states. Analytic condyles and groove (no contact stage)."""

import numpy as np
import pytest

from cosim.core.errors import InputError
from cosim.core.frames import Side
from cosim.msk.fdk import FdkSettings, fdk_trial, patellar_geometry
from cosim.msk.fdk.convergence import newton_step
from cosim.msk.trials.generic_gait import generic_gait
from cosim.msk.verification import CondyleContact, GrooveContact

NEUTRAL = (0.0, 0.0, 0.0, 0.0, 0.05, 0.0)
JOINT_LINE = -0.042
SWING = list(range(12, 21))  # 60-100 % of the 21-frame generic cycle: the soft IE


class _Implant:
    side, neutral_pose = Side.RIGHT, NEUTRAL


def _swing(**settings):
    res = fdk_trial(generic_gait(n_frames=21), _Implant(), CondyleContact(),
                    FdkSettings(**settings), joint_line_y_m=JOINT_LINE, frames=SWING)
    assert res.converged.all()
    return res


def _apart(a, b):
    """(rotation [deg], translation [mm], total contact force [-]) largest differences."""
    d = np.abs(a.pose - b.pose)
    force = np.abs(a.force_total_N - b.force_total_N) / np.maximum(a.force_total_N, 1.0)
    return np.degrees(d[:, 1:3]).max(), d[:, 3:].max() * 1e3, force.max()


def test_newton_step_solves_the_linear_system():
    rng = np.random.default_rng(5)
    jac = rng.normal(size=(5, 5)) + 5.0 * np.eye(5)
    r = rng.normal(size=5)
    np.testing.assert_allclose(jac @ newton_step(jac, r), -r, atol=1e-12)
    singular = np.diag([1.0, 1.0, 0.0, 1.0, 1.0])
    assert np.all(np.isfinite(newton_step(singular, np.ones(5))))


def test_schemes_agree_at_the_default_tolerances():
    """The issue's check (pose within 0.1 deg / 0.1 mm, contact force within 1 %) between the
    joint scheme and the alternation on the swing frames, at the default tolerances: with the
    pose settled it holds (the check 10x the 0.01 deg pose tolerance); with the residual test
    alone (pose tolerances of 1 rad / 1 m) the two stop at different points inside the
    0.05 N m on the soft IE (about tol / k apart) and it fails (measured: docs/fdk.md)."""
    alt, joint = _swing(scheme="alternation"), _swing(scheme="joint")
    deg, mm, force = _apart(alt, joint)
    assert deg <= 0.1 and mm <= 0.1 and force <= 0.01
    off = {"pose_tolerance_m": 1.0, "pose_tolerance_rad": 1.0}
    loose = _apart(_swing(scheme="alternation", **off), _swing(scheme="joint", **off))
    assert loose[0] > 0.1


def test_settled_frames_are_at_the_tight_solution():
    """A settled frame is where the solve to 0.01 x every tolerance (residuals and pose) puts
    it, within the issue's 0.1 deg / 0.1 mm (measured: docs/fdk.md)."""
    tight = _swing(force_tolerance_N=0.01, moment_tolerance_Nm=5e-4, pose_tolerance_m=1e-8,
                   pose_tolerance_rad=np.radians(1e-4))
    for scheme in ("alternation", "joint"):
        deg, mm, _ = _apart(_swing(scheme=scheme), tight)
        assert deg <= 0.1 and mm <= 0.1


def test_a_stalled_joint_frame_is_handed_over_to_the_alternation():
    """With a stall window of one iteration the joint scheme hands frames over to the
    alternation (counted); they converge to the alternation's states (the same solutions,
    asserted to the issue's 0.1 deg / 0.1 mm / 1 %; measured: docs/fdk.md)."""
    alt = _swing(scheme="alternation")
    handed = _swing(scheme="joint", joint_stall_iterations=1)
    assert handed.solver_counts["handovers"] > 0
    deg, mm, force = _apart(alt, handed)
    assert deg <= 0.1 and mm <= 0.1 and force <= 0.01


def test_the_convergence_settings_are_checked():
    with pytest.raises(InputError, match="joint_stall_iterations.*got 0"):
        FdkSettings(joint_stall_iterations=0)
    with pytest.raises(InputError, match="pose_tolerance_m"):
        FdkSettings(pose_tolerance_m=0.0)


def test_free_patella_warm_start_carries_xi():
    """Started from its own states (poses and ``patella_xi``, as a study's next epoch starts),
    a free-patella solve whose frames the alternation settled (no coupled fallback: its
    convergence test is the one the warm start applies) is a fixed point: no iteration, the
    same states to rounding. From the poses alone ``xi`` starts from the frame-to-frame
    predictor and needs iterations. A start of another shape is refused."""
    button, groove = patellar_geometry(interference_m=1e-3)
    kw = {"joint_line_y_m": JOINT_LINE, "frames": [4, 5, 6],
          "patellofemoral": GrooveContact(button, groove)}
    trial = generic_gait(n_frames=21)

    def solve(start=None):
        return fdk_trial(trial, _Implant(), CondyleContact(), FdkSettings(), start_pose=start,
                         **kw)

    cold = solve()
    assert cold.converged.all() and cold.solver_counts["coupled_fallbacks"] == 0
    states = np.c_[cold.pose, cold.patella_xi]
    warm = solve(states)
    assert warm.converged.all() and warm.iterations.sum() == 0
    np.testing.assert_allclose(warm.patella_xi, cold.patella_xi, rtol=0, atol=1e-15)
    np.testing.assert_allclose(warm.pose, cold.pose, rtol=0, atol=1e-15)
    assert solve(cold.pose).iterations.sum() > 0
    with pytest.raises(InputError, match="start_pose"):
        solve(states[:, :10])


def test_a_frame_whose_pose_cannot_settle_is_accepted_on_its_residual_and_counted():
    """With a pose tolerance no Newton step can meet (1e-15 m / rad), every frame ends with its
    residual within the tolerance and its pose unsettled: it is reported converged on the
    residual (the issue's check) with the recruitment at the reported state, and counted in
    ``solver_counts["unsettled"]``; with the default tolerances none is."""
    kw = {"joint_line_y_m": JOINT_LINE, "frames": [3, 4]}
    trial = generic_gait(n_frames=21)
    strict = FdkSettings(scheme="alternation", pose_tolerance_m=1e-15, pose_tolerance_rad=1e-15,
                         coupled_iterations=5)
    res = fdk_trial(trial, _Implant(), CondyleContact(), strict, **kw)
    assert res.converged.all() and res.solver_counts["unsettled"] == 2
    assert np.all(np.abs(res.residual) <= strict.tolerance)
    default = fdk_trial(trial, _Implant(), CondyleContact(), FdkSettings(), **kw)
    assert default.converged.all() and default.solver_counts["unsettled"] == 0
