"""The FDK frame's convergence test (issue #15): the residual within its tolerance and the pose
settled.

A frame is converged at the state ``z`` when every residual meets its tolerance,
``|r_i| <= tol_i`` (1 N, 0.05 N m), and the Newton step that the frame's current Jacobian
``J = dr/dz`` predicts from there,

    dz = -J^-1 r,

is at most the pose tolerance on every solved unknown (``FdkSettings.pose_tolerance_m`` /
``pose_tolerance_rad``). The test needs no evaluation: ``J`` is the one the solve holds at
``z`` (the secant or inherited one, the contacts' part exact). Why: on a soft DOF of stiffness
``k`` the residual test alone leaves the pose anywhere in ``|dz| <= tol / k``, so two solves of
the same equilibrium that stop at different points inside it differ by that much (the swing
IE's, measured: docs/fdk.md). Where the step is larger, the solver takes it (one more
evaluation) and tests again.
"""

import numpy as np
from numpy.typing import NDArray

__all__ = ["distance", "newton_step", "settled"]


def newton_step(jac: NDArray[np.float64], r: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n,) Newton step ``-J^-1 r`` [rad, m] from the residual ``r`` (n,) [N m, N] with the
    Jacobian ``jac`` (n, n); the least-squares step where ``J`` is singular."""
    try:
        return -np.linalg.solve(jac, r)
    except np.linalg.LinAlgError:
        return -np.linalg.lstsq(jac, r, rcond=None)[0]


def distance(knee, r: NDArray[np.float64], jac: NDArray[np.float64], rows=None) -> float:
    """How far the state of the residual ``r`` (of the unknowns ``rows``, default all) is from
    converged: the largest residual in units of its tolerance or the largest Newton step of
    ``jac`` from it in units of the pose tolerance, whichever is larger (at most 1 with the
    residual within its tolerance: settled); ``knee``: the :class:`~cosim.msk.fdk.FdkKnee`
    whose ``tol`` and ``pose_tol`` apply."""
    rows = np.arange(len(knee.tol)) if rows is None else rows
    r = np.asarray(r, dtype=float)
    step = newton_step(np.asarray(jac, dtype=float), r)
    return max(float(np.max(np.abs(r) / knee.tol[rows])),
               float(np.max(np.abs(step) / knee.pose_tol[rows])))


def settled(knee, r: NDArray[np.float64], jac: NDArray[np.float64], rows=None) -> bool:
    """Whether the residual ``r`` (of the unknowns ``rows``, default all) meets the
    tolerance and the Newton step of ``jac`` from it the pose tolerance (module docstring,
    :func:`distance` at most 1); ``knee``: the :class:`~cosim.msk.fdk.FdkKnee` whose ``tol``
    and ``pose_tol`` apply."""
    rows = np.arange(len(knee.tol)) if rows is None else rows
    if not np.all(np.abs(np.asarray(r, dtype=float)) <= knee.tol[rows]):
        return False
    return distance(knee, r, jac, rows) <= 1.0
