"""The quadriceps' part of the free patella's ``dr/dz``: the Hessians of the muscle paths' lengths
in the FDK unknowns ``z`` (pose (6,), then ``xi`` (5,), :func:`cosim.msk.model.tendon_patella_q`).

A muscle of tension ``F`` (held) adds ``F dL/dz`` to the residual and ``F d2L/dz2`` to its
Jacobian. With a free patella the quadriceps end on the patella, so a new recruitment changes
``dr/dz`` by ``sum_i dF_i d2L_i/dz2`` over them: :meth:`FdkKnee.tension_part` adds that to an
inherited Jacobian instead of differencing its patellar columns again.

A path segment from a point ``o`` fixed in the femoral knee frame (on the femur or the pelvis,
which the unknowns do not move) to a patellar point ``c`` (patella frame) has the length
``l = |p - o|`` with ``p = t(z) + R(theta(z)) c``, ``t`` the patella origin and
``R = Rz Rx Ry`` of the patellar rotations ``theta = (xi_2 - k flexion, xi_3, xi_4)``::

    dl/dz   = u . P,                         P = dp/dz (3, 11),  u = (p - o) / l
    d2l/dz2 = P^T (I - u u^T) P / l + sum_k u_k d2p_k/dz2

with ``d2p/dz2 = d2t/dz2 + C^T d2(R c)/dtheta2 C`` (``C = dtheta/dz``, constant) and ``t`` from the
tendon model ``t = K R_tf^T (x_tub + L w(a, b) - t_tf)`` (pose rotation ``R_tf``, translation
``t_tf``; ``K`` the insert frame in the femoral knee frame at the neutral pose). Segments with
both ends on the patella keep their length.
"""

import numpy as np
from numpy.typing import NDArray

from cosim.core.frames import (
    euler_zxy_derivatives,
    pose_rotation_derivatives,
    tibial_point_derivatives,
)

__all__ = ["euler_zxy_derivatives", "patella_point_hessian", "pose_rotation",
           "segment_length_hessian", "tibial_point_hessian"]

def pose_rotation(pose, knee_m_insert0) -> tuple[NDArray, NDArray]:
    """``K R_tf^T`` (3, 3) and its derivatives in the pose angles (3 angles, 3, 3)
    (:func:`cosim.core.frames.pose_rotation_derivatives`)."""
    k = np.asarray(knee_m_insert0, dtype=float)[:3, :3]
    rt, drt = pose_rotation_derivatives(pose, second=False)
    return k @ rt, np.einsum("ij,ajk->aik", k, drt)


def tibial_point_hessian(pose, points, knee_m_insert0) -> tuple[NDArray, NDArray, NDArray]:
    """Points fixed to the tibia (insert frame, (m, 3) [m]) in the femoral knee frame,
    ``p = K R_tf^T (x - t_tf) + K_t``, as functions of the pose (6,): positions (m, 3) [m],
    ``dp/dpose`` (m, 3, 6) and ``d2p/dpose2`` (m, 3, 6, 6) (``K``: ``knee_m_insert0`` (4, 4),
    the insert frame in the femoral knee frame at the neutral pose;
    :func:`cosim.core.frames.tibial_point_derivatives` at one pose)."""
    p, jac, hess = tibial_point_derivatives(
        np.asarray(pose, dtype=float)[None], np.atleast_2d(np.asarray(points, dtype=float))[None],
        knee_m_insert0, second=True)
    return p[0], jac[0], hess[0]


def patella_point_hessian(pose, xi, points, knee_m_insert0, tuberosity_m, length_m,
                          flexion_ratio) -> tuple[NDArray, NDArray, NDArray]:
    """Patellar points in the femoral knee frame as functions of the unknowns ``z = (pose,
    xi)`` (11,): positions (m, 3) [m], ``dp/dz`` (m, 3, 11) and ``d2p/dz2`` (m, 3, 11, 11).

    ``points`` (m, 3) in the patella frame [m]; ``knee_m_insert0`` (4, 4), ``tuberosity_m``
    (3,) and ``length_m`` the tendon model's (:class:`cosim.msk.model.PatellarTendon`);
    ``flexion_ratio`` the held track's patellar flexion ratio. The patella origin is the
    tibial point ``x_tub + L w(a, b)`` (:func:`tibial_point_hessian`) moved by ``a, b``."""
    pose, xi = np.asarray(pose, dtype=float), np.asarray(xi, dtype=float)
    a, b = xi[0], xi[1]
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    w = np.array([sa * cb, ca * cb, sb])
    dw = np.array([[ca * cb, -sa * sb], [-sa * cb, -ca * sb], [0.0, cb]])  # (3, 2): a, b
    d2w = np.array([[[-sa * cb, -ca * sb], [-ca * sb, -sa * cb]],
                    [[-ca * cb, sa * sb], [sa * sb, -ca * cb]],
                    [[0.0, 0.0], [0.0, -sb]]])  # (3, 2, 2)
    origin, jac_t, hess_t = tibial_point_hessian(
        pose, np.asarray(tuberosity_m, dtype=float) + length_m * w, knee_m_insert0)
    k_rt, kdrt = pose_rotation(pose, knee_m_insert0)
    jac = np.zeros((3, 11))
    hess = np.zeros((3, 11, 11))
    jac[:, :6], hess[:, :6, :6] = jac_t[0], hess_t[0]
    # the tendon direction: d/d(a, b) of K R^T L w and its cross terms with the pose angles
    jac[:, 6:8] = length_m * (k_rt @ dw)
    cross_w = length_m * (kdrt @ dw).transpose(1, 0, 2)  # (3, 3 angles, 2)
    hess[:, 0:3, 6:8] = cross_w
    hess[:, 6:8, 0:3] = cross_w.transpose(0, 2, 1)
    hess[:, 6:8, 6:8] = length_m * np.einsum("ij,jab->iab", k_rt, d2w)
    # the patellar rotation theta = C z: Rz(xi_2 - k flexion) Rx(xi_3) Ry(xi_4); C has one
    # entry per angle but for flexion's -k
    theta = np.array([xi[2] - flexion_ratio * pose[0], xi[3], xi[4]])
    r, dr, d2r = euler_zxy_derivatives(theta)
    c = np.zeros((3, 11))
    c[0, 0], c[0, 8], c[1, 9], c[2, 10] = -flexion_ratio, 1.0, 1.0, 1.0
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    jac_r = np.einsum("aij,mj->mia", dr, pts) @ c  # (m, 3, 11)
    d2_r = np.einsum("abij,mj->miab", d2r, pts)  # (m, 3, 3, 3)
    hess_r = np.einsum("ai,mkab,bj->mkij", c, d2_r, c)
    return origin[0] + pts @ r.T, jac + jac_r, hess + hess_r


def segment_length_hessian(v, dv, d2v) -> tuple[NDArray, NDArray, NDArray]:
    """Lengths ``l = |v|`` of straight segments ``v = p_b - p_a`` (..., 3) with ``dv/dz``
    (..., 3, n) and ``d2v/dz2`` (..., 3, n, n): ``l`` (...) [m], ``dl/dz = u . dv`` (..., n) and
    ``d2l/dz2 = dv^T (I - u u^T) dv / l + u . d2v`` (..., n, n), ``u = v / l``."""
    v = np.asarray(v, dtype=float)
    length = np.linalg.norm(v, axis=-1)
    u = v / length[..., None]
    g = np.einsum("...k,...kn->...n", u, dv)
    proj = dv - u[..., :, None] * g[..., None, :]
    hess = np.einsum("...kn,...km->...nm", dv, proj) / length[..., None, None] \
        + np.einsum("...k,...knm->...nm", u, d2v)
    return length, g, hess
