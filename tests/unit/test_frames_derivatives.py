"""Pose derivatives of cosim.core.frames: the rotation R^T of a pose and a tibial point seen from
the femur, p = K R^T (x - t) + k, with their first and second derivatives, against the transforms
of pose_matrices and central differences."""

import numpy as np

from cosim.core.frames import (
    euler_zxy_derivatives,
    inverse_transform,
    pose_matrices,
    pose_rotation_derivatives,
    tibial_point_derivatives,
)

H = 1e-6  # central-difference step [rad, m]: truncation ~1e-13, round-off ~1e-10 relative


def _poses_points(rng, n=5, m=3):
    poses = rng.normal(scale=[0.8, 0.1, 0.2, 5e-3, 5e-3, 5e-3], size=(n, 6))
    poses[:, 4] += 0.05
    points = rng.normal(scale=0.04, size=(n, m, 3))
    k = np.eye(4)
    k[:3, :3] = pose_matrices([[0.3, -0.2, 0.4, 0, 0, 0]])[0, :3, :3]
    k[:3, 3] = (0.01, -0.03, 0.02)
    return poses, points, k


def _central(fn, poses):
    """(out..., 6) central differences of fn over the 6 pose values of every row at once."""
    cols = []
    for j in range(6):
        e = np.zeros(6)
        e[j] = H
        cols.append((fn(poses + e) - fn(poses - e)) / (2 * H))
    return np.stack(cols, axis=-1)


def test_rotation_is_the_transpose_of_the_pose_matrix():
    """R^T of pose_rotation_derivatives is pose_matrices' rotation transposed (1e-15) and its
    derivatives in flexion, adduction, internal equal central differences (1e-8; errors ~1e-10)."""
    poses, _, _ = _poses_points(np.random.default_rng(1))
    rt, drt, d2rt = pose_rotation_derivatives(poses)
    np.testing.assert_allclose(rt, np.swapaxes(pose_matrices(poses)[:, :3, :3], 1, 2),
                               atol=1e-15)
    fd = _central(lambda p: pose_rotation_derivatives(p)[0], poses)
    np.testing.assert_allclose(np.moveaxis(drt, 1, -1), fd[..., :3], atol=1e-8)
    np.testing.assert_allclose(fd[..., 3:], 0.0, atol=1e-12)
    fd2 = _central(lambda p: pose_rotation_derivatives(p)[1], poses)
    np.testing.assert_allclose(np.moveaxis(d2rt, 2, -1), fd2[..., :3], atol=1e-8)
    first = pose_rotation_derivatives(poses, second=False)
    assert len(first) == 2
    np.testing.assert_array_equal(first[1], drt)


def test_euler_derivatives_are_vectorised_over_leading_axes():
    """A (2, 4, 3) batch of angles gives, row by row, the single-row results (1e-15)."""
    a = np.random.default_rng(2).normal(size=(2, 4, 3))
    m, dm, d2m = euler_zxy_derivatives(a)
    assert dm.shape == (2, 4, 3, 3, 3) and d2m.shape == (2, 4, 3, 3, 3, 3)
    for idx in np.ndindex(2, 4):
        for got, one in zip((m, dm, d2m), euler_zxy_derivatives(a[idx]), strict=True):
            np.testing.assert_allclose(got[idx], one, atol=1e-15)


def test_tibial_point_and_its_pose_derivatives():
    """p = K R^T (x - t) + k equals the point moved by K (insert_M_femur)^-1 (1e-15 m);
    dp/dpose and d2p/dpose2 equal central differences (errors ~1e-10 of entries up to ~1:
    tolerance 1e-8, ~100x clear); the Hessian is symmetric; the first derivative alone is the
    same array as with the second."""
    poses, points, k = _poses_points(np.random.default_rng(3))
    p, jac, hess = tibial_point_derivatives(poses, points, k, second=True)
    m = k @ inverse_transform(pose_matrices(poses))
    moved = np.einsum("nij,nmj->nmi", m[:, :3, :3], points) + m[:, None, :3, 3]
    np.testing.assert_allclose(p, moved, atol=1e-15)

    def position(pp):
        return tibial_point_derivatives(pp, points, k)[0]

    def gradient(pp):
        return tibial_point_derivatives(pp, points, k)[1]

    np.testing.assert_allclose(jac, _central(position, poses), atol=1e-8)
    np.testing.assert_allclose(hess, _central(gradient, poses), atol=1e-8)
    np.testing.assert_array_equal(hess, np.swapaxes(hess, -1, -2))
    np.testing.assert_array_equal(hess[..., 3:, 3:], 0.0)
    p1, jac1 = tibial_point_derivatives(poses, points, k)
    np.testing.assert_array_equal(p1, p)
    np.testing.assert_array_equal(jac1, jac)
