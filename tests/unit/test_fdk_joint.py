"""The FDK joint scheme (cosim.msk.fdk.joint, #15 item 1) on the analytic contacts: the
linearisation it builds the QP from is exact in the muscle tensions, the QP's KKT conditions
hold at a gait state, and its frames meet the issue's residual check."""

import numpy as np
import pytest

from cosim.core.errors import InputError
from cosim.core.frames import Side
from cosim.msk.dynamics import right_leg_states
from cosim.msk.fdk import FdkScheme, FdkSettings, build_knee, fdk_trial, patellar_geometry
from cosim.msk.fdk.joint import joint_step
from cosim.msk.fdk.solver import _frame_settled, _grf_function
from cosim.msk.knee_cycle import MskSettings, model_for_trial
from cosim.msk.trials.generic_gait import generic_gait
from cosim.msk.verification import CondyleContact, GrooveContact

NEUTRAL = (0.0, 0.0, 0.0, 0.0, 0.05, 0.0)
JOINT_LINE = -0.042


class _Implant:
    side, neutral_pose = Side.RIGHT, NEUTRAL


def _gait_state(frame, patellofemoral=None, settings=None):
    """The FDK workspace (``settings``, default :class:`FdkSettings`) on the generic 21-frame
    cycle and one frame's arguments (q, v, a, ground reaction) and a state ``z`` near the
    neutral pose at that frame's flexion."""
    trial = generic_gait(n_frames=21)
    msk = MskSettings()
    lm = model_for_trial(trial, np.asarray(NEUTRAL), msk)
    st = right_leg_states(lm, trial, None, msk.filter)
    knee = build_knee(lm, JOINT_LINE, CondyleContact(), settings or FdkSettings(), msk,
                      patellofemoral=patellofemoral)
    args = (st.q[frame], st.v[frame], st.a[frame],
            _grf_function(lm, st.grf_force_N[frame], st.grf_point_m[frame],
                          st.grf_torque_Nm[frame]))
    z = np.array(NEUTRAL, dtype=float)
    z[0] = st.flexion[frame]
    z += np.array([0.0, 0.01, -0.02, 5e-4, -3e-3, 4e-4])
    if patellofemoral is not None:
        z = np.r_[z, knee.held_xi(z[0]) + np.array([0.002, -0.003, 0.01, 0.005, -0.01])]
    return knee, args, z


@pytest.mark.parametrize("free", [False, True])
def test_linearisation_is_exact_in_the_tensions(free):
    """``r(z, F) = r(z, 0) + (dr/dF) F`` for any tensions (ideal muscles act on the residual
    through the RNEA's external wrenches, linearly); the linearisation's recruitment problem is
    the one :meth:`FdkKnee.recruit` solves."""
    pf = None
    if free:
        button, groove = patellar_geometry(interference_m=1e-3)
        pf = GrooveContact(button, groove)
    knee, args, z = _gait_state(4, pf)
    lin = knee.linearise(*args, z)
    rng = np.random.default_rng(3)
    for _ in range(3):
        force = rng.uniform(0.0, 0.3, knee.lm.n_muscles) * knee.lm.max_force_N
        exact = knee.evaluate(*args, z, force).residual
        linear = lin.passive.residual + lin.residual_per_N @ force
        assert np.abs(linear - exact).max() <= 1e-9 * np.abs(exact).max()
        assert np.array_equal(knee.evaluation_with(lin, args[1], args[2], force).residual,
                              exact)
    sol = knee.recruit(*args, z)
    again = knee.recruitment.solve(lin.moment_arms, lin.tau)
    np.testing.assert_array_equal(again.activation, sol.activation)


def test_joint_qp_meets_its_kkt_conditions_at_a_gait_state():
    """At a stance state of the generic cycle, with the differenced ``dr/dz``: the QP's
    activations balance the actuated DOFs with the reserves, its step solves the linearised
    secondary equilibrium ``r(z, a0) + G (a - a0) + J dz = 0``, and its multipliers make the
    gradient of the Lagrangian vanish on the free muscles with the right signs at the bounds
    and on the step (``W d = J_s^T nu``)."""
    knee, args, z = _gait_state(4)
    lin = knee.linearise(*args, z)
    sol = knee.recruitment.solve(lin.moment_arms, lin.tau)
    force = sol.force_N
    r0 = lin.passive.residual + lin.residual_per_N @ force
    jac = knee.differenced_jacobian(lambda p: knee.evaluate(*args, p, force), z, r0)
    qp, dz = joint_step(knee, lin, sol.activation, jac)
    assert qp.success
    f0 = knee.lm.max_force_N
    a, res = qp.activation, qp.reserve_Nm
    np.testing.assert_allclose(lin.moment_arms @ (a * f0) + res, lin.tau, atol=1e-9)
    g = lin.residual_per_N * f0
    linear = r0 + g @ (a - sol.activation) + jac @ dz
    assert np.abs(linear / knee.tol).max() <= 1e-8
    tol, cap = knee.tol, knee.cap
    lam, nu = qp.multiplier[:len(lin.tau)], qp.multiplier[len(lin.tau):]
    w = knee.recruitment.weights
    grad = 2.0 * w * a - (lin.moment_arms * f0).T @ lam - (g / tol[:, None]).T @ nu
    scale = float(np.abs(2.0 * w * a).max())
    free = (a > 0.0) & (a < 1.0)
    assert np.abs(grad[free]).max() <= 1e-8 * scale
    assert grad[a == 0.0].min() >= -1e-8 * scale
    np.testing.assert_allclose(2.0 * res / knee.recruitment.reserve_optimal_Nm ** 2, lam,
                               atol=1e-8 * max(1.0, np.abs(lam).max()))
    prox = knee.settings.joint_proximal_weight
    np.testing.assert_allclose(prox * dz / cap, (jac * cap / tol[:, None]).T @ nu,
                               atol=1e-8 * max(1.0, np.abs(prox * dz / cap).max()))
    # the step is the Newton step of the held-tension residual at the QP's activations
    held = lin.passive.residual + lin.residual_per_N @ (a * f0)
    np.testing.assert_allclose(jac @ dz, -held, atol=1e-8 * np.abs(held).max())


def test_joint_frames_meet_the_residual_check():
    """Stance and swing frames of the generic cycle with the joint scheme: every frame
    converged, each reported residual within 1 N / 0.05 N m with the recruitment at the
    reported pose, and the actuated DOFs balanced to 1e-6 N m (the reserves close them)."""
    settings = FdkSettings(scheme="joint")
    res = fdk_trial(generic_gait(n_frames=21), _Implant(), CondyleContact(), settings,
                    joint_line_y_m=JOINT_LINE, frames=list(range(0, 7)))
    assert res.converged.all()
    assert np.all(np.abs(res.residual) <= settings.tolerance)
    assert res.solver_counts["coupled_fallbacks"] == 0
    assert np.all(res.recruitment_passes >= 1)


def test_scheme_setting_is_checked():
    assert FdkSettings(scheme="Joint").scheme is FdkScheme.JOINT
    assert FdkSettings().scheme is FdkScheme.JOINT
    assert FdkSettings(scheme="alternation").scheme is FdkScheme.ALTERNATION
    with pytest.raises(InputError, match="FdkSettings.scheme"):
        FdkSettings(scheme="comak")
    with pytest.raises(InputError, match="joint_proximal_weight"):
        FdkSettings(joint_proximal_weight=0.0)


def test_joint_free_patella_frames_meet_the_residual_check():
    """With the free patella (analytic groove, its QP solved again with the quadriceps'
    tension part): stance frames converge with all ten residuals within tolerance and give
    the alternation's states within the tolerance's precision (0.5 deg, 0.5 mm)."""
    button, groove = patellar_geometry(interference_m=1e-3)
    pf = GrooveContact(button, groove)
    out = [fdk_trial(generic_gait(n_frames=21), _Implant(), CondyleContact(),
                     FdkSettings(scheme=scheme), joint_line_y_m=JOINT_LINE, frames=[2, 3, 4],
                     patellofemoral=pf) for scheme in ("joint", "alternation")]
    joint, alt = out
    assert joint.converged.all() and alt.converged.all()
    assert np.all(np.abs(joint.residual) <= FdkSettings().tolerance)
    assert np.all(np.abs(joint.patella_residual) <= FdkSettings().moment_tolerance_Nm)
    d = np.abs(joint.pose - alt.pose)
    assert np.degrees(d[:, 1:3]).max() < 0.5 and d[:, 3:].max() < 5e-4


def test_a_differenced_jacobian_is_stored_with_its_tensions():
    """With a free patella on the analytic groove (no secant update) the frame's convergence
    test that differences a Jacobian stores the tensions it was taken with: the next test adds
    the quadriceps' part of the tension change since (zero here: the same state and tensions,
    so the same settled answer), not of the whole tension over a stale or missing one."""
    button, groove = patellar_geometry(interference_m=1e-3)
    loose = FdkSettings(force_tolerance_N=1e9, moment_tolerance_Nm=1e9)  # the pose test only
    knee, args, z = _gait_state(6, GrooveContact(button, groove), loose)
    sol, ev = knee.recruit_and_evaluate(*args, z)
    assert not knee.secant and None not in knee.jacobian
    first = _frame_settled(knee, args, z, ev, sol.force_N)
    np.testing.assert_array_equal(knee.jacobian_force[None], sol.force_N)
    assert _frame_settled(knee, args, z, ev, sol.force_N) == first
