"""Quasi-static pose solver: the free DOFs at which contact, soft tissue and loads balance.

For one frame, the pose ``q`` (``cosim.core.frames.POSE_DOFS``) has prescribed DOFs (fixed) and
free DOFs ``u``. The residual on the free DOFs is the sum of the generalised forces on the femur

    r(u) = Q_contact(q) + Q_spring(q) + Q_applied = 0,

    Q_spring_j = -k_j · dz(q_j - q0_j, w_j),   dz(x, w) = sign(x) · max(|x| - w, 0)

(soft-tissue springs linear outside a dead zone of half-width ``w_j`` about the neutral ``q0``).
It is solved by the scaled Levenberg-Marquardt of :mod:`cosim.core.least_squares` (shared with
the FDK knee) on the residual scaled by the tolerances (``ContactSettings.force_tolerance_N`` /
``moment_tolerance_Nm``), with the analytic contact Jacobian of
:func:`cosim.contact.evaluate.contact_state`, Marquardt's diagonal scaling (so that radians and
metres need no weights), a step limit per DOF kind and acceptance only of steps that lower the
residual. A frame is *converged* when every scaled residual is at most 1.

Under a compressive load the contact makes the superior and adduction DOFs orders of magnitude
stiffer than the others (a JW swing frame at 168 N: 1.5e7 N/m superior against 1.7e5 N/m AP and
about 20 N m/rad IE), and an LM step on all of them creeps along the curved valley where those
two stay balanced (50-140 iterations on CAD inserts, some frames never converged). So they are
eliminated: for every trial of the other free DOFs, a Newton solve on superior and adduction
alone balances them, starting from the valley's tangent, and the LM works on the others with the
Schur complement ``J_ss - J_sk J_kk⁻¹ J_ks`` of the Jacobian. On flat (cylindrical)
compartment floors at a light load the medial-lateral place is nearly neutral between the
eminence's walls: the scaled Jacobian has a near-null direction whose residual part already
meets the tolerance, and the LM leaves it out of the step (``LevenbergMarquardt.
truncate_tolerated``) instead of a step of many caps along it that the cap would shrink
together with the rest. A frame that this does not
converge (on a worn insert, the femur on the ramp of a wear groove, where ``|r|²`` has a false
minimum) goes on with a Newton descent of the potential energy with medial-lateral translation
eliminated too (``_energy_descent``), then, if still needed, the LM on all free DOFs from the
best pose so far.

**Simulator placements** (seed 004, :class:`~cosim.core.stage_data.KneeLoading`
``tray_M_insert`` / ``carriage_M_femoral``): the cycle is then solved in the simulator's frames,
the pose being that of the femoral carriage frame F (origin on the FE axis) in the tray frame T
(origin on the tibial IE axis), on the implant placed there (:func:`cosim.implant.alignment.
placed_implant`: the insert moved by ``tray_M_insert``, the femoral surface wrapped by
``carriage_M_femoral``, both exact rigid motions). So flexion turns about the FE axis, internal
rotation about the tibial axis and the loads are those of the rig. The results are reported in
the insert frame: the component pose ``insert_M_femur = tray_M_insert⁻¹ · tray_M_carriage ·
carriage_M_femoral`` (``KneeCycle.pose``, ``ContactHistory.femur_pose``), slip from that motion
on the insert's own nodes, centres of pressure and compartment forces rotated back; node
pressures and areas do not depend on the frame.

Out of contact, a free superior DOF under a compressive load is first moved down by the
smallest gap so that contact starts; a frame that ends without contact is reported as
``SEPARATED`` (converged only if the loads on the free DOFs balance without contact). No frame
returns NaN and none runs past ``max_iterations``.
"""

import logging
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cosim.contact.evaluate import (
    ContactResult,
    NodeClusters,
    contact_state,
    node_clusters,
)
from cosim.contact.law import foundation_pressure
from cosim.contact.settings import ContactSettings
from cosim.core.errors import InputError
from cosim.core.frames import inverse_transform, pose_from_matrices, pose_matrices, pose_matrix
from cosim.core.kinematics import slip_vectors
from cosim.core.least_squares import (
    LeastSquaresResult,
    LevenbergMarquardt,
    levenberg_marquardt,
)
from cosim.core.stage_data import ContactHistory, KneeCycle, KneeLoading
from cosim.implant.alignment import placed_implant
from cosim.implant.implant import Implant
from cosim.implant.insert import LATERAL, MEDIAL

__all__ = ["FrameStatus", "InsertContact", "PoseSolution", "Springs", "solve_cycle",
           "solve_pose", "spring_force"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]
_SUPERIOR = 4
_ROTATION = np.array([True, True, True, False, False, False])
_STIFF = np.array([False, True, False, False, True, False])  # adduction, superior
_ADDUCTION = 1
_LATERAL = 5  # medial-lateral translation: also eliminated by the energy descent
_LATERAL_MASK = np.arange(6) == _LATERAL
_CLUSTER_SIZE = 2e-3  # [m] x-z cells of the node clusters of the near set
_MIN_RELIEF = 5e-3  # [m] the dish bound of a flat insert (_dish_bounds)
_TOUCH = 1e-7  # [m] lowered past the smallest gap so that contact starts (_seat)
_SEAT_RANGE = 5.5e-3  # [m] the seat moves the femur by at most this once in contact
_BALANCE_TOLERANCE = 0.25  # scaled residual of the stiff DOFs after their Newton balance
_HOPELESS = 10.0  # an eliminated-LM trial whose linearly balanced cost is this x the current's
_MIN_RADIUS = 1e-3  # the energy descent gives up below this trust radius [step caps]
# the damping schedule of the pose solve; the stall test lets the caller re-approach a frame
_LM = LevenbergMarquardt(damping=1e-3, damping_decrease=3.0, damping_min=1e-9,
                         damping_max=1e16, max_trials=30, floor_relative=1e-7, stall_window=10,
                         push_unresisted=True, rejected_step_fraction=0.5, truncate_tolerated=True)


class FrameStatus(Enum):
    """Outcome of one frame's pose solve."""

    CONVERGED = "converged"
    NOT_CONVERGED = "not converged"
    SEPARATED = "separated"


@dataclass(frozen=True)
class Springs:
    """Soft-tissue restraint per DOF (see :class:`~cosim.core.stage_data.KneeLoading`).

    stiffness : (6,) [N m/rad or N/m]; dead_zone : (6,) half-widths [rad or m];
    neutral : (6,) centre of the dead zone [rad or m].
    """

    stiffness: Array
    dead_zone: Array
    neutral: Array

    @classmethod
    def none(cls) -> "Springs":
        return cls(np.zeros(6), np.zeros(6), np.zeros(6))

    @classmethod
    def of(cls, loading: KneeLoading) -> "Springs":
        return cls(np.asarray(loading.spring_stiffness, float),
                   np.asarray(loading.spring_dead_zone, float),
                   np.asarray(loading.spring_neutral, float))


def spring_force(pose: ArrayLike, springs: Springs) -> tuple[Array, Array]:
    """Generalised soft-tissue force and its (diagonal) stiffness.

    ``Q_j = -k_j sign(x_j) max(|x_j| - w_j, 0)``, ``x = q - q0``; returns ``(Q (6,), ∂Q/∂q (6,))``.
    """
    x = np.asarray(pose, dtype=float) - springs.neutral
    outside = np.abs(x) > springs.dead_zone
    q = -springs.stiffness * np.sign(x) * np.maximum(np.abs(x) - springs.dead_zone, 0.0)
    return q, np.where(outside, -springs.stiffness, 0.0)


@dataclass(frozen=True)
class PoseSolution:
    """One frame's solve.

    pose : (6,) solved pose; contact : the contact at that pose; status : :class:`FrameStatus`;
    converged : the scaled residual met the tolerance; iterations : LM iterations used;
    residual : (6,) unbalanced generalised force on the free DOFs (0 on prescribed ones)
    [N m, N]; residual_norm : its Euclidean norm [N, N m combined].
    """

    pose: Array
    contact: ContactResult
    status: FrameStatus
    converged: bool
    iterations: int
    residual: Array
    residual_norm: float


class _NearSet:
    """The nodes that can touch the femur near a reference pose, for exact culling.

    At a reference pose, the insert's node clusters get the lower bound ``L_c = d(centre) -
    radius`` of their members' distances to the femur; the members of the clusters with
    ``L_c < margin`` get their distances ``d_i`` (both with ``r``, the distance from the femoral
    origin, of the node or of the cluster's farthest point). At a pose moved by ``Δt`` and
    rotations ``Δθ`` from it, no femoral-frame point of a node moves by more than
    ``b = |Δt| + Σ|Δθ| (r + |Δt|)`` and the distance is 1-Lipschitz, so only the members with
    ``d_i < b_i + slack`` can touch (``slack`` covers the distance grid's interpolation error);
    they are returned. The reference is renewed when a far cluster could be within ``slack``
    (``L_c - b_c``), or by a caller (``renew``) that needs a tight ``gap_bound``, a lower bound
    of the distance of every node the last call did not return (loose far from the reference).
    """

    def __init__(self, implant, clusters, margin: float = 1.5e-3, slack: float = 2e-5):
        self.implant, self.clusters, self.margin, self.slack = implant, clusters, margin, slack
        self.ref = None
        self.gap_bound = 0.0

    def _renew(self, q: Array) -> None:
        self.ref = np.array(q, dtype=float)
        m = pose_matrix(q)
        rot, t = m[:3, :3], m[:3, 3]
        c = self.clusters
        dc = np.asarray(self.implant.femoral.signed_distance((c.centres - t) @ rot)[0], float)
        lower = dc - c.radius
        near = lower < self.margin
        self.far_lower = lower[~near]
        self.far_r = np.linalg.norm(c.centres[~near] - t, axis=1) + c.radius[~near]
        self.nodes = c.members(np.flatnonzero(near))
        p = self.implant.insert.node_positions[self.nodes] - t
        self.r = np.linalg.norm(p, axis=1)
        self.d = np.asarray(self.implant.femoral.signed_distance(p @ rot)[0], dtype=float)

    def renew(self, q: ArrayLike) -> float:
        """Renew the reference at ``q``; returns ``gap_bound`` there [m]."""
        self._renew(np.asarray(q, dtype=float))
        self(q)
        return self.gap_bound

    def _moved(self, q: Array) -> tuple[float, float]:
        return (float(np.linalg.norm(q[3:] - self.ref[3:])),
                float(np.abs(q[:3] - self.ref[:3]).sum()))

    def __call__(self, q: Array) -> NDArray[np.int64]:
        q = np.asarray(q, dtype=float)
        if self.ref is None:
            self._renew(q)
        dt, dr = self._moved(q)
        far = (self.far_lower - (dt + dr * (self.far_r + dt))).min(initial=np.inf)
        if far < self.slack:
            self._renew(q)
            dt = dr = 0.0
            far = self.far_lower.min(initial=np.inf)
        gap = self.d - (dt + dr * (self.r + dt))
        keep = gap < self.slack
        self.gap_bound = float(min(gap[~keep].min(initial=np.inf), far))
        return self.nodes[keep]


class InsertContact:
    """The contact of one implant at any pose, for a caller that solves the pose itself (the
    FDK knee of ``cosim.msk.fdk``, which takes it as its tibiofemoral contact).

    ``contact(pose)`` is :func:`~cosim.contact.evaluate_contact` (frictionless, moment about the
    femoral origin); ``contact.with_jacobian(pose)`` adds the analytic ``dQ/dq`` (6, 6) of the
    generalised force (:func:`~cosim.contact.evaluate.contact_state`). Nodes far from the femur
    are culled with the insert's node clusters and the motion bounds of a near set
    (``_NearSet``): exact culling, the same result as without.
    """

    def __init__(self, implant: Implant, settings: ContactSettings | None = None):
        self.implant, self.settings = implant, settings or ContactSettings()
        self._near = _NearSet(implant, node_clusters(implant.insert.node_positions, _CLUSTER_SIZE))

    def with_jacobian(self, pose: ArrayLike) -> tuple[ContactResult, Array]:
        q = np.asarray(pose, dtype=float)
        res, jac = contact_state(self.implant, q, self.settings, jacobian=True,
                                 nodes=self._near(q))
        return res, jac

    def __call__(self, pose: ArrayLike) -> ContactResult:
        q = np.asarray(pose, dtype=float)
        return contact_state(self.implant, q, self.settings, nodes=self._near(q))[0]


def _residual(implant, q, free, applied, springs, settings, slip, clusters=None):
    nodes = clusters(q) if isinstance(clusters, _NearSet) else None
    res, jac = contact_state(implant, q, settings, slip=slip, jacobian=True,
                             clusters=None if nodes is not None else clusters, nodes=nodes)
    qs, ks = spring_force(q, springs)
    r = res.generalised_force + qs + applied
    jac = jac + np.diag(ks)
    return res, r[free], jac[np.ix_(free, free)]


def _seat(implant, q, free, applied, springs, settings, slip, start, clusters=None
          ) -> tuple[float, tuple] | None:
    """Superior position at which the femur, moved along y alone, carries the applied superior
    load, and ``(contact, residual, Jacobian)`` there (:func:`_residual`); None where none is
    found. Out of contact the femur is lowered by the smallest gap (plus ``_TOUCH``; the near
    set renewed where its bound of the culled nodes is the smaller); in contact, a Newton solve
    of the monotone 1-D balance ``f(y) = r_y = 0`` on ``√P``, P the contact's superior force
    and P* = P - f the force that balances the rest: ``y ← y - 2 (P - √(P P*)) / (∂r_y/∂y)``,
    exact where P grows as the square of the depth (a foundation on a curved surface) and
    shorter than a plain Newton step from the shallow side, where P is carried by a few nodes
    (plain Newton there overshot to the step cap and came back; docs/implants.md).
    From the deep side the step is longer than plain Newton's: it can cross the root, or lift
    the femur off where P grows slower than the square of the depth (a linear foundation on a
    flat patch); the lift-off branch and the bracket below then take over.
    ``f`` is a sum of ramps (every node's pressure grows with its penetration); once both
    sides are known, a step outside the bracket is replaced by the bracket's false position
    (secant), and a step that lifted the femur off goes down by the smallest gap. Once in
    contact the femur moves by at most ``_SEAT_RANGE`` (a start far from any seat, e.g. deep
    in the insert at 20 deg adduction, is left to the pose solve)."""
    sup = int(np.flatnonzero(free).tolist().index(_SUPERIOR))
    y = float(q[_SUPERIOR])

    def at(y_t):
        trial = q.copy()
        trial[_SUPERIOR] = y_t
        return _residual(implant, trial, free, applied, springs, settings, slip, clusters)

    def gap_below(y_t, res_t):  # the smallest distance of any node to the femur at y_t [m]
        gap = res_t.min_gap_m
        if not isinstance(clusters, _NearSet):
            return gap
        trial = q.copy()
        trial[_SUPERIOR] = y_t
        if not np.isfinite(gap):  # no node within the near set's margin (a femur flexed
            every = np.arange(implant.insert.n_nodes)  # well above the insert)
            return contact_state(implant, trial, settings, slip=slip, nodes=every)[0].min_gap_m
        if clusters.gap_bound < gap:  # the culled nodes' bound, loose far from the reference
            gap = min(gap, clusters.renew(trial))
        return gap

    state = start
    for _ in range(50):  # lower onto the insert: the vertical gap >= the smallest distance
        if state[0].in_contact:
            break
        gap = gap_below(y, state[0])
        if not np.isfinite(gap):
            return None
        y -= gap + _TOUCH
        state = at(y)
    else:
        return None
    y_ref = y
    lo = hi = None  # (y, f): carrying at least the load (deeper) / less than it
    for _ in range(40):
        res, r, jac = state
        f, slope = float(r[sup]), float(jac[sup, sup])
        if abs(f) <= settings.force_tolerance_N:
            return y, state
        if f >= 0:
            lo = (y, f)
        else:
            hi = (y, f)
        if lo is not None and hi is not None and abs(hi[0] - lo[0]) < 1e-12:
            return y, state
        carried = float(res.generalised_force[_SUPERIOR])  # the contact's force P
        load = carried - f  # the P that balances the rest
        if res.in_contact and slope < 0 and carried > 0 and load > 0:  # Newton on √P
            y_n = y - 2.0 * (carried - np.sqrt(carried * load)) / slope
        elif res.in_contact:
            y_n = y - f / slope if slope < 0 else np.nan
        else:  # lifted off: down by the smallest gap
            y_n = y - (gap_below(y, res) + _TOUCH)
        if lo is not None and hi is not None:
            if not min(lo[0], hi[0]) < y_n < max(lo[0], hi[0]):
                y_n = hi[0] - hi[1] * (hi[0] - lo[0]) / (hi[1] - lo[1])
        elif not np.isfinite(y_n):  # no usable slope on one side only: step by the cap
            y_n = y + (settings.max_step_m if f >= 0 else -settings.max_step_m)
        else:
            y_n = float(np.clip(y_n, y - settings.max_step_m, y + settings.max_step_m))
        y_n = float(np.clip(y_n, y_ref - _SEAT_RANGE, y_ref + _SEAT_RANGE))
        if y_n == y:  # the end of the range, no bracket: a start far from any seat
            return None
        y = y_n
        state = at(y)
    return (y, state) if lo is not None and hi is not None else None


def solve_pose(implant: Implant, pose: ArrayLike, prescribed: ArrayLike,
               applied: ArrayLike, settings: ContactSettings | None = None,
               springs: Springs | None = None, slip: ArrayLike | None = None,
               clusters: NodeClusters | None = None) -> PoseSolution:
    """Solve one frame.

    Parameters
    ----------
    implant : the implant (right-knee form).
    pose : (6,) prescribed DOF values and the initial guess (warm start) of the free ones.
    prescribed : (6,) bool, True where the DOF is fixed to ``pose``.
    applied : (6,) external generalised force on the femur (``KneeLoading.generalised_force``).
    settings : tolerances and contact law.
    springs : soft-tissue springs (default none).
    slip : optional (k, 3) slip per node for friction (see :func:`evaluate_contact`).
    clusters : optional node clusters of the insert (:func:`~cosim.contact.evaluate.
        node_clusters`), built here when not given; pass them when solving many frames.
    """
    settings = settings or ContactSettings()
    springs = springs or Springs.none()
    if clusters is None:
        clusters = node_clusters(implant.insert.node_positions, _CLUSTER_SIZE)
    clusters = _NearSet(implant, clusters)
    q = np.array(pose, dtype=float)
    applied = np.asarray(applied, dtype=float)
    free = ~np.asarray(prescribed, dtype=bool)
    if q.shape != (6,) or free.shape != (6,) or applied.shape != (6,):
        raise InputError("pose, prescribed and applied must each have 6 values", "solve_pose")
    scale = np.where(_ROTATION, settings.moment_tolerance_Nm, settings.force_tolerance_N)[free]
    step_cap = np.where(_ROTATION, settings.max_step_rad, settings.max_step_m)[free]

    res, r, jac = _residual(implant, q, free, applied, springs, settings, slip, clusters)
    sup = int(np.flatnonzero(free).tolist().index(_SUPERIOR)) if free[_SUPERIOR] else -1
    if sup >= 0 and applied[_SUPERIOR] < 0 and (
            not res.in_contact or abs(r[sup]) > 0.2 * abs(applied[_SUPERIOR])):
        seated = _seat(implant, q, free, applied, springs, settings, slip, (res, r, jac),
                       clusters)
        if seated is not None:
            q[_SUPERIOR], (res, r, jac) = seated
    pressed = sup >= 0 and applied[_SUPERIOR] < 0
    stiff = free & _STIFF
    options = replace(_LM, max_iterations=settings.max_iterations)
    lm, spent = None, 0
    if pressed and (free & ~_STIFF).any():
        tries = [lambda: _eliminated_lm(implant, q, free, stiff, applied, springs, settings,
                                        slip, clusters, scale, step_cap, options,
                                        (res, r, jac))]
        if free[_LATERAL] and (free & ~_STIFF & ~_LATERAL_MASK).any():  # a flat valley (a
            # worn groove) traps the LM: follow the force along the DOFs left after ML
            tries.append(lambda: _energy_descent(implant, q, free, applied, springs, settings,
                                                 slip, clusters, scale, step_cap))
        for attempt in tries:
            lm = attempt()
            q_e, res_e, jac_e, _, r_e = lm.value
            if lm.converged:
                q, res, r = q_e, res_e, r_e
                break
            spent += lm.iterations
            if res_e.in_contact and np.max(np.abs(r_e / scale)) < np.max(np.abs(r / scale)):
                q, res, r, jac = q_e, res_e, r_e, jac_e  # go on from the better pose
            lm = None  # then again on every free DOF
    if lm is None:
        def evaluate(x):
            trial = q.copy()
            trial[free] = x
            res_t, r_t, jac_t = _residual(implant, trial, free, applied, springs, settings,
                                          slip, clusters)
            return r_t, (trial, res_t, jac_t)

        lm = levenberg_marquardt(
            evaluate, lambda x, r_x, value: value[2], q[free], scale, step_cap, options,
            admissible=(lambda value: value[1].in_contact) if pressed else None,
            start=(r, (q, res, jac)))
        (q, res, _), r = lm.value, lm.residual
    iterations, rs = lm.iterations + spent, r / scale
    converged = bool(np.max(np.abs(rs), initial=0.0) <= 1.0)
    if not res.in_contact:
        status = FrameStatus.SEPARATED
    else:
        status = FrameStatus.CONVERGED if converged else FrameStatus.NOT_CONVERGED
    full = np.zeros(6)
    full[free] = r
    return PoseSolution(q, res, status, converged, iterations, full, float(np.linalg.norm(r)))


def _eliminated_lm(implant, q, free, stiff, applied, springs, settings, slip, clusters, scale,
                   step_cap, options, start):
    """LM on the soft free DOFs with the stiff ones (superior, adduction) eliminated.

    For every trial ``x`` of the soft DOFs, the stiff ones start from the valley tangent
    ``q_k = q_k0 - J_kk⁻¹ J_ks (x - x0)`` at the last Jacobian's point and are balanced by a
    damped Newton solve (:func:`_balance_stiff`); the LM sees the soft residual there and the
    Schur complement ``J_ss - J_sk J_kk⁻¹ J_ks``. A trial whose soft residual balanced to
    first order with its own Jacobian, ``r_s - J_sk J_kk⁻¹ r_k``, has a scaled cost over
    ``_HOPELESS`` times the current point's is rejected without the balance (the balance would
    have to beat its linearisation by √10 in the residual; a rejected trial costs one
    evaluation instead of its balance's several). Returns the LM result; its ``value`` is
    ``(pose, contact, Jacobian on the free DOFs, balanced, residual on them)``."""
    ks = np.flatnonzero(stiff[free])
    ss = np.flatnonzero(~stiff[free])
    soft = free & ~stiff
    base = {}

    def reduced(q_at, jac, r_at):
        m = np.linalg.lstsq(jac[np.ix_(ks, ks)], jac[np.ix_(ks, ss)], rcond=1e-12)[0]
        base.update(q=q_at, x=q_at[soft].copy(), m=m,
                    cost=float(np.sum((r_at[ss] / scale[ss]) ** 2)))
        return jac[np.ix_(ss, ss)] - jac[np.ix_(ss, ks)] @ m

    def balanced(q_t):
        return _balance_stiff(implant, q_t, free, stiff, ks, applied, springs, settings, slip,
                              clusters, scale[ks], step_cap[ks])

    res, r, jac = start
    q, res, r, jac, ok = balanced(q) if len(ks) else (q, res, r, jac, True)

    def evaluate(x):
        trial = base["q"].copy()
        trial[soft] = x
        trial[stiff] -= base["m"] @ (x - base["x"])
        state = _residual(implant, trial, free, applied, springs, settings, slip, clusters)
        res_t, r_t, jac_t = state
        if res_t.in_contact and len(ks):  # the balanced soft residual, to first order
            guess = (r_t[ss] - jac_t[np.ix_(ss, ks)] @ np.linalg.lstsq(
                jac_t[np.ix_(ks, ks)], r_t[ks], rcond=1e-12)[0]) / scale[ss]
            if guess @ guess > _HOPELESS * base["cost"]:  # rejected without its balance
                return r_t[ss], (trial, res_t, jac_t, False, r_t)
        q_t, res_t, r_t, jac_t, ok_t = _balance_stiff(
            implant, trial, free, stiff, ks, applied, springs, settings, slip, clusters,
            scale[ks], step_cap[ks], start=state)
        return r_t[ss], (q_t, res_t, jac_t, ok_t, r_t)

    return levenberg_marquardt(
        evaluate, lambda x, r_x, value: reduced(value[0], value[2], value[4]), q[soft], scale[ss],
        step_cap[ss], options,
        admissible=lambda value: value[3] and value[1].in_contact,
        start=(r[ss], (q, res, jac, ok, r)))


def _potential(implant, q, res, applied, springs, settings) -> float:
    """Potential energy of a pose [J]: the foundation's ``Σ A_i ∫_0^δi p dδ`` (Simpson's rule:
    exact for the linear law), the springs' ``Σ k dz(q - q0, w)² / 2`` and the loads'
    ``-Q·q``. The contact force is minus its gradient where the femoral and insert normals are
    opposite (the kernel pushes along the insert normal); friction is left out."""
    hit = res.penetration_m > 0
    d, h = res.penetration_m[hit], implant.insert.thickness[hit]
    half, _ = foundation_pressure(0.5 * d, h, settings.aggregate_modulus_Pa, settings.law,
                                  settings.log_strain_limit)
    contact = float(implant.insert.node_areas[hit] @ (d * (4.0 * half + res.pressure_Pa[hit]))
                    / 6.0)
    x = np.asarray(q, dtype=float) - springs.neutral
    over = np.maximum(np.abs(x) - springs.dead_zone, 0.0)
    return contact + 0.5 * float(springs.stiffness @ (over * over)) - float(applied @ q)


def _energy_descent(implant, q, free, applied, springs, settings, slip, clusters, scale,
                    step_cap) -> LeastSquaresResult:
    """Newton on the potential energy, for a frame the eliminated LM leaves in a flat valley.

    On a worn insert the femur can rest in a wear groove whose floor is a ramp: along it the
    force stays nearly constant (a light-load JW frame; docs/implants.md) until the groove's
    end, so ``|r|²`` has a false minimum on the ramp where the LM stops. The residual is the
    generalised force, minus the gradient of the potential energy E (contact, springs, loads),
    and E has no such minimum. Here superior, adduction and medial-lateral translation are
    balanced for every trial (:func:`_balance_stiff`) and the others ``x`` step by
    ``Δx = A K⁺⁻¹ A r``: ``K⁺`` is the symmetric part of ``A K A``, K = -(J_ss - J_sk J_kk⁻¹
    J_ks) the Schur stiffness, A = diag(√(step cap / tolerance)), shifted to eigenvalues of
    at least 1 (Newton where the frame is stable, along the force on a ramp, and always
    ``r·Δx > 0``), within a trust region of at most one step cap per DOF: a step is
    accepted when the energy (:func:`_potential`) falls, the largest scaled residual halves
    (near the solution, where the energy's minimum and r = 0 part by the normals' mismatch) or
    meets the tolerance (even where the energy rose), and the
    region shrinks where the fall is under a quarter of the quadratic model's (an estimate of
    the fall from the work of the force let large steps across a changing contact patch
    cycle). The descent gives up when the region is below ``_MIN_RADIUS`` of a cap: a step
    well below the span of the force tolerance at a light-load frame's AP stiffness (on a
    rough floor every smaller trial was rejected, each halving costing several evaluations;
    docs/contact.md). Returns a :class:`LeastSquaresResult` whose
    ``value`` is ``(pose, contact, Jacobian on the free DOFs, balanced, residual on them)``."""
    stiff = free & (_STIFF | _LATERAL_MASK)
    ks, ss = np.flatnonzero(stiff[free]), np.flatnonzero(~stiff[free])
    soft = free & ~stiff

    def balanced(q_t):
        return _balance_stiff(implant, q_t, free, stiff, ks, applied, springs, settings, slip,
                              clusters, scale[ks], step_cap[ks])

    q, res, r, jac, ok = balanced(q)
    energy = _potential(implant, q, res, applied, springs, settings)
    cap = step_cap[ss]
    a = np.sqrt(cap / scale[ss])  # x = a z: K in z is a K a, the force a r
    its, schur, radius = 0, np.zeros((len(ss), len(ss))), 1.0
    while its < settings.max_iterations and radius > _MIN_RADIUS and not (
            ok and np.max(np.abs(r / scale), initial=0.0) <= 1.0):
        its += 1
        m = np.linalg.lstsq(jac[np.ix_(ks, ks)], jac[np.ix_(ks, ss)], rcond=1e-12)[0]
        schur = jac[np.ix_(ss, ss)] - jac[np.ix_(ss, ks)] @ m
        k = -schur * np.outer(a, a)
        k = 0.5 * (k + k.T)
        k += max(1.0 - float(np.linalg.eigvalsh(k).min()), 0.0) * np.eye(len(ss))
        dz = np.linalg.solve(k, a * r[ss])
        while radius > _MIN_RADIUS:
            dz *= min(1.0, radius / float(np.max(np.abs(a * dz) / cap)))
            dx = a * dz
            trial = q.copy()
            trial[soft] += dx
            trial[stiff] -= m @ dx
            q_t, res_t, r_t, jac_t, ok_t = balanced(trial)
            energy_t = _potential(implant, q_t, res_t, applied, springs, settings)
            fall = energy - energy_t
            model = (a * r[ss]) @ dz - 0.5 * dz @ k @ dz
            size = float(np.max(np.abs(dx) / cap))
            worst = np.max(np.abs(r_t / scale), initial=0.0)
            if ok_t and res_t.in_contact and (fall > 0 or worst <= 1.0 or worst < 0.5 * np.max(
                    np.abs(r / scale), initial=0.0)):
                if fall < 0.25 * model:  # the quadratic model failed: a smaller region
                    radius = 0.5 * size
                elif fall > 0.75 * model and size > 0.99 * radius:
                    radius = min(2.0 * radius, 1.0)
                break
            radius = 0.5 * size
        else:
            break
        q, res, r, jac, ok, energy = q_t, res_t, r_t, jac_t, ok_t, energy_t
    converged = bool(ok and np.max(np.abs(r / scale), initial=0.0) <= 1.0)
    return LeastSquaresResult(q[soft], (q, res, jac, ok, r), r[ss], schur, its, converged)


def _balance_stiff(implant, q, free, stiff, ks, applied, springs, settings, slip, clusters,
                   tolerance, step_cap, max_iterations: int = 12, start=None):
    """Newton on the stiff DOFs alone (the others held) until their scaled residuals are
    below ``_BALANCE_TOLERANCE``, halving a step that does not lower them; returns
    ``(pose, contact, residual, Jacobian, balanced)`` (the last two on the free DOFs).
    ``start``: :func:`_residual` at ``q`` where the caller has it."""
    q = q.copy()
    res, r, jac = (_residual(implant, q, free, applied, springs, settings, slip, clusters)
                   if start is None else start)
    for _ in range(max_iterations):
        rk = r[ks] / tolerance
        if not res.in_contact or np.max(np.abs(rk)) <= _BALANCE_TOLERANCE:
            break
        step = np.linalg.lstsq(jac[np.ix_(ks, ks)], -r[ks], rcond=1e-12)[0]
        step /= max(1.0, float(np.max(np.abs(step) / step_cap)))
        for _ in range(8):
            trial = q.copy()
            trial[stiff] += step
            res_t, r_t, jac_t = _residual(implant, trial, free, applied, springs, settings, slip,
                                          clusters)
            rk_t = r_t[ks] / tolerance
            if res_t.in_contact and rk_t @ rk_t < rk @ rk:
                break
            step *= 0.5
        else:
            break
        q, res, r, jac = trial, res_t, r_t, jac_t
    ok = bool(res.in_contact and np.max(np.abs(r[ks] / tolerance), initial=0.0)
              <= _BALANCE_TOLERANCE)
    return q, res, r, jac, ok


def _badness(sol: PoseSolution, settings: ContactSettings, free) -> float:
    scale = np.where(_ROTATION, settings.moment_tolerance_Nm, settings.force_tolerance_N)
    return float(np.max(np.abs(sol.residual[free]) / scale[free], initial=0.0))


def _dish_bounds(insert) -> tuple[float, float]:
    """``(lift, tilt)``: the articular relief ``h = max y - min y`` of the insert's articular
    nodes (at least ``_MIN_RELIEF``, for flat inserts) [m] and ``arcsin(min(1, h / w))`` [rad],
    ``w`` their largest ``|z|``. A femur raised above the loading's pose by more than ``h``, or
    turned in adduction from it by more than the tilt that moves a condyle at ``w`` by ``h``,
    has left the dish (e.g. perched on the central eminence): no equilibrium of the joint the
    loading describes."""
    art = insert.node_positions
    relief = max(float(np.ptp(art[:, 1])), _MIN_RELIEF)
    return relief, float(np.arcsin(min(1.0, relief / float(np.abs(art[:, 2]).max()))))


def _off_dish(q: Array, q_loading: Array, bounds: tuple[float, float], free) -> bool:
    lift, tilt = bounds
    return bool(free[_SUPERIOR] and q[_SUPERIOR] - q_loading[_SUPERIOR] > lift
                or free[_ADDUCTION] and abs(q[_ADDUCTION] - q_loading[_ADDUCTION]) > tilt)


def _solve_frames(implant, loading, settings, slips, n_substeps: int = 4, progress=None,
                  guesses=None):
    """Frame by frame, warm-started from the last converged frame's pose plus the change of the
    loading's own free-DOF values since that frame (zero where the loading holds them constant;
    for an FDK cycle, the FDK's solved motion), or from ``guesses[i]`` ((n, 6) poses in the
    loading's frame) where given, and from the former where that fails; a failed frame's pose
    is no warm start. After two consecutive converged frames in contact, a free superior DOF
    also goes on by its own solved change over the last frame: flexion about a fitted axis
    that is not the condyles' centre of curvature raises or lowers the femur every frame (DM),
    which the seat had to find again every stance frame. A frame that stalls in contact inside
    the dish is solved once more from its stalled pose (a fresh Jacobian and damping: far
    cheaper than the path following; docs/contact.md). A frame that still fails is
    re-approached in ``n_substeps`` load / motion increments from the last converged frame
    (path following; before any, from a tenth of its load), then restarted from the loading's
    own initial guess; the best of the tries is kept. A pose whose superior or adduction DOF
    has left the insert's dish (:func:`_dish_bounds`, measured from the loading's pose) is
    never accepted: it counts as not converged, and a try inside the dish is preferred."""
    springs = Springs.of(loading)
    clusters = node_clusters(implant.insert.node_positions, _CLUSTER_SIZE)
    free = ~loading.prescribed
    pose, gen = np.asarray(loading.pose, float), np.asarray(loading.generalised_force, float)
    bounds = _dish_bounds(implant.insert)

    def solve(q_prescribed, guess, applied, i):  # frame i's solve from guess
        q0 = np.array(q_prescribed, dtype=float)
        q0[free] = guess[free]
        slip = None if slips is None else slips[i]
        sol = solve_pose(implant, q0, loading.prescribed, applied, settings, springs, slip,
                         clusters)
        if sol.converged and _off_dish(sol.pose, pose[i], bounds, free):
            log.info("frame %d: a pose off the dish (superior %+.1f mm, adduction %+.1f deg "
                     "from the loading's) is not accepted", i,
                     1e3 * (sol.pose[_SUPERIOR] - pose[i, _SUPERIOR]),
                     np.degrees(sol.pose[_ADDUCTION] - pose[i, _ADDUCTION]))
            sol = replace(sol, converged=False, status=FrameStatus.NOT_CONVERGED)
        return sol

    def rank(sol, i):
        return (not sol.converged, _off_dish(sol.pose, pose[i], bounds, free),
                _badness(sol, settings, free))

    seed, last = None, None  # the last frame in contact and converged; the last converged
    out: list[PoseSolution] = []

    def predicted(i):  # the seed's pose moved by the loading's own change since that frame
        if seed is None:
            return pose[0]
        q = out[seed].pose.copy()
        q[free] += pose[i, free] - pose[seed, free]
        if free[_SUPERIOR] and seed == i - 1 and seed >= 1 and (
                out[seed - 1].status is FrameStatus.CONVERGED):  # the superior DOF's trend
            q[_SUPERIOR] += (out[seed].pose[_SUPERIOR] - out[seed - 1].pose[_SUPERIOR]
                             - (pose[seed, _SUPERIOR] - pose[seed - 1, _SUPERIOR]))
        return q

    for i in range(loading.n_frames):
        guess = predicted(i) if guesses is None else guesses[i]
        sol = solve(pose[i], guess, gen[i], i)
        if not sol.converged and guesses is not None:  # then the cycle's own warm start
            sol = min([sol, solve(pose[i], predicted(i), gen[i], i)],
                      key=lambda t: rank(t, i))
        if not sol.converged and sol.contact.in_contact and not _off_dish(
                sol.pose, pose[i], bounds, free):  # a stall: once more from where it stopped
            sol = min([sol, solve(pose[i], sol.pose, gen[i], i)], key=lambda t: rank(t, i))
        if not sol.converged:
            tries = [sol]
            if last is not None:
                sub, q_from, g_from = out[last], pose[last], gen[last]
            else:  # no converged frame yet: ramp the load up from a tenth of it
                sub = solve(pose[i], guess, 0.1 * gen[i], i)
                q_from, g_from = pose[i], 0.1 * gen[i]
            for a in np.linspace(0, 1, n_substeps + 1)[1:]:
                sub = solve((1 - a) * q_from + a * pose[i], sub.pose,
                            (1 - a) * g_from + a * gen[i], i)
            tries.append(sub)
            if not sub.converged:
                tries.append(solve(pose[i], pose[i], gen[i], i))
            sol = min(tries, key=lambda t: rank(t, i))
        if sol.converged:
            last = i
            if sol.status is FrameStatus.CONVERGED:
                seed = i
        out.append(sol)
        if progress is not None:
            progress(1)
    return out


def solve_cycle(implant: Implant, loading: KneeLoading, settings: ContactSettings | None = None,
                progress: Callable[[int], object] | None = None,
                guesses: ArrayLike | None = None) -> tuple[KneeCycle, ContactHistory]:
    """Solve every frame of a loading cycle, warm-starting each from the previous one (moved by
    the loading's own change of the free DOFs between the frames, ``KneeLoading.pose``), or with
    ``guesses`` ((n, 6) femur-in-insert poses, e.g. the ``KneeCycle.pose`` of the same loading
    on a slightly different surface) from those: the free DOFs of frame ``i`` start at
    ``guesses[i]``.

    Returns the tibiofemoral boundary conditions (:class:`~cosim.core.stage_data.KneeCycle`:
    pose, medial / lateral / total compressive force, residual norm and convergence flag per
    frame) and the :class:`~cosim.core.stage_data.ContactHistory` for the wear stage (node
    pressures, slip vectors from ``cosim.core.kinematics.slip_vectors``, areas, peak and mean
    pressure, compartment forces and centres of pressure).

    With ``settings.friction_in_equilibrium`` the cycle is solved a second time with the friction
    traction along the slip directions of the first pass. ``progress(1)`` is called after each
    frame of the first pass (e.g. a progress bar's ``update``).
    """
    settings = settings or ContactSettings()
    insert = implant.insert
    solved = _rig_implant(implant, loading)  # the implant the pose refers to
    if guesses is not None:
        guesses = np.asarray(guesses, dtype=float)
        if guesses.shape != (loading.n_frames, 6):
            raise InputError(f"guesses must be ({loading.n_frames}, 6), got {guesses.shape}",
                             "solve_cycle")
        guesses = _rig_poses(loading, guesses)
    sols = _solve_frames(solved, loading, settings, None, progress=progress, guesses=guesses)
    if settings.friction_in_equilibrium and settings.friction_coefficient > 0:
        slip = slip_vectors(pose_matrices(np.array([s.pose for s in sols])),
                            solved.insert.node_positions, solved.insert.node_normals)
        sols = _solve_frames(solved, loading, settings, slip)
    poses = np.array([s.pose for s in sols])
    femur_pose = pose_matrices(poses)
    contacts = [s.contact for s in sols]
    force_medial = np.array([c.force_medial_N for c in contacts])
    force_lateral = np.array([c.force_lateral_N for c in contacts])
    force_total = np.array([c.force_total_N for c in contacts])
    centres = np.array([c.centre_of_pressure_m for c in contacts])
    if loading.placed:  # back to the insert frame: the component in the insert
        tray_m_insert, carriage_m_femoral = _placements(loading)
        insert_m_tray = inverse_transform(tray_m_insert)
        femur_pose = insert_m_tray @ femur_pose @ carriage_m_femoral
        poses = pose_from_matrices(femur_pose)
        r = insert_m_tray[:3, :3]
        comp = np.array([c.compartment_force_N for c in contacts]) @ r.T  # (n, 2, 3)
        force_medial, force_lateral = comp[:, 0, 1], comp[:, 1, 1]
        force_total = force_medial + force_lateral
        centres = centres @ r.T + insert_m_tray[:3, 3]
    slip = slip_vectors(femur_pose, insert.node_positions, insert.node_normals)
    converged = np.array([s.converged for s in sols])
    n_bad = int((~converged).sum())
    if n_bad:
        log.warning("%s: %d of %d frames did not converge", loading.source or "cycle", n_bad,
                    len(sols))
    cycle = KneeCycle(
        time_s=np.asarray(loading.time_s, dtype=float), pose=poses,
        force_medial_N=force_medial, force_lateral_N=force_lateral, force_total_N=force_total,
        patellofemoral_force_N=np.zeros(len(sols)),
        residual=np.array([s.residual_norm for s in sols]), converged=converged,
        source=f"contact:{loading.source}" if loading.source else "contact",
    )
    pressure = np.array([c.pressure_Pa for c in contacts])
    history = ContactHistory(
        time_s=np.asarray(loading.time_s, dtype=float), femur_pose=femur_pose,
        pressure_Pa=pressure, slip_m=slip,
        contact_area_m2=np.array([c.contact_area_m2 for c in contacts]),
        peak_pressure_Pa=np.array([c.peak_pressure_Pa for c in contacts]),
        mean_pressure_Pa=np.array([c.mean_pressure_Pa for c in contacts]),
        force_medial_N=cycle.force_medial_N, force_lateral_N=cycle.force_lateral_N,
        centre_of_pressure_m=centres,
        friction_coefficient=settings.friction_coefficient,
        compartment_contact_area_m2=np.stack(
            [((pressure > 0) * insert.node_areas)[:, insert.compartment == c].sum(axis=1)
             for c in (MEDIAL, LATERAL)], axis=1),
    )
    return cycle, history


def _placements(loading: KneeLoading) -> tuple[Array, Array]:
    """``(tray_M_insert, carriage_M_femoral)`` of a loading, identity where not given."""
    return (np.eye(4) if loading.tray_M_insert is None else np.asarray(loading.tray_M_insert),
            np.eye(4) if loading.carriage_M_femoral is None
            else np.asarray(loading.carriage_M_femoral))


def _rig_poses(loading: KneeLoading, poses: Array) -> Array:
    """Femur-in-insert poses (n, 6) in the frames of the loading's pose (the inverse of the
    report's ``insert_M_femur = tray_M_insert⁻¹ · tray_M_carriage · carriage_M_femoral``)."""
    if not loading.placed:
        return poses
    tray_m_insert, carriage_m_femoral = _placements(loading)
    return pose_from_matrices(tray_m_insert @ pose_matrices(poses)
                              @ inverse_transform(carriage_m_femoral))


def _rig_implant(implant: Implant, loading: KneeLoading) -> Implant:
    """The implant in the frames of the loading's pose: itself, or placed in a simulator."""
    if not loading.placed:
        return implant
    return placed_implant(implant, *_placements(loading))
