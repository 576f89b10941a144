"""Tibiofemoral pose and the frame conventions of cosim.

Insert (tibial) frame: x anterior, y superior (proximal), z to the right, which is lateral for a
right knee. All geometry is built and solved as a *right* knee; a left knee is mirrored in z once,
at the edge where its data enters (``mirror_z``), and its clinical pose values are unchanged.

Pose of the femur relative to the insert, six values in the order ``POSE_DOFS``:

=================== ===== ========================================================================
name                unit  meaning (right knee, clinical sign)
=================== ===== ========================================================================
flexion             rad   knee flexion, rotation about the femoral z (medial-lateral) axis
adduction           rad   tibial adduction (varus) about the floating x axis
internal            rad   tibial internal rotation about the tibial y (long) axis
anterior            m     x of the femoral-frame origin in the insert frame
superior            m     y of the femoral-frame origin in the insert frame
lateral             m     z of the femoral-frame origin in the insert frame
=================== ===== ========================================================================

Grood & Suntay (1983) order: the rotation of the femur in the insert frame is
``R = Ry(-internal) @ Rx(-adduction) @ Rz(flexion)``; the femur point ``q`` (femoral frame) is at
``p = R q + t`` in the insert frame, with ``t = (anterior, superior, lateral)``. Tibial internal
rotation is, relative to the insert, femoral external rotation: the femur turns about -y, its
anterior axis swinging laterally (+z); a positive ``adduction`` (varus) tilts the femoral shaft
medially (toward -z).

:func:`pose_from_matrices` inverts :func:`pose_matrices`; its adduction is ``asin(R[1, 2])``, so
poses with |adduction| > 90° (never met in a knee) do not round-trip.

Derivatives in the pose: ``R^T = Rz(-flexion) Rx(adduction) Ry(internal)`` is an Euler ZXY
product (:func:`euler_zxy_derivatives`, :func:`pose_rotation_derivatives`); a point fixed to the
tibia seen from a frame fixed to the femur, with its first and second derivatives, is
:func:`tibial_point_derivatives` (the free patella's tendon origin and its path Hessians).
"""

from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["POSE_DOFS", "Side", "euler_zxy_derivatives", "inverse_transform", "mirror_z",
           "pose_from_matrices", "pose_from_matrix", "pose_matrices", "pose_matrix",
           "pose_rotation_derivatives", "tibial_point_derivatives", "transform_points"]

POSE_DOFS: tuple[str, ...] = ("flexion", "adduction", "internal", "anterior", "superior", "lateral")

_E = np.array([[[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],  # [e_x]x
               [[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]],  # [e_y]x
               [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])  # [e_z]x
_E_ZXY = _E[[2, 0, 1]]
_E_POSE = _E_ZXY * np.array([-1.0, 1.0, 1.0])[:, None, None]  # R^T = Rz(-f) Rx(add) Ry(int)


class Side(Enum):
    """Which knee: geometry is always solved as a right knee; a left one is mirrored in z."""

    RIGHT = "right"
    LEFT = "left"


def pose_matrices(poses: ArrayLike) -> NDArray[np.float64]:
    """Homogeneous transforms ``insert_M_femur`` for a history of poses.

    Parameters
    ----------
    poses : (n, 6) pose values in ``POSE_DOFS`` order [rad, rad, rad, m, m, m].

    Returns
    -------
    (n, 4, 4) transforms taking femoral-frame points to the insert frame.
    """
    q = np.atleast_2d(np.asarray(poses, dtype=float))
    if q.shape[-1] != 6:
        raise ValueError(f"poses must have 6 columns {POSE_DOFS}, got shape {q.shape}")
    a, b, g = q[:, 0], -q[:, 1], -q[:, 2]
    ca, sa, cb, sb, cg, sg = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(g), np.sin(g)
    n = len(q)
    rz = np.zeros((n, 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = ca, -sa, sa, ca, 1.0
    rx = np.zeros((n, 3, 3))
    rx[:, 0, 0], rx[:, 1, 1], rx[:, 1, 2], rx[:, 2, 1], rx[:, 2, 2] = 1.0, cb, -sb, sb, cb
    ry = np.zeros((n, 3, 3))
    ry[:, 0, 0], ry[:, 0, 2], ry[:, 1, 1], ry[:, 2, 0], ry[:, 2, 2] = cg, sg, 1.0, -sg, cg
    m = np.zeros((n, 4, 4))
    m[:, :3, :3] = ry @ rx @ rz
    m[:, :3, 3] = q[:, 3:]
    m[:, 3, 3] = 1.0
    return m


def pose_matrix(pose: ArrayLike) -> NDArray[np.float64]:
    """Single-pose version of :func:`pose_matrices`: (6,) -> (4, 4)."""
    return pose_matrices(np.asarray(pose, dtype=float)[None, :])[0]


def inverse_transform(m: ArrayLike) -> NDArray[np.float64]:
    """Inverse of a rigid (4, 4) or (n, 4, 4) transform: ``(R, t)⁻¹ = (Rᵀ, -Rᵀ t)``."""
    m = np.asarray(m, dtype=float)
    out = np.zeros_like(m)
    rt = np.swapaxes(m[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -(rt @ m[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def pose_from_matrices(m: ArrayLike) -> NDArray[np.float64]:
    """Pose values (``POSE_DOFS``) of (n, 4, 4) transforms: the inverse of ``pose_matrices``.

    With ``R = Ry(g) Rx(b) Rz(a)`` (``a`` = flexion, ``b`` = -adduction, ``g`` = -internal):
    row 1 of R is ``(cos b sin a, cos b cos a, -sin b)`` and column 2 is
    ``(sin g cos b, -sin b, cos g cos b)``, so ``adduction = asin(R[1, 2])``,
    ``flexion = atan2(R[1, 0], R[1, 1])``, ``internal = -atan2(R[0, 2], R[2, 2])``; the
    translations are ``t``. Returns (n, 6) [rad, m].
    """
    m = np.asarray(m, dtype=float)
    if m.ndim != 3 or m.shape[1:] != (4, 4):
        raise ValueError(f"transforms must be (n, 4, 4), got {m.shape}")
    r = m[:, :3, :3]
    out = np.empty((len(m), 6))
    out[:, 0] = np.arctan2(r[:, 1, 0], r[:, 1, 1])
    out[:, 1] = np.arcsin(np.clip(r[:, 1, 2], -1.0, 1.0))
    out[:, 2] = -np.arctan2(r[:, 0, 2], r[:, 2, 2])
    out[:, 3:] = m[:, :3, 3]
    return out


def pose_from_matrix(m: ArrayLike) -> NDArray[np.float64]:
    """Single-transform version of :func:`pose_from_matrices`: (4, 4) -> (6,)."""
    return pose_from_matrices(np.asarray(m, dtype=float)[None])[0]


def transform_points(m: NDArray[np.float64], points: ArrayLike) -> NDArray[np.float64]:
    """Apply a (4, 4) transform to (n, 3) points: ``p' = R p + t``."""
    p = np.asarray(points, dtype=float)
    return p @ m[:3, :3].T + m[:3, 3]


def mirror_z(points: ArrayLike) -> NDArray[np.float64]:
    """Reflect (n, 3) points or vectors in the z = 0 plane (left knee <-> right knee).

    This is the one place where a left knee becomes a right one. A mirrored triangle mesh must
    also reverse its face winding (``faces[:, ::-1]``) to keep outward normals.
    """
    p = np.array(points, dtype=float, copy=True)
    p[..., 2] *= -1.0
    return p


def _exp_product_derivatives(generators: NDArray, angles: ArrayLike,
                             second: bool) -> tuple[NDArray, ...]:
    """``M = exp(a0 G0) exp(a1 G1) exp(a2 G2)`` of unit skew generators ``G`` (3, 3, 3) and its
    derivatives in the angles (..., 3): each factor ``F = I + sin a G + (1 - cos a) G^2`` has
    ``F' = G F`` and ``F'' = G^2 F``."""
    a = np.asarray(angles, dtype=float)[..., None, None]
    g2 = generators @ generators
    f = np.eye(3) + np.sin(a) * generators + (1.0 - np.cos(a)) * g2  # (..., 3 factors, 3, 3)
    f0, f1, f2 = f[..., 0, :, :], f[..., 1, :, :], f[..., 2, :, :]
    f12 = f1 @ f2
    m = f0 @ f12
    dm = np.empty(f.shape)
    dm[..., 0, :, :] = generators[0] @ m
    dm[..., 1, :, :] = f0 @ (generators[1] @ f12)
    dm[..., 2, :, :] = m @ generators[2]  # G2 commutes with F2
    if not second:
        return m, dm
    df = generators @ f
    d2f = g2 @ f
    d2m = np.empty(f.shape[:-3] + (3, 3, 3, 3))
    for i in range(3):
        for j in range(i, 3):
            h = [f0, f1, f2]
            if i == j:
                h[i] = d2f[..., i, :, :]
            else:
                h[i], h[j] = df[..., i, :, :], df[..., j, :, :]
            d2m[..., i, j, :, :] = d2m[..., j, i, :, :] = h[0] @ h[1] @ h[2]
    return m, dm, d2m


def euler_zxy_derivatives(angles: ArrayLike, second: bool = True) -> tuple[NDArray, ...]:
    """``M = Rz(a0) Rx(a1) Ry(a2)`` and its first and second derivatives in the angles [rad].

    ``angles`` (..., 3) gives ``M`` (..., 3, 3), ``dM`` (..., 3, 3, 3) with
    ``dM[..., i, :, :] = dM/da_i`` and, with ``second``, ``d2M`` (..., 3, 3, 3, 3) with
    ``d2M[..., i, j, :, :]``; each factor ``F = exp(a E) = I + sin a E + (1 - cos a) E^2``
    (``E = [e]x`` of its axis) has ``F' = E F`` and ``F'' = E^2 F``.
    """
    return _exp_product_derivatives(_E_ZXY, angles, second)


def pose_rotation_derivatives(poses: ArrayLike, second: bool = True) -> tuple[NDArray, ...]:
    """``R^T`` of :func:`pose_matrices` (the insert's axes in the femoral frame) and its first and
    (with ``second``) second derivatives in the pose angles (flexion, adduction, internal) [rad].

    ``R^T = Rz(-flexion) Rx(adduction) Ry(internal)``: the product of :func:`euler_zxy_derivatives`
    with the generators ``(-[e_z]x, [e_x]x, [e_y]x)``. ``poses`` (..., 6) gives (..., 3, 3),
    (..., 3, 3, 3) and (..., 3, 3, 3, 3), angle axes before the matrix axes.
    """
    return _exp_product_derivatives(_E_POSE, np.asarray(poses, dtype=float)[..., :3], second)


def tibial_point_derivatives(poses: ArrayLike, points: ArrayLike, knee_m_insert0: ArrayLike,
                             second: bool = False) -> tuple[NDArray, ...]:
    """Points fixed to the tibia, seen from a frame fixed to the femur, as functions of the pose.

    ``p = K R^T (x - t) + k``: ``x`` a tibial point (insert frame), ``(R, t)`` the pose's
    ``insert_M_femur`` (:func:`pose_matrices`), ``(K, k)`` the transform ``knee_m_insert0``
    (4, 4) from the femoral frame of the pose to the one the points are wanted in (for the
    model, the femoral knee frame: the insert frame placed in it at the neutral pose). With
    ``d = x - t``:

    ``dp/da_i = K (dR^T/da_i) d``, ``dp/dt = -K R^T``,
    ``d2p/da_i da_j = K (d2R^T/da_i da_j) d``, ``d2p/da_i dt = -K dR^T/da_i``, ``d2p/dt2 = 0``
    (``a`` the pose angles, :func:`pose_rotation_derivatives`).

    Parameters
    ----------
    poses : (n, 6) poses (``POSE_DOFS``) [rad, m].
    points : (n, m, 3) tibial points per pose (insert frame) [m].
    knee_m_insert0 : (4, 4) transform ``(K, k)`` [-, m].
    second : also return the second derivatives.

    Returns
    -------
    ``p`` (n, m, 3) [m], ``dp/dpose`` (n, m, 3, 6) [m/rad, -] and, with ``second``,
    ``d2p/dpose2`` (n, m, 3, 6, 6) [m/rad², 1/rad].
    """
    poses = np.asarray(poses, dtype=float)
    km = np.asarray(knee_m_insert0, dtype=float)
    k_rot = km[:3, :3]
    rot = pose_rotation_derivatives(poses, second)
    k_rt = k_rot @ rot[0]  # (n, 3, 3)
    k_drt = k_rot @ rot[1]  # (n, 3 angles, 3, 3)
    d = np.asarray(points, dtype=float) - poses[:, None, 3:]
    n, m = d.shape[:2]
    jac = np.empty((n, m, 3, 6))
    jac[..., :3] = np.swapaxes((k_drt[:, None] @ d[:, :, None, :, None])[..., 0], -1, -2)
    jac[..., 3:] = -k_rt[:, None]
    p = d @ np.swapaxes(k_rt, -1, -2) + km[:3, 3]
    if not second:
        return p, jac
    hess = np.zeros((n, m, 3, 6, 6))
    hess[..., :3, :3] = np.einsum("ij,nabjk,nmk->nmiab", k_rot, rot[2], d)
    cross = -k_drt.transpose(0, 2, 3, 1)[:, None]  # d2p / dt_k da_a: (n, 1, 3, 3 k, 3 a)
    hess[..., 3:, :3] = cross
    hess[..., :3, 3:] = np.swapaxes(cross, -1, -2)
    return p, jac, hess
