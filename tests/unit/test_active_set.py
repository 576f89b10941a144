"""The squared recruitment QP (cosim.msk.recruitment.active_set, used by StaticOptimisation and the
FDK knee) is the unique optimum: it agrees with an independent bounded-variable least-squares
solve (scipy BVLS on the reserve-eliminated problem) on seeded random problems with muscles at
both bounds, with and without per-muscle weights, in equilibrium to round-off, and a warm start
along a path of nearby problems needs one or two solves."""

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from cosim.msk.recruitment.active_set import solve_recruitment_qp
from cosim.msk.recruitment.optimisation import (
    Recruitment,
    StaticOptimisation,
    StaticOptimisationSettings,
)

M, K = 30, 5


def _problem(rng, load_Nm):
    arms = rng.uniform(-0.05, 0.05, (K, M))
    return arms, rng.uniform(-load_Nm, load_Nm, K)


def _bvls(b_mat, tau, w, r_opt):
    """min |sqrt(w) a|^2 + |(tau - B a) / r_opt|^2, 0 <= a <= 1 (the reserves eliminated)."""
    lhs = np.vstack([np.diag(np.sqrt(w)), b_mat / r_opt])
    rhs = np.r_[np.zeros(b_mat.shape[1]), tau / r_opt]
    return lsq_linear(lhs, rhs, bounds=(0.0, 1.0), method="bvls", tol=1e-13).x


@pytest.mark.parametrize("criterion", [Recruitment.ACTIVATION_SQUARED,
                                       Recruitment.VOLUME_WEIGHTED_SQUARED])
@pytest.mark.parametrize("per_muscle", [False, True])
def test_static_optimisation_is_the_bvls_optimum(criterion, per_muscle):
    rng = np.random.default_rng(11)
    f0 = rng.uniform(200.0, 3000.0, M)
    volume = rng.uniform(0.5, 1.5, M)
    volume /= volume.mean()
    extra = rng.uniform(0.2, 5.0, M) if per_muscle else None
    w = (volume if criterion is Recruitment.VOLUME_WEIGHTED_SQUARED else np.ones(M)) \
        * (extra if per_muscle else 1.0)
    so = StaticOptimisation(f0, K, StaticOptimisationSettings(criterion=criterion), volume,
                            muscle_weights=extra)
    at_upper = 0
    for load in (20.0, 200.0, 600.0, 2000.0):  # from all free to many at a = 1
        arms, tau = _problem(rng, load)
        sol = so.solve(arms, tau)
        assert sol.success
        np.testing.assert_allclose(sol.activation, _bvls(arms * f0, tau, w, 1.0), atol=1e-7)
        assert sol.residual_Nm <= 1e-9 * load
        assert sol.activation.min() >= 0.0 and sol.activation.max() <= 1.0
        at_upper += int((sol.activation == 1.0).sum())
    assert at_upper > 0  # the upper bound was exercised


def test_weights_are_checked():
    with pytest.raises(ValueError, match="weights"):
        StaticOptimisation(np.ones(3), 1, muscle_weights=np.array([1.0, -1.0, 1.0]))


def test_warm_start_along_a_path_needs_few_solves():
    rng = np.random.default_rng(5)
    f0 = rng.uniform(200.0, 3000.0, M)
    so = StaticOptimisation(f0, K)
    arms, tau = _problem(rng, 300.0)
    so.solve(arms, tau)
    its = []
    for _ in range(10):  # small steps, as between the FDK's residuals
        arms = arms + rng.normal(0.0, 1e-5, arms.shape)
        tau = tau + rng.normal(0.0, 0.05, K)
        a = so.solve(arms, tau)
        its.append(so.iterations)
        cold = solve_recruitment_qp(arms * f0, tau, np.ones(M), 1.0)
        np.testing.assert_allclose(a.activation, cold.activation, atol=1e-9)
    assert np.mean(its) <= 2.0


def _coupled_problem(rng, s=5):
    """Seeded recruitment with ``s`` coupled rows ``G a + J d = b`` (J square, regular)."""
    f0 = rng.uniform(200.0, 3000.0, M)
    arms, tau = _problem(rng, 300.0)
    g_mat = rng.uniform(-0.02, 0.02, (s, M)) * f0
    j_mat = rng.uniform(-1.0, 1.0, (s, s)) + 3.0 * np.eye(s)
    return arms * f0, tau, g_mat, j_mat, rng.uniform(-20.0, 20.0, s), rng.uniform(0.5, 2.0, s)


@pytest.mark.parametrize("prox_scale", [1e-4, 1.0, 100.0])
def test_coupled_rows_are_the_reduced_bvls_optimum(prox_scale):
    """With coupled rows the step is ``d = J^-1 (b - G a)`` and the activations minimise
    ``sum w a^2 + |(tau - A a) / r_opt|^2 + 1/2 |W^1/2 J^-1 (b - G a)|^2`` on the box: BVLS on
    that reduced problem gives the same optimum; the KKT conditions hold (stationarity with
    the returned multipliers, bound multipliers of the right sign, both equality rows)."""
    rng = np.random.default_rng(5)
    b_mat, tau, g_mat, j_mat, rhs, prox = _coupled_problem(rng)
    prox = prox * prox_scale
    w = rng.uniform(0.5, 2.0, M)
    sol = solve_recruitment_qp(b_mat, tau, w, 1.0, coupled=(g_mat, j_mat, rhs, prox))
    assert sol.success
    j_inv = np.linalg.inv(j_mat)
    root = np.sqrt(prox / 2.0)[:, None]
    lhs = np.vstack([np.diag(np.sqrt(w)), b_mat, root * (j_inv @ g_mat)])
    ref = lsq_linear(lhs, np.r_[np.zeros(M), tau, root[:, 0] * (j_inv @ rhs)],
                     bounds=(0.0, 1.0), method="bvls", tol=1e-13).x
    np.testing.assert_allclose(sol.activation, ref, atol=1e-7)
    a, r, d = sol.activation, sol.reserve_Nm, sol.step
    np.testing.assert_allclose(b_mat @ a + r, tau, atol=1e-9)
    np.testing.assert_allclose(g_mat @ a + j_mat @ d, rhs, atol=1e-9)
    # stationarity: H x - B^T lam is zero on the free variables, >= 0 at a = 0, <= 0 at 1
    lam_a, lam_s = sol.multiplier[:K], sol.multiplier[K:]
    grad_a = 2.0 * w * a - b_mat.T @ lam_a - g_mat.T @ lam_s
    np.testing.assert_allclose(2.0 * r, lam_a, atol=1e-9)  # reserves, r_opt = 1
    np.testing.assert_allclose(prox * d, j_mat.T @ lam_s, atol=1e-9 * max(1.0, prox.max()))
    free = (a > 0.0) & (a < 1.0)
    scale = np.abs(2.0 * w * a).max() + 1.0
    assert np.abs(grad_a[free]).max() <= 1e-9 * scale
    assert grad_a[a == 0.0].min() >= -1e-9 * scale
    assert np.all(grad_a[a == 1.0] <= 1e-9 * scale)
    assert 0 < int(free.sum()) < M  # some muscles at a bound: the working set was exercised


def test_coupled_rows_leave_the_recruitment_unchanged_without_a_step_cost():
    """A very small proximal weight leaves the secondary rows to ``d``: the activations are the
    plain recruitment's (the coupled rows only price a step)."""
    rng = np.random.default_rng(6)
    b_mat, tau, g_mat, j_mat, rhs, prox = _coupled_problem(rng)
    plain = solve_recruitment_qp(b_mat, tau, np.ones(M), 1.0)
    joint = solve_recruitment_qp(b_mat, tau, np.ones(M), 1.0,
                                 coupled=(g_mat, j_mat, rhs, 1e-12 * prox))
    np.testing.assert_allclose(joint.activation, plain.activation, atol=1e-8)
    np.testing.assert_allclose(j_mat @ joint.step, rhs - g_mat @ joint.activation, atol=1e-9)
