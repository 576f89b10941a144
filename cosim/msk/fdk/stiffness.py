"""The FDK residual's analytic Jacobian ``dr/dz`` at held muscle tensions, without its contact
part (:meth:`cosim.msk.fdk.FdkKnee.contact_rows` adds that).

The residual conjugate to the state coordinates ``z`` (pose (6,), with a free patella ``xi``
(5,) after it) is a sum of parts, each differentiated where it is simplest::

    r = T^T tau_d(q(z)) + sum_s F_s dl_s/dz + sum_b F_b(l_b) dl_b/dz + g_pf(z) - Q_c - Q_reg

- ``tau_d``: ``pinocchio.rnea`` with the prescribed ``v, a`` under the ground reaction, a wrench
  fixed in the world, differentiated on the model's :class:`SimpleChain` (composite joints
  split, depth-first order). ``computeRNEADerivatives`` holds external wrenches fixed in the
  joints' local frames; a world-fixed one seen from a body moving with ``dq_k`` turns as
  ``df = -(J_k x* f)`` (``J_k`` the body's local Jacobian column, ``x*`` the dual cross
  product), which adds ``J^T (J_k x* f)`` to column ``k``. With ``T = dq/dz``
  (``TIBIOFEMORAL_SIGN`` on the tibiofemoral rows, :func:`cosim.msk.model.tendon_patella_q`'s
  maps on the patellar ones): ``T^T (dtau_d/dq) T + sum_k tau_d,k d2q_k/dz2`` (only the patella
  origin's coordinates are not linear in ``z``).
- the held muscle tensions and the ligaments: a tension ``F`` along a path of length ``l``
  gives ``F dl/dz`` (its wrenches' virtual work), so ``F d2l/dz2 + (dF/dl) dl/dz dl/dz^T``
  (``dF/dl = 0`` for the held muscles). Points are written in the femoral knee frame, which
  ``z`` does not move: femoral and pelvic points fixed, tibial (and ankle, foot: held at the
  frame's coordinates) points through :func:`~cosim.msk.fdk.path_hessians.tibial_point_hessian`,
  patellar ones through :func:`~cosim.msk.fdk.path_hessians.patella_point_hessian`; lengths by
  :func:`~cosim.msk.fdk.path_hessians.segment_length_hessian`, or over a cylinder fixed to the
  femur or pelvis (the gastrocnemii) by :func:`cosim.msk.muscles.wrapping.cylinder_wrap_hessian`.
- ``g_pf = -A^T w``, the button contact on a free patella (:meth:`FdkKnee.patella_part`): its
  stiffness part ``-A^T K A`` is among the contacts', the rest here is ``w`` held while the
  patella moves: ``-(F . d2t/dz2 + M . domega/dz)`` (``t`` the patella origin, ``omega_j`` its
  angular velocity per unit ``z_j``, both in the femoral knee frame).
- ``Q_reg``: the constant stiffness of the regularising springs.

The actuated rows (:func:`actuated_jacobians`): the z-derivatives of the recruitment
problem's ``tau`` and moment arms (the paths' mixed Hessians in the actuated coordinates and
``z``), and through them the recruitment's sensitivity (:func:`recruited_force_derivative`),
which gives the coupled fallback's ``dr/dz`` with the recruitment inside
(:meth:`FdkKnee.recruited_jacobian`).

Not covered (:func:`rest_jacobian` returns None, and the solver differences the Jacobian,
counted in ``FdkKnee.counts["differenced_jacobians"]``): a wrap on a body the unknowns move, a
segment over several surfaces, sphere, torus and ellipsoid wraps on a path the unknowns change,
a moving or conditional path point on a path the unknowns change (the generic model has none of
these), and a patellofemoral contact that gives no stiffness.
"""

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from cosim.core.errors import InputError
from cosim.msk.fdk.path_hessians import (
    euler_zxy_derivatives,
    patella_point_hessian,
    pose_rotation,
    segment_length_hessian,
    tibial_point_hessian,
)
from cosim.msk.fdk.settings import SECONDARY
from cosim.msk.ligaments import blankevoort_force
from cosim.msk.model import TIBIOFEMORAL_SIGN
from cosim.msk.model_description import WrapKind
from cosim.msk.muscles.geometry import muscle_geometry
from cosim.msk.muscles.wrapping import cylinder_wrap_hessian
from cosim.msk.recruitment.optimisation import Recruitment

if TYPE_CHECKING:
    from cosim.msk.fdk.residual import FdkKnee

__all__ = ["KneeFrames", "SimpleChain", "actuated_jacobians", "recruited_force_derivative",
           "rest_jacobian"]

_FIXED, _TIBIAL, _PATELLAR = 0, 1, 2


class KneeFrames:
    """What the analytic Jacobian needs of a model once: which joints the unknowns move (the
    tibiofemoral joint's subtree; a free patella's joint), the femoral knee frame's placement
    and the insert frame in it, and a workspace ``data``."""

    def __init__(self, lm, patella_free: bool):
        model = lm.model
        self.tib, self.pat, self.hip = (lm.joint_ids[k] for k in
                                        ("tibiofemoral", "patellofemoral", "hip"))
        group = np.full(model.njoints, _FIXED)
        group[list(model.subtrees[self.tib])] = _TIBIAL
        if patella_free:
            group[self.pat] = _PATELLAR
        self.group = group
        self.hip_m_knee = model.jointPlacements[self.pat]
        self.knee_m_insert0 = (model.jointPlacements[self.pat].inverse()
                               * model.jointPlacements[self.tib]).homogeneous
        self.data = model.createData()
        self.chain = SimpleChain(model)
        self.nz = 11 if patella_free else 6
        self.cols = np.r_[lm.tibiofemoral, lm.patellofemoral] if patella_free \
            else np.asarray(lm.tibiofemoral)
        moved = set(lm.tibiofemoral) | (set(lm.patellofemoral) if patella_free else set())
        self.moving_points = any(qi in moved for _, _, qi, _ in lm.point_kinematics)


class SimpleChain:
    """A model written for ``pinocchio.computeRNEADerivatives``: its joints in depth-first
    order, each composite joint as the chain of its simple joints (massless bodies between
    them), the same bodies and ``rnea``; ``ids`` (njoints,) the new id of each joint (its last
    simple joint, which carries the body) and ``order`` (nv,) the model's coordinate of each
    new one (``q_new = q[order]``).

    Why: Pinocchio's derivative holds a joint's motion subspace constant in its own
    coordinates, which a composite's is not (the rotations' columns of ``Rz Rx Ry T3`` move
    with its translation: on the tibiofemoral composite it misses the rotation rows'
    translation columns), and it takes a joint's subtree to be the contiguous coordinates
    after it, which the lower-limb model's order (the patella between the tibia and the ankle)
    breaks (the ankle rows' tibiofemoral columns go wrong, and tibiofemoral x patellofemoral
    entries appear where sibling joints have none); docs/fdk.md gives the errors measured."""

    def __init__(self, model):
        for j in range(1, model.njoints):
            if model.joints[j].nq != model.joints[j].nv:
                raise InputError(f"SimpleChain: joint {model.names[j]!r} has nq = "
                                 f"{model.joints[j].nq} != nv = {model.joints[j].nv} (the "
                                 "chain permutes q by the velocity coordinates)")
        out = pin.Model()
        out.gravity = model.gravity
        ids = np.zeros(model.njoints, dtype=np.int64)
        order: list[int] = []
        children = {j: [k for k in range(1, model.njoints) if model.parents[k] == j]
                    for j in range(model.njoints)}
        stack = list(reversed(children[0]))
        while stack:  # depth first, children in id order
            j = stack.pop()
            joint, parent = model.joints[j], int(ids[model.parents[j]])
            placement = model.jointPlacements[j]
            if joint.shortname() == "JointModelComposite":
                parts = list(zip(joint.extract().joints, joint.extract().jointPlacements,
                                 strict=True))
                for k, (sub, place) in enumerate(parts):
                    parent = out.addJoint(parent, sub, placement * place if k == 0 else place,
                                          f"{model.names[j]}_{k}")
                    if k < len(parts) - 1:
                        out.appendBodyToJoint(parent, pin.Inertia.Zero(), pin.SE3.Identity())
                ids[j] = parent
            else:
                ids[j] = out.addJoint(parent, joint, placement, model.names[j])
            out.appendBodyToJoint(int(ids[j]), model.inertias[j], pin.SE3.Identity())
            order.extend(range(joint.idx_v, joint.idx_v + joint.nv))
            stack.extend(reversed(children[j]))
        self.model, self.ids, self.order = out, ids, np.array(order, dtype=np.int64)
        self.index = np.argsort(self.order)  # the new coordinate of each of the model's
        self.data = out.createData()

    def rnea_derivative(self, q, v, a, fext, cols) -> tuple[NDArray, NDArray]:
        """``tau = rnea(q, v, a, fext)`` (nv,) and ``dtau/dq`` (nv, len(cols)) over the
        coordinates ``cols``, in the model's coordinates, with the external wrenches ``fext``
        (the model's njoints, 6) ``[force, moment]`` in the joints' local frames *fixed in the
        world*: Pinocchio's derivative (wrenches fixed in the local frames) plus
        ``J_j^T (J_j[:, k] x* f_j)`` for every loaded joint ``j`` (``J_j`` its local
        Jacobian)."""
        model, data, order = self.model, self.data, self.order
        ext = np.zeros((model.njoints, 6))
        ext[self.ids] = fext
        forces = [pin.Force(w[:3], w[3:]) for w in ext]
        qn, vn, an = (np.asarray(x, dtype=float)[order] for x in (q, v, a))
        new_cols = self.index[np.asarray(cols)]
        pin.computeRNEADerivatives(model, data, qn, vn, an, forces)
        dtau = np.array(data.dtau_dq[:, new_cols])
        tau = pin.rnea(model, data, qn, vn, an, forces)
        pin.computeJointJacobians(model, data, qn)
        for j in np.flatnonzero(np.any(ext[1:] != 0.0, axis=1)) + 1:
            jac = pin.getJointJacobian(model, data, int(j), pin.ReferenceFrame.LOCAL)
            turned = np.array([pin.Motion(jac[:, k]).cross(forces[j]).vector
                               for k in new_cols]).T  # (6, c)
            dtau += jac.T @ turned
        return np.asarray(tau)[self.index], dtau[self.index]


def _points_in_knee(frames: KneeFrames, lm, data, joints, world, z):
    """Points (n, 3) (world, their joints ``joints``) in the femoral knee frame with their
    first (n, 3, nz) and second (n, 3, nz, nz) derivatives in ``z``, and their groups (fixed,
    tibial, patellar)."""
    nz, o_m_k = frames.nz, data.oMi[frames.hip] * frames.hip_m_knee
    n = len(world)
    p = np.array([o_m_k.actInv(x) for x in world]).reshape(n, 3)
    dp, d2p = np.zeros((n, 3, nz)), np.zeros((n, 3, nz, nz))
    group = frames.group[joints]
    tib = np.flatnonzero(group == _TIBIAL)
    if len(tib):
        local = np.array([data.oMi[frames.tib].actInv(world[i]) for i in tib])
        p[tib], dp[tib, :, :6], d2p[tib, :, :6, :6] = tibial_point_hessian(
            z[:6], local, frames.knee_m_insert0)
    pat = np.flatnonzero(group == _PATELLAR)
    if len(pat):
        t = lm.patellar_tendon
        local = np.array([data.oMi[frames.pat].actInv(world[i]) for i in pat])
        p[pat], dp[pat], d2p[pat] = patella_point_hessian(
            z[:6], z[6:11], local, t.knee_M_insert0, t.tuberosity_m, t.length_m,
            lm.description.patella_flexion_ratio)
    return p, dp, d2p, group


def _ligament_points(frames, lm, data, placed, z):
    """The bundles' end points (2b: all ``a`` ends, then all ``b`` ends) in the knee frame
    (:func:`_points_in_knee`), their joints and world positions."""
    ja, jb = placed.joint_a, placed.joint_b
    joints = np.r_[ja, jb]
    world = np.array([data.oMi[int(j)].act(x) for j, x in
                      zip(joints, np.r_[placed.local_a, placed.local_b], strict=True)])
    return (*_points_in_knee(frames, lm, data, joints, world, z), joints, world)


def _bundle_forces(placed, p):
    """Tensions (b,) [N] and ``dF/dl`` (b,) [N/m] of the bundles with end points ``p``."""
    n = len(placed.joint_a)
    lig = placed.ligaments
    force, dforce = blankevoort_force(np.linalg.norm(p[n:] - p[:n], axis=1)
                                      / placed.slack_length_m - 1.0, lig.stiffness_N,
                                      lig.transition_strain)
    return force, dforce / placed.slack_length_m


def rest_jacobian(knee: "FdkKnee", q_frame, v, a, grf, z, force) -> NDArray[np.float64] | None:
    """(nz, nz) ``dr/dz`` over all state coordinates less the contacts' part, at the state
    ``z`` with the recruited tensions ``force`` (m,) [N] held (None: none; the knee's fixed
    tensions act in any case); None where a path or contact is not covered (module
    docstring)."""
    parts = _rest_parts(knee, q_frame, v, a, grf, z, force)
    return None if parts is None else parts[0]


def _rest_parts(knee, q_frame, v, a, grf, z, force):
    """:func:`rest_jacobian` and the state's parts it was formed from, which
    :func:`actuated_jacobians` reuses: ``(dr/dz, q, maps, geometry, dtau/dq)``; None where not
    covered."""
    lm, frames, settings = knee.lm, knee.frames, knee.settings
    data, nz = frames.data, frames.nz
    z = np.asarray(z, dtype=float)
    q, maps = knee.configuration(q_frame, z)
    if frames.moving_points:
        return None
    free = knee.patella_free
    tension = np.zeros(lm.n_muscles) if force is None else np.array(force, dtype=float)
    if knee.fixed_force is not None:
        tension = tension + knee.fixed_force
    out = np.zeros((nz, nz))
    # paths: held muscle tensions and ligaments
    geo = muscle_geometry(lm, data, q, jacobians=False)
    if not _add_muscles(out, frames, lm, data, geo, tension, z):
        return None
    _add_ligaments(out, frames, lm, data, knee.ligaments, z)
    patellar_origin = None
    if free:
        t = lm.patellar_tendon
        patellar_origin = patella_point_hessian(
            z[:6], z[6:11], np.zeros((1, 3)), t.knee_M_insert0, t.tuberosity_m, t.length_m,
            lm.description.patella_flexion_ratio)
    # gravity, inertia and the ground reaction
    tau, dtau = frames.chain.rnea_derivative(q, v, a, grf(data), frames.cols)
    tmap = _coordinate_map(knee, maps)
    out += tmap.T @ dtau[frames.cols] @ tmap
    if free:
        out += np.einsum("k,kij->ij", tau[lm.patellofemoral[:3]], patellar_origin[2][0])
        pfc = knee.pf_result(z)
        if pfc is None:
            return None
        out += _button_smooth_part(frames, lm, pfc, z, patellar_origin)
    # the regularising springs (r = ... - Q_reg, Q_reg = -k (z - z_ref))
    out[SECONDARY, SECONDARY] += settings.regularisation
    if free:
        out[6:11, 6:11] += settings.regularisation_Nm_per_rad * np.eye(5)
    return out, q, maps, geo, dtau


def _coordinate_map(knee: "FdkKnee", maps) -> NDArray[np.float64]:
    """``T = dq/dz`` (len(cols), nz) of the chain's columns (:attr:`KneeFrames.cols`): the
    tibiofemoral ``TIBIOFEMORAL_SIGN``, with a free patella ``tendon_patella_q``'s maps."""
    frames = knee.frames
    tmap = np.zeros((len(frames.cols), frames.nz))
    tmap[:6, :6] = np.diag(knee.sign)
    if maps is not None:
        tmap[6:, :6], tmap[6:, 6:] = maps[1], maps[0]
    return tmap


def _wrapped(frames, lm, geo, group, active=None):
    """The segments the unknowns change split into straight ones (a mask (S,)) and wrapped
    ones (``{segment: wrap}``), among those ``active`` (S,) (None: all): a segment changes if
    its end points' groups (``group`` (P,), :func:`_points_in_knee`) differ, or if it wraps a
    surface on a body of another group than its ends'; None if one is not covered (a wrap on
    a moved body, several surfaces on one segment, or not a cylinder)."""
    a, b = lm.segment_from, lm.segment_to
    moved = group[a] != group[b]
    for k in geo.wrap_order:
        seg = lm.wraps[k].segment
        moved[seg] |= frames.group[lm.wraps[k].joint] != group[a[seg]]
    if active is not None:
        moved &= active
    straight, wraps = moved.copy(), {}
    for k in geo.wrap_order:
        seg = lm.wraps[k].segment
        if not moved[seg]:
            continue
        w = lm.wraps[k]
        if seg in wraps or w.kind is not WrapKind.CYLINDER or frames.group[w.joint] != _FIXED:
            return None
        straight[seg], wraps[seg] = False, w
    return straight, wraps


def _add_segments(out, weights, dweights, p, dp, d2p, a, b) -> None:
    """``sum_s w_s d2l_s/dz2 + dw_s dl_s/dz dl_s/dz^T`` of straight segments ``a -> b``
    (indices into ``p``) into ``out``."""
    if not len(a):
        return
    _, g, h = segment_length_hessian(p[b] - p[a], dp[b] - dp[a], d2p[b] - d2p[a])
    out += np.einsum("s,sij->ij", weights, h)
    if dweights is not None:
        out += np.einsum("s,si,sj->ij", dweights, g, g)


def _add_muscles(out, frames, lm, data, geo, tension, z) -> bool:
    """The held muscle tensions' ``sum F d2L/dz2`` into ``out``; False if a path the unknowns
    change is not covered (a wrap on a moved body, several surfaces or not a cylinder)."""
    p, dp, d2p, group = _points_in_knee(frames, lm, data, lm.point_joint, geo.points, z)
    a, b = lm.segment_from, lm.segment_to
    f = tension[lm.segment_muscle]
    split = _wrapped(frames, lm, geo, group, f != 0.0)
    if split is None:
        return False
    straight, wraps = split
    for seg, w in wraps.items():
        _add_cylinder(out, frames, data, w, f[seg], p[a[seg]], p[b[seg]],
                      (dp[a[seg]], dp[b[seg]]), (d2p[a[seg]], d2p[b[seg]]))
    s = np.flatnonzero(straight)
    _add_segments(out, f[s], None, p, dp, d2p, a[s], b[s])
    return True


def _add_cylinder(out, frames, data, w, tension, pa, pb, dps, d2ps) -> None:
    """``F d2L/dz2`` of a segment wrapped over a cylinder on a body the unknowns do not move:
    ``P^T H P + g . d2x/dz2`` with ``x = (p_a, p_b)``, ``P = dx/dz`` and ``g``, ``H`` of
    :func:`cylinder_wrap_hessian` (knee frame)."""
    g, h = _cylinder_in_knee(frames, data, w, pa, pb)
    jac = np.concatenate(dps, axis=0)  # (6, nz)
    out += tension * (jac.T @ h @ jac + np.einsum("k,kij->ij", g[:3], d2ps[0])
                      + np.einsum("k,kij->ij", g[3:], d2ps[1]))


def _add_ligaments(out, frames, lm, data, placed, z) -> None:
    """The ligaments' ``sum F d2l/dz2 + (dF/dl) dl/dz dl/dz^T`` into ``out``."""
    n = len(placed.joint_a)
    moved = frames.group[placed.joint_a] != frames.group[placed.joint_b]
    if not np.any(moved):
        return
    p, dp, d2p, *_ = _ligament_points(frames, lm, data, placed, z)
    force, dforce = _bundle_forces(placed, p)
    s = np.flatnonzero(moved)
    _add_segments(out, force[s], dforce[s], p, dp, d2p, s, s + n)


def _button_smooth_part(frames, lm, pfc, z, origin) -> NDArray[np.float64]:
    """``-(F . d2t/dz2 + M . domega/dz)`` (11, 11): the button's wrench ``w = (M, F)`` held
    (femoral knee frame, moment about the patella origin ``t``) while the patella moves;
    ``omega_j = vee(dR/dz_j R^T)``, ``R = Rz Rx Ry`` of ``theta = (xi_2 - k flexion, xi_3,
    xi_4)``."""
    rot_kc = frames.knee_m_insert0[:3, :3]
    force = rot_kc @ np.asarray(pfc.force_N, dtype=float)
    moment = rot_kc @ np.asarray(pfc.moment_Nm, dtype=float)
    ratio = lm.description.patella_flexion_ratio
    theta = np.array([z[8] - ratio * z[0], z[9], z[10]])
    r, dr, d2r = euler_zxy_derivatives(theta)
    c = np.zeros((3, 11))
    c[0, 0], c[0, 8], c[1, 9], c[2, 10] = -ratio, 1.0, 1.0, 1.0
    # d omega_a / d theta_b: vee(d2R_ab R^T + dR_a dR_b^T)
    m = np.einsum("abij,kj->abik", d2r, r) + np.einsum("aij,bkj->abik", dr, dr)
    vee = 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                          m[..., 1, 0] - m[..., 0, 1]], axis=-1)  # (a, b, 3)
    d_omega = np.einsum("aj,abx,bk->xjk", c, vee, c)
    return -(np.einsum("x,xjk->jk", force, origin[2][0]) + np.einsum("x,xjk->jk", moment,
                                                                     d_omega))


def _owner(model, index: int) -> int:
    """The joint whose velocity coordinates hold ``index``."""
    for j in range(1, model.njoints):
        if model.joints[j].idx_v <= index < model.joints[j].idx_v + model.joints[j].nv:
            return j
    raise IndexError(index)


def _actuated_point_derivatives(frames, lm, data, joints, world, z, dp, d2p, act):
    """Derivatives of the knee-frame points (:func:`_points_in_knee`, with their ``dp``,
    ``d2p``) in the actuated coordinates ``act`` (k,): ``dp/dq`` (n, 3, k) and ``d2p/dq dz``
    (n, 3, k, nz); None for an actuated coordinate other than the knee's flexion among the
    tibiofemoral ones, or of a joint neither above the femur nor below the tibia. ``data``
    holds the joint Jacobians of the state.

    Knee flexion is ``z_0`` (``q = S_0 z_0``). A coordinate of the hip or a joint above it
    (the pelvis) moves the bodies outside that joint's subtree against the femoral knee frame:
    ``dp/dq = -R_ok^T J_femur(p)[:, q]``, a femur-fixed point's world Jacobian column (none of
    them moves with ``z``); the points inside it move with the femur (``dp/dq = 0``: a pelvis
    coordinate moves every point of the model's bodies). One below the tibia (ankle,
    subtalar) moves its subtree's points in the insert frame, ``dx/dq = R_tib^T J(p)[:, q]``,
    which the pose carries into the knee frame by ``M(z) = K R^T(pose)``: ``dp/dq = M dx/dq``,
    ``d2p/dq dz_j = dM/dz_j dx/dq``."""
    model, nz, n = lm.model, frames.nz, len(world)
    dq, dqz = np.zeros((n, 3, len(act))), np.zeros((n, 3, len(act), nz))
    r_ko = (data.oMi[frames.hip] * frames.hip_m_knee).rotation.T
    tib_rot = data.oMi[frames.tib].rotation
    m, dm = pose_rotation(z[:6], frames.knee_m_insert0)
    for c, qi in enumerate(act):
        owner = _owner(model, int(qi))
        if owner == frames.tib:
            if qi != lm.tibiofemoral[0]:
                return None
            dq[:, :, c], dqz[:, :, c] = TIBIOFEMORAL_SIGN[0] * dp[:, :, 0], \
                TIBIOFEMORAL_SIGN[0] * d2p[:, :, 0]
            continue
        if owner in set(model.supports[frames.hip]):  # the hip or above it
            moved = ~np.isin(joints, model.subtrees[owner])
            if not moved.any():
                continue
            jac = pin.getJointJacobian(model, data, frames.hip,
                                       pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:, qi]
            lin = jac[:3] + np.cross(jac[3:], world[moved] - data.oMi[frames.hip].translation)
            dq[moved, :, c] = -lin @ r_ko.T
        elif frames.group[owner] == _TIBIAL:
            for i in np.flatnonzero(np.isin(joints, model.subtrees[owner])):
                j = int(joints[i])
                jac = pin.getJointJacobian(model, data, j,
                                           pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[:, qi]
                dx = tib_rot.T @ (jac[:3] + np.cross(jac[3:], world[i] - data.oMi[j].translation))
                dq[i, :, c] = m @ dx
                dqz[i, :, c, :3] = np.einsum("aij,j->ia", dm, dx)
        else:
            return None
    return dq, dqz


def _mixed(p, dp, dq, dqz, a, b):
    """``d2l/dq dz`` (s, k, nz) and ``dl/dq`` (s, k) of straight segments ``a -> b``:
    ``dv_q^T (I - u u^T) dv_z / l + u . d2v/dq dz``."""
    v = p[b] - p[a]
    length = np.linalg.norm(v, axis=1)
    u = v / length[:, None]
    dvz, dvq, dvqz = dp[b] - dp[a], dq[b] - dq[a], dqz[b] - dqz[a]
    proj = dvz - u[:, :, None] * np.einsum("sx,sxn->sn", u, dvz)[:, None, :]
    mixed = np.einsum("sxk,sxn->skn", dvq, proj) / length[:, None, None] \
        + np.einsum("sx,sxkn->skn", u, dvqz)
    return mixed, np.einsum("sx,sxk->sk", u, dvq)


def actuated_jacobians(knee: "FdkKnee", q_frame, v, a, grf, z) -> tuple[NDArray, NDArray] | None:
    """The z-derivatives of the actuated DOFs' recruitment problem at the state ``z``
    (:meth:`FdkKnee.linearise`'s ``tau`` (k,) and ``moment_arms`` (k, m)), over all state
    coordinates: ``dtau/dz`` (k, nz) [N m or N per rad or m] and ``d(moment arms)/dz``
    (k, m, nz), the mixed Hessian ``-d2L/dq dz`` of the muscle paths; None where not covered
    (:func:`rest_jacobian`'s cases, or an actuated coordinate
    :func:`_actuated_point_derivatives` does not take).

    The knee-flexion row of ``tau`` is ``S_0`` times the flexion row of the residual's
    ``dr/dz`` without recruited tensions (:func:`rest_jacobian` and the contacts' rows): the
    reduced flexion force at fixed ``xi`` less the contact's flexion moment. The other rows:
    the RNEA's (:meth:`SimpleChain.rnea_derivative`) through ``T = dq/dz``, plus the
    ligaments' and the fixed tensions' ``F d2l/dq dz + (dF/dl) dl/dq dl/dz^T``."""
    lm, frames = knee.lm, knee.frames
    data, nz, act = frames.data, frames.nz, knee.actuated
    z = np.asarray(z, dtype=float)
    parts = _rest_parts(knee, q_frame, v, a, grf, z, None)
    if parts is None:
        return None
    rest, q, maps, geo, dtau = parts
    pin.computeJointJacobians(lm.model, data, q)
    p, dp, d2p, group = _points_in_knee(frames, lm, data, lm.point_joint, geo.points, z)
    out = _actuated_point_derivatives(frames, lm, data, lm.point_joint, geo.points, z, dp,
                                      d2p, act)
    if out is None:
        return None
    dq, dqz = out
    sa, sb = lm.segment_from, lm.segment_to
    per_segment = np.zeros((len(sa), len(act), nz))
    split = _wrapped(frames, lm, geo, group)
    if split is None:
        return None
    straight, wraps = split
    for seg, w in wraps.items():
        g, h = _cylinder_in_knee(frames, data, w, p[sa[seg]], p[sb[seg]])
        xz = np.concatenate([dp[sa[seg]], dp[sb[seg]]])  # (6, nz)
        xq = np.concatenate([dq[sa[seg]], dq[sb[seg]]])  # (6, k)
        xqz = np.concatenate([dqz[sa[seg]], dqz[sb[seg]]])
        per_segment[seg] = xq.T @ h @ xz + np.einsum("x,xkn->kn", g, xqz)
    s = np.flatnonzero(straight)
    if len(s):
        per_segment[s] = _mixed(p, dp, dq, dqz, sa[s], sb[s])[0]
    d_arms = -np.einsum("is,skn->kin", lm.segment_matrix, per_segment)
    # tau: the RNEA through T, the ligaments and the fixed tensions
    d_tau = dtau[act] @ _coordinate_map(knee, maps)
    if knee.fixed_force is not None:
        d_tau -= np.einsum("i,kin->kn", knee.fixed_force, d_arms)
    lp, ldp, ld2p, _, ljoints, lworld = _ligament_points(frames, lm, data, knee.ligaments, z)
    out = _actuated_point_derivatives(frames, lm, data, ljoints, lworld, z, ldp, ld2p, act)
    if out is None:
        return None
    n = len(knee.ligaments.joint_a)
    moved = np.flatnonzero(frames.group[ljoints[:n]] != frames.group[ljoints[n:]])
    if len(moved):
        force, dforce = _bundle_forces(knee.ligaments, lp)
        mixed, dl_dq = _mixed(lp, ldp, *out, moved, moved + n)
        _, dl_dz, _ = segment_length_hessian(lp[moved + n] - lp[moved],
                                             ldp[moved + n] - ldp[moved],
                                             ld2p[moved + n] - ld2p[moved])
        d_tau += np.einsum("s,skn->kn", force[moved], mixed) \
            + np.einsum("s,sk,sn->kn", dforce[moved], dl_dq, dl_dz)
    # the knee-flexion row: S_0 times the residual's flexion row without recruited tensions
    flex = np.flatnonzero(act == lm.tibiofemoral[0])
    if len(flex):
        row = rest[0].copy()
        row[:6] -= knee.contact_jacobian(np.ascontiguousarray(z[:6]))[1][0]
        if knee.patella_free and knee.button_stiffness:
            row += knee.patella_part(z)[1][0]
        d_tau[flex] = TIBIOFEMORAL_SIGN[0] * row
    return d_tau, d_arms


def _cylinder_in_knee(frames, data, w, pa, pb):
    """:func:`cylinder_wrap_hessian`'s gradient and Hessian of the wrap ``w`` (on a body the
    unknowns do not move) for the knee-frame end points ``pa``, ``pb``."""
    k_m_j = (data.oMi[frames.hip] * frames.hip_m_knee).actInv(data.oMi[w.joint])
    rot = k_m_j.rotation
    side = None if w.side is None else rot @ w.side
    e1, e2 = w.basis
    _, g, h = cylinder_wrap_hessian(pa, pb, k_m_j.act(w.centre_m), rot @ w.axis, w.radius_m,
                                    side, (rot @ e1, rot @ e2))
    return g, h


def recruited_force_derivative(recruitment, solution, moment_arms, d_arms, d_tau
                               ) -> NDArray[np.float64] | None:
    """``dF/dz`` (m, nz) [N per rad or m] of the squared-criterion recruitment's tensions
    ``F = F0 a`` when its problem moves with the state: ``moment_arms`` (k, m) and the
    derivatives ``d_arms`` (k, m, nz) of them and ``d_tau`` (k, nz) of its ``tau``
    (:func:`actuated_jacobians`), at its ``solution`` (a
    :class:`~cosim.msk.recruitment.optimisation.FrameSolution`: activations (m,), reserves
    (k,) [N m]), the activations at their bounds held (the active set fixed).

    On the free muscles ``f`` (``0 < a < 1``; the reserves are always free), with
    ``A = R diag(F0)`` and ``b`` the muscles at a bound, the optimum is
    ``a_f = (2 w_f)^-1 A_f^T lam``, ``S lam = tau - A_b a_b``,
    ``S = A_f (2 w_f)^-1 A_f^T + diag(r_opt^2 / 2)`` (:mod:`cosim.msk.recruitment.active_set`),
    and the free reserves give the multiplier, ``r = (r_opt^2 / 2) lam``; so
    ``dlam = S^-1 (dtau - dA_b a_b - dS lam)``, ``dS = dA_f (2 w_f)^-1 A_f^T + its
    transpose``, and ``da_f = (2 w_f)^-1 (dA_f^T lam + A_f^T dlam)``. None for the cubed
    criterion (IPOPT)."""
    if recruitment.settings.criterion is Recruitment.ACTIVATION_CUBED:
        return None
    f0, w, r_opt = recruitment.f0, recruitment.weights, recruitment.reserve_optimal_Nm
    a = np.asarray(solution.activation, dtype=float)
    free = (a > 0.0) & (a < 1.0)
    amat = np.asarray(moment_arms, dtype=float) * f0
    da = np.asarray(d_arms, dtype=float) * f0[None, :, None]
    inv_h = 1.0 / (2.0 * w[free])
    af, daf, dab = amat[:, free], da[:, free], da[:, ~free]
    s = (af * inv_h) @ af.T + np.diag(r_opt ** 2 / 2.0)
    lam = 2.0 * np.asarray(solution.reserve_Nm, dtype=float) / r_opt ** 2
    ds = np.einsum("kin,i,li->kln", daf, inv_h, af)
    ds = ds + ds.transpose(1, 0, 2)
    rhs = np.asarray(d_tau, dtype=float) - np.einsum("kin,i->kn", dab, a[~free]) \
        - np.einsum("kln,l->kn", ds, lam)
    dlam = np.linalg.solve(s, rhs)
    out = np.zeros((len(a), da.shape[2]))
    out[free] = inv_h[:, None] * (np.einsum("kin,k->in", daf, lam) + af.T @ dlam)
    return out * f0[:, None]
