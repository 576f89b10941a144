"""The FDK residual's analytic Jacobian (cosim.msk.fdk.stiffness, #15): each part against
central differences on its own (the cylinder wrap's length, the RNEA of the simple-joint chain
with world-fixed loads, the muscles at held tension over their wraps, the ligaments, the
inertia and ground reaction, the button's held wrench), the actuated rows' derivatives and
the points' behind them, the coupled fallback's Jacobian, and the solver taking it where it
took differences. The whole ``dr/dz`` at gait states, held and free patella, is the
verification case ``fdk_analytic_jacobian`` (cosim.msk.verification)."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

from cosim.msk.fdk.stiffness import (
    _FIXED,
    _TIBIAL,
    SimpleChain,
    _actuated_point_derivatives,
    _points_in_knee,
    _wrapped,
    actuated_jacobians,
)
from cosim.msk.model import TIBIOFEMORAL_SIGN
from cosim.msk.model_description import WrapKind
from cosim.msk.muscles.wrapping import cylinder_wrap, cylinder_wrap_hessian
from cosim.msk.verification import (
    PatellarSpring,
    actuated_central_derivatives,
    analytic_jacobian_states,
    central_jacobian,
    recruited_central_jacobian,
)
from tests.unit.test_fdk_path_hessians import H, _central


@pytest.mark.parametrize("wrapped", [True, False])
def test_cylinder_wrap_hessian_is_the_differences(wrapped):
    """The gradient and Hessian of the wrapped length in its end points (6,) equal central
    differences of :func:`cylinder_wrap`'s length and of the gradient (tolerance 1e-7 of the
    largest entry, the differences' error orders below: docs/fdk.md); a segment that misses
    the cylinder gets the straight segment's."""
    c = np.array([0.01, -0.02, 0.0])
    a = np.array([0.1, 0.2, 1.0]) / np.linalg.norm([0.1, 0.2, 1.0])
    radius = 0.02 if wrapped else 0.002
    side = np.array([1.0, -1.0, 0.0])
    x = np.r_[0.06, 0.05, 0.01, -0.05, -0.06, 0.04]
    w, g, h = cylinder_wrap_hessian(x[:3], x[3:], c, a, radius, side)
    assert w.active is wrapped

    def length(y):
        return cylinder_wrap(y[:3], y[3:], c, a, radius, side).length_m

    np.testing.assert_allclose(g, _central(length, x), rtol=0, atol=1e-8)
    fd = _central(lambda y: cylinder_wrap_hessian(y[:3], y[3:], c, a, radius, side)[1], x)
    np.testing.assert_allclose(h, h.T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(h, fd, rtol=0, atol=1e-7 * np.abs(fd).max())


def test_simple_chain_rnea_and_world_fixed_derivative():
    """The simple-joint, depth-first chain has the model's RNEA (1e-12 N m); its ``dtau/dq``
    over the tibiofemoral and patellofemoral coordinates, with the frame's ground reaction
    fixed in the world, equals central differences of the model's RNEA with the reaction
    re-expressed in the moved frames on every row (1e-7 of the largest entry): the ankle's
    rows and the tibiofemoral x patellofemoral entries (zero) included."""
    knee, states = analytic_jacobian_states(frames=(4,), free=True)
    (q_frame, v, a, grf), z, _ = states[0]
    lm = knee.lm
    model, data = lm.model, lm.model.createData()
    chain = SimpleChain(model)
    q, _ = knee.configuration(q_frame, z)
    pin.forwardKinematics(model, data, q)
    loads = grf(data)
    assert np.abs(loads).max() > 100.0  # a stance frame: the reaction loads the foot

    def tau(qq):
        pin.forwardKinematics(model, data, qq)
        return pin.rnea(model, data, qq, v, a, [pin.Force(w[:3], w[3:]) for w in grf(data)])

    cols = np.r_[lm.tibiofemoral, lm.patellofemoral]
    tau0, dtau = chain.rnea_derivative(q, v, a, loads, cols)
    np.testing.assert_allclose(tau0, tau(q), rtol=0, atol=1e-12 * np.abs(tau0).max())
    fd = np.zeros((lm.nq, len(cols)))
    for j, k in enumerate(cols):
        e = np.zeros(lm.nq)
        e[k] = H
        fd[:, j] = (tau(q + e) - tau(q - e)) / (2 * H)
    np.testing.assert_allclose(dtau, fd, rtol=0, atol=1e-7 * np.abs(fd).max())
    np.testing.assert_array_equal(dtau[np.ix_(lm.tibiofemoral, range(6, 12))], 0.0)


@pytest.mark.parametrize("free", [False, True])
def test_actuated_rows_derivatives(free):
    """``actuated_jacobians``: the z-derivatives of the recruitment problem's ``tau`` (k,) and
    moment arms (k, m) (:meth:`FdkKnee.linearise`), the mixed Hessians of the paths in the
    actuated coordinates and ``z``, equal central differences over all state coordinates at a
    stance and a swing state (the gastrocnemii wrapping at 0), to 1e-6 of their largest
    entries; the contact's flexion moment moves with the
    secondary pose, so the flexion row's contact term is checked."""
    knee, states = analytic_jacobian_states(frames=(0, 14), free=free, flexion_coupling=True)
    for args, z, force in states:
        knee.evaluate(*args, z, force)
        d_tau, d_arms = actuated_jacobians(knee, *args, z)
        fd_tau, fd_arms = actuated_central_derivatives(knee, args, z, H)
        assert np.abs(fd_arms).max() > 0.5
        np.testing.assert_allclose(d_tau, fd_tau, rtol=0, atol=1e-6 * np.abs(fd_tau).max())
        np.testing.assert_allclose(d_arms, fd_arms, rtol=0, atol=1e-6 * np.abs(fd_arms).max())


def _part(knee, states, change, floor=1.0):
    """Largest error of the analytic Jacobian's share of one part, relative to the part's
    largest entry (above ``floor``), over the states: ``change`` is two callables
    ``(args, z, force) -> (args, force)`` (either may also swap a component of the knee) that
    give the residual with the part and without it."""
    worst = 0.0
    for args, z, force in states:
        jac, fd = [], []
        for variant in change:
            a, f = variant(args, z, force)
            knee.evaluate(*a, z, f)  # the button's stiffness is known after one
            jac.append(knee.analytic_jacobian(*a, z, f))
            fd.append(central_jacobian(knee, a, z, f, H))
        share = fd[0] - fd[1]
        assert np.abs(share).max() > floor
        worst = max(worst, float(np.abs(jac[0] - jac[1] - share).max() / np.abs(share).max()))
    return worst


def _unchanged(args, z, force):
    return args, force


@pytest.mark.parametrize("free", [False, True])
def test_muscles_at_held_tension_over_their_wraps(free):
    """The muscles' share, ``sum F d2L/dz2`` (the residual is linear in the held tensions: the
    difference of two tensions' residuals), with every muscle at 20 % of its strength, at the
    frames where the gastrocnemii wrap the femoral cylinders (0, 9) and where they do not (4):
    1e-6 of the share's largest entry."""
    knee, states = analytic_jacobian_states(frames=(0, 4, 9), free=free)
    f = 0.2 * knee.lm.max_force_N
    assert _part(knee, states, (lambda args, z, force: (args, f),
                                lambda args, z, force: (args, None))) < 1e-6


def test_ligament_stiffness():
    """The ligaments' share, ``sum F d2l/dz2 + dF/dl dl/dz dl/dz^T`` (the residual less that of
    bundles of zero stiffness): 1e-6 of its largest entry."""
    knee, states = analytic_jacobian_states(frames=(4, 14))
    stiff = knee.ligaments
    slack = replace(stiff, ligaments=stiff.ligaments.scaled_stiffness(0.0))

    def with_ligaments(placed):
        def variant(args, z, force):
            knee.ligaments = placed
            return args, force
        return variant

    assert _part(knee, states, (with_ligaments(stiff), with_ligaments(slack)), 100.0) < 1e-6


@pytest.mark.parametrize("free", [False, True])
def test_inertia_and_ground_reaction(free):
    """The share of the prescribed motion's inertia and the ground reaction (the residual
    with the frame's ``v, a`` and reaction less the one at rest without it; gravity stays in
    both): 1e-6 of its largest entry at a stance and a swing frame."""
    knee, states = analytic_jacobian_states(frames=(4, 14), free=free)
    none = np.zeros((knee.lm.model.njoints, 6))

    def at_rest(args, z, force):
        q, v, a, _ = args
        return (q, 0 * v, 0 * a, lambda data: none), force

    assert _part(knee, states, (_unchanged, at_rest)) < 1e-6


def test_button_wrench_held_while_the_patella_moves():
    """With a free patella the button's share of ``dr/dz``, ``-A^T K A - (dA/dz)^T w`` (the
    residual with the spring less that with a spring of no stiffness): 1e-6 of its largest
    entry; the spring is far from rest, so ``w`` is not small."""
    knee, states = analytic_jacobian_states(frames=(4, 14), free=True)
    spring = knee.patellofemoral

    def with_button(pf):
        def variant(args, z, force):
            knee.patellofemoral = pf
            knee._pf_results.clear()
            knee._pf_parts.clear()
            return args, force
        return variant

    assert _part(knee, states, (with_button(spring),
                                with_button(PatellarSpring(spring.x_b, spring.y0, k=0.0))),
                 10.0) < 1e-6


def test_solver_takes_the_analytic_jacobian():
    """A frame solved cold takes the analytic Jacobian where it differenced one: no
    differenced Jacobian, at least one analytic, the frame converged."""
    from cosim.msk.fdk.solver import solve_frame

    knee, states = analytic_jacobian_states(frames=(4,))
    args, z, _ = states[0]
    fr = solve_frame(knee, *args, z)
    assert fr.converged
    assert knee.counts["differenced_jacobians"] == 0
    assert knee.counts["analytic_jacobians"] >= 1


@pytest.mark.parametrize("free", [False, True])
def test_recruited_jacobian_holds_the_recruitment_sensitivity(free):
    """The coupled fallback's ``dr/dz`` of ``r(z, F_SO(z))`` (:meth:`FdkKnee.recruited_jacobian`:
    the held-tension Jacobian at the recruited tensions plus ``(dr/dF) dF_SO/dz``, the active
    set held) equals central differences of the residual with the recruitment re-solved at
    each state, at a stance and a swing state; the recruitment's share (the difference from
    the held-tension Jacobian) is checked to 1e-6 of its largest entry."""
    knee, states = analytic_jacobian_states(frames=(4, 14), free=free)
    for args, z, _ in states:
        ev = knee.recruited(args)(z)
        jac = knee.recruited_jacobian(*args, z)
        held = knee.analytic_jacobian(*args, z, ev.recruitment.force_N)
        share = recruited_central_jacobian(knee, args, z, H) - held
        assert np.abs(share).max() > 10.0
        np.testing.assert_allclose(jac - held, share, rtol=0, atol=1e-6 * np.abs(share).max())


def test_coupled_fallback_takes_the_analytic_jacobian():
    """The coupled fallback (``solver._coupled``) on a frame forms its Jacobians analytically:
    none differenced, and its result meets the tolerance."""
    from cosim.msk.fdk.settings import FdkFrameStatus
    from cosim.msk.fdk.solver import _coupled

    knee, states = analytic_jacobian_states(frames=(14,))
    args, z, _ = states[0]
    ev = knee.recruited(args)(z)
    out = _coupled(knee, args, z, ev, ev.recruitment, FdkFrameStatus.MAX_ITERATIONS)
    assert knee.counts["differenced_jacobians"] == 0
    assert knee.counts["analytic_jacobians"] >= 1
    assert out[-1] is FdkFrameStatus.CONVERGED


@pytest.mark.parametrize("free", [False, True])
def test_actuated_point_derivatives(free):
    """The muscle path points in the femoral knee frame, differentiated in the actuated
    coordinates (``_actuated_point_derivatives``: ``dp/dq`` and ``d2p/dq dz``), equal central
    differences of ``_points_in_knee``'s ``p`` and ``dp/dz`` over the pelvis's coordinates
    (which move every point with the femur: zero), the hip's, knee flexion (``q = S_0 z_0``),
    the ankle and the subtalar joint (the points below the tibia), at a stance state;
    tolerance 1e-8 m/rad, the differences' error being ~h^2 plus round-off ~1e-16 |p| / h."""
    knee, states = analytic_jacobian_states(frames=(4,), free=free)
    (q_frame, *_), z, _ = states[0]
    lm, frames = knee.lm, knee.frames
    data = lm.model.createData()
    pelvis = lm.model.joints[lm.joint_ids["pelvis"]]
    coords = np.r_[np.arange(pelvis.idx_v, pelvis.idx_v + pelvis.nv), knee.actuated]

    def points(qf, zz):
        q, _ = knee.configuration(qf, zz)
        pin.computeJointJacobians(lm.model, data, q)
        world = np.array([data.oMi[int(j)].act(x)
                          for j, x in zip(lm.point_joint, lm.point_local, strict=True)])
        return world, *_points_in_knee(frames, lm, data, lm.point_joint, world, zz)[:3]

    world, p, dp, d2p = points(q_frame, z)
    dq, dqz = _actuated_point_derivatives(frames, lm, data, lm.point_joint, world, z, dp, d2p,
                                          coords)
    flex = lm.tibiofemoral[0]
    for c, qi in enumerate(coords):
        e = np.zeros(len(q_frame))
        ez = np.zeros(len(z))
        if qi == flex:
            ez[0] = TIBIOFEMORAL_SIGN[0] * H  # q_flexion = S_0 z_0
        else:
            e[qi] = H
        (_, pp, dpp, _), (_, pm, dpm, _) = points(q_frame + e, z + ez), points(q_frame - e,
                                                                             z - ez)
        np.testing.assert_allclose(dq[:, :, c], (pp - pm) / (2 * H), rtol=0, atol=1e-8)
        np.testing.assert_allclose(dqz[:, :, c], (dpp - dpm) / (2 * H), rtol=0, atol=1e-8)
    below = np.isin(lm.point_joint, lm.model.subtrees[lm.joint_ids["ankle"]])
    assert np.abs(dqz[below][:, :, np.isin(coords, lm.tibiofemoral, invert=True)]).max() > 0.01


def test_wrapped_segments_include_a_wrap_on_another_group():
    """``_wrapped``: a segment whose ends share a group changes with the unknowns when it wraps
    a surface on a body of another group: over a femoral cylinder with both ends on the tibia
    it is a covered wrap, over a tibial cylinder with both ends on the femur it is not covered
    (None); a segment across the groups without a wrap is straight, one within a group and
    without a wrap is not changed."""
    femur, tibia = 0, 1
    frames = SimpleNamespace(group=np.array([_FIXED, _TIBIAL]))
    group = np.array([_FIXED, _TIBIAL, _TIBIAL, _TIBIAL, _FIXED, _FIXED])

    def lm(*wraps):
        return SimpleNamespace(segment_from=np.array([0, 2, 4]), segment_to=np.array([1, 3, 5]),
                               wraps=[SimpleNamespace(segment=s, joint=j, kind=WrapKind.CYLINDER)
                                      for s, j in wraps])

    on_femur = lm((1, femur))
    straight, wraps = _wrapped(frames, on_femur, SimpleNamespace(wrap_order=(0,)), group)
    np.testing.assert_array_equal(straight, [True, False, False])
    assert wraps == {1: on_femur.wraps[0]}
    none = _wrapped(frames, on_femur, SimpleNamespace(wrap_order=()), group)
    np.testing.assert_array_equal(none[0], [True, False, False])
    assert _wrapped(frames, lm((2, tibia)), SimpleNamespace(wrap_order=(0,)), group) is None
