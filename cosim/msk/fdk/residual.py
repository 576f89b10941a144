"""The FDK knee's residual: the workspace :class:`FdkKnee` that evaluates, at one knee state,
the unbalanced generalised forces on the solved unknowns and the muscle recruitment.

Residual on the secondary DOFs, conjugate to the pose (femur in insert) coordinates::

    r(s) = S tau_tf(q(s); F, L(s)) - Q_c(s) - Q_reg(s)

with ``tau_tf`` the tibiofemoral rows of ``pinocchio.rnea`` under the ground reaction, the
muscle tensions ``F`` and the ligament tensions ``L(s)`` applied as external wrenches,
``S = TIBIOFEMORAL_SIGN``, ``Q_c`` the contact's generalised force on the femur and ``Q_reg`` the
regularising spring towards the neutral pose; with a free patella the reduced residuals
``(dq/dz)^T tau`` add the patellar rows (see :mod:`cosim.msk.fdk`).
"""

import time
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from cosim.core.errors import InputError
from cosim.implant.patella import PatellarButton, TrochlearGroove, fit_trochlea
from cosim.msk.fdk.path_hessians import patella_point_hessian, segment_length_hessian
from cosim.msk.fdk.result import Evaluation
from cosim.msk.fdk.settings import (
    ROTATIONAL,
    SECONDARY,
    DifferentiableContact,
    FdkSettings,
    PatellofemoralContact,
    TibiofemoralContact,
)
from cosim.msk.fdk.stiffness import (
    KneeFrames,
    actuated_jacobians,
    recruited_force_derivative,
    rest_jacobian,
)
from cosim.msk.knee_cycle import compartment_centroids
from cosim.msk.ligaments import PlacedLigaments, ligament_state
from cosim.msk.model import (
    TIBIOFEMORAL_SIGN,
    LowerLimbModel,
    tendon_coordinates,
    tendon_patella_q,
    tibiofemoral_q,
    with_patellar_tendon,
)
from cosim.msk.model_description import ModelDescription, load_model_description
from cosim.msk.muscles.geometry import muscle_geometry, muscle_joint_forces
from cosim.msk.recruitment.optimisation import FrameSolution, StaticOptimisation

__all__ = ["FdkKnee", "HeldTensions", "Linearisation", "LinearisedContact",
           "LinearisedPatellofemoral", "RecruitedTensions", "joint_line_height",
           "patellar_geometry", "quadriceps_preload"]


@dataclass(frozen=True)
class LinearisedContact:
    """The tibiofemoral contact near a pose where it was evaluated with its Jacobian: the
    expanded ``generalised_force`` (6,) [N m, N]; the compartment forces are those at the
    expansion point (a Jacobian column needs only the generalised force)."""

    at: Any
    generalised_force: NDArray[np.float64]

    @property
    def force_medial_N(self) -> float:
        return self.at.force_medial_N

    @property
    def force_lateral_N(self) -> float:
        return self.at.force_lateral_N

    @property
    def force_total_N(self) -> float:
        return self.at.force_total_N


@dataclass(frozen=True)
class LinearisedPatellofemoral:
    """The patellofemoral contact near a patella pose where it was evaluated with its
    ``stiffness``: the wrench expanded to first order in the patella's rigid motion,
    ``(M, F) + K (theta, u)`` (:func:`cosim.contact.patellofemoral.patella_stiffness`
    convention); the contact's force magnitude is the expanded force's."""

    at: Any
    force_N: NDArray[np.float64]
    moment_Nm: NDArray[np.float64]

    @property
    def force_total_N(self) -> float:
        return float(np.linalg.norm(self.force_N))


@dataclass(frozen=True)
class Linearisation:
    """What the joint solve (:mod:`cosim.msk.fdk.joint`) needs at one knee state: the
    residual without recruited tensions and its exact dependence on them, and the actuated
    DOFs' recruitment problem there.

    Attributes
    ----------
    z : the state (11,) or (6,).
    passive : :class:`Evaluation` with no recruited tension (the fixed ones act).
    residual_per_N : (n, m) ``dr/dF``: the residual with tensions ``F`` is
        ``passive.residual + residual_per_N F`` exactly (ideal muscles: the tensions enter the
        RNEA as external wrenches, linearly) [m or -].
    moment_arms : (k, m) of the actuated DOFs [m or -] and ``tau`` (k,) the generalised forces
        they balance [N m or N] (:meth:`FdkKnee.recruit`'s problem).
    loads : the state's passive loads (for :meth:`FdkKnee.evaluation_with`).
    """

    z: NDArray[np.float64]
    passive: Evaluation
    residual_per_N: NDArray[np.float64]
    moment_arms: NDArray[np.float64]
    tau: NDArray[np.float64]
    loads: tuple

    def residual_with(self, force) -> NDArray[np.float64]:
        """The residual (n,) with the recruited tensions ``force`` (m,) [N]:
        ``passive.residual + residual_per_N F``."""
        return self.passive.residual + self.residual_per_N @ force


def _expanded_pf(c0, m0: NDArray[np.float64], m: NDArray[np.float64]) -> LinearisedPatellofemoral:
    """:class:`LinearisedPatellofemoral` of the result ``c0`` at the pose ``m0`` (4, 4), at the
    nearby pose ``m``: rotation ``theta = vee(R R0^T - I)`` (first order), translation
    ``u = t - t0``."""
    d = m[:3, :3] @ m0[:3, :3].T
    theta = 0.5 * np.array([d[2, 1] - d[1, 2], d[0, 2] - d[2, 0], d[1, 0] - d[0, 1]])
    w = np.r_[c0.moment_Nm, c0.force_N] + c0.stiffness @ np.r_[theta, m[:3, 3] - m0[:3, 3]]
    return LinearisedPatellofemoral(c0, w[3:], w[:3])


def patellar_geometry(description: ModelDescription | None = None,
                      button: PatellarButton | None = None,
                      **fit) -> tuple[PatellarButton, TrochlearGroove]:
    """The default patellar button and the trochlear groove fitted to a model's held track
    (:func:`cosim.implant.fit_trochlea`; ``fit`` passes its keyword arguments), for the generic
    description by default: the groove is implant geometry and, like the implant, not scaled
    with the subject."""
    d = description if description is not None else load_model_description()
    b = button if button is not None else PatellarButton()
    return b, fit_trochlea(b, d.patella_inferior_pole_m, d.patella_flexion_ratio, **fit)



def quadriceps_preload(lm: LowerLimbModel, total_N: float) -> NDArray[np.float64]:
    """(m,) tensions of the muscles with a path point on the patella (the quadriceps), sharing
    ``total_N`` in proportion to their maximum isometric forces [N]."""
    pat = lm.joint_ids["patellofemoral"]
    quad = np.zeros(lm.n_muscles, dtype=bool)
    quad[lm.segment_muscle[lm.point_joint[lm.segment_from] == pat]] = True
    quad[lm.segment_muscle[lm.point_joint[lm.segment_to] == pat]] = True
    f = np.where(quad, lm.max_force_N, 0.0)
    return float(total_N) * f / f.sum()



def joint_line_height(implant) -> float:
    """Height of the tibial articular surface below the flexion axis at the neutral pose [m]:
    the mean height of the compartment centres (area centroids of the articular nodes) in the
    insert frame less the neutral pose's superior offset (negative)."""
    centres = compartment_centroids(implant.insert)
    return float(centres[:, 1].mean() - np.asarray(implant.neutral_pose, dtype=float)[4])


@dataclass(frozen=True)
class _PatellarSegments:
    """Muscle path segments between the patella and a body the FDK unknowns do not move:
    ``muscle`` (k,), the patellar end ``patella_point`` (k, 3) in the patella frame [m], the
    other end's joint ``fixed_joint`` (k,) and point ``fixed_point`` (k, 3) in its frame [m]."""

    muscle: NDArray[np.int64]
    patella_point: NDArray[np.float64]
    fixed_joint: NDArray[np.int64]
    fixed_point: NDArray[np.float64]


def _patellar_segments(lm: LowerLimbModel) -> _PatellarSegments:
    """The free-patella model's :class:`_PatellarSegments`; raises :class:`InputError` for a
    segment from the patella to the shank or foot (moved by the pose: not in the quadriceps'
    tension part, :meth:`FdkKnee.tension_part`) or a wrapping one."""
    model, pat = lm.model, lm.joint_ids["patellofemoral"]
    tib, moved = lm.joint_ids["tibiofemoral"], set()
    for j in range(1, model.njoints):  # the tibiofemoral joint and what hangs from it
        if j == tib or model.parents[j] in moved:
            moved.add(j)
    ja, jb = lm.point_joint[lm.segment_from], lm.point_joint[lm.segment_to]
    wrapped = {w.segment for w in lm.wraps}
    rows = []
    for k, (a, b) in enumerate(zip(ja, jb, strict=True)):
        if (a == pat) == (b == pat):
            continue
        other = b if a == pat else a
        if other in moved or k in wrapped:
            raise InputError(f"muscle {lm.muscle_names[lm.segment_muscle[k]]!r}: a path segment "
                             "from the patella to the shank, or wrapping, is not supported with "
                             "a free patella", f"{lm.description.source} (patellar segments)")
        ends = (lm.segment_from[k], lm.segment_to[k])
        pat_end, fixed_end = ends if a == pat else ends[::-1]
        rows.append((lm.segment_muscle[k], lm.point_local[pat_end], other,
                     lm.point_local[fixed_end]))
    muscle, point, joint, fixed = zip(*rows, strict=True) if rows else ((), (), (), ())
    return _PatellarSegments(np.array(muscle, dtype=np.int64),
                             np.array(point, dtype=float).reshape(-1, 3),
                             np.array(joint, dtype=np.int64),
                             np.array(fixed, dtype=float).reshape(-1, 3))


_CONTACT_MEMO = 4  # tibiofemoral contacts with their stiffness kept, by pose
_PF_MEMO = 8  # patellofemoral contact results and their parts of dr/dz kept, by state


def _kept(memo: dict, key, value, size: int):
    """``value``, stored under ``key`` in the insertion-ordered ``memo``, whose oldest entries
    beyond ``size`` are dropped."""
    memo[key] = value
    if len(memo) > size:
        del memo[next(iter(memo))]
    return value


class _Timer:
    def __init__(self):
        self.t = {"contact": 0.0, "contact_pf": 0.0, "ligaments": 0.0, "recruitment": 0.0,
                  "dynamics": 0.0}

    def add(self, key: str, t0: float) -> float:
        t1 = time.perf_counter()
        self.t[key] += t1 - t0
        return t1



@dataclass(frozen=True, eq=False)
class HeldTensions:
    """``z -> knee.evaluate(*args, z, force)``: a frame's residual with the recruited tensions
    held (:meth:`FdkKnee.held`), which :meth:`FdkKnee.fresh_jacobian` differentiates
    analytically."""

    knee: "FdkKnee"
    args: tuple
    force: NDArray[np.float64] | None

    def __call__(self, z) -> Evaluation:
        return self.knee.evaluate(*self.args, z, self.force)


@dataclass(frozen=True, eq=False)
class RecruitedTensions:
    """``z -> knee.recruit_and_evaluate(*args, z)``: a frame's residual with the recruitment
    re-solved at every state (the coupled fallback; the evaluation carries its
    ``recruitment``), which :meth:`FdkKnee.fresh_jacobian` differentiates analytically."""

    knee: "FdkKnee"
    args: tuple

    def __call__(self, z) -> Evaluation:
        so, ev = self.knee.recruit_and_evaluate(*self.args, z)
        return replace(ev, recruitment=so)


class FdkKnee:
    """Workspace of the FDK solve for one model, ligament set and contact model.

    The unknowns of a frame are ``z``: the pose (6,) (flexion prescribed, ``SECONDARY`` solved)
    and, with a patellofemoral contact, the five patellar coordinates ``xi`` (z[6:11], see
    :func:`cosim.msk.model.tendon_patella_q`).

    Parameters
    ----------
    lm : the model (built with the implant's neutral pose); with ``patellofemoral`` it is
        turned into the free-patella model (:func:`cosim.msk.model.with_patellar_tendon`).
    contact : :class:`~cosim.msk.fdk.TibiofemoralContact` on the current insert.
    ligaments : placed bundles.
    settings : :class:`~cosim.msk.fdk.FdkSettings`.
    recruitment : the static optimisation of the actuated DOFs
        (:class:`~cosim.msk.recruitment.optimisation.StaticOptimisation`; None without muscles).
    actuated : (k,) indices of the actuated coordinates.
    patellofemoral : :class:`~cosim.msk.fdk.PatellofemoralContact` (None: the held patellar
        track).
    fixed_muscle_force : (m,) muscle tensions applied when there is no recruitment [N]
        (default zero; e.g. a quadriceps pre-load of a passive sweep).
    """

    def __init__(self, lm: LowerLimbModel, contact: TibiofemoralContact,
                 ligaments: PlacedLigaments, settings: FdkSettings,
                 recruitment: StaticOptimisation | None,
                 actuated: NDArray[np.int64],
                 patellofemoral: PatellofemoralContact | None = None,
                 fixed_muscle_force: NDArray | None = None):
        if patellofemoral is not None:
            lm = with_patellar_tendon(lm)
        self.lm, self.contact, self.ligaments, self.settings = lm, contact, ligaments, settings
        self.recruitment, self.actuated = recruitment, np.asarray(actuated, dtype=np.int64)
        self.patellofemoral = patellofemoral
        if patellofemoral is not None and settings.quadriceps_tone_N > 0:
            tone = quadriceps_preload(lm, settings.quadriceps_tone_N)
            fixed_muscle_force = tone if fixed_muscle_force is None else fixed_muscle_force + tone
        self.fixed_force = fixed_muscle_force
        self.data = lm.model.createData()
        self.tf = lm.tibiofemoral
        self.pf = lm.patellofemoral
        self.sign = TIBIOFEMORAL_SIGN
        self.neutral = np.asarray(lm.neutral_pose, dtype=float)
        self.timer = _Timer()
        # solver events per cycle: Jacobians formed (differenced, analytic), coupled
        # fallbacks, joint frames handed over to the alternation, frames converged in the
        # residual only
        self.counts = {"differenced_jacobians": 0, "analytic_jacobians": 0,
                       "coupled_fallbacks": 0, "handovers": 0, "unsettled": 0}
        self.jacobian: dict = {}  # LM Jacobian per block (None: all unknowns, "tf", "pf")
        # the muscle tensions each stored Jacobian was formed with (free patella)
        self.jacobian_force: dict = {}
        self._last_contact: tuple | None = None
        self._linear: tuple | None = None  # (pose, result, dQ/dpose) while linearised
        # pose key -> (result, dQ/dpose) of the last few poses: a secant update needs the
        # stiffness at both ends of the step, a line search evaluates points in between
        self._contact_jac: dict = {}
        self._pf_linear: tuple | None = None  # (pose (4, 4), result) while linearised
        # state key -> patellofemoral result of an evaluation there / its part of r and dr/dz
        self._pf_results: dict = {}
        self._pf_parts: dict = {}
        self._pf_stiffness: bool | None = None  # whether the button contact gives it
        self.differentiable = isinstance(contact, DifferentiableContact)
        self._held_xi: tuple = (None, None)
        # knee flexion's position among the actuated DOFs (the contact's flexion moment)
        flex = lm.index(lm.description.joint("tibiofemoral").coordinates[0])
        self._flex_act = np.flatnonzero(self.actuated == flex)
        s = settings
        if self.patella_free:
            self.free = np.r_[SECONDARY, np.arange(6, 11)]
            rot = np.r_[ROTATIONAL, np.ones(5, dtype=bool)]
            model = lm.model
            self._world_M_component = model.jointPlacements[lm.joint_ids["tibiofemoral"]]
            self._hip, self._pat = lm.joint_ids["hip"], lm.joint_ids["patellofemoral"]
            self._tub_joint = lm.joint_ids["tibiofemoral"]
            joint = model.joints[self._pat]
            self._pf_v = np.arange(joint.idx_v, joint.idx_v + joint.nv)
            self._pf_data = model.createData()  # kinematics of the button's part of dr/dz
            self._patellar_segments = _patellar_segments(lm)
        else:
            self.free = SECONDARY
            rot = ROTATIONAL
        self.frames = KneeFrames(lm, self.patella_free)
        self.tol = np.where(rot, s.moment_tolerance_Nm, s.force_tolerance_N)
        self.pose_tol = np.where(rot, s.pose_tolerance_rad, s.pose_tolerance_m)
        self.cap = np.where(rot, s.max_step_rad, s.max_step_m)
        self.fd_step = np.where(rot, s.fd_step_rad, s.fd_step_m)
        self.n_tf = len(SECONDARY)

    @property
    def patella_free(self) -> bool:
        return self.patellofemoral is not None

    @property
    def button_stiffness(self) -> bool:
        """Whether the free patella's contact has been seen to give its ``stiffness`` (False
        before its first evaluation and with the patella held)."""
        return bool(self._pf_stiffness)

    @property
    def secant(self) -> bool:
        """Whether the solves update their Jacobians by the secant rule
        (:meth:`secant_jacobian`): with a differentiable tibiofemoral contact and
        ``FdkSettings.secant_jacobian``; with a free patella only once its contact has been
        seen to give its ``stiffness``. The button's stiffness changes by a node's share
        whenever one of the few nodes in contact (7-9 on the generic swing frames) enters or
        leaves, which a rank-one update cannot follow, so its part of ``dr/dz`` is exact
        (:meth:`patella_part`) like the tibiofemoral contact's. Otherwise every accepted step
        gets a differenced Jacobian, in which both contacts enter through their analytic
        stiffness (:meth:`linearised_contact`, :meth:`linearised_patella`)."""
        return (self.differentiable and self.settings.secant_jacobian
                and (not self.patella_free or bool(self._pf_stiffness)))

    def block(self, block) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(indices into z, rows of r) of a block: None all unknowns, "tf" or "pf"."""
        n = len(self.free)
        rows = {None: np.arange(n), "tf": np.arange(self.n_tf),
                "pf": np.arange(self.n_tf, n)}[block]
        return self.free[rows], rows

    def differenced_jacobian(self, fn, z, r0, block=None, pf_base=None) -> NDArray[np.float64]:
        """dr/dz of a block by forward differences of ``fn`` (state -> :class:`Evaluation`)
        from ``r0 = fn(z).residual``; the tibiofemoral contact enters through its analytic
        Jacobian where it has one (:meth:`linearised_contact`), and so does the patellofemoral
        one, given its result ``pf_base`` at ``z`` (:meth:`linearised_patella`). Counted in
        ``counts["differenced_jacobians"]``."""
        var, rows = self.block(block)
        h = self.fd_step[rows]
        jac = np.zeros((len(rows), len(rows)))
        self.counts["differenced_jacobians"] += 1
        with self.linearised_contact(z[:6]), self.linearised_patella(pf_base):
            for j in range(len(rows)):
                p = z.copy()
                p[var[j]] += h[j]
                jac[:, j] = (fn(p).residual[rows] - r0[rows]) / h[j]
        return jac

    def held(self, args, force) -> "HeldTensions":
        """The residual of the frame ``args = (q_frame, v, a, grf)`` as a function of the
        state with the recruited tensions ``force`` (m,) [N] held (None: none recruited)."""
        return HeldTensions(self, tuple(args), force)

    def analytic_jacobian(self, q_frame, v, a, grf, z, force, block=None) -> NDArray | None:
        """dr/dz of a block at the state ``z`` with the recruited tensions ``force`` held,
        analytic (:mod:`cosim.msk.fdk.stiffness` plus the contacts' part,
        :meth:`contact_rows`); None where it is not covered (a tibiofemoral contact without its
        Jacobian, or a path or contact that module lists)."""
        if not self.differentiable:
            return None
        rest = rest_jacobian(self, q_frame, v, a, grf, z, force)
        if rest is None:
            return None
        var, rows = self.block(block)
        return rest[np.ix_(self.free[rows], var)] + self.contact_rows(z, var, rows)

    def actuated_jacobians(self, q_frame, v, a, grf, z) -> tuple[NDArray, NDArray] | None:
        """The z-derivatives (over all state coordinates) of :meth:`linearise`'s ``tau`` (k,)
        and ``moment_arms`` (k, m): ``dtau/dz`` (k, nz) and ``d(moment arms)/dz`` (k, m, nz)
        (:func:`cosim.msk.fdk.stiffness.actuated_jacobians`), for a recruitment's sensitivity
        to the pose; None where not covered."""
        if not self.differentiable:
            return None
        return actuated_jacobians(self, q_frame, v, a, grf, z)

    def recruited(self, args) -> "RecruitedTensions":
        """The residual of the frame ``args = (q_frame, v, a, grf)`` as a function of the
        state with the recruitment re-solved there (the coupled fallback's)."""
        return RecruitedTensions(self, tuple(args))

    def recruited_jacobian(self, q_frame, v, a, grf, z, block=None) -> NDArray | None:
        """dr/dz of a block of ``r(z, F_SO(z))``, the residual with the recruitment at the
        state: the held-tension Jacobian at the recruited tensions (:meth:`analytic_jacobian`)
        plus ``(dr/dF) dF_SO/dz`` (``dr/dF`` exact, :meth:`linearise`; ``dF_SO/dz`` the
        recruitment's sensitivity with its active set held,
        :func:`cosim.msk.fdk.stiffness.recruited_force_derivative`, from
        :meth:`actuated_jacobians`); None where not covered (or the cubed criterion)."""
        if not self.differentiable or self.recruitment is None:
            return None
        lin = self.linearise(q_frame, v, a, grf, z)
        sol = self.recruitment.solve(lin.moment_arms, lin.tau)
        if not sol.success:
            return None
        held = self.analytic_jacobian(q_frame, v, a, grf, z, sol.force_N, block)
        act = None if held is None else self.actuated_jacobians(q_frame, v, a, grf, z)
        if act is None:
            return None
        d_force = recruited_force_derivative(self.recruitment, sol, lin.moment_arms, act[1],
                                             act[0])
        if d_force is None:
            return None
        var, rows = self.block(block)
        return held + lin.residual_per_N[rows] @ d_force[:, var]

    def fresh_jacobian(self, fn, z, r0, block=None, pf_base=None) -> NDArray[np.float64]:
        """A new dr/dz of a block at ``z`` (arguments as :meth:`differenced_jacobian`'s):
        analytic, counted in ``counts["analytic_jacobians"]``, where ``fn`` holds the tensions
        of a frame (:meth:`held`: :meth:`analytic_jacobian`) or re-solves its recruitment
        (:meth:`recruited`: :meth:`recruited_jacobian`) and it is covered; else differenced."""
        jac = None
        if isinstance(fn, HeldTensions) and fn.knee is self:
            jac = self.analytic_jacobian(*fn.args, z, fn.force, block)
        elif isinstance(fn, RecruitedTensions) and fn.knee is self:
            jac = self.recruited_jacobian(*fn.args, z, block)
        if jac is not None:
            self.counts["analytic_jacobians"] += 1
            return jac
        return self.differenced_jacobian(fn, z, r0, block, pf_base)

    # -- the patella ----------------------------------------------------------------------
    def held_xi(self, flexion: float) -> NDArray[np.float64]:
        """(5,) patellar coordinates of the held track at a knee flexion, neutral secondary
        tibiofemoral pose: the initial guess and the regularisation's reference."""
        key = float(flexion)
        if self._held_xi[0] != key:
            pose = self.neutral.copy()
            pose[0] = key
            self._held_xi = (key, tendon_coordinates(self.lm, pose,
                                                     self.lm.held_patella([key]))[0])
        return self._held_xi[1]

    def initial(self, previous_z, flexion: float) -> NDArray[np.float64]:
        """Start of a frame at ``flexion`` from the previous solution (the patella moved along
        the held track by the flexion increment)."""
        z = np.array(previous_z, dtype=float)
        if self.patella_free:
            z[6:] += self.held_xi(flexion) - self.held_xi(z[0])
        z[0] = flexion
        return z

    # -- one evaluation -------------------------------------------------------------------
    def configuration(self, q_frame, z) -> tuple[NDArray[np.float64], tuple | None]:
        """The model's configuration ``q`` (nq,) of the frame ``q_frame`` at the state ``z``
        and, with a free patella, the maps ``(dq_pf/dxi, dq_pf/dpose)`` of
        :func:`cosim.msk.model.tendon_patella_q` (None held)."""
        q = np.array(q_frame)
        q[self.tf] = tibiofemoral_q(z[:6])
        maps = None
        if self.patella_free:
            q_pf, dxi, dpose = tendon_patella_q(self.lm, z[:6], z[6:11], derivatives=True)
            q[self.pf] = q_pf[0]
            maps = (dxi[0], dpose[0])
        return q, maps

    def _tf_contact(self, pose):
        if self._linear is not None:
            base, c0, jac = self._linear
            if not np.array_equal(pose, base):
                return LinearisedContact(c0, c0.generalised_force + jac @ (pose - base))
        if self.differentiable and self.settings.secant_jacobian:
            # the secant Jacobian of an accepted point needs the stiffness there: evaluating
            # it with every state costs about as much as the contact alone
            return self._with_jacobian(pose)[0]
        key = pose.tobytes()
        if self._last_contact is not None and self._last_contact[0] == key:
            return self._last_contact[1]
        c = self.contact(pose)
        self._last_contact = (key, c)
        return c

    @contextmanager
    def linearised_contact(self, pose):
        """Within the block, the tibiofemoral contact away from ``pose`` is its first-order
        expansion ``Q(pose) + dQ/dpose (p - pose)`` from the contact's analytic Jacobian (a
        :class:`DifferentiableContact`; otherwise the contact itself is evaluated)."""
        if not self.differentiable:
            yield
            return
        base = np.ascontiguousarray(pose, dtype=float)
        c0, jac = self.contact_jacobian(base)
        self._linear = (base, c0, jac)
        try:
            yield
        finally:
            self._linear = None

    @contextmanager
    def linearised_patella(self, pf_base):
        """Within the block, the patellofemoral contact away from the patella pose of
        ``pf_base`` (an evaluated state's result, with its ``stiffness``) is its first-order
        expansion (:class:`LinearisedPatellofemoral`); without a stiffness (a contact that
        gives none, e.g. a test double) the contact itself is evaluated."""
        if pf_base is None or getattr(pf_base, "stiffness", None) is None:
            yield
            return
        self._pf_linear = (np.asarray(pf_base.femur_M_patella, dtype=float), pf_base)
        try:
            yield
        finally:
            self._pf_linear = None

    def contact_jacobian(self, pose):
        """The tibiofemoral contact at ``pose`` and its analytic ``dQ/dpose`` (6, 6) (a
        :class:`DifferentiableContact`), memoised on the pose."""
        t0 = time.perf_counter()
        out = self._with_jacobian(pose)
        self.timer.add("contact", t0)
        return out

    def _with_jacobian(self, pose):
        base = np.ascontiguousarray(pose, dtype=float)
        key = base.tobytes()
        hit = self._contact_jac.get(key)
        if hit is None:
            c, jac = self.contact.with_jacobian(base)
            hit = _kept(self._contact_jac, key, (c, np.asarray(jac, dtype=float)), _CONTACT_MEMO)
        self._last_contact = (key, hit[0])
        return hit

    def contact_rows(self, z, var, rows) -> NDArray[np.float64]:
        """The contacts' part of ``dr/dz`` (rows ``rows`` of the residual, columns the
        unknowns ``var`` of z): the tibiofemoral ``-dQ_c/dpose`` on the tibiofemoral rows and
        pose columns, zero elsewhere; with a free patella whose contact gives its stiffness,
        plus the button's ``-A^T K A`` (:meth:`patella_part`)."""
        _, jac = self.contact_jacobian(z[:6])
        out = np.zeros((len(rows), len(var)))
        tf, pose = rows < self.n_tf, var < 6
        out[np.ix_(tf, pose)] = -jac[np.ix_(SECONDARY[rows[tf]], var[pose])]
        if self.patella_free and self._pf_stiffness:
            out += self.patella_part(z)[1][np.ix_(self.free[rows], var)]
        return out

    def patella_part(self, z) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The button contact's part of the residual over all eleven state coordinates and its
        exact stiffness part (a contact that gives its ``stiffness``), memoised on ``z``::

            r_pf = -A^T w,    dr_pf/dz = -A^T K A (+ the smooth -(dA/dz)^T w, left to the
                                                    secant update)

        with ``w = (M, F)`` the femur's wrench on the patella (femoral-component frame, moment
        about the patella origin), ``K = dw/d(theta, u)`` its stiffness and
        ``A = d(theta, u)/dz`` (6, 11) the patella's rigid motion in the component frame:
        ``[R w_l; R v_l] dq_pf/dz`` from the patellofemoral joint's local Jacobian (angular
        ``w_l``, linear ``v_l``; the femur carries both the component and the joint, so only
        ``q_pf`` moves one against the other), ``R`` the patella's rotation in the component
        frame and ``dq_pf/dz`` of :func:`cosim.msk.model.tendon_patella_q`. The virtual work
        of ``w`` is ``w . A dz``, and the RNEA applies it as an external wrench, hence the
        minus sign. Returns (r_pf (11,) [N m or N], dr_pf/dz (11, 11))."""
        z = np.ascontiguousarray(z, dtype=float)
        key = z.tobytes()
        part = self._pf_parts.get(key)
        if part is not None:
            return part
        lm, data = self.lm, self._pf_data
        q = lm.neutral_q()
        res, q[self.pf], (dxi, dpose) = self._pf_state(z, key)
        jac = pin.computeJointJacobian(lm.model, data, q, self._pat)[:, self._pf_v]
        rot = np.asarray(res.femur_M_patella, dtype=float)[:3, :3]
        a = np.r_[rot @ jac[3:], rot @ jac[:3]] @ np.c_[dpose, dxi]
        w = np.r_[np.asarray(res.moment_Nm, dtype=float), np.asarray(res.force_N, dtype=float)]
        return _kept(self._pf_parts, key, (-a.T @ w, -a.T @ np.asarray(res.stiffness) @ a),
                     _PF_MEMO)

    def _pf_state(self, z, key):
        """The patellofemoral result, ``q_pf`` and its maps at the state ``z`` (11,) (key: its
        bytes): an evaluated state's, else the contact at the state's kinematics."""
        hit = self._pf_results.get(key)
        if hit is not None:
            return hit
        lm, data = self.lm, self._pf_data
        q = lm.neutral_q()
        q_pf, dxi, dpose = tendon_patella_q(lm, z[:6], z[6:11], derivatives=True)
        q[self.pf] = q_pf[0]
        pin.forwardKinematics(lm.model, data, q)
        o_m_c = data.oMi[self._hip] * self._world_M_component
        res = self.patellofemoral((o_m_c.inverse() * data.oMi[self._pat]).homogeneous)
        return res, q_pf[0], (dxi[0], dpose[0])

    def pf_result(self, z):
        """The patellofemoral contact's result at the state ``z`` (11,) if it gives its
        stiffness (else None)."""
        if not self._pf_stiffness:
            return None
        z = np.ascontiguousarray(z, dtype=float)
        return self._pf_state(z, z.tobytes())[0]

    def tension_part(self, z, q, force_change) -> NDArray[np.float64]:
        """(11, 11) change of ``dr/dz`` over all state coordinates when the held muscle tensions
        change by ``force_change`` (m,) [N], free patella: ``sum_i dF_i d2L_i/dz2`` over the
        path segments between the patella and the femur or pelvis
        (:mod:`cosim.msk.fdk.path_hessians`; the other muscles' paths do not depend on ``xi``,
        and their part is left to the secant update as with a held patella). ``q`` (nq,): a
        state of the frame (its hip and pelvis place the segments' fixed ends)."""
        seg = self._patellar_segments
        df = np.asarray(force_change, dtype=float)[seg.muscle]
        out = np.zeros((11, 11))
        if not np.any(df):
            return out
        lm, data = self.lm, self._pf_data
        pin.forwardKinematics(lm.model, data, q)
        o_m_k = data.oMi[self._hip] * lm.model.jointPlacements[self._pat]
        t = lm.patellar_tendon
        p, dp, d2p = patella_point_hessian(z[:6], z[6:11], seg.patella_point,
                                           t.knee_M_insert0, t.tuberosity_m, t.length_m,
                                           lm.description.patella_flexion_ratio)
        for i, (j, local) in enumerate(zip(seg.fixed_joint, seg.fixed_point, strict=True)):
            o = o_m_k.actInv(data.oMi[int(j)].act(local))
            out += df[i] * segment_length_hessian(p[i] - o, dp[i], d2p[i])[2]
        return out

    def inherited_jacobian(self, block, z, q, var, rows, force) -> NDArray[np.float64] | None:
        """The stored Jacobian of a block (None if there is none) at the state ``z`` with the
        held tensions ``force`` (m,) [N] (None: none recruited): its rest part plus the
        contacts' part here (:meth:`contact_rows`) and, with a free patella, the quadriceps'
        part of the tension change since it was formed (:meth:`tension_part`; ``q`` a state
        of the frame)."""
        rest = self.jacobian.get(block)
        if rest is None:
            return None
        jac = rest + self.contact_rows(z, var, rows)
        if self.patella_free:
            jac += self.tension_change_part(block, z, q, var, rows, force)
        return jac

    def tension_change_part(self, block, z, q, var, rows, force) -> NDArray[np.float64]:
        """The quadriceps' part of ``dr/dz`` (the block's ``rows`` x ``var``) of the change of
        the held tensions from those the block's stored Jacobian was formed with to ``force``
        (m,) [N] (None: none recruited; :meth:`tension_part`, free patella)."""
        old = self.jacobian_force.get(block)
        change = (np.zeros(self.lm.n_muscles) if force is None else force) \
            - (0.0 if old is None else old)
        return self.tension_part(z, q, change)[np.ix_(self.free[rows], var)]

    def store_jacobian(self, block, z, jac, var, rows, force) -> None:
        """Keep a block's Jacobian at ``z``, formed with the held tensions ``force``, for the
        next solve (:meth:`inherited_jacobian`): its part without the contacts."""
        self.jacobian[block] = jac - self.contact_rows(z, var, rows)
        self.jacobian_force[block] = force

    def _remember_pf(self, z, res, q, maps) -> None:
        """Keep an evaluated state's patellofemoral result, coordinates ``q_pf`` and their
        derivatives ``maps`` for :meth:`patella_part`."""
        if self._pf_linear is not None:
            return  # a first-order expansion, not the contact
        self._pf_stiffness = getattr(res, "stiffness", None) is not None
        if self._pf_stiffness:
            key = np.ascontiguousarray(z, dtype=float).tobytes()
            _kept(self._pf_results, key, (res, np.array(q[self.pf]), maps), _PF_MEMO)

    def secant_jacobian(self, jac, before, after, var, rows) -> NDArray[np.float64]:
        """``dr/dz`` at the state ``after`` from the one at ``before`` (each ``(z,
        Evaluation)``): the contacts' part exact (:meth:`contact_rows`), the rest (muscles,
        ligaments, dynamics; a patellofemoral contact without a stiffness) by Broyden's
        rank-one update in the scaled unknowns ``u = z / cap``:
        ``J_s += (dr_rest - J_s du) du^T / du^T du``, with ``r_rest = r + Q_c`` on the
        tibiofemoral rows, less the button's part ``r_pf`` (:meth:`patella_part`) with a free
        patella (Broyden 1965; Nocedal & Wright 2006, eq. 11.27)."""
        (z0, ev0), (z1, ev1) = before, after
        rest = jac - self.contact_rows(z0, var, rows)
        cap = self.cap[rows]
        du = (z1[var] - z0[var]) / cap
        dr = ev1.residual[rows] - ev0.residual[rows]
        tf = rows < self.n_tf
        dq = (np.asarray(ev1.contact.generalised_force, dtype=float)
              - np.asarray(ev0.contact.generalised_force, dtype=float))
        dr[tf] += dq[SECONDARY[rows[tf]]]
        if self.patella_free and self._pf_stiffness:
            at = self.free[rows]
            dr -= self.patella_part(z1)[0][at] - self.patella_part(z0)[0][at]
        rest_s = rest * cap
        rest_s += np.outer(dr - rest_s @ du, du) / (du @ du)
        return rest_s / cap + self.contact_rows(z1, var, rows)

    def _pf_wrench(self):
        """Patellofemoral contact at the current kinematics: its result and the world wrenches
        (about the world origin) on the patella and, opposite, on the femur."""
        data = self.data
        o_m_c = data.oMi[self._hip] * self._world_M_component
        o_m_p = data.oMi[self._pat]
        m = (o_m_c.inverse() * o_m_p).homogeneous
        if self._pf_linear is None:
            res = self.patellofemoral(m)
        elif np.array_equal(m, self._pf_linear[0]):
            res = self._pf_linear[1]
        else:
            res = _expanded_pf(self._pf_linear[1], self._pf_linear[0], m)
        # the wrench in the patella's local frame (moment about its origin), and its opposite
        # on the femur, moved to the hip joint's frame
        p_m_c = o_m_p.actInv(o_m_c)
        f_p = p_m_c.rotation @ np.asarray(res.force_N, dtype=float)
        m_p = p_m_c.rotation @ np.asarray(res.moment_Nm, dtype=float)
        w = np.zeros((self.lm.model.njoints, 6))
        w[self._pat] = np.r_[f_p, m_p]
        h_m_p = data.oMi[self._hip].actInv(o_m_p)
        f_h = h_m_p.rotation @ f_p
        w[self._hip] = -np.r_[f_h, h_m_p.rotation @ m_p + np.cross(h_m_p.translation, f_h)]
        return res, w

    def _passive_loads(self, q_frame, grf, z, jacobians):
        """State, muscle geometry, ligaments, contacts and the external wrenches (ground
        reaction + ligaments + patellofemoral contact) at one knee state, timed per part.
        Returns (q, maps, geo, lig, c, pfc, ext, t0)."""
        t0 = time.perf_counter()
        q, maps = self.configuration(q_frame, z)
        geo = muscle_geometry(self.lm, self.data, q, jacobians=jacobians)
        t0 = self.timer.add("dynamics", t0)
        lig = ligament_state(self.lm, self.data, self.ligaments)
        t0 = self.timer.add("ligaments", t0)
        c = self._tf_contact(np.ascontiguousarray(z[:6]))
        t0 = self.timer.add("contact", t0)
        ext = grf(self.data) + lig.wrenches
        pfc = None
        if self.patella_free:
            pfc, w = self._pf_wrench()
            ext = ext + w
            t0 = self.timer.add("contact_pf", t0)
        return q, maps, geo, lig, c, pfc, ext, t0

    def _reduced(self, tau, maps):
        """Generalised forces conjugate to the pose (6,) and to xi (5,) (or None) from the joint
        forces: ``S tau_tf + (dq_pf/dpose)^T tau_pf`` and ``(dq_pf/dxi)^T tau_pf``."""
        g_pose = (self.sign * tau[self.tf].T).T  # tau (n,) or a matrix of columns (n, m)
        if maps is None:
            return g_pose, None
        dxi, dpose = maps
        tau_pf = tau[self.pf]
        return g_pose + dpose.T @ tau_pf, dxi.T @ tau_pf

    def _regularisation(self, z):
        s = self.settings
        reg = -s.regularisation * (z[SECONDARY] - self.neutral[SECONDARY])
        if not self.patella_free:
            return reg, None
        reg_pf = -s.regularisation_Nm_per_rad * (z[6:11] - self.held_xi(z[0]))
        return reg, reg_pf

    def evaluate(self, q_frame, v, a, grf, z, muscle_force) -> Evaluation:
        """Residual and its parts at the state ``z`` with the muscle tensions ``muscle_force``
        (m,) [N] held (None: none recruited; the fixed tensions act in any case)."""
        loads = self._passive_loads(q_frame, grf, z, jacobians=False)
        return self._evaluation(z, v, a, loads, muscle_force)

    def _evaluation(self, z, v, a, loads, muscle_force) -> Evaluation:
        """:meth:`evaluate` from the state's passive loads (:meth:`_passive_loads`)."""
        lm, data = self.lm, self.data
        q, maps, geo, lig, c, pfc, ext, t0 = loads
        force = muscle_force
        if self.fixed_force is not None:
            force = self.fixed_force if force is None else force + self.fixed_force
        if force is not None:
            ext = ext + muscle_joint_forces(lm, data, geo, force)
        tau = pin.rnea(lm.model, data, q, v, a, [pin.Force(w[:3], w[3:]) for w in ext])
        g_pose, g_xi = self._reduced(tau, maps)
        self.timer.add("dynamics", t0)
        q_c = np.asarray(c.generalised_force, dtype=float)
        reg, reg_pf = self._regularisation(z)
        r = g_pose[SECONDARY] - q_c[SECONDARY] - reg
        tendon = np.nan
        if pfc is None:
            pf = float(np.linalg.norm(data.f[lm.joint_ids["patellofemoral"]].linear))
        else:
            pf = float(pfc.force_total_N)
            self._remember_pf(z, pfc, q, maps)
            r = np.r_[r, g_xi - reg_pf]
            t = lm.patellar_tendon
            tub = (data.oMi[self._tub_joint].act(t.tuberosity_m))
            u = tub - data.oMi[self._pat].translation
            # tau_pf[:3] is the supplied force in the joint's parent (femoral knee) frame
            o_m_k = data.oMi[self._hip] * lm.model.jointPlacements[self._pat]
            tendon = float((o_m_k.rotation @ tau[self.pf][:3]) @ (u / np.linalg.norm(u)))
        return Evaluation(r, c, pfc, lig, reg, reg_pf, tau, pf, tendon, q)

    def recruit(self, q_frame, v, a, grf, z) -> FrameSolution:
        """Static optimisation at one knee state (with a free patella, the knee-flexion row
        of the moment arms and of the load is the reduced one, at fixed ``xi``)."""
        return self._recruit(q_frame, v, a, grf, z)[0]

    def recruit_and_evaluate(self, q_frame, v, a, grf, z) -> tuple[FrameSolution, Evaluation]:
        """:meth:`recruit` at ``z`` and :meth:`evaluate` there with the recruited tensions,
        sharing the state's kinematics, muscle paths, ligaments and contacts."""
        sol, loads = self._recruit(q_frame, v, a, grf, z)
        return sol, self._evaluation(z, v, a, (*loads[:-1], time.perf_counter()), sol.force_N)

    def _recruit(self, q_frame, v, a, grf, z) -> tuple[FrameSolution, tuple]:
        """:meth:`recruit` and the state's passive loads (:meth:`_passive_loads`)."""
        lm, data = self.lm, self.data
        loads = self._passive_loads(q_frame, grf, z, jacobians=True)
        q, maps, geo, lig, c, pfc, ext, t0 = loads
        if self.fixed_force is not None:
            ext = ext + muscle_joint_forces(lm, data, geo, self.fixed_force)
        tau = pin.rnea(lm.model, data, q, v, a, [pin.Force(w[:3], w[3:]) for w in ext])
        t0 = self.timer.add("dynamics", t0)
        arms, tau_act = self._actuated(tau, geo, maps, c)
        sol = self.recruitment.solve(arms, tau_act)
        self.timer.add("recruitment", t0)
        return sol, loads

    def _actuated(self, tau, geo, maps, c):
        """The actuated DOFs' moment arms (k, m) and the generalised forces (k,) the muscles
        balance, from the RNEA forces ``tau`` without recruited tensions (with a free patella
        the knee-flexion row is the reduced one at fixed ``xi``; less the contact's flexion
        moment)."""
        tau_act = np.array(tau[self.actuated])
        arms = np.array(geo.moment_arms[self.actuated])
        if maps is not None:
            d_flex = maps[1][:, 0] * self.sign[0]  # dq_pf / dq_flexion
            tau_act[self._flex_act] += d_flex @ tau[self.pf]
            arms[self._flex_act] += d_flex @ geo.moment_arms[self.pf]
        q_c = np.asarray(c.generalised_force, dtype=float)
        tau_act[self._flex_act] -= self.sign[0] * q_c[0]
        return arms, tau_act

    def linearise(self, q_frame, v, a, grf, z) -> Linearisation:
        """The state's :class:`Linearisation`: one state evaluation with the muscles' moment
        arms; ``residual_per_N`` is ``-`` the moment arms reduced to the solved unknowns as
        the residual reduces the joint forces (the muscles supply ``R F``, which the RNEA's
        required joint forces lose)."""
        loads = self._passive_loads(q_frame, grf, z, jacobians=True)
        passive = self._evaluation(z, v, a, loads, None)
        geo, maps = loads[2], loads[1]
        g_pose, g_xi = self._reduced(-np.asarray(geo.moment_arms, dtype=float), maps)
        per_n = g_pose[SECONDARY] if g_xi is None else np.vstack([g_pose[SECONDARY], g_xi])
        arms, tau_act = self._actuated(passive.tau, geo, maps, loads[4])
        return Linearisation(np.array(z, dtype=float), passive, per_n, arms, tau_act, loads)

    def evaluation_with(self, lin: Linearisation, v, a, muscle_force) -> Evaluation:
        """:meth:`evaluate` at a linearised state with the recruited tensions ``muscle_force``
        (m,) [N], from its passive loads (one RNEA)."""
        return self._evaluation(lin.z, v, a, (*lin.loads[:-1], time.perf_counter()),
                                muscle_force)
