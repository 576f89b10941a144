"""Scaled Levenberg-Marquardt for the equilibrium solves (contact pose, FDK knee).

Find ``x`` with ``|r_i(x)| <= tol_i`` for every residual ``i``: a root of a square system of
generalised forces whose unknowns mix radians and metres and whose residuals mix newtons and
newton metres. Both are scaled away: variables in units of their step caps ``c`` and residuals
in units of their tolerances ``t``, ``J_s = diag(1/t) J diag(c)``, ``r_s = r / t``; the step is

    dx = c * solve(J_s^T J_s + lam diag(J_s^T J_s) + floor I, -J_s^T r_s)

(Marquardt's diagonal scaling), shrunk as a whole so that no ``|dx_j|`` exceeds ``c_j``, and
accepted only when it lowers ``|r_s|^2`` (and the caller finds the new state admissible). The
damping ``lam`` falls after an accepted step and rises after a rejected one. A Jacobian handed
in from an earlier solve (``jacobian0``, e.g. the previous frame's) is used until a step with it
fails, then recomputed before any damping; after every accepted step the Jacobian is the one
at the new point, or, with a ``secant`` update (a quasi-Newton Jacobian, e.g. Broyden's
rank-one update of the part of ``J`` that has no cheap exact form), the updated one, treated
like a handed-in Jacobian: recomputed when a step with it fails. The solve stops when every
scaled residual is at most 1 (converged), after ``max_iterations``, when the cost has not
fallen 10 % in ``stall_window`` iterations, or when no damping gives a descent step.

References: Marquardt DW (1963) J Soc Ind Appl Math 11:431-441; Nocedal J, Wright SJ (2006)
Numerical Optimization, ch. 10.
"""

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cosim.core.errors import InputError

__all__ = ["LeastSquaresResult", "LevenbergMarquardt", "levenberg_marquardt"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LevenbergMarquardt:
    """Options of :func:`levenberg_marquardt`.

    Attributes
    ----------
    max_iterations : iterations (each one Jacobian and at least one trial step).
    damping : initial ``lam``.
    damping_decrease, damping_increase : ``lam`` divided after an accepted step, multiplied
        after a rejected one.
    damping_min : smallest ``lam`` after a decrease.
    damping_max : ``lam`` is clipped to it on an increase.
    damping_stop : no trial is made with ``lam >= damping_stop`` (the iteration gives up).
    max_trials : trial steps per iteration.
    floor_relative, floor_absolute : ``floor = floor_relative * max diag(J_s^T J_s) +
        floor_absolute``: keeps the matrix regular for DOFs without stiffness.
    stall_window : stop when the cost is above 0.9 of its value this many iterations earlier
        (0: never).
    push_unresisted : where a scaled residual exceeds 1 on a DOF without stiffness (its
        diagonal below 1e-14 of the largest), step it by its cap in the direction of the load
        (the femur slides until something resists) and accept steps that do not raise the cost.
    rejected_step_fraction : after a rejected trial, ``lam`` is raised (by
        ``damping_increase`` at a time, without evaluations) until the next step's largest
        ``|dx_j| / c_j`` is at most this fraction of the rejected step's (the damped step's,
        so pushed DOFs excepted: ``push_unresisted`` still steps them by a whole cap); None
        (default): one raise. Where a small ``lam`` barely shortens the Gauss-Newton step, or
        the cap clips it, a single raise repeats nearly the rejected step.
    truncate_tolerated : restrict the step to the span of the right singular vectors ``v_k``
        of ``J_s`` save those whose residual part is within the tolerance, ``|u_k · r_s| <=
        1``, but whose Gauss-Newton step is over a cap, ``|u_k · r_s| > σ_k`` (default False).
        Along a near-null direction (a DOF that the others balance almost without stiffness,
        e.g. the medial-lateral place of a light-load knee on flat floors) the step would be
        many caps for a residual that already meets the tolerance, and the cap, which shrinks
        the step as a whole, would shrink the needed parts with it; with Marquardt's diagonal,
        damping alone couples such a direction back in. The linear prediction after the step
        still meets the tolerance along the left-out directions.
    """

    max_iterations: int = 100
    damping: float = 1e-3
    damping_decrease: float = 3.0
    damping_increase: float = 10.0
    damping_min: float = 1e-9
    damping_max: float = 1e16
    damping_stop: float = np.inf
    max_trials: int = 30
    floor_relative: float = 1e-7
    floor_absolute: float = 0.0
    stall_window: int = 0
    push_unresisted: bool = False
    rejected_step_fraction: float | None = None
    truncate_tolerated: bool = False

    def __post_init__(self):
        for name in ("damping", "damping_min", "damping_max", "damping_stop"):
            if not getattr(self, name) > 0:
                raise InputError(f"must be > 0, got {getattr(self, name)!r}",
                                 f"LevenbergMarquardt.{name}")
        for name in ("damping_decrease", "damping_increase"):
            if not getattr(self, name) > 1:
                raise InputError(f"must be > 1, got {getattr(self, name)!r}",
                                 f"LevenbergMarquardt.{name}")
        if self.rejected_step_fraction is not None and not 0 < self.rejected_step_fraction < 1:
            raise InputError(f"must be in (0, 1) or None, got {self.rejected_step_fraction!r}",
                             "LevenbergMarquardt.rejected_step_fraction")
        if self.max_iterations < 0 or self.max_trials < 1 or self.stall_window < 0:
            raise InputError("max_iterations >= 0, max_trials >= 1, stall_window >= 0",
                             "LevenbergMarquardt")


@dataclass(frozen=True)
class LeastSquaresResult:
    """Outcome of :func:`levenberg_marquardt`.

    x : (n,) the last accepted point; value : the caller's evaluation there; residual : (n,)
    r(x) [caller's units]; jacobian : (n, n) dr/dx at ``x`` or the last one used (for the next
    solve's ``jacobian0``); iterations : iterations used; converged : every ``|r_i| <= tol_i``.
    """

    x: Array
    value: Any
    residual: Array
    jacobian: Array
    iterations: int
    converged: bool


def _damped_step(a: Array, g: Array, diag: Array, floor: float, lam: float, cap: Array,
                 basis: Array | None = None) -> tuple[Array, float]:
    """The step ``cap * solve(a + diag(lam diag + floor), -g)``, or with a ``basis`` (n, m) the
    step ``cap * B y`` with ``(B^T (a + diag(lam diag + floor)) B) y = -B^T g``, and its largest
    ``|dx_j| / c_j``."""
    m = a + np.diag(lam * diag + floor)
    if basis is None:
        step = cap * np.linalg.solve(m, -g)
    else:
        step = cap * (basis @ np.linalg.solve(basis.T @ m @ basis, -basis.T @ g))
    return step, float(np.max(np.abs(step) / cap))


def _trusted_basis(js: Array, rs: Array) -> Array | None:
    """The right singular vectors ``v_k`` of ``J_s`` (columns) save those with
    ``σ_k < |u_k · r_s| <= 1`` (see ``LevenbergMarquardt.truncate_tolerated``); None when none
    is left out (or all would be)."""
    u, sv, vt = np.linalg.svd(js)
    part = u.T @ rs
    drop = (np.abs(part) <= 1.0) & (np.abs(part) > sv)
    return vt[~drop].T if drop.any() and not drop.all() else None


def levenberg_marquardt(evaluate: Callable[[Array], tuple[Array, Any]],
                        jacobian: Callable[[Array, Array, Any], Array],
                        x0: ArrayLike, tolerance: ArrayLike, step_cap: ArrayLike,
                        options: LevenbergMarquardt = LevenbergMarquardt(),
                        jacobian0: ArrayLike | None = None,
                        admissible: Callable[[Any], bool] | None = None,
                        start: tuple[Array, Any] | None = None,
                        secant: Callable[..., Array] | None = None) -> LeastSquaresResult:
    """Solve ``r(x) = 0`` to ``|r_i| <= tolerance_i`` (see the module docstring).

    Parameters
    ----------
    evaluate : ``x (n,) -> (r (n,), value)``; ``value`` is anything the caller wants back (it
        is handed to ``jacobian`` and ``admissible``).
    jacobian : ``(x, r, value) -> (n, n)`` dr/dx.
    x0 : (n,) start; tolerance : (n,) > 0 per residual; step_cap : (n,) > 0 per variable.
    options : :class:`LevenbergMarquardt`.
    jacobian0 : (n, n) Jacobian to start with (recomputed if its first step fails).
    admissible : ``value -> bool``; a trial point that is not is rejected.
    start : ``evaluate(x0)`` when the caller has it already (saves one evaluation).
    secant : ``(jac, x, value, x_new, value_new) -> (n, n)`` the Jacobian at an accepted point
        from the one before it (default None: ``jacobian`` at every accepted point).
    """
    o = options
    x = np.array(x0, dtype=float)
    tol = np.asarray(tolerance, dtype=float)
    cap = np.asarray(step_cap, dtype=float)
    r, value = evaluate(x) if start is None else start
    r = np.asarray(r, dtype=float)
    rs = r / tol
    cost = float(rs @ rs)
    if jacobian0 is None:
        jac, fresh = (jacobian(x, r, value) if len(x) else np.zeros((0, 0))), True
    else:
        jac, fresh = np.asarray(jacobian0, dtype=float), False
    lam = o.damping
    its = 0
    history = [cost]
    while len(x) and np.max(np.abs(rs)) > 1.0 and its < o.max_iterations:
        if o.stall_window and len(history) > o.stall_window \
                and cost > 0.9 * history[-1 - o.stall_window]:
            break
        its += 1
        js = jac * (cap / tol[:, None])
        a, g = js.T @ js, js.T @ rs
        basis = _trusted_basis(js, rs) if o.truncate_tolerated else None
        diag = np.diag(a).copy()
        floor = o.floor_relative * max(diag.max(), 1e-300) + o.floor_absolute
        push = ((diag < 1e-14 * diag.max()) & (np.abs(rs) > 1.0) if o.push_unresisted
                else np.zeros(len(x), dtype=bool))
        accepted = False
        for _ in range(o.max_trials):
            if lam >= o.damping_stop:
                break
            step, ratio = _damped_step(a, g, diag, floor, lam, cap, basis)
            if ratio > 1.0:
                step /= ratio
            step[push] = np.sign(rs[push]) * cap[push]
            x_t = x + step
            r_t, value_t = evaluate(x_t)
            rs_t = r_t / tol
            cost_t = float(rs_t @ rs_t)
            if admissible is not None and not admissible(value_t):
                cost_t = np.inf
            if cost_t < cost or (push.any() and cost_t <= cost):
                accepted = True
                break
            if not fresh:  # a stale Jacobian: recompute it before damping more
                break
            lam = min(lam * o.damping_increase, o.damping_max)
            if o.rejected_step_fraction is not None:
                limit = o.rejected_step_fraction * min(ratio, 1.0)
                while lam < min(o.damping_max, o.damping_stop) and _damped_step(
                        a, g, diag, floor, lam, cap, basis)[1] > limit:
                    lam = min(lam * o.damping_increase, o.damping_max)
        if accepted:
            if np.max(np.abs(rs_t)) > 1.0:
                jac, fresh = ((jacobian(x_t, r_t, value_t), True) if secant is None
                              else (secant(jac, x, value, x_t, value_t), False))
            x, r, rs, value, cost = x_t, r_t, rs_t, value_t, cost_t
            lam = max(lam / o.damping_decrease, o.damping_min)
        elif not fresh:
            jac, fresh = jacobian(x, r, value), True
        else:
            break
        history.append(cost)
    converged = bool(np.max(np.abs(rs), initial=0.0) <= 1.0)
    return LeastSquaresResult(x, value, r, jac, its, converged)
