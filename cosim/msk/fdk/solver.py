"""The FDK knee's solve: frame by frame, the secondary DOFs (and a free patella) in equilibrium
with the muscle recruitment of the actuated DOFs (see :mod:`cosim.msk.fdk` for the scheme).

Per frame (warm-started from the previous frames' states, a linear predictor, and the last
Jacobian), by default the joint scheme (:mod:`cosim.msk.fdk.joint`: one recruitment QP per
iteration with the linearised secondary equilibrium as its constraint rows), a frame that stalls
there handed over to the alternation: recruitment at the current knee state, then the secondary
solve with the tensions held: Newton globalised by the potential energy whose gradient the
residual is (:func:`_energy_newton`), with secant Jacobians (the contacts' stiffness exact, the
rest by Broyden's update, and with a free patella the quadriceps' part of a tension change
analytic; formed afresh, analytically (:mod:`cosim.msk.fdk.stiffness`), only when a step finds
no energy descent or none is stored), and the scaled Levenberg-Marquardt of
:mod:`cosim.core.least_squares` from where it stops if it has not converged; repeated until the
residual with the *new* recruitment at the new state meets the tolerance; if the alternation
does not settle, LM on ``r(z, F_SO(z))`` with the recruitment inside every residual (its
Jacobian analytic with the recruitment's response to the pose, :meth:`FdkKnee.recruited_jacobian`);
a frame that still fails is re-approached in four flexion increments from the previous frame. A
frame converges when its residual meets the tolerance and the Newton step its Jacobian predicts
is within the pose tolerance (:mod:`cosim.msk.fdk.convergence`).
"""

import logging
import time
from dataclasses import replace

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from cosim.core.errors import InputError
from cosim.core.least_squares import LevenbergMarquardt, levenberg_marquardt
from cosim.core.stage_data import KneeCycle
from cosim.msk.dynamics import ground_wrench_world, right_leg_states
from cosim.msk.fdk.convergence import newton_step, settled
from cosim.msk.fdk.joint import solve_frame_joint
from cosim.msk.fdk.residual import FdkKnee, joint_line_height, quadriceps_preload
from cosim.msk.fdk.result import Evaluation, FdkResult, FrameSolve
from cosim.msk.fdk.settings import (
    SECONDARY,
    FdkFrameStatus,
    FdkScheme,
    FdkSettings,
    PatellofemoralContact,
    TibiofemoralContact,
)
from cosim.msk.knee_cycle import MskSettings, model_for_trial, recruitment_vectors, volume_weights
from cosim.msk.ligaments import place_ligaments
from cosim.msk.model import LowerLimbModel
from cosim.msk.muscles.geometry import world_to_local
from cosim.msk.recruitment.optimisation import MuscleModel, Recruitment, StaticOptimisation
from cosim.msk.trials.trial import GaitTrial

__all__ = ["build_knee", "fdk_knee_cycle", "fdk_trial", "passive_flexion", "solve_frame",
           "solve_secondary"]

log = logging.getLogger(__name__)
_DEFAULT_SETTINGS = FdkSettings()

# the damping schedule of the secondary solves: no trial beyond lam = 1e12, no stall test
_LM = LevenbergMarquardt(damping=1e-4, damping_decrease=10.0, damping_min=1e-12,
                         damping_max=np.inf, damping_stop=1e12, max_trials=64,
                         floor_relative=0.0, floor_absolute=1e-12)


def _newton(knee: FdkKnee, fn, z, budget, reuse=True, block=None, quasi_newton=True, ev=None,
            force=None):
    """LM on r(z) = 0 (or on one block of it, the other unknowns held) with the muscle tensions
    ``force`` held in ``fn``; the first step reuses the block's Jacobian of the previous pass or
    frame (:meth:`FdkKnee.inherited_jacobian`). With a differentiable contact (and
    ``quasi_newton``) the Jacobian after an accepted step is the secant one
    (:meth:`FdkKnee.secant_jacobian`: the contact's part exact, the rest by Broyden's update),
    formed afresh (:meth:`FdkKnee.fresh_jacobian`) only when a step with it fails. ``ev``:
    ``fn(z)`` where the caller has it. Returns (z, evaluation, iterations)."""
    var, rows = knee.block(block)
    at = [None]  # the state of the last Jacobian

    def evaluate(x):
        p = z.copy()
        p[var] = x
        ev = fn(p)
        return ev.residual[rows], (p, ev)

    def jacobian(x, r, value):
        at[0] = value[0]
        return knee.fresh_jacobian(fn, value[0], value[1].residual, block,
                                   value[1].pf_contact)

    def secant(jac, x, value, x_new, value_new):
        at[0] = value_new[0]
        return knee.secant_jacobian(jac, value, value_new, var, rows)

    quasi = quasi_newton and knee.secant
    start = None
    if reuse and quasi:
        ev = fn(z) if ev is None else ev  # the LM's first evaluation
        start = knee.inherited_jacobian(block, z, ev.q, var, rows, force)
    elif reuse:
        start = knee.jacobian.get(block)
    out = levenberg_marquardt(evaluate, jacobian, z[var], knee.tol[rows], knee.cap[rows],
                              replace(_LM, max_iterations=max(int(budget), 0)),
                              jacobian0=start, secant=secant if quasi else None,
                              start=None if ev is None else (ev.residual[rows], (z, ev)))
    if quasi:  # the part without the contact, which the next start adds at its state
        knee.store_jacobian(block, z if at[0] is None else at[0], out.jacobian, var, rows,
                            force)
    else:
        knee.jacobian[block] = out.jacobian
    p, ev = out.value
    return p, ev, out.iterations


def _energy_newton(knee: FdkKnee, fn, z, budget, block=None, reuse=True, ev=None, force=None):
    """Newton on r(z) = 0 (one block, the other unknowns held) with the muscle tensions held,
    globalised by the potential energy ``U`` whose gradient ``r`` is (ligaments, held muscle
    tensions, the frictionless contact, the loads of the prescribed motion and the regularising
    springs are all conservative; the FDK's residuals are tested to be ``dU/dz``).

    In the unknowns scaled by their step caps, ``u = z / cap``: ``g = cap r``,
    ``H = sym(diag(cap) J diag(cap))``; the step ``d = -(H + mu I)^-1 g`` with the smallest
    ``mu >= 0`` (from 0, 1e-10 max|diag H|, then x4) that makes the matrix positive definite
    (then ``d`` descends ``U``), capped at one cap per unknown, and halved until the energy
    change along it, ``dU = (g + g(u + d)) . d / 2`` (trapezoidal rule of ``int r dz``), is
    negative. The least-squares merit ``|r|^2`` of :func:`_newton` has non-root local minima
    where a condyle just lifts off (the contact stiffness jumps there, and the Gauss-Newton
    directions of both sides raise ``|r|``); the energy has none. The Jacobian: the stored one
    of the previous pass or frame to start, then, with a differentiable contact and
    ``FdkSettings.secant_jacobian``, the secant one (:meth:`FdkKnee.secant_jacobian`);
    formed afresh (:meth:`FdkKnee.fresh_jacobian`: analytic where covered, else differenced)
    when a step with an inherited or updated one finds no energy descent. The inherited one
    gets the quadriceps' part of the change of the held tensions ``force`` since it was formed
    (:meth:`FdkKnee.inherited_jacobian`). ``ev``: ``fn(z)`` where the caller has it. Returns
    (z, evaluation, iterations, converged).
    """
    var, rows = knee.block(block)
    cap = knee.cap[rows]
    ev = fn(z) if ev is None else ev
    quasi = knee.secant  # after an evaluation: it tells whether the button gives its stiffness
    fresh = False
    jac = knee.inherited_jacobian(block, z, ev.q, var, rows, force) if reuse and quasi else None
    last = None if quasi else knee.jacobian.get(block)  # formed afresh at the last iterate
    its, done = 0, False
    while True:
        r = ev.residual[rows]
        if np.all(np.abs(r) <= knee.tol[rows]):  # converged if the pose is settled too
            if jac is None and last is None and its < budget:
                jac = knee.fresh_jacobian(fn, z, ev.residual, block, ev.pf_contact)
                fresh = True
            if jac is not None or last is not None:
                done = settled(knee, r, jac if jac is not None else last, rows)
            if done:
                break
        if its >= budget:
            break
        its += 1
        if jac is None:
            jac = knee.fresh_jacobian(fn, z, ev.residual, block, ev.pf_contact)
            fresh = True
        h = jac * cap * cap[:, None]
        h = 0.5 * (h + h.T)
        g = cap * r
        if not (np.all(np.isfinite(h)) and np.all(np.isfinite(g))):
            break  # a non-finite state: leave it to the LM
        mu, scale = 0.0, max(float(np.abs(np.diag(h)).max()), 1e-300)
        for _ in range(64):  # mu up to 4^62 1e-10 scale, beyond any negative eigenvalue
            try:
                np.linalg.cholesky(h + mu * np.eye(len(g)))
                break
            except np.linalg.LinAlgError:
                mu = max(4.0 * mu, 1e-10 * scale)
        d = -np.linalg.solve(h + mu * np.eye(len(g)), g)
        d /= max(1.0, float(np.abs(d).max()))
        alpha, accepted = 1.0, None
        while alpha > 1e-6:
            p = z.copy()
            p[var] += alpha * d * cap
            ev_t = fn(p)
            if 0.5 * (g + cap * ev_t.residual[rows]) @ (alpha * d) < 0.0:
                accepted = (p, ev_t)
                break
            alpha *= 0.5
        if accepted is None:
            if fresh:  # no energy descent along the exact Newton direction: stalled
                break
            jac = None  # an inherited or updated Jacobian: form it afresh
            continue
        if quasi:
            jac, fresh = knee.secant_jacobian(jac, (z, ev), accepted, var, rows), False
        else:
            jac, last = None, jac
        z, ev = accepted
    if quasi and jac is not None:  # the part without the contact, for the next start
        knee.store_jacobian(block, z, jac, var, rows, force)
    elif not quasi and (jac is not None or last is not None):  # the frame's convergence test
        knee.jacobian[block] = jac if jac is not None else last
        knee.jacobian_force[block] = force
    return z, ev, its, done


def _held_solve(knee: FdkKnee, fn, z, budget, reuse=True, block=None, ev=None, force=None):
    """The secondary solve of one block with the tensions ``force`` held in ``fn``: the
    energy-globalised Newton (:func:`_energy_newton`, ``FdkSettings.energy_merit``), then, if
    it has not converged, LM (:func:`_newton`) from where it stopped with the iterations left.
    ``ev``: ``fn(z)`` where the caller has it."""
    its = 0
    if knee.settings.energy_merit:
        z, ev, its, ok = _energy_newton(knee, fn, z, budget, block, reuse, ev, force)
        if ok or its >= budget:
            return z, ev, its
    z, ev, k = _newton(knee, fn, z, budget - its, reuse, block, ev=ev, force=force)
    return z, ev, its + k


def solve_secondary(knee: FdkKnee, fn, z, budget, reuse=True, ev=None, force=None):
    """The secondary solve of one recruitment pass. Held patella: LM on the five tibiofemoral
    DOFs. Free patella: block Gauss-Seidel sweeps (LM on the patella with the tibiofemoral pose
    held, then on the tibiofemoral pose with ``xi`` held; ``FdkSettings.block_sweeps``), then LM
    on all ten unknowns if the sweeps have not reached the tolerance. The lightly loaded
    patella's contact is non-smooth at the scale of the tolerance, and in the joint Jacobian
    that slows the tibiofemoral steps; the block sweep keeps the two apart, the final joint
    solve handles the strong coupling of loaded frames (the tendon on the tibia). ``ev``:
    ``fn(z)`` where the caller has it (it saves the first evaluation); ``force``: the muscle
    tensions ``fn`` holds (m,) [N] (None: none recruited), with which the inherited Jacobians
    are brought up to date (:meth:`FdkKnee.inherited_jacobian`)."""
    if not knee.patella_free:
        return _held_solve(knee, fn, z, budget, reuse, ev=ev, force=force)
    its = 0
    for _ in range(knee.settings.block_sweeps):
        for block in ("pf", "tf"):
            z, ev, k = _held_solve(knee, fn, z, budget - its, reuse, block, ev, force)
            its += k
        if np.all(np.abs(ev.residual) <= knee.tol) or its >= budget:
            return z, ev, its
    z, ev, k = _held_solve(knee, fn, z, budget - its, reuse, ev=ev, force=force)
    return z, ev, its + k


def solve_frame(knee: FdkKnee, q_frame, v, a, grf, z0) -> FrameSolve:
    """Solve one frame from the initial state ``z0`` (the pose (6,), and the patellar
    coordinates (5,) after it with a free patella; its flexion is prescribed), by the
    settings' scheme (:class:`~cosim.msk.fdk.FdkScheme`; a passive knee has no recruitment
    and always takes the held-tension solve)."""
    args = (q_frame, v, a, grf)
    if knee.settings.scheme is FdkScheme.JOINT and knee.recruitment is not None:
        fr = solve_frame_joint(knee, *args, z0)
        if fr.converged or fr.status is FdkFrameStatus.RECRUITMENT_FAILED:
            return fr
        # stalled or out of iterations: the alternation from there (the same solutions),
        # with its coupled fallback
        knee.counts["handovers"] += 1
        alt = _alternation(knee, args, fr.z)
        return replace(alt, iterations=fr.iterations + alt.iterations,
                       passes=fr.passes + alt.passes)
    return _alternation(knee, args, z0)


def _alternation(knee: FdkKnee, args, z0) -> FrameSolve:
    """One frame by the alternation of the recruitment and the held-tension secondary solve
    (:mod:`cosim.msk.fdk`), with the coupled fallback where it does not settle."""
    s = knee.settings
    z = np.array(z0, dtype=float)
    its, passes, sol, force = 0, 0, None, None
    unsettled = []  # consistent states whose residual met the tolerance, their pose unsettled
    status = FdkFrameStatus.MAX_ITERATIONS
    while passes < s.max_recruitment_passes:
        passes += 1
        recruited = None
        if knee.recruitment is not None:
            sol, ev = knee.recruit_and_evaluate(*args, z)
            recruited = sol.force_N
            if not sol.success:
                status = FdkFrameStatus.RECRUITMENT_FAILED
        else:
            ev = knee.evaluate(*args, z, None)
        if _frame_settled(knee, args, z, ev, recruited):
            if sol is None or sol.success:
                status = FdkFrameStatus.CONVERGED
            break
        if sol is not None and sol.success and np.all(np.abs(ev.residual) <= knee.tol):
            unsettled.append((z, ev, sol))
        if its >= s.max_iterations:
            break
        # under-relaxed muscle tensions for the next secondary solve (damps the period-2
        # oscillation between recruitment and knee pose seen in swing)
        if recruited is not None:
            relaxed = force is not None and s.recruitment_relaxation != 1.0
            force = force + s.recruitment_relaxation * (recruited - force) if relaxed \
                else recruited
        # ev is the secondary solve's residual at z unless the tensions were relaxed. Each
        # pass starts from the last Jacobian; with a free patella it gets the quadriceps'
        # part of the tension change (the quadriceps end on the patella, so the new
        # recruitment changes dr/dz by dF d2L/dz2 there, :meth:`FdkKnee.tension_part`)
        new_z, ev, k = solve_secondary(knee, knee.held(args, force), z,
                                       s.max_iterations - its,
                                       ev=None if force is not recruited else ev, force=force)
        its += k
        stalled = np.allclose(new_z, z, rtol=0, atol=1e-12)
        z = new_z
        if knee.recruitment is None:
            status = (FdkFrameStatus.CONVERGED if _frame_settled(knee, args, z, ev, None)
                      else FdkFrameStatus.STALLED if stalled
                      else FdkFrameStatus.MAX_ITERATIONS)
            break
        if stalled and k > 0:
            status = FdkFrameStatus.STALLED
            break
    if status is not FdkFrameStatus.CONVERGED and knee.recruitment is not None \
            and s.coupled_iterations > 0:
        z, ev, sol, k, status = _coupled(knee, args, z, ev, sol, status)
        its += k
        if ev.recruitment is not None and sol.success and np.all(np.abs(ev.residual)
                                                                 <= knee.tol):
            unsettled.append((z, ev, sol))
    if status is not FdkFrameStatus.CONVERGED and unsettled:
        # the residual met the tolerance but no step settled the pose (the held and
        # the coupled Jacobians' Newton steps both fail there): the least residual of those
        # states, counted, rather than a frame reported unconverged
        z, ev, sol = min(unsettled, key=lambda u: u[1].badness(knee.tol))
        status = FdkFrameStatus.CONVERGED
        knee.counts["unsettled"] += 1
    elif status is not FdkFrameStatus.CONVERGED and knee.recruitment is not None:
        # report a consistent state: the recruitment at the kept pose and its residual
        sol, ev = knee.recruit_and_evaluate(*args, z)
    return FrameSolve(z, ev, sol, its, passes, status)


def _frame_settled(knee: FdkKnee, args, z, ev: Evaluation, force) -> bool:
    """The frame's convergence test (:func:`cosim.msk.fdk.convergence.settled`) at the state
    ``z`` evaluated as ``ev`` with the tensions ``force`` (m,) [N] (None: none recruited), with
    the Jacobian the solve holds there (inherited, :meth:`FdkKnee.inherited_jacobian`), or,
    where it holds none yet, a fresh one (:meth:`FdkKnee.fresh_jacobian`), stored for the solve
    that follows."""
    if not np.all(np.abs(ev.residual) <= knee.tol):
        return False
    var, rows = knee.block(None)
    if knee.secant:
        jac = knee.inherited_jacobian(None, z, ev.q, var, rows, force)
    else:  # the last fresh one, with the quadriceps' part of the tension change since
        jac = knee.jacobian.get(None)
        if jac is not None and knee.patella_free:
            jac = jac + knee.tension_change_part(None, z, ev.q, var, rows, force)
    if jac is None:
        jac = knee.fresh_jacobian(knee.held(args, force), z, ev.residual, None, ev.pf_contact)
        if knee.secant:
            knee.store_jacobian(None, z, jac, var, rows, force)
        else:  # with its tensions: the next test adds the quadriceps' part of their change
            knee.jacobian[None], knee.jacobian_force[None] = jac, force
    return settled(knee, ev.residual, jac)


def _coupled(knee: FdkKnee, args, z, ev: Evaluation, sol, status):
    """Fallback when the recruitment / pose alternation does not settle (light, soft swing
    frames): LM on ``r(z, F_SO(z))`` with the recruitment re-solved inside every residual, so
    that the Jacobian holds dF/dz (analytic, :meth:`FdkKnee.recruited_jacobian`, where
    covered; else forward differences, one recruitment per unknown)."""
    fn = knee.recruited(args)
    knee.counts["coupled_fallbacks"] += 1
    saved = dict(knee.jacobian), dict(knee.jacobian_force)
    budget = knee.settings.coupled_iterations
    new_z, new_ev, k = _newton(knee, fn, z, budget, reuse=False, quasi_newton=False)
    jac = knee.jacobian[None]  # the LM's last, formed afresh with the recruitment inside
    knee.jacobian, knee.jacobian_force = saved
    # the pose settled too: Newton steps with that Jacobian (each one evaluation)
    while (k < budget and np.all(np.abs(new_ev.residual) <= knee.tol)
           and not settled(knee, new_ev.residual, jac)):
        k += 1
        step = newton_step(jac, new_ev.residual)
        p = new_z.copy()
        p[knee.free] += step / max(1.0, float(np.abs(step / knee.cap).max()))
        trial = fn(p)
        if trial.badness(knee.tol) > 1.0:
            break
        new_z, new_ev = p, trial
    ok = bool(settled(knee, new_ev.residual, jac) and new_ev.recruitment.success)
    if ok or new_ev.badness(knee.tol) < ev.badness(knee.tol):
        status = FdkFrameStatus.CONVERGED if ok else status
        return new_z, new_ev, new_ev.recruitment, k, status
    return z, ev, sol, k, status


def _grf_function(lm, force, point, torque):
    """The frame's ground reaction in the joints' frames of the current kinematics
    (:func:`~cosim.msk.dynamics.ground_wrench`, its world wrench computed once per frame)."""
    world = ground_wrench_world(lm, force, point, torque)
    return lambda data: world_to_local(lm, data, world)


def _substepped(knee: FdkKnee, q, v, a, grf, previous, flexion, failed: FrameSolve,
                n_substeps=4) -> FrameSolve:
    """Re-approach a frame that failed from the previous frame's state in ``n_substeps``
    flexion increments (path following); the better of the two attempts is kept."""
    z = np.array(previous, dtype=float)
    its = failed.iterations
    fr = failed
    for k in range(1, n_substeps + 1):
        z = knee.initial(z, previous[0] + (flexion - previous[0]) * k / n_substeps)
        fr = solve_frame(knee, q, v, a, grf, z)
        its += fr.iterations
        z = fr.z
    fr = replace(fr, iterations=its)
    best = min((failed, fr), key=lambda f: f.evaluation.badness(knee.tol))
    if best is fr and fr.converged:
        log.info("FDK frame converged on a %d-step re-approach", n_substeps)
    return best


def _increment(knee: FdkKnee, before, after) -> NDArray[np.float64]:
    """The solved motion from the state ``before`` to ``after`` that a predictor adds again:
    the secondary pose's change and, with a free patella, the change of ``xi``'s offset from the
    held track (:meth:`FdkKnee.initial` moves it along the track with the flexion)."""
    out = np.zeros_like(after)
    out[SECONDARY] = after[SECONDARY] - before[SECONDARY]
    if knee.patella_free:
        out[6:] = (after[6:] - knee.held_xi(after[0])) - (before[6:] - knee.held_xi(before[0]))
    return out


def _solve_frames(knee: FdkKnee, q, v, a, grfs, pose0, time_s, gait_percent,
                  body_weight_N, start=None, start_jacobian=None) -> FdkResult:
    """Every frame in order, each warm-started from the previous ones: frame i (i > 1) starts
    from the solution of frame i - 1 plus its increment from frame i - 2 (a linear predictor,
    :func:`_increment`; generic cycle, held patella: 630 iterations against 875 from the last
    solution alone). With ``start`` (n, 6) or, with a free patella, (n, 11) (e.g. the previous
    epoch's solution: its poses, then its ``patella_xi``) frame 0 starts from ``start[0]``
    and frame i from the solution of frame i - 1 plus ``start[i] - start[i - 1]`` instead (the
    secondary motion between the frames as it was, added on the current insert; without the
    patella's columns ``xi`` starts from the last solution's, moved along the held track by the
    flexion increment, :meth:`FdkKnee.initial`). A frame that fails is
    re-approached from the previous frame as without. ``start_jacobian``: a previous solve's
    :attr:`FdkResult.carried_jacobian`, the first frame's start instead of a fresh Jacobian."""
    n = len(q)
    t_start, cpu_start = time.perf_counter(), time.process_time()
    z = np.array(pose0[0], dtype=float)
    if knee.patella_free:
        z = np.r_[z, knee.held_xi(z[0])]
    frames: list[FrameSolve] = []
    for block, (rest, force) in (start_jacobian or {}).items():
        knee.jacobian[block] = np.array(rest)
        knee.jacobian_force[block] = None if force is None else np.array(force)
    carried = {}
    for i in range(n):
        z = knee.initial(z, pose0[i, 0])
        if start is not None:  # predictor: the last solution + the given states' increment
            given = np.r_[SECONDARY, np.arange(6, start.shape[1])]
            z[given] = (start[i, given] if i == 0
                        else frames[-1].z[given] + start[i, given] - start[i - 1, given])
        elif i > 1:  # predictor: the last solution + its last increment (linear extrapolation)
            z += _increment(knee, frames[-2].z, frames[-1].z)
        unsettled = knee.counts["unsettled"]
        fr = solve_frame(knee, q[i], v[i], a[i], grfs[i], z)
        if not fr.converged and i > 0:
            fr = _substepped(knee, q[i], v[i], a[i], grfs[i], frames[-1].z, pose0[i, 0], fr)
        elif not fr.converged:  # the cold first frame: go on once
            again = solve_frame(knee, q[i], v[i], a[i], grfs[i], fr.z)
            again = replace(again, iterations=again.iterations + fr.iterations)
            fr = min((fr, again), key=lambda f: f.evaluation.badness(knee.tol))
        z = fr.z
        frames.append(fr)
        if i == 0:  # what the same frame of the next solve (epoch) starts from
            carried = {b: (np.array(j), knee.jacobian_force.get(b))
                       for b, j in knee.jacobian.items()}
        if knee.counts["unsettled"] > unsettled:
            log.info("FDK frame %d (%.0f %%): converged on its residual, its pose unsettled "
                     "(solver_counts['unsettled'])", i, gait_percent[i])
        if not fr.converged:
            log.warning("FDK frame %d (%.0f %%): %s, residual %s", i, gait_percent[i],
                        fr.status.value, np.array2string(fr.evaluation.residual, precision=3))
    timing = dict(knee.timer.t, total=time.perf_counter() - t_start,
                  cpu=time.process_time() - cpu_start)
    result = replace(_result(knee, frames, time_s, gait_percent, body_weight_N, timing),
                     carried_jacobian=carried)
    if not result.converged.all():
        log.warning("FDK: %d of %d frames did not converge", int((~result.converged).sum()), n)
    log.info("FDK: %d frames%s, %d iterations, %d converged; wall %.1f s, process CPU %.1f s",
             n, " (warm-started from given poses)" if start is not None else "",
             int(result.iterations.sum()), int(result.converged.sum()), timing["total"],
             timing["cpu"])
    return result


def _result(knee: FdkKnee, frames: list[FrameSolve], time_s, gait_percent, body_weight_N,
            timing) -> FdkResult:
    """The cycle's :class:`FdkResult` from its frames."""
    lm = knee.lm
    n, m, k = len(frames), lm.n_muscles, len(knee.actuated)
    evs = [f.evaluation for f in frames]
    act, force, reserve = np.zeros((n, m)), np.zeros((n, m)), np.zeros((n, k))
    for i, f in enumerate(frames):
        if f.recruitment is not None:
            act[i], force[i], reserve[i] = (f.recruitment.activation, f.recruitment.force_N,
                                            f.recruitment.reserve_Nm)
    if knee.fixed_force is not None:  # the quadriceps tone or a pre-load
        force += knee.fixed_force
    contact = [e.contact for e in evs]
    lig_force = np.array([e.ligaments.force_N for e in evs])
    reg = np.array([e.regularisation for e in evs])
    load = np.array([np.linalg.norm(np.asarray(c.generalised_force)[3:]) for c in contact]) \
        + lig_force.sum(axis=1)
    z = np.array([f.z for f in frames])
    q = np.array([e.q for e in evs])
    status = tuple(f.status for f in frames)
    free = knee.patella_free
    nan5 = np.full((n, 5), np.nan)
    if free:
        pres = np.array([e.residual[5:] for e in evs])
        preg = np.array([e.patella_regularisation for e in evs])
        ppeak = np.array([getattr(e.pf_contact, "peak_pressure_Pa", np.nan) for e in evs])
        parea = np.array([getattr(e.pf_contact, "contact_area_m2", np.nan) for e in evs])
    else:
        pres, preg, ppeak, parea = np.zeros((n, 5)), np.zeros((n, 5)), np.zeros(n), np.zeros(n)
    return FdkResult(
        np.asarray(time_s, dtype=float), np.asarray(gait_percent, dtype=float), z[:, :6], q,
        act, force, reserve, knee.ligaments.names, lig_force,
        np.array([e.ligaments.strain for e in evs]),
        np.array([c.force_medial_N for c in contact]),
        np.array([c.force_lateral_N for c in contact]),
        np.array([c.force_total_N for c in contact]),
        np.array([e.patellofemoral_force_N for e in evs]),
        np.array([e.residual[:5] for e in evs]), reg,
        np.linalg.norm(reg[:, 2:], axis=1) / np.maximum(load, 1e-9),
        np.array([f.iterations for f in frames], dtype=int),
        np.array([f.passes for f in frames], dtype=int), status,
        np.array([st is FdkFrameStatus.CONVERGED for st in status]), float(body_weight_N),
        timing, patella_free=free, patella_q=q[:, lm.patellofemoral],
        patella_xi=z[:, 6:] if free else nan5, patella_residual=pres,
        patella_regularisation=preg,
        patellar_tendon_N=np.array([e.patellar_tendon_N for e in evs]),
        patellofemoral_peak_pressure_Pa=ppeak, patellofemoral_area_m2=parea,
        contact_generalised_force=np.array([np.asarray(c.generalised_force, dtype=float)
                                            for c in contact]),
        solver_counts=dict(knee.counts))


def build_knee(lm: LowerLimbModel, joint_line_y_m: float, contact: TibiofemoralContact,
               settings: FdkSettings, msk_settings: MskSettings, muscles: bool = True,
               patellofemoral: PatellofemoralContact | None = None,
               fixed_muscle_force: NDArray | None = None) -> FdkKnee:
    """The FDK workspace of a model: ligaments placed on the joint line, the recruitment of
    the actuated DOFs (None when ``muscles`` or ``settings.muscles`` is False): the
    :class:`~cosim.msk.recruitment.optimisation.StaticOptimisation` of the rigid knee (its
    warm-started active-set QP for the squared criteria, IPOPT for the cubed one)."""
    placed = place_ligaments(lm, settings.ligament_set(), joint_line_y_m)
    act = lm.indices(msk_settings.actuated)
    so = None
    if muscles and settings.muscles:
        criterion = msk_settings.optimisation.criterion
        weights = volume_weights(lm) if criterion is \
            Recruitment.VOLUME_WEIGHTED_SQUARED else None
        so = StaticOptimisation(lm.max_force_N, len(act), msk_settings.optimisation, weights,
                                *recruitment_vectors(lm, msk_settings))
    return FdkKnee(lm, contact, placed, settings, so, act, patellofemoral, fixed_muscle_force)


def fdk_trial(trial: GaitTrial, implant, contact: TibiofemoralContact,
              settings: FdkSettings = _DEFAULT_SETTINGS,
              msk_settings: MskSettings | None = None,
              frames: ArrayLike | None = None,
              joint_line_y_m: float | None = None,
              patellofemoral: PatellofemoralContact | None = None,
              start_pose: ArrayLike | None = None,
              start_jacobian: dict | None = None) -> FdkResult:
    """The FDK knee over a gait trial.

    Parameters
    ----------
    trial : the gait cycle (a left one is mirrored to the right model).
    implant : ``cosim.implant.Implant`` (right-knee form; its insert may be worn) of the same
        side as the trial; ``contact`` must evaluate contact on this implant.
    contact : :class:`~cosim.msk.fdk.TibiofemoralContact`.
    frames : indices of the frames to solve (default all, in order; warm start runs along them).
    joint_line_y_m : height of the joint line below the flexion axis [m] (default
        :func:`~cosim.msk.fdk.joint_line_height` of the implant).
    patellofemoral : :class:`~cosim.msk.fdk.PatellofemoralContact` (right-knee form): frees the
        five patellofemoral DOFs (inextensible patellar tendon, quadriceps inserting on the
        patella). Default None: the patella rides the held track (quadriceps as a pulley).
    start_pose : (n, 6) poses (``POSE_DOFS``, one per solved frame) of a previous solve of
        the same frames, e.g. ``pose`` of the previous epoch on the less worn insert: frame 0
        starts from its pose, each later frame from the previous frame's solution plus the
        increment of ``start_pose`` between the two frames (default None: from the previous
        frame's solution alone). With a free patella it may be (n, 11): the poses, then the
        patellar coordinates (``FdkResult.patella_xi``), which then start the same way.
    start_jacobian : :attr:`FdkResult.carried_jacobian` of a previous solve of the same
        frames (e.g. the previous epoch's): the first frame starts from it instead of a
        fresh one (its contact part is the current insert's, added at the state).
    """
    if trial.side is not implant.side:
        raise InputError(f"the trial's instrumented leg is {trial.side.value} but the implant "
                         f"is a {implant.side.value} knee", f"fdk_trial({trial.name!r})")
    msk_settings = msk_settings if msk_settings is not None else MskSettings()
    if msk_settings.optimisation.muscle_model is not MuscleModel.IDEAL:
        raise InputError("the FDK knee recruits ideal muscles only: Hill muscles "
                         "(optimisation.muscle_model: rigid_tendon) need the rigid knee",
                         f"fdk_trial({trial.name!r})")
    neutral = np.asarray(implant.neutral_pose, dtype=float)
    lm = model_for_trial(trial, neutral, msk_settings)
    st = right_leg_states(lm, trial, None, msk_settings.filter)
    idx = np.arange(trial.n_frames) if frames is None else np.asarray(frames, dtype=int)
    jl = joint_line_height(implant) if joint_line_y_m is None else float(joint_line_y_m)
    knee = build_knee(lm, jl, contact, settings, msk_settings, patellofemoral=patellofemoral)
    pose0 = np.tile(neutral, (len(idx), 1))
    pose0[:, 0] = st.flexion[idx]
    grfs = [_grf_function(lm, st.grf_force_N[i], st.grf_point_m[i], st.grf_torque_Nm[i])
            for i in idx]
    time_s = st.time_s[idx] - st.time_s[0]
    start = None
    if start_pose is not None:
        start = np.asarray(start_pose, dtype=float)
        shapes = [pose0.shape] + ([(len(idx), 11)] if patellofemoral is not None else [])
        if start.shape not in shapes or not np.all(np.isfinite(start)):
            raise InputError(f"start_pose must be finite, of shape "
                             f"{' or '.join(map(str, shapes))} (one pose, with a free patella "
                             f"one state, per solved frame), not {start.shape}",
                             f"fdk_trial({trial.name!r})")
    return _solve_frames(knee, st.q[idx], st.v[idx], st.a[idx], grfs, pose0, time_s,
                         np.asarray(trial.gait_percent)[idx], trial.body_weight_N, start,
                         start_jacobian)


def fdk_knee_cycle(trial: GaitTrial, implant, contact: TibiofemoralContact,
                   settings: FdkSettings = _DEFAULT_SETTINGS,
                   msk_settings: MskSettings | None = None,
                   patellofemoral: PatellofemoralContact | None = None) -> KneeCycle:
    """Tibiofemoral boundary conditions of a trial from the FDK knee (``source="fdk"``);
    with ``patellofemoral`` the patella is free and ``patellofemoral_force_N`` is its contact
    force (:func:`fdk_trial`). The contact stage's input is
    :func:`~cosim.msk.fdk.equilibrium_loading` of the :func:`fdk_trial` result."""
    return fdk_trial(trial, implant, contact, settings, msk_settings,
                     patellofemoral=patellofemoral).knee_cycle()


def passive_flexion(lm: LowerLimbModel, contact: TibiofemoralContact, flexion_rad: ArrayLike,
                    joint_line_y_m: float, settings: FdkSettings = _DEFAULT_SETTINGS,
                    axial_load_N: float = 0.0,
                    patellofemoral: PatellofemoralContact | None = None,
                    quadriceps_preload_N: float = 0.0) -> FdkResult:
    """A quasi-static passive flexion sweep (no muscles, no motion, no ground reaction).

    The femur is held in the model's standing posture and the knee is flexed through
    ``flexion_rad``, frame after frame (each warm-started from the previous one); gravity acts on
    the shank and foot, and an optional compressive ``axial_load_N`` presses the tibia against
    the femur along the femoral knee frame's y axis, applied at the knee centre (equal and
    opposite on the femur). The secondary DOFs follow from ligaments, contact and gravity alone.

    Parameters
    ----------
    lm : model built with the implant's neutral pose;
    contact : :class:`~cosim.msk.fdk.TibiofemoralContact`.
    flexion_rad : (n,) knee flexion angles [rad].
    joint_line_y_m : see :func:`~cosim.msk.fdk.joint_line_height`.
    axial_load_N : compressive load [N] (>= 0).
    patellofemoral : frees the patella (see :func:`fdk_trial`); it then needs a quadriceps
        pre-load to stay in the groove.
    quadriceps_preload_N : constant total quadriceps tension [N]
        (:func:`~cosim.msk.fdk.quadriceps_preload`).
    """
    flex = np.atleast_1d(np.asarray(flexion_rad, dtype=float))
    n = len(flex)
    settings = replace(settings, muscles=False)
    pre = quadriceps_preload(lm, quadriceps_preload_N) if quadriceps_preload_N else None
    knee = build_knee(lm, joint_line_y_m, contact, settings, MskSettings(), muscles=False,
                      patellofemoral=patellofemoral, fixed_muscle_force=pre)
    q = np.tile(lm.neutral_q(), (n, 1))
    q[:, lm.patellofemoral] = lm.held_patella(flex)
    zeros = np.zeros(lm.nq)
    location = np.asarray(lm.description.joint("tibiofemoral").location_m, dtype=float)
    hip, tib = lm.joint_ids["hip"], lm.joint_ids["tibiofemoral"]
    load = float(axial_load_N)

    def axial(data):
        w = np.zeros((lm.model.njoints, 6))
        if load:
            o_m_knee = data.oMi[hip] * pin.SE3(np.eye(3), location)
            f = o_m_knee.rotation @ np.array([0.0, load, 0.0])  # on the tibia, proximal
            w[tib] = np.hstack([f, np.cross(o_m_knee.translation, f)])
            w[hip] = -w[tib]
        return world_to_local(lm, data, w)

    pose0 = np.tile(np.asarray(lm.neutral_pose, dtype=float), (n, 1))
    pose0[:, 0] = flex
    return _solve_frames(knee, q, [zeros] * n, [zeros] * n, [axial] * n, pose0,
                         np.arange(n, dtype=float), np.linspace(0, 100, n), 0.0)
