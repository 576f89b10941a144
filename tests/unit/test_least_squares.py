"""The scaled Levenberg-Marquardt shared by the contact pose solve and the FDK knee."""

import numpy as np
import pytest

from cosim.core.errors import InputError
from cosim.core.least_squares import LevenbergMarquardt, levenberg_marquardt

# a stiff spring pair in mixed units: x = (rotation [rad], translation [m]),
# r = K x + c x^3 - b [N m, N], with a known root x*
K = np.array([[40.0, 300.0], [300.0, 2e5]])
C = np.array([50.0, 1e8])
X_STAR = np.array([0.02, 1.5e-3])
B = K @ X_STAR + C * X_STAR ** 3
TOL = np.array([1e-3, 1e-2])
CAP = np.array([0.03, 1e-3])


def residual(x):
    return K @ x + C * x ** 3 - B, None


def jacobian(x, r, value):
    return K + np.diag(3 * C * x ** 2)


def test_converges_to_the_root_within_the_tolerance():
    out = levenberg_marquardt(residual, jacobian, np.zeros(2), TOL, CAP)
    assert out.converged and np.all(np.abs(out.residual) <= TOL)
    # |x - x*| <= |J^-1| |r|: the root to the precision the tolerance allows
    bound = np.abs(np.linalg.inv(jacobian(X_STAR, None, None))) @ TOL
    assert np.all(np.abs(out.x - X_STAR) <= bound)


def test_steps_never_exceed_their_caps():
    seen = [np.zeros(2)]

    def tracked(x):
        seen.append(np.array(x))
        return residual(x)

    levenberg_marquardt(tracked, jacobian, np.zeros(2), TOL, CAP)
    steps = np.abs(np.diff(np.array(seen), axis=0))
    # trial points are each one capped step from the last accepted point
    assert np.all(steps <= 2 * CAP + 1e-15)


def test_a_wrong_starting_jacobian_is_replaced():
    out = levenberg_marquardt(residual, jacobian, np.zeros(2), TOL, CAP,
                              jacobian0=-np.eye(2))
    assert out.converged


def test_inadmissible_points_are_rejected():
    """Points with x_1 > 1 mm are refused: the solve stops at the boundary, unconverged."""
    out = levenberg_marquardt(lambda x: (residual(x)[0], x), jacobian, np.zeros(2), TOL, CAP,
                              admissible=lambda x: x[1] <= 1e-3)
    assert not out.converged and out.x[1] <= 1e-3


def test_an_unresisted_load_is_followed_by_capped_steps():
    """r = (F, k y - f): no stiffness on x, so x moves by its cap every iteration."""
    def r(x):
        return np.array([5.0, 1e4 * x[1] - 1.0]), None

    def jac(x, r_x, value):
        return np.array([[0.0, 0.0], [0.0, 1e4]])

    options = LevenbergMarquardt(max_iterations=4, push_unresisted=True)
    out = levenberg_marquardt(r, jac, np.zeros(2), np.array([1.0, 1.0]), CAP, options)
    assert out.x[0] == pytest.approx(4 * CAP[0]) and out.iterations == 4


def test_options_are_checked():
    with pytest.raises(InputError, match="damping_increase"):
        LevenbergMarquardt(damping_increase=1.0)
    with pytest.raises(InputError, match="rejected_step_fraction"):
        LevenbergMarquardt(rejected_step_fraction=1.0)


def test_a_rejected_step_is_followed_by_a_shorter_one():
    """r = atan(x - 3), root x* = 3, from x = 0 (cap 100: no clipping): the Gauss-Newton step
    (1 + 9) atan 3 = 12.5 overshoots to |r| = atan 9.5 > atan 3 and is rejected. A tenfold
    raise of lam = 1e-3 shortens it by 1 % (Marquardt's scaling: step / (1 + lam)), so the
    plain schedule tries 12.4 and 11.4 next; with ``rejected_step_fraction = 0.5`` every trial
    after a rejection is at most half the rejected one, and the root is reached with fewer
    evaluations."""
    def solve(fraction):
        points = []

        def r(x):
            points.append(float(x[0]))
            return np.arctan(x - 3.0), None

        def jac(x, r_x, value):
            return np.array([[1.0 / (1.0 + (x[0] - 3.0) ** 2)]])

        out = levenberg_marquardt(r, jac, [0.0], [1e-3], [100.0],
                                  LevenbergMarquardt(rejected_step_fraction=fraction))
        return out, points

    plain, seen_plain = solve(None)
    halved, seen = solve(0.5)
    assert plain.converged and halved.converged
    assert abs(halved.x[0] - 3.0) <= 1e-3 * (1 + 1e-9)
    def first_rejected(points):  # the trials from the start x = 0 (points[0]) until accepted
        steps = np.array(points[1:])
        return steps[:int(np.argmin(np.abs(np.arctan(steps - 3.0)) > np.arctan(3.0))) + 1]

    plain_steps, steps = first_rejected(seen_plain), first_rejected(seen)
    assert len(plain_steps) >= 4 and plain_steps[1] == pytest.approx(0.99 * plain_steps[0],
                                                                      rel=2e-3)
    assert len(steps) >= 2 and np.all(steps[1:] <= 0.5 * steps[:-1] + 1e-12)
    assert len(seen) < len(seen_plain)


def test_a_secant_update_converges_with_fewer_jacobians():
    """Broyden's rank-one update between exact Jacobians (recomputed only when a step with
    the updated one fails) reaches the same root with fewer Jacobian evaluations."""
    calls = {"exact": 0}

    def counted(x, r, value):
        calls["exact"] += 1
        return jacobian(x, r, value)

    def broyden(jac, x, value, x_new, value_new):
        dx = x_new - x
        return jac + np.outer(value_new - value - jac @ dx, dx) / (dx @ dx)

    def with_r(x):
        r = residual(x)[0]
        return r, r

    exact = levenberg_marquardt(with_r, counted, np.zeros(2), TOL, CAP)
    n_exact, calls["exact"] = calls["exact"], 0
    out = levenberg_marquardt(with_r, counted, np.zeros(2), TOL, CAP, secant=broyden)
    assert exact.converged and out.converged
    bound = np.abs(np.linalg.inv(jacobian(X_STAR, None, None))) @ TOL
    assert np.all(np.abs(out.x - X_STAR) <= bound)
    assert calls["exact"] < n_exact


# A translation free on a plateau between two walls, as the femur's medial-lateral place on
# flat (cylindrical) compartment floors between the eminence's flanks, coupled to a rotation:
# in tolerances and caps, r_1 = 40 (z_1 - 0.5) + 0.5 z_2 and r_2 = f + 0.02 z_2 + 1e3 (|z_2| -
# 0.1)+ sign(z_2), with z = x / cap, r_s = r / tol. On the plateau the Jacobian's near-null
# direction (σ ≈ 0.02, along z_2) carries the residual part f.
PLATEAU_TOL = np.array([5e-3, 0.5])  # [N m, N]
PLATEAU_CAP = np.array([0.035, 1e-3])  # [rad, m]


def _plateau(offset):
    def evaluate(x):
        z = x / PLATEAU_CAP
        wall = np.sign(z[1]) * max(abs(z[1]) - 0.1, 0.0)
        rs = np.array([40.0 * (z[0] - 0.5) + 0.5 * z[1], offset + 0.02 * z[1] + 1e3 * wall])
        return rs * PLATEAU_TOL, None

    def jacobian(x, r, value):
        z = x / PLATEAU_CAP
        wall = 1e3 if abs(z[1]) > 0.1 else 0.0
        return np.array([[40.0, 0.5], [0.0, 0.02 + wall]]) * PLATEAU_TOL[:, None] / PLATEAU_CAP

    return evaluate, jacobian


def _counted(evaluate):
    calls = []

    def counted(x):
        calls.append(1)
        return evaluate(x)

    return counted, calls


def test_a_tolerated_near_null_direction_is_left_out_of_the_step():
    """Plateau problem with f = -0.6 (within the tolerance): the Gauss-Newton step puts 30 caps
    on the plateau's translation, and the cap, shrinking the step as a whole, leaves 1/30 of the
    rotation's half cap, while the translation lands on a wall. Left out, the rotation takes
    its whole step: converged in one iteration on the plateau, the translation barely moved,
    where the full step needs over five times the evaluations."""
    evaluate, jacobian = _plateau(-0.6)
    options = LevenbergMarquardt(rejected_step_fraction=0.5, truncate_tolerated=True)
    counted, calls = _counted(evaluate)
    out = levenberg_marquardt(counted, jacobian, np.zeros(2), PLATEAU_TOL, PLATEAU_CAP, options)
    assert out.converged and np.all(np.abs(out.residual) <= PLATEAU_TOL)
    assert out.iterations == 1 and len(calls) <= 2
    assert abs(out.x[1]) < 0.02 * PLATEAU_CAP[1]  # on the plateau (its walls at 0.1 cap)
    counted, full = _counted(evaluate)
    levenberg_marquardt(counted, jacobian, np.zeros(2), PLATEAU_TOL, PLATEAU_CAP,
                        LevenbergMarquardt(rejected_step_fraction=0.5))
    assert len(full) > 5 * len(calls)


def test_a_near_null_direction_beyond_the_tolerance_is_kept():
    """Plateau problem with f = -1.5: the translation must reach the wall; no direction's
    residual part is within the tolerance while it is on the plateau, so the solve is the same
    with and without ``truncate_tolerated``, bit for bit."""
    evaluate, jacobian = _plateau(-1.5)
    runs = [levenberg_marquardt(evaluate, jacobian, np.zeros(2), PLATEAU_TOL, PLATEAU_CAP,
                                LevenbergMarquardt(rejected_step_fraction=0.5,
                                                   truncate_tolerated=truncate))
            for truncate in (False, True)]
    assert runs[1].converged and runs[1].x[1] > 0.1 * PLATEAU_CAP[1]
    np.testing.assert_array_equal(runs[0].x, runs[1].x)
    assert runs[0].iterations == runs[1].iterations
