"""The FDK residual's analytic Jacobian ``dr/dz`` at held muscle tensions, without its contact
part (:meth:`cosim.msk.fdk.FdkKnee.contact_rows` adds that).

The residual conjugate to the state coordinates ``z`` (pose (6,), with a free patella ``xi``
(5,) after it) is a sum of parts, each differentiated where it is simplest::

    r = T^T tau_d(q(z)) + sum_s F_s dl_s/dz + sum_b F_b(l_b) dl_b/dz + g_pf(z) - Q_c - Q_reg

- ``tau_d``: ``pinocchio.rnea`` with the prescribed ``v, a`` under the ground reaction, a wrench
  fixed in the world. ``computeRNEADerivatives`` holds external wrenches fixed in the joints'
  local frames; a world-fixed one seen from a body moving with ``dq_k`` turns as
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

Not covered (:func:`rest_jacobian` returns None, and the solver differences the Jacobian,
counted in ``FdkKnee.counts["differenced_jacobians"]``): a wrap on a body the unknowns move, a
segment over several surfaces, sphere, torus and ellipsoid wraps on a path the unknowns change,
a moving or conditional path point on a path the unknowns change (the generic model has none of
these), and a patellofemoral contact that gives no stiffness.
"""

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from cosim.msk.fdk.path_hessians import (
    euler_zxy_derivatives,
    patella_point_hessian,
    segment_length_hessian,
    tibial_point_hessian,
)
from cosim.msk.fdk.settings import SECONDARY
from cosim.msk.ligaments import blankevoort_force
from cosim.msk.model_description import WrapKind
from cosim.msk.muscles.geometry import muscle_geometry
from cosim.msk.muscles.wrapping import cylinder_wrap_hessian

__all__ = ["KneeFrames", "rest_jacobian", "simple_joint_model", "world_fixed_rnea_derivative"]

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
        for j in range(1, model.njoints):
            if j == self.tib or group[model.parents[j]] == _TIBIAL:
                group[j] = _TIBIAL
        if patella_free:
            group[self.pat] = _PATELLAR
        self.group = group
        self.hip_m_knee = model.jointPlacements[self.pat]
        self.knee_m_insert0 = (model.jointPlacements[self.pat].inverse()
                               * model.jointPlacements[self.tib]).homogeneous
        self.data = model.createData()
        self.simple, self.simple_id = simple_joint_model(model)
        self.simple_data = self.simple.createData()
        self.nz = 11 if patella_free else 6
        self.cols = np.r_[lm.tibiofemoral, lm.patellofemoral] if patella_free \
            else np.asarray(lm.tibiofemoral)
        # computeRNEADerivatives also writes entries between the tibiofemoral and the
        # patellofemoral coordinates (0.87 N at a gait state), which sibling joints do not have
        joint_of = np.array([model.joints[j].idx_v for j in range(1, model.njoints)])
        owner = np.searchsorted(joint_of, self.cols, side="right")  # joint id of each column
        support = [set(model.supports[int(j)]) for j in owner]
        self.related = np.array([[int(owner[k]) in support[i] or int(owner[i]) in support[k]
                                  for k in range(len(owner))] for i in range(len(owner))])
        moved = set(lm.tibiofemoral) | (set(lm.patellofemoral) if patella_free else set())
        self.moving_points = any(qi in moved for _, _, qi, _ in lm.point_kinematics)


def simple_joint_model(model) -> tuple[pin.Model, NDArray[np.int64]]:
    """``model`` with each composite joint written as the chain of its simple joints (massless
    bodies between them), and (njoints,) the new id of each joint (its last simple joint, which
    carries the body): the same coordinates, bodies and ``rnea``. Pinocchio's
    ``computeRNEADerivatives`` holds a joint's motion subspace constant in its own
    coordinates, which a composite's is not (the rotations' columns of ``Rz Rx Ry T3`` move
    with its translation): on the tibiofemoral composite its ``dtau/dq`` misses the rotation
    rows' translation columns (41 N against central differences at a gait state); on the
    chain it is exact."""
    out = pin.Model()
    out.gravity = model.gravity
    ids = np.zeros(model.njoints, dtype=np.int64)
    for j in range(1, model.njoints):
        joint, parent, placement = model.joints[j], int(ids[model.parents[j]]), \
            model.jointPlacements[j]
        if joint.shortname() == "JointModelComposite":
            comp = joint.extract()
            parts = list(zip(comp.joints, comp.jointPlacements, strict=True))
            for k, (sub, place) in enumerate(parts):
                parent = out.addJoint(parent, sub, placement * place if k == 0 else place,
                                      f"{model.names[j]}_{k}")
                if k < len(parts) - 1:
                    out.appendBodyToJoint(parent, pin.Inertia.Zero(), pin.SE3.Identity())
            ids[j] = parent
        else:
            ids[j] = out.addJoint(parent, joint, placement, model.names[j])
        out.appendBodyToJoint(int(ids[j]), model.inertias[j], pin.SE3.Identity())
    return out, ids


def world_fixed_rnea_derivative(model, data, q, v, a, fext, cols) -> tuple[NDArray, NDArray]:
    """``tau = rnea(q, v, a, fext)`` (nv,) and ``dtau/dq`` (nv, len(cols)) over the coordinates
    ``cols`` with the external wrenches ``fext`` (njoints, 6) ``[force, moment]`` in the joints'
    local frames *fixed in the world*: Pinocchio's derivative (wrenches fixed in the local
    frames) plus ``J_j^T (J_j[:, k] x* f_j)`` for every loaded joint ``j`` (``J_j`` its local
    Jacobian). ``data`` is overwritten."""
    forces = [pin.Force(w[:3], w[3:]) for w in fext]
    pin.computeRNEADerivatives(model, data, q, v, a, forces)
    dtau = np.array(data.dtau_dq[:, cols])
    tau = pin.rnea(model, data, q, v, a, forces)
    pin.computeJointJacobians(model, data, q)
    for j in np.flatnonzero(np.any(fext[1:] != 0.0, axis=1)) + 1:
        jac = pin.getJointJacobian(model, data, int(j), pin.ReferenceFrame.LOCAL)
        f = forces[j]
        turned = np.array([pin.Motion(jac[:, k]).cross(f).vector for k in cols]).T  # (6, c)
        dtau += jac.T @ turned
    return np.array(tau), dtau


def _points_in_knee(frames: KneeFrames, data, joints, world, z):
    """Points (n, 3) (world, their joints ``joints``) in the femoral knee frame with their
    first (n, 3, nz) and second (n, 3, nz, nz) derivatives in ``z``."""
    nz, lm_knee = frames.nz, data.oMi[frames.hip] * frames.hip_m_knee
    n = len(world)
    p = np.array([lm_knee.actInv(x) for x in world]).reshape(n, 3)
    dp, d2p = np.zeros((n, 3, nz)), np.zeros((n, 3, nz, nz))
    group = frames.group[joints]
    tib = np.flatnonzero(group == _TIBIAL)
    if len(tib):
        local = np.array([data.oMi[frames.tib].actInv(world[i]) for i in tib])
        p[tib], dp[tib, :, :6], d2p[tib, :, :6, :6] = tibial_point_hessian(
            z[:6], local, frames.knee_m_insert0)
    return p, dp, d2p, group


def rest_jacobian(knee, q_frame, v, a, grf, z, force) -> NDArray[np.float64] | None:
    """(nz, nz) ``dr/dz`` over all state coordinates less the contacts' part, at the state
    ``z`` with the recruited tensions ``force`` (m,) [N] held (None: none; the knee's fixed
    tensions act in any case); None where a path or contact is not covered (module
    docstring)."""
    lm, frames, settings = knee.lm, knee.frames, knee.settings
    data, nz = frames.data, frames.nz
    z = np.asarray(z, dtype=float)
    q, maps = knee._state(q_frame, z)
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
    cols = frames.cols
    ext = np.zeros((frames.simple.njoints, 6))
    ext[frames.simple_id] = grf(data)
    tau, dtau = world_fixed_rnea_derivative(frames.simple, frames.simple_data, q, v, a, ext,
                                            cols)
    dtau = np.where(frames.related, dtau[cols], 0.0)
    tmap = np.zeros((len(cols), nz))
    tmap[:6, :6] = np.diag(knee.sign)
    if free:
        dxi, dpose = maps
        tmap[6:, :6], tmap[6:, 6:] = dpose, dxi
        pf = lm.patellofemoral
        out += tmap.T @ dtau @ tmap
        out += np.einsum("k,kij->ij", tau[pf[:3]], patellar_origin[2][0])
        pfc = knee.pf_result(z)
        if pfc is None:
            return None
        out += _button_smooth_part(frames, lm, pfc, z, patellar_origin)
    else:
        out += tmap.T @ dtau @ tmap
    # the regularising springs (r = ... - Q_reg, Q_reg = -k (z - z_ref))
    out[SECONDARY, SECONDARY] += settings.regularisation
    if free:
        out[6:11, 6:11] += settings.regularisation_Nm_per_rad * np.eye(5)
    return out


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
    joints = lm.point_joint
    p, dp, d2p, group = _points_in_knee(frames, data, joints, geo.points, z)
    if np.any(group == _PATELLAR):
        pts = np.flatnonzero(group == _PATELLAR)
        t = lm.patellar_tendon
        local = np.array([data.oMi[frames.pat].actInv(geo.points[i]) for i in pts])
        p[pts], dp[pts], d2p[pts] = patella_point_hessian(
            z[:6], z[6:11], local, t.knee_M_insert0, t.tuberosity_m, t.length_m,
            lm.description.patella_flexion_ratio)
    a, b = lm.segment_from, lm.segment_to
    moved = group[a] != group[b]
    f = tension[lm.segment_muscle]
    wrapped = {}
    for k in geo.wrap_order:
        wrapped.setdefault(lm.wraps[k].segment, []).append(k)
    straight = moved & (f != 0.0)
    for seg, ks in wrapped.items():
        if not straight[seg]:
            continue
        straight[seg] = False
        w = lm.wraps[ks[0]]
        if len(ks) > 1 or w.kind is not WrapKind.CYLINDER or frames.group[w.joint] != _FIXED:
            return False
        _add_cylinder(out, frames, data, w, f[seg], p[a[seg]], p[b[seg]],
                      (dp[a[seg]], dp[b[seg]]), (d2p[a[seg]], d2p[b[seg]]))
    s = np.flatnonzero(straight)
    _add_segments(out, f[s], None, p, dp, d2p, a[s], b[s])
    return True


def _add_cylinder(out, frames, data, w, tension, pa, pb, dps, d2ps) -> None:
    """``F d2L/dz2`` of a segment wrapped over a cylinder on a body the unknowns do not move:
    ``P^T H P + g . d2x/dz2`` with ``x = (p_a, p_b)``, ``P = dx/dz`` and ``g``, ``H`` of
    :func:`cylinder_wrap_hessian` (knee frame)."""
    k_m_j = (data.oMi[frames.hip] * frames.hip_m_knee).actInv(data.oMi[w.joint])
    rot = k_m_j.rotation
    side = None if w.side is None else rot @ w.side
    e1, e2 = w.basis
    _, g, h = cylinder_wrap_hessian(pa, pb, k_m_j.act(w.centre_m), rot @ w.axis, w.radius_m,
                                    side, (rot @ e1, rot @ e2))
    jac = np.concatenate(dps, axis=0)  # (6, nz)
    out += tension * (jac.T @ h @ jac + np.einsum("k,kij->ij", g[:3], d2ps[0])
                      + np.einsum("k,kij->ij", g[3:], d2ps[1]))


def _add_ligaments(out, frames, lm, data, placed, z) -> None:
    """The ligaments' ``sum F d2l/dz2 + (dF/dl) dl/dz dl/dz^T`` into ``out``."""
    ja, jb = placed.joint_a, placed.joint_b
    moved = frames.group[ja] != frames.group[jb]
    if not np.any(moved):
        return
    world = np.concatenate([[data.oMi[int(j)].act(x) for j, x in zip(ja, placed.local_a,
                                                                        strict=True)],
                            [data.oMi[int(j)].act(x) for j, x in zip(jb, placed.local_b,
                                                                        strict=True)]])
    n = len(ja)
    p, dp, d2p, _ = _points_in_knee(frames, data, np.r_[ja, jb], world, z)
    pat = np.flatnonzero(frames.group[np.r_[ja, jb]] == _PATELLAR)
    if len(pat):
        t = lm.patellar_tendon
        local = np.r_[placed.local_a, placed.local_b][pat]
        p[pat], dp[pat], d2p[pat] = patella_point_hessian(
            z[:6], z[6:11], local, t.knee_M_insert0, t.tuberosity_m, t.length_m,
            lm.description.patella_flexion_ratio)
    length = np.linalg.norm(p[n:] - p[:n], axis=1)
    lig = placed.ligaments
    force, dforce = blankevoort_force(length / placed.slack_length_m - 1.0, lig.stiffness_N,
                                      lig.transition_strain)
    s = np.flatnonzero(moved)
    _add_segments(out, force[s], dforce[s] / placed.slack_length_m[s], p, dp, d2p, s, s + n)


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
