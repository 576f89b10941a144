"""The FDK frame as one problem (issue #15, COMAK-style: Smith et al. 2016): each iteration solves
one recruitment QP whose unknowns are the activations, the reserves and the secondary step.

At the state ``z`` (pose and, with a free patella, ``xi``; :class:`~cosim.msk.fdk.FdkKnee`), with
the activations ``a0`` held there (the recruitment's at the frame's start, then the last QP's;
the rows are exact in ``a``, so the QP's optimum does not depend on them)::

    minimise    sum_i w_i a_i^2 + sum_j (r_j / r_opt_j)^2 + 1/2 W |d|^2
    subject to  A a + r = tau                         (actuated DOFs at z)
                r_s(z, a0) + G (a - a0) + J_z cap d = 0  (secondary DOFs, linearised)
                0 <= a <= 1

with ``A = R diag(F0)`` the actuated moment arms, ``G = dr_s/da`` the muscles' generalised
forces on the solved unknowns per unit activation (exact: ideal muscles enter the residual
linearly, :attr:`Linearisation.residual_per_N`), ``J_z = dr_s/dz`` at held tension (the
contacts' part analytic, the rest Broyden's, :meth:`FdkKnee.secant_jacobian`, as the
alternation builds it; with a free patella the QP is solved again with the quadriceps'
tension part at its tensions), ``d`` the step in units of the step caps and ``W``
(``FdkSettings.joint_proximal_weight``) its price. The secondary rows are scaled by their
tolerances. It is :func:`cosim.msk.recruitment.active_set.solve_recruitment_qp` with coupled rows.

Globalisation: with the QP's activations ``a1`` held every load is conservative and
``r_s(., a1)`` is the gradient of a potential ``U``; the QP's step solves
``r_s(z, a1) + J_z cap d = 0``, Newton's step for it, capped at one cap per unknown and halved
until ``U`` falls (``dU = (g + g(z + d)) . d / 2``, ``g = cap r_s(., a1)``, as
:func:`cosim.msk.fdk.solver._energy_newton`). A step that finds no descent with an inherited or
updated Jacobian is retried with a fresh one; with a fresh one, or a second time,
or when the frame's distance from converged (the largest residual in units of its tolerance;
once within it :func:`cosim.msk.fdk.convergence.distance`, which adds the predicted Newton step
in units of the pose tolerance) has not fallen below 0.9 x the best seen so far in
``FdkSettings.joint_stall_iterations`` iterations (the best kept across the switch of measure,
so a pose that settles slowly once the residual meets its tolerance is handed over; docs/fdk.md),
the frame is ``STALLED`` and the caller
hands it over to the alternation (:func:`cosim.msk.fdk.solver.solve_frame`). At a converged
state ``d = 0`` and the secondary rows' multipliers vanish (``W d = J^T nu``), so the
activations are the plain recruitment's: the joint solve and the alternation have the same
solutions and differ only in the path. The convergence test is the alternation's: the residual
with the plain recruitment at the state (:meth:`StaticOptimisation.solve`, solved where the
one with ``a0`` meets it) within its tolerance and the pose settled
(:mod:`cosim.msk.fdk.convergence`).
"""

import time
from dataclasses import replace

import numpy as np

from cosim.msk.fdk import convergence
from cosim.msk.fdk.residual import FdkKnee, Linearisation
from cosim.msk.fdk.result import Evaluation, FrameSolve
from cosim.msk.fdk.settings import FdkFrameStatus
from cosim.msk.recruitment.active_set import solve_recruitment_qp

__all__ = ["joint_step", "solve_frame_joint"]


def _with_force(lin: Linearisation, force) -> Evaluation:
    """The passive evaluation with the residual of the tensions ``force`` (m,) [N] (the other
    fields are the passive ones: enough for a secant update and the inherited Jacobian)."""
    return replace(lin.passive, residual=lin.residual_with(force))


def joint_step(knee: FdkKnee, lin: Linearisation, activation, jac):
    """One QP of the joint solve at the linearised state ``lin`` from the recruitment's
    activations ``activation`` (m,) there, with ``jac`` = ``dr/dz`` (n, n) at held tension:
    (the QP's :class:`~cosim.msk.recruitment.active_set.QpSolution`, the step ``dz`` (n,) in
    the solved unknowns [rad, m]), or None where the QP's system is singular."""
    so = knee.recruitment
    f0 = knee.lm.max_force_N
    _, rows = knee.block(None)
    tol, cap = knee.tol[rows], knee.cap[rows]
    a0 = np.asarray(activation, dtype=float)
    g_mat = lin.residual_per_N * f0 / tol[:, None]
    r0 = lin.residual_with(a0 * f0) / tol
    j_mat = jac * cap / tol[:, None]
    prox = np.full(len(rows), knee.settings.joint_proximal_weight)
    try:
        qp = solve_recruitment_qp(lin.moment_arms * f0, lin.tau, so.weights,
                                  so.reserve_optimal_Nm, a0,
                                  coupled=(g_mat, j_mat, g_mat @ a0 - r0, prox))
    except np.linalg.LinAlgError:
        return None
    return qp, qp.step * cap


def _recruited(knee: FdkKnee, lin: Linearisation):
    """The recruitment (static optimisation) at the linearised state, timed."""
    t0 = time.perf_counter()
    sol = knee.recruitment.solve(lin.moment_arms, lin.tau)
    knee.timer.add("recruitment", t0)
    return sol


def _fresh(knee: FdkKnee, args, lin: Linearisation, force):
    """A new ``dr/dz`` at the linearised state with the tensions ``force`` (m,) [N] held
    (:meth:`FdkKnee.fresh_jacobian`: analytic where covered, else differenced)."""
    return knee.fresh_jacobian(knee.held(args, force), lin.z, lin.residual_with(force), None,
                               lin.passive.pf_contact)


def solve_frame_joint(knee: FdkKnee, q_frame, v, a, grf, z0) -> FrameSolve:
    """Solve one frame by the joint QP iteration (module docstring) from ``z0``. The QP's
    activations at the state it stepped to are held until the residual with them meets the
    tolerance; then the recruitment there decides (the QP's optimum does not depend on the
    activations it starts from, so the plain recruitment is needed only for the test)."""
    s = knee.settings
    args = (q_frame, v, a, grf)
    f0 = knee.lm.max_force_N
    var, rows = knee.block(None)
    tol, cap = knee.tol[rows], knee.cap[rows]
    z = np.array(z0, dtype=float)
    lin = knee.linearise(*args, z)
    sol = _recruited(knee, lin)
    act, recruited = sol.activation, True
    its, jac, fresh, last = 0, None, False, None
    best, best_its, retried = np.inf, 0, False
    status = FdkFrameStatus.MAX_ITERATIONS
    while True:
        if recruited and not sol.success:
            status = FdkFrameStatus.RECRUITMENT_FAILED
            break
        force = act * f0
        r = lin.residual_with(force)
        small = bool(np.all(np.abs(r) <= tol))
        if small and not recruited:
            sol = _recruited(knee, lin)
            act, recruited = sol.activation, True
            continue
        if jac is None and knee.secant:
            jac = knee.inherited_jacobian(None, z, lin.passive.q, var, rows, force)
            fresh = False
        if small and jac is None and last is None:  # none to test the pose with
            jac, fresh = _fresh(knee, args, lin, force), True
        distance = convergence.distance(knee, r, jac if jac is not None else last, rows) \
            if small else float(np.max(np.abs(r) / tol))
        if distance <= 1.0:
            status = FdkFrameStatus.CONVERGED
            break
        if distance < 0.9 * best:
            best, best_its = distance, its
        if its >= s.max_iterations:
            break
        if its - best_its >= s.joint_stall_iterations:  # no progress: the caller hands over
            status = FdkFrameStatus.STALLED
            break
        its += 1
        if jac is None:
            jac, fresh = _fresh(knee, args, lin, force), True
        t0 = time.perf_counter()
        step = joint_step(knee, lin, act, jac)
        if knee.patella_free and step is not None:
            # the quadriceps' part of dr/dz at the QP's tensions, not the held ones, and the
            # QP again with it (FdkKnee.tension_part; zero on the held track)
            change = step[0].activation * f0 - force
            jac = jac + knee.tension_part(z, lin.passive.q, change)[np.ix_(knee.free[rows], var)]
            step = joint_step(knee, lin, act, jac)
        knee.timer.add("recruitment", t0)
        accepted = None
        if step is not None and step[0].success:
            held = step[0].activation * f0
            dz = step[1] / max(1.0, float(np.abs(step[1] / cap).max()))
            g = cap * lin.residual_with(held)
            alpha = 1.0
            while alpha > 1e-6:
                p = z.copy()
                p[var] += alpha * dz
                trial = knee.linearise(*args, p)
                g_t = cap * trial.residual_with(held)
                if 0.5 * (g + g_t) @ (alpha * dz / cap) < 0.0:
                    accepted = trial
                    break
                alpha *= 0.5
        if accepted is None:
            if fresh or retried:  # no energy descent along a fresh Jacobian's step, or a
                status = FdkFrameStatus.STALLED  # second time: stalled
                break
            jac, retried = None, True
            if knee.secant:  # not the inherited one again: form it afresh
                knee.jacobian.pop(None, None)
            continue
        if knee.secant:  # at the held tensions of the step, kept for the next iteration
            jac = knee.secant_jacobian(jac, (z, _with_force(lin, held)),
                                       (accepted.z, _with_force(accepted, held)), var, rows)
            knee.store_jacobian(None, accepted.z, jac, var, rows, held)
            fresh = False
        jac, last = None, jac
        z, lin = accepted.z, accepted
        act, recruited = step[0].activation, False
    if not recruited:  # report the recruitment at the kept state
        sol = _recruited(knee, lin)
    ev = knee.evaluation_with(lin, v, a, sol.force_N)
    return FrameSolve(z, ev, sol, its, its + 1, status)
