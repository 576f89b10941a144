"""The squared muscle-recruitment QP by a warm-started primal active-set method.

The problem of :mod:`cosim.msk.recruitment.optimisation` for the squared criteria,

    minimise    sum_i w_i a_i^2 + sum_j (r_j / r_opt_j)^2
    subject to  A a + r = tau,   0 <= a_i <= 1,

(``A = R diag(F0)`` (k, m) [N m per unit activation], ``w > 0`` the per-muscle weights) is a
strictly convex QP with the diagonal Hessian ``H = diag(2 w, 2 / r_opt^2)`` over ``x = (a, r)``.
Primal active-set method (Nocedal & Wright 2006, Algorithm 16.3): on a working set ``W``
(activations held at 0 or 1) the equality-constrained optimum is closed-form,

    x_F = H_F^-1 B_F^T lam,   (B_F H_F^-1 B_F^T) lam = tau - B_W x_W,   B = [A  I],

a ``k x k`` system, regular for any ``W`` because the reserves are always free. A step towards
it stops at the first bound it meets (added to ``W``); at the optimum of ``W`` a bound whose
multiplier ``g = H x - B^T lam`` has the wrong sign (``g < 0`` at 0, ``g > 0`` at 1) leaves
``W``. Any start in the box is feasible (the reserves take up the difference) and the method
ends at the QP's unique optimum in finitely many steps; from the previous solution of a
nearby problem (the next frame, the FDK's next residual) the working set rarely changes and
one or two ``k x k`` solves suffice. Inactive muscles get exactly zero force and the
equilibrium holds to round-off.

Coupled rows (the FDK knee's joint solve, COMAK-style: Smith et al. 2016). With ``coupled =
(G, J, b, W)`` the unknowns gain a free step ``d`` (n,) with the proximal cost ``1/2 d^T W d``
(``W`` diagonal, positive) and the rows ``G a + J d = b`` (``G`` (s, m), ``J`` (s, n) of full row
rank): the linearised secondary equilibrium of the knee. ``B = [[A, I, 0], [G, 0, J]]`` and
``H = diag(2 w, 2 / r_opt^2, W)``; the method is unchanged, the system ``(k + s) x (k + s)``,
still regular for any working set because ``r`` and ``d`` are always free and ``J`` has full
row rank; the start is made feasible by ``d = J^+ (b - G a0)``.
"""

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["QpSolution", "solve_recruitment_qp"]


@dataclass(frozen=True)
class QpSolution:
    """Activations (m,) in [0, 1], reserves (k,) [N m], the number of equality-constrained
    solves and whether the KKT conditions were met; with coupled rows the step ``d`` (n,), and
    the equality rows' multipliers ``multiplier`` (k + s,) of the last solve (stationarity:
    ``H x = B^T lam + g``, ``g`` the bound multipliers)."""

    activation: NDArray[np.float64]
    reserve_Nm: NDArray[np.float64]
    iterations: int
    success: bool
    step: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    multiplier: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))


def _equality_optimum(b_mat, h, t, x, free):
    """The optimum with ``x`` fixed outside ``free``: (x*, lam)."""
    h_inv = 1.0 / h[free]
    bf = b_mat[:, free]
    lam = np.linalg.solve((bf * h_inv) @ bf.T, t - b_mat[:, ~free] @ x[~free])
    out = x.copy()
    out[free] = h_inv * (bf.T @ lam)
    return out, lam


def solve_recruitment_qp(a_mat: ArrayLike, tau: ArrayLike, weights: ArrayLike,
                         reserve_optimal_torque_Nm: ArrayLike,
                         start: ArrayLike | None = None,
                         coupled: tuple | None = None) -> QpSolution:
    """Solve ``min sum w a^2 + |r / r_opt|^2`` s.t. ``A a + r = tau``, ``0 <= a <= 1``.

    Parameters
    ----------
    a_mat : (k, m) ``A = R diag(F0)`` [N m or N per unit activation].
    tau : (k,) generalised forces to balance [N m or N].
    weights : (m,) positive criterion weights ``w`` [-].
    reserve_optimal_torque_Nm : ``r_opt``, one for all reserves or (k,) one per reserve [N m].
    start : (m,) activations in [0, 1] to start from (default all 0); activations at a bound
        start in the working set.
    coupled : ``(G (s, m), J (s, n), b (s,), W (n,))``: also the free step ``d`` with the cost
        ``1/2 d^T diag(W) d`` and the rows ``G a + J d = b`` (module docstring); default none.
    """
    a_mat = np.asarray(a_mat, dtype=float)
    t = np.asarray(tau, dtype=float)
    k, m = a_mat.shape
    a0 = np.zeros(m) if start is None else np.clip(np.asarray(start, dtype=float), 0.0, 1.0)
    cat = np.concatenate  # (np.r_ took about a third of a warm-started solve)
    h = cat([2.0 * np.asarray(weights, dtype=float),
             2.0 / np.broadcast_to(np.asarray(reserve_optimal_torque_Nm, dtype=float), (k,)) ** 2])
    b_mat = np.hstack([a_mat, np.eye(k)])
    x = cat([a0, t - a_mat @ a0])
    n = 0
    if coupled is not None:
        g_mat, j_mat, rhs, prox = (np.asarray(c, dtype=float) for c in coupled)
        s, n = j_mat.shape
        h = cat([h, prox])
        b_mat = np.block([[b_mat, np.zeros((k, n))], [g_mat, np.zeros((s, k)), j_mat]])
        x = cat([x, np.linalg.lstsq(j_mat, rhs - g_mat @ a0, rcond=None)[0]])
        t = cat([t, rhs])
    lower = cat([a0 <= 0.0, np.zeros(k + n, dtype=bool)])
    upper = cat([a0 >= 1.0, np.zeros(k + n, dtype=bool)])
    bound_lo = cat([np.zeros(m), np.full(k + n, -np.inf)])
    bound_hi = cat([np.ones(m), np.full(k + n, np.inf)])
    ok, its, lam = False, 0, np.zeros(len(t))
    while its < 4 * (m + k):
        its += 1
        free = ~(lower | upper)
        target, lam = _equality_optimum(b_mat, h, t, x, free)
        p = target - x
        with np.errstate(divide="ignore", invalid="ignore"):
            to_lo = np.where(free & (p < 0), (bound_lo - x) / p, np.inf)
            to_hi = np.where(free & (p > 0), (bound_hi - x) / p, np.inf)
        alpha = min(1.0, float(to_lo.min()), float(to_hi.min()))
        if alpha < 1.0:  # blocked: move to the bound and hold it
            x = x + alpha * p
            j = int(np.argmin(np.minimum(to_lo, to_hi)))
            (lower if to_lo[j] <= to_hi[j] else upper)[j] = True
            x[j] = bound_lo[j] if lower[j] else bound_hi[j]
            continue
        x = target
        g = h * x - b_mat.T @ lam  # bound multipliers (>= 0 at 0, <= 0 at 1)
        scale = max(1.0, float(np.abs(g).max()))
        wrong = np.where(lower, -g, 0.0) + np.where(upper, g, 0.0)
        j = int(np.argmax(wrong))
        if wrong[j] <= 1e-12 * scale:
            ok = True
            break
        lower[j] = upper[j] = False
    a = np.clip(x[:m], 0.0, 1.0)
    return QpSolution(a, t[:k] - a_mat @ a, its, ok, x[m + k:], lam)
