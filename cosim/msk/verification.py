"""Musculoskeletal-model verification cases (``cosim verify``).

1. Moment arms from Pinocchio Jacobians equal central finite differences of the muscle lengths
   (``r = -dL/dq``), to 1e-6 m, at a random configuration.
2. RNEA at a static pose equals the gravity torques computed independently from the segment
   masses and centres of mass: for the hip-flexion coordinate, ``tau = -z_p . sum_i (c_i - o) x
   m_i g`` over the leg's segments (``z_p`` the hip-flexion axis, ``o`` the hip centre).
3. Static optimisation satisfies moment equilibrium ``R F + r = tau`` to 1e-6 N m on the generic
   walking cycle, and RNEA with the muscle tensions applied as external wrenches leaves exactly
   the reserves on the actuated DOFs.
4. Zero ground reaction, zero motion and zero gravity give zero muscle force (1e-9 N; the
   active-set polish of the squared criteria makes inactive forces exactly zero).
5. FDK (:mod:`cosim.msk.fdk`, with the analytic :class:`CondyleContact`):
   the ligament generalised forces from RNEA equal the pose gradient of the Blankevoort strain
   energy (central differences, 1e-6 relative); a passive flexion sweep 0-90 deg under 300 N
   converges on every frame with residuals below the FDK's tolerance (1 N, 0.05 N m), is
   repeatable to round-off, follows one continuous path (5 deg and 10 deg steps give the same
   poses at the common angles to 0.1 deg / 0.1 mm: no jumps between branches) and its
   regularising springs carry under 1 % of the load; a left trial gives the mirror image of the
   right one (identical right-leg-form poses, 1e-9).
6. FDK with the free patella (five patellofemoral DOFs on an inextensible tendon, analytic
   :class:`GrooveContact` of the default button on the groove fitted to the
   held track, 1 mm interference): a passive sweep 0-90 deg under 300 N axial load and a 200 N
   quadriceps pre-load converges on every frame with all ten residuals below tolerance, is
   repeatable, follows one path (5 and 10 deg steps agree to 0.1 deg / 0.1 mm, tibiofemoral
   and patellar), keeps the patellar regularisation under 1 % of the patella's load,
   and gives a patellar path in physical bands (stated as such, not convergence tolerances):
   patellar flexion / knee flexion at 90 deg within 0.45-0.85 around the 0.7 of van Eijden et
   al. (1986, J Biomech 19:219-229; natural knee); tilt and rotation from 30 deg of flexion
   below 10 deg, the MRI tilt angle that separates clinically significant patellar tilt from
   none (Grelsamer et al. 2008, The Knee 15:3-8; a dome carries no moment about its centre, so
   these angles are set by the extensor mechanism and the retinacula alone, and at full
   extension the lightly engaged dome turns more freely: the value is reported); the
   medio-lateral shift from 30 deg lateral and within 5 mm, the direction that the lateral
   tibial tuberosity gives and that is measured after TKA (Keshmiri et al. 2015, Acta Orthop
   86:444-450, in vivo, navigation: the patella shifts laterally in flexion) and the magnitude
   of patellar tracking reviewed by Katchburian et al. (2003, Clin Orthop 412:241-259). The
   shift band fails a model with the tuberosity on the medial side (the patella then shifts
   1.3-2.2 mm medially over 30-90 deg); a left trial gives the right one's right-leg-form
   poses and patella coordinates (1e-9).
7. The FDK joint solve (``FdkSettings(scheme="joint")``, :mod:`cosim.msk.fdk.joint`: one QP
   in activations, reserves and the secondary step per iteration) and the alternation solve
   the same problem: on the generic cycle (21 frames, analytic condyles), both solved to
   :data:`_AGREEMENT_FRACTION` of the FDK tolerances, their poses agree within the issue's
   0.1 deg / 0.1 mm and their contact forces within 1 % (#15). (At the default tolerances the
   two stop at different points inside the tolerance on swing's soft internal rotation, about
   0.3 deg apart: a 0.05 N m test on a DOF of about 10 N m/rad admits that.)
7b. The FDK residual's analytic Jacobian at held tensions (:meth:`cosim.msk.fdk.FdkKnee.
   analytic_jacobian`, :mod:`cosim.msk.fdk.stiffness`) equals central differences of the
   residual at four generic-cycle states (frames 0, 4, 9, 14 of 21, off the neutral pose, the
   recruited tensions held; the gastrocnemii wrapping at 0 and 9), held and free patella, on
   the analytic contacts that give their Jacobians (:class:`PoseSpring`,
   :class:`PatellarSpring`), to 1e-6 of its largest entry; so do the
   z-derivatives of the actuated DOFs' recruitment problem (:meth:`FdkKnee.actuated_jacobians`:
   ``tau`` and the moment arms of :meth:`FdkKnee.linearise`) at the swing state, and the
   coupled fallback's ``dr/dz`` with the recruitment inside (:meth:`FdkKnee.recruited_jacobian`)
   there.
8. Muscle models: :mod:`cosim.msk.muscles.verification` (Hill curves, rigid-tendon fibre,
   recruitment with strengths, wrapping).
8. The rigid knee's load line (:func:`cosim.msk.knee_cycle.load_line_z`): over 200 seeded joint
   reactions, ``F z_F = M_x(c)`` (the frontal moment about the centres' height) wherever the
   split is not clipped and ``z_F`` at the loaded centre where it is; the knee mirrored in z
   (force ``(f_x, f_y, -f_z)``, moment ``(-M_x, -M_y, M_z)``, centres mirrored) keeps the split
   and negates the line (round-off, 1e-12).
9. Compliant tendons (:func:`cosim.msk.muscles.hill.fibre_state`): at the bisection's fibre
   length the passive fibre's force along the line equals the tendon's,
   ``f_P(l_M) cos(alpha) = f_T((L - l_M cos(alpha)) / l_ts - 1)`` (to the 2^-50 bracket), and
   where that fibre is not stretched past ``l_opt`` (no passive force, a slack tendon) the
   compliant muscle's strength and passive force are the rigid-tendon ones.
10. Periodic filter edges (:attr:`cosim.msk.dynamics.FilterEdges.PERIODIC`): a drifting
    three-harmonic cycle filtered at 6 Hz equals its exact steady-state response (each harmonic
    times ``|H|^2`` of the Butterworth design, the drift unchanged) at every frame, and its
    accelerations by the model's differences (``numpy.gradient`` twice) equal the exact
    response's at the end frames too; the reflected edges miss them there by a third.

Margins. The residual and path checks of the sweeps depend on how far the solver converged, so
the sweeps are solved to 1/50 of the FDK's tolerances (:data:`_SOLVE_FRACTION`) and checked
against the tolerances themselves: a check that only met the stopping criterion would sit at
about 1.0 of its tolerance and fail on round-off from another machine (it did, at 1.0002).
Each such row states its margin in its note.
"""

from dataclasses import dataclass, replace
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from cosim.core.frames import Side, pose_matrix
from cosim.core.verification import CaseResult, check
from cosim.implant.patella import PatellarButton, TrochlearGroove
from cosim.msk.dynamics import (
    FilterEdges,
    FilterSettings,
    TrialStates,
    ground_wrench,
    low_pass,
    right_leg_states,
)
from cosim.msk.knee_cycle import (
    MskSettings,
    analyse_trial,
    load_line_z,
    model_for_trial,
    split_compartments,
)
from cosim.msk.model import build_model, with_patellar_tendon
from cosim.msk.muscles.geometry import muscle_geometry, muscle_joint_forces, muscle_lengths
from cosim.msk.muscles.hill import (
    MuscleArchitecture,
    fibre_state,
    passive_force_length,
    rigid_tendon_forces,
    tendon_force_length,
)
from cosim.msk.muscles.verification import MUSCLE_CASES
from cosim.msk.trials.generic_gait import generic_gait

__all__ = ["CASES", "CondyleContact", "GrooveContact", "PatellarSpring", "PoseSpring",
           "actuated_central_derivatives", "analytic_jacobian_states", "central_jacobian",
           "drifting_cycle", "patellar_tracking_bands", "recruited_central_jacobian"]

@dataclass(frozen=True)
class CondyleContact:
    """An analytic contact model (for verification and tests, no contact stage needed): two
    rigid spherical condyles on flat linear foundations.

    Condyle ``c`` is a sphere of radius ``radius_m`` centred at ``(0, 0, z_c)`` in the femoral
    frame (on the flexion axis, ``z_c = -+ spacing/2`` medial / lateral); each compartment is a
    plane ``y = plane_y_m`` of the insert with stiffness ``stiffness_N_per_m``. With the sphere
    centre ``c'`` in the insert frame, the penetration is ``d = max(0, plane_y - (c'_y - R))``
    and the contact energy ``U = sum k d^2 / 2``; the generalised force conjugate to the pose is
    ``Q = -dU/dpose`` (central differences, step 1e-7), the compartment force ``k d``.
    """

    radius_m: float = 0.042
    spacing_m: float = 0.044
    plane_y_m: float = 0.008
    stiffness_N_per_m: float = 5e6

    def _depth(self, pose):
        m = pose_matrix(pose)
        z = np.array([-self.spacing_m / 2, self.spacing_m / 2])
        centre_y = m[1, 2] * z + m[1, 3]
        return np.maximum(0.0, self.plane_y_m - (centre_y - self.radius_m))

    def energy(self, pose) -> float:
        return float(0.5 * self.stiffness_N_per_m * np.sum(self._depth(pose) ** 2))

    def __call__(self, pose):
        pose = np.asarray(pose, dtype=float)
        q = np.zeros(6)
        h = 1e-7
        for j in range(6):
            e = np.zeros(6)
            e[j] = h
            q[j] = -(self.energy(pose + e) - self.energy(pose - e)) / (2 * h)
        f = self.stiffness_N_per_m * self._depth(pose)
        return SimpleNamespace(generalised_force=q, force_medial_N=float(f[0]),
                               force_lateral_N=float(f[1]), force_total_N=float(f.sum()))


@dataclass(frozen=True)
class GrooveContact:
    """An analytic patellofemoral contact (for verification and tests, no contact stage
    needed): the button's dome sphere on a rigid groove with a nonlinear spring.

    With ``c`` the dome-sphere centre (``button.sphere_centre_m``, patella frame) in the
    femoral frame and ``d`` the groove's signed distance there, the penetration is
    ``delta = max(0, R - d)`` and the femur pushes the patella at ``c`` with
    ``F = k delta^1.5 n`` along the groove's outward normal ``n`` (the Hertz-like exponent of a
    ball in a groove); the energy is ``U = 0.4 k delta^2.5``. The moment is about the patella
    frame origin, femoral frame (the :class:`PatellofemoralContact` contract).
    """

    button: PatellarButton
    groove: TrochlearGroove
    stiffness_N_per_m15: float = 2e8

    def _centre(self, femur_M_patella):
        m = np.asarray(femur_M_patella, dtype=float)
        return m, m[:3, :3] @ self.button.sphere_centre_m + m[:3, 3]

    def _depth(self, femur_M_patella):
        m, c = self._centre(femur_M_patella)
        d, n = self.groove.signed_distance(c[None, :])
        return m, c, max(0.0, self.button.dome_radius_m - float(d[0])), n[0]

    def energy(self, femur_M_patella) -> float:
        return 0.4 * self.stiffness_N_per_m15 * self._depth(femur_M_patella)[2] ** 2.5

    def __call__(self, femur_M_patella):
        m, c, delta, n = self._depth(femur_M_patella)
        f = self.stiffness_N_per_m15 * delta ** 1.5 * n
        return SimpleNamespace(force_N=f, moment_Nm=np.cross(c - m[:3, 3], f),
                               force_total_N=float(np.linalg.norm(f)))


@dataclass(frozen=True)
class PoseSpring:
    """An analytic tibiofemoral contact with its Jacobian (a ``DifferentiableContact``, for
    verification and tests of the FDK's analytic ``dr/dz``): a linear spring on the pose,
    ``Q = -K (pose - rest)`` with ``K`` (6, 6) symmetric positive definite [N m/rad ... N/m],
    ``dQ/dpose = -K``; the compartment forces are the superior spring force shared equally."""

    stiffness: NDArray[np.float64]
    rest: NDArray[np.float64]

    def __call__(self, pose):
        q = -np.asarray(self.stiffness) @ (np.asarray(pose, dtype=float) - self.rest)
        total = float(max(q[4], 0.0))
        return SimpleNamespace(generalised_force=q, force_medial_N=total / 2,
                               force_lateral_N=total / 2, force_total_N=total)

    def with_jacobian(self, pose):
        return self(pose), -np.asarray(self.stiffness, dtype=float)


@dataclass(frozen=True)
class PatellarSpring:
    """An analytic patellofemoral contact with its stiffness (for verification and tests of
    the FDK's analytic ``dr/dz``): the patella point ``x_b`` (patella frame) pulled to the
    femoral point ``y0`` (femoral-component frame) by ``F = -k (y - y0)``, ``y = M x_b``;
    moment about the patella origin ``t``. With ``r = y - t`` and ``dy = theta x r + u``:
    ``dF/dtheta = k [r]x``, ``dF/du = -k I``, ``dM/dtheta = [F]x [r]x + k [r]x [r]x``,
    ``dM/du = -k [r]x`` (``stiffness`` = d(M, F)/d(theta, u), the convention of
    ``cosim.contact.patella_stiffness``)."""

    x_b: NDArray[np.float64]
    y0: NDArray[np.float64]
    k: float = 2e4

    def __call__(self, femur_M_patella):
        m = np.asarray(femur_M_patella, dtype=float)
        r = m[:3, :3] @ self.x_b
        f = -self.k * (r + m[:3, 3] - self.y0)
        rx, fx = _skew(r), _skew(f)
        stiffness = np.block([[fx @ rx + self.k * rx @ rx, -self.k * rx],
                              [self.k * rx, -self.k * np.eye(3)]])
        return SimpleNamespace(force_N=f, moment_Nm=np.cross(r, f),
                               force_total_N=float(np.linalg.norm(f)), stiffness=stiffness,
                               femur_M_patella=m)


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


_NEUTRAL = (0.0, 0.0, 0.0, 0.0, 0.03, 0.0)
_CENTRES = np.array([[0.0, 0.01, -0.022], [0.0, 0.01, 0.022]])


def _random_q(lm, seed: int = 7):
    rng = np.random.default_rng(seed)
    q = lm.neutral_q()
    q[lm.indices(("hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion",
                  "ankle_angle", "subtalar_angle"))] += rng.uniform(-0.4, 0.4, 6)
    q[lm.indices(("pelvis_tilt", "pelvis_list", "pelvis_rotation"))] += rng.uniform(-0.2, 0.2, 3)
    return q


def moment_arm_finite_difference() -> CaseResult:
    """max |r_jacobian - r_fd| over all muscles and coordinates, h = 1e-6 (central)."""
    lm = build_model(neutral_pose=_NEUTRAL)
    q = _random_q(lm)
    arms = muscle_geometry(lm, lm.model.createData(), q).moment_arms
    h = 1e-6
    fd = np.zeros_like(arms)
    for k in range(lm.nq):
        e = np.zeros(lm.nq)
        e[k] = h
        fd[k] = -(muscle_lengths(lm, q + e) - muscle_lengths(lm, q - e)) / (2 * h)
    return check("msk: moment arm = -dL/dq (finite difference)", "max |error| [m]", 0.0,
                 float(np.abs(arms - fd).max()), 1e-6, scale=1.0)


def rnea_static_equals_gravity() -> list[CaseResult]:
    """RNEA(q, 0, 0) vs an independent sum of segment weights about the hip-flexion axis."""
    lm = build_model(neutral_pose=_NEUTRAL)
    q = _random_q(lm, seed=3)
    data = lm.model.createData()
    tau = pin.rnea(lm.model, data, q, np.zeros(lm.nq), np.zeros(lm.nq))
    pin.forwardKinematics(lm.model, data, q)  # RNEA works in local frames: world poses here
    g = lm.model.gravity.linear
    hip = lm.joint_ids["hip"]
    o = data.oMi[hip].translation
    axis = data.oMi[lm.joint_ids["pelvis"]].rotation[:, 2]  # first hip rotation: pelvis z
    moment = np.zeros(3)
    for j in range(hip, lm.model.njoints):
        inertia = lm.model.inertias[j]
        c = data.oMi[j].rotation @ inertia.lever + data.oMi[j].translation
        moment += np.cross(c - o, inertia.mass * g)
    return [
        check("msk: RNEA static = gravity torque (hip flexion)", "tau [N m]",
              -axis @ moment, tau[lm.index("hip_flexion")], 1e-9, scale=1.0),
        check("msk: RNEA static = computeGeneralizedGravity", "max |diff| [N m]", 0.0,
              float(np.abs(tau - pin.computeGeneralizedGravity(lm.model, data, q)).max()),
              1e-9, scale=1.0),
    ]


def static_optimisation_equilibrium() -> list[CaseResult]:
    """On the generic cycle: max |R F + r - tau| and max |RNEA(with muscles) - r| (actuated)."""
    trial = generic_gait(n_frames=21)
    lm = model_for_trial(trial, _NEUTRAL)
    settings = MskSettings()
    st = right_leg_states(lm, trial, None, settings.filter)
    res = analyse_trial(trial, _NEUTRAL, _CENTRES, settings, model=lm, states=st)
    act = lm.indices(settings.actuated)
    data = lm.model.createData()
    worst = 0.0
    for i in range(len(st.q)):
        geo = muscle_geometry(lm, data, st.q[i], jacobians=False)
        ext = ground_wrench(lm, data, st.grf_force_N[i], st.grf_point_m[i], st.grf_torque_Nm[i])
        ext = ext + muscle_joint_forces(lm, data, geo, res.muscle_force_N[i])
        tau = pin.rnea(lm.model, data, st.q[i], st.v[i], st.a[i],
                       [pin.Force(w[:3], w[3:]) for w in ext])
        worst = max(worst, float(np.abs(tau[act] - res.reserve_Nm[i]).max()))
    return [
        check("msk: static optimisation equilibrium R F + r = tau", "max |error| [N m]", 0.0,
              float(res.equilibrium_residual_Nm.max()), 1e-6, scale=1.0),
        check("msk: RNEA with muscle wrenches leaves the reserves", "max |error| [N m]", 0.0,
              worst, 1e-6, scale=1.0),
        check("msk: static optimisation converged every frame", "frames failed", 0.0,
              float((~res.converged).sum()), 0.0, scale=1.0),
    ]


def zero_load_zero_force() -> CaseResult:
    """No gravity, no motion, no ground reaction: every muscle force is zero."""
    trial = generic_gait(n_frames=11)
    lm = model_for_trial(trial, _NEUTRAL)
    lm.model.gravity = pin.Motion.Zero()
    q = np.tile(lm.neutral_q(), (trial.n_frames, 1))
    zeros = np.zeros((trial.n_frames, 3))
    st = TrialStates(trial.time_s, q, np.zeros_like(q), np.zeros_like(q), zeros, zeros, zeros,
                     np.zeros(trial.n_frames))
    res = analyse_trial(trial, _NEUTRAL, _CENTRES, MskSettings(), model=lm, states=st)
    return check("msk: zero load -> zero muscle force", "max force [N]", 0.0,
                 float(res.muscle_force_N.max()), 1e-9, scale=1.0)


_FDK_NEUTRAL = (0.0, 0.0, 0.0, 0.0, 0.05, 0.0)
_FDK_JOINT_LINE = -0.042
_SOLVE_FRACTION = 0.02  # the sweeps' solver tolerance / the checked tolerance
_AGREEMENT_FRACTION = 0.01  # the schemes' solver tolerance in the agreement case (case 7)


def _tight(settings, fraction: float = _SOLVE_FRACTION):
    """``settings`` with both residual tolerances at ``fraction`` of their value."""
    return replace(settings, force_tolerance_N=settings.force_tolerance_N * fraction,
                   moment_tolerance_Nm=settings.moment_tolerance_Nm * fraction)


def _margin_note(row: CaseResult,
                 note: str = f"solved to {_SOLVE_FRACTION:g} x the FDK tolerances") -> CaseResult:
    """The row with ``note`` and its margin (a check whose error is a convergence one)."""
    return replace(row, note=f"{note}; margin {row.margin:.2g} of the tolerance (aim <= 0.1)")


class _FdkImplant:
    """The minimum :func:`~cosim.msk.fdk.fdk_trial` reads when the joint line is given: the
    side and the neutral pose."""

    def __init__(self, side: Side = Side.RIGHT):
        self.side, self.neutral_pose = side, _FDK_NEUTRAL


def fdk_ligament_energy_gradient() -> CaseResult:
    """S tau_tf (RNEA with the ligament wrenches, no gravity) = dU/dpose, U = sum L0 int F de."""
    from cosim.msk.ligaments import (
        blankevoort_energy,
        ligament_state,
        load_ligaments,
        place_ligaments,
    )
    from cosim.msk.model import TIBIOFEMORAL_SIGN, tibiofemoral_q

    lm = build_model(neutral_pose=_FDK_NEUTRAL)
    lm.model.gravity.linear[:] = 0.0
    placed = place_ligaments(lm, load_ligaments(), _FDK_JOINT_LINE)
    data = lm.model.createData()

    def state(pose):
        q = lm.neutral_q()
        q[lm.tibiofemoral] = tibiofemoral_q(pose)
        pin.forwardKinematics(lm.model, data, q)
        st = ligament_state(lm, data, placed)
        u = blankevoort_energy(st.strain, placed.ligaments.stiffness_N,
                               placed.ligaments.transition_strain) * placed.slack_length_m
        return u.sum(), st, q

    pose = np.array(_FDK_NEUTRAL) + np.array([0.6, 0.05, 0.1, 0.003, -0.002, 0.002])
    _, st, q = state(pose)
    zero = np.zeros(lm.nq)
    tau = pin.rnea(lm.model, data, q, zero, zero, [pin.Force(w[:3], w[3:]) for w in st.wrenches])
    analytic = TIBIOFEMORAL_SIGN * tau[lm.tibiofemoral]
    fd = np.zeros(6)
    for j in range(6):
        e = np.zeros(6)
        e[j] = 1e-7
        fd[j] = (state(pose + e)[0] - state(pose - e)[0]) / 2e-7
    err = np.max(np.abs(analytic - fd))
    return check("fdk ligament forces = strain-energy gradient", "max |S tau - dU/dpose| [N, N m]",
                 0.0, err, 1e-6, scale=float(np.abs(fd).max()))


def fdk_passive_flexion_sweep() -> list[CaseResult]:
    """Passive 0-90 deg sweep under 300 N on the analytic condyles: converged, repeatable,
    continuous, regularisation < 1 %."""
    from cosim.msk.fdk import FdkSettings, passive_flexion

    lm = build_model(neutral_pose=_FDK_NEUTRAL)
    settings = FdkSettings()

    def sweep(n):
        return passive_flexion(lm, CondyleContact(), np.radians(np.linspace(0.0, 90.0, n)),
                               _FDK_JOINT_LINE, _tight(settings), 300.0)

    a, b, fine = sweep(10), sweep(10), sweep(19)
    scaled = np.abs(a.residual) / settings.tolerance
    # the same path whatever the step: fine-sweep poses at the coarse angles
    gap = np.abs(fine.pose[::2, 1:] - a.pose[:, 1:]) / np.array([np.radians(0.1)] * 2
                                                                 + [1e-4] * 3)
    return [
        check("fdk passive sweep converges", "frames not converged", 0,
              int((~a.converged).sum() + (~fine.converged).sum()), 0.0),
        _margin_note(check("fdk passive sweep residual", "max |r| / tolerance", 0.0,
                           scaled.max(), 1.0, scale=1.0)),
        check("fdk passive sweep repeatable", "max |pose_1 - pose_2| [rad, m]", 0.0,
              np.abs(a.pose - b.pose).max(), 1e-12, scale=1.0),
        _margin_note(check("fdk passive path independent of the step",
                           "max |pose_5deg - pose_10deg| / (0.1 deg, 0.1 mm)", 0.0, gap.max(),
                           1.0, scale=1.0)),
        check("fdk regularisation share", "max regularising / contact + ligament force", 0.0,
              a.regularisation_share.max(), 0.01, scale=1.0),
    ]


def _left_and_right_fdk(frames, patellofemoral=None):
    """FDK results of the right and the left generic trial (right-leg form) at ``frames``."""
    from cosim.msk.fdk import FdkSettings, fdk_trial

    return [fdk_trial(generic_gait(n_frames=21, side=side), _FdkImplant(side), CondyleContact(),
                      FdkSettings(), joint_line_y_m=_FDK_JOINT_LINE, frames=frames,
                      patellofemoral=patellofemoral)
            for side in (Side.RIGHT, Side.LEFT)]


def fdk_joint_agrees_with_alternation() -> list[CaseResult]:
    """The joint and the alternation scheme on the generic cycle (21 frames, analytic
    condyles) at :data:`_AGREEMENT_FRACTION` of the tolerances: every frame converged in
    both, poses within (0.1 deg, 0.1 mm), total contact force within 1 %."""
    from cosim.msk.fdk import FdkSettings, fdk_trial

    tight = _tight(FdkSettings(), _AGREEMENT_FRACTION)
    alt, joint = (fdk_trial(generic_gait(n_frames=21), _FdkImplant(), CondyleContact(),
                            replace(tight, scheme=scheme), joint_line_y_m=_FDK_JOINT_LINE)
                  for scheme in ("alternation", "joint"))
    d = np.abs(alt.pose - joint.pose)
    pose = max(np.degrees(d[:, 1:3]).max() / 0.1, d[:, 3:].max() / 1e-4)
    force = float((np.abs(alt.force_total_N - joint.force_total_N)
                   / np.maximum(alt.force_total_N, 1.0)).max())
    note = f"both solved to {_AGREEMENT_FRACTION:g} x the FDK tolerances"
    rows = [check("fdk joint and alternation converge", "frames not converged", 0,
                  int((~alt.converged).sum() + (~joint.converged).sum()), 0.0),
            check("fdk joint = alternation: pose", "max |pose_J - pose_A| / (0.1 deg, 0.1 mm)",
                  0.0, float(pose), 1.0, scale=1.0),
            check("fdk joint = alternation: contact force", "max |F_J - F_A| / F_A", 0.0,
                  force, 0.01, scale=1.0)]
    return [rows[0]] + [_margin_note(r, note) for r in rows[1:]]


def fdk_left_mirrors_right() -> CaseResult:
    """A left generic trial gives the same right-leg-form FDK poses as the right one."""
    right, left = _left_and_right_fdk([2, 4])
    err = np.abs(right.pose - left.pose).max()
    return check("fdk left = mirrored right", "max |pose_R - pose_L| [rad, m]", 0.0, err, 1e-9,
                 scale=1.0)


def _groove_contact():
    from cosim.msk.fdk import patellar_geometry

    button, groove = patellar_geometry(interference_m=1e-3)
    return GrooveContact(button, groove)


def fdk_patella_passive_sweep() -> list[CaseResult]:
    """Free patella, passive sweep 0-90 deg, 300 N axial, 200 N quadriceps pre-load."""
    from cosim.msk.fdk import FdkSettings, passive_flexion

    lm = build_model(neutral_pose=_FDK_NEUTRAL)
    settings = FdkSettings(quadriceps_tone_N=0.0)
    pf = _groove_contact()

    def sweep(n):
        return passive_flexion(lm, CondyleContact(), np.radians(np.linspace(0.0, 90.0, n)),
                               _FDK_JOINT_LINE, _tight(settings), 300.0, patellofemoral=pf,
                               quadriceps_preload_N=200.0)

    a, b, fine = sweep(10), sweep(10), sweep(19)
    tol = np.r_[settings.tolerance, np.full(5, settings.moment_tolerance_Nm)]
    scaled = np.abs(np.hstack([a.residual, a.patella_residual])) / tol
    gap = np.abs(np.hstack([fine.pose[::2, 1:] - a.pose[:, 1:],
                            fine.patella_q[::2] - a.patella_q]))
    gap /= np.r_[[np.radians(0.1)] * 2, [1e-4] * 3, [1e-4] * 3, [np.radians(0.1)] * 3]
    tendon_length = with_patellar_tendon(lm).patellar_tendon.length_m
    share = np.linalg.norm(a.patella_regularisation, axis=1) / (
        tendon_length * (a.patellofemoral_force_N + np.abs(a.patellar_tendon_N)))
    ratio = -a.patella_q[-1, 3] / a.pose[-1, 0]
    return [
        check("fdk patella sweep converges", "frames not converged", 0,
              int((~a.converged).sum() + (~fine.converged).sum()), 0.0),
        _margin_note(check("fdk patella sweep residual (10 DOF)", "max |r| / tolerance", 0.0,
                           scaled.max(), 1.0, scale=1.0)),
        check("fdk patella sweep repeatable", "max |state_1 - state_2|", 0.0,
              float(max(np.abs(a.pose - b.pose).max(), np.abs(a.patella_q - b.patella_q).max())),
              1e-12, scale=1.0),
        _margin_note(check("fdk patella path independent of the step",
                           "max |5 deg - 10 deg| / (0.1 deg, 0.1 mm)", 0.0, gap.max(), 1.0,
                           scale=1.0)),
        check("fdk patella regularisation share", "max |reg| / (L (F_pf + T))", 0.0,
              share.max(), 0.01, scale=1.0),
        check("fdk patellar flexion ratio at 90 deg", "in 0.45-0.85", 1.0,
              float(0.45 <= ratio <= 0.85), 0.0, note=f"ratio {ratio:.2f}"),
        *patellar_tracking_bands(a),
    ]


def patellar_tracking_bands(sweep) -> list[CaseResult]:
    """The physical bands of a free-patella flexion sweep (an :class:`FdkResult` with frames
    from 30 deg of flexion): tilt and rotation below 10 deg, shift lateral and within 5 mm
    (module docstring, case 6), with the values at its first frame in the notes."""
    q = sweep.patella_q
    engaged = sweep.pose[:, 0] >= np.radians(30.0) - 1e-9
    shift = q[engaged, 2] * 1e3  # lateral (+z of the right knee) [mm]
    return [
        check("fdk patellar tilt, rotation, 30-90 deg", "max |angle| [deg] < 10 (clinical)",
              0.0, float(np.degrees(np.abs(q[engaged, 4:6]).max())), 10.0, scale=1.0,
              note=f"physical band, not a convergence tolerance: tilt below the 10 deg of "
                   f"clinically significant tilt (Grelsamer 2008); at "
                   f"{np.degrees(sweep.pose[0, 0]):.0f} deg: "
                   f"{np.degrees(np.abs(q[0, 4:6]).max()):.1f} deg"),
        check("fdk patellar shift lateral, 30-90 deg", "pf_lateral [mm] in 0-5 (lateral)",
              2.5, float(shift[np.argmax(np.abs(shift - 2.5))]), 1.0, scale=2.5,
              note=f"physical band: lateral with the lateral tuberosity (Keshmiri 2015), "
                   f"within Katchburian's 5 mm; medial tuberosity: -1.3 to -2.2 mm; at "
                   f"{np.degrees(sweep.pose[0, 0]):.0f} deg: {q[0, 2] * 1e3:.1f} mm"),
    ]


def fdk_patella_left_mirrors_right() -> CaseResult:
    """Left and right generic trials with the free patella give the same right-leg-form
    tibiofemoral poses and patellofemoral coordinates."""
    right, left = _left_and_right_fdk([4, 5], patellofemoral=_groove_contact())
    err = max(np.abs(right.pose - left.pose).max(),
              np.abs(right.patella_q - left.patella_q).max())
    return check("fdk free patella: left = mirrored right", "max |state_R - state_L|", 0.0,
                 err, 1e-9, scale=1.0)


def analytic_jacobian_states(frames=(0, 4, 9, 14), free: bool = False,
                             flexion_coupling: bool = False):
    """The FDK knee on the generic 21-frame cycle with the analytic contacts that give their
    Jacobians (:class:`PoseSpring`, with a free patella :class:`PatellarSpring` off its rest)
    and, per frame, ``(args, z, force)``: the frame's ``(q, v, a, ground reaction)``, a state
    off the neutral pose (and off the held patellar track) and the recruited tensions there
    (the gastrocnemii wrap the femoral cylinders at frames 0 and 9). The spring gives no
    flexion moment, or with ``flexion_coupling`` one that the secondary pose changes
    (``K[0, 1:] = K[1:, 0]`` 10 N m/rad and 1e3 N m/m, ``K[0, 0] = 0``)."""
    from cosim.msk.dynamics import right_leg_states
    from cosim.msk.fdk import FdkSettings, build_knee
    from cosim.msk.fdk.solver import _grf_function
    from cosim.msk.knee_cycle import MskSettings, model_for_trial

    trial = generic_gait(n_frames=21)
    msk = MskSettings()
    lm = model_for_trial(trial, np.asarray(_FDK_NEUTRAL), msk)
    st = right_leg_states(lm, trial, None, msk.filter)
    rng = np.random.default_rng(11)
    a = rng.normal(size=(6, 6))
    k = a @ a.T * 1e3 + np.diag([50.0, 50.0, 50.0, 2e5, 2e5, 2e5])
    k[0, :] = k[:, 0] = 0.0  # no flexion moment: the muscles carry the knee (few reserves)
    if flexion_coupling:
        k[0, 1:] = k[1:, 0] = [10.0, 10.0, 1e3, 1e3, 1e3]
    spring = PoseSpring(k, np.asarray(_FDK_NEUTRAL) + 1e-3)
    pf = PatellarSpring(np.array([0.01, 0.02, 0.005]), np.array([0.03, -0.01, 0.02])) \
        if free else None
    knee = build_knee(lm, _FDK_JOINT_LINE, spring, FdkSettings(), msk, patellofemoral=pf)
    states = []
    for i in frames:
        args = (st.q[i], st.v[i], st.a[i], _grf_function(lm, st.grf_force_N[i],
                                                         st.grf_point_m[i],
                                                         st.grf_torque_Nm[i]))
        z = np.array(_FDK_NEUTRAL, dtype=float)
        z[0] = st.flexion[i]
        z += np.r_[0.0, rng.normal(scale=0.02, size=2), rng.normal(scale=1e-3, size=3)]
        if free:
            z = np.r_[z, knee.held_xi(z[0]) + rng.normal(scale=0.01, size=5)]
        states.append((args, z, knee.recruit(*args, z).force_N))
    return knee, states


def central_jacobian(knee, args, z, force, step: float = 1e-6):
    """``dr/dz`` (n, n) of the knee's residual over its unknowns by central differences of
    :meth:`~cosim.msk.fdk.FdkKnee.evaluate` (step ``step`` in rad and m)."""
    var, rows = knee.block(None)
    cols = []
    for j in var:
        e = np.zeros(len(z))
        e[j] = step
        cols.append(knee.evaluate(*args, z + e, force).residual[rows]
                    - knee.evaluate(*args, z - e, force).residual[rows])
    return np.array(cols).T / (2 * step)


def actuated_central_derivatives(knee, args, z, step: float = 1e-6):
    """``dtau/dz`` (k, nz) and ``d(moment arms)/dz`` (k, m, nz) of the actuated rows'
    recruitment problem (:meth:`~cosim.msk.fdk.FdkKnee.linearise`) by central differences over
    all state coordinates (step ``step`` in rad and m)."""
    lin = [(knee.linearise(*args, z + e), knee.linearise(*args, z - e))
           for e in step * np.eye(len(z))]
    return (np.stack([(p.tau - m.tau) / (2 * step) for p, m in lin], axis=-1),
            np.stack([(p.moment_arms - m.moment_arms) / (2 * step) for p, m in lin], axis=-1))


def recruited_central_jacobian(knee, args, z, step: float = 1e-6):
    """``dr/dz`` (n, n) of the residual with the recruitment re-solved at each state
    (:meth:`~cosim.msk.fdk.FdkKnee.recruited`, the coupled fallback's) over the knee's unknowns
    by central differences (step ``step`` in rad and m)."""
    fn = knee.recruited(args)
    var, rows = knee.block(None)
    return np.stack([(fn(z + e).residual[rows] - fn(z - e).residual[rows]) / (2 * step)
                     for e in step * np.eye(len(z))[var]], axis=-1)


def fdk_analytic_jacobian() -> list[CaseResult]:
    """The FDK residual's analytic ``dr/dz`` at held tensions (:meth:`FdkKnee.analytic_jacobian`:
    RNEA derivatives of the simple-joint chain with the ground reaction fixed in the world, the
    muscles' ``F d2L/dz2`` with the gastrocnemii's cylinder wraps, the ligaments' stiffness, the
    button's held wrench, the regularisation, the contacts' Jacobians) equals central
    differences of the residual (step 1e-6) at four generic-cycle states, held and free
    patella, to 1e-6 of its largest entry, far above the differences' own error (truncation
    ~h^2, round-off ~1e-16 |r| / h); and the actuated rows' z-derivatives
    (:meth:`FdkKnee.actuated_jacobians`) equal central differences of
    :meth:`FdkKnee.linearise`'s ``tau`` and moment arms at the swing state, to 1e-6, as does
    the coupled fallback's (:meth:`FdkKnee.recruited_jacobian`) against differences of the
    residual with the recruitment re-solved at each state."""
    rows = []
    for free in (False, True):
        knee, states = analytic_jacobian_states(free=free)
        err = 0.0
        for args, z, force in states:
            knee.evaluate(*args, z, force)  # the button's stiffness is known after one
            fd = central_jacobian(knee, args, z, force)
            ana = knee.analytic_jacobian(*args, z, force)
            err = max(err, float(np.abs(ana - fd).max() / np.abs(fd).max()))
        row = check(f"fdk analytic Jacobian = differences ({'free' if free else 'held'} "
                    "patella)", "max |J_analytic - J_central| / max |J|", 0.0, err, 1e-6,
                    scale=1.0)
        rows.append(replace(row, note=f"differencing error ~1e-10; margin {row.margin:.2g} of "
                                      "the tolerance (aim <= 0.1)"))
        args, z, _ = states[-1]  # the actuated rows' derivatives at the swing state
        d_tau, d_arms = knee.actuated_jacobians(*args, z)
        fd_tau, fd_arms = actuated_central_derivatives(knee, args, z)
        err = max(float(np.abs(d_tau - fd_tau).max() / np.abs(fd_tau).max()),
                  float(np.abs(d_arms - fd_arms).max() / np.abs(fd_arms).max()))
        row = check(f"fdk actuated rows' d/dz = differences ({'free' if free else 'held'} "
                    "patella)", "max |d(tau, R)/dz - central| / max", 0.0, err, 1e-6,
                    scale=1.0)
        rows.append(replace(row, note=f"differencing error ~1e-9; margin {row.margin:.2g} of "
                                      "the tolerance (aim <= 0.1)"))
        fd = recruited_central_jacobian(knee, args, z)  # the coupled fallback's
        err = float(np.abs(knee.recruited_jacobian(*args, z) - fd).max() / np.abs(fd).max())
        row = check(f"fdk recruited Jacobian = differences ({'free' if free else 'held'} "
                    "patella)", "max |J_recruited - J_central| / max |J|", 0.0, err, 1e-6,
                    scale=1.0)
        rows.append(replace(row, note=f"differencing error ~1e-10; margin {row.margin:.2g} of "
                                      "the tolerance (aim <= 0.1)"))
    return rows


CASES = [moment_arm_finite_difference, rnea_static_equals_gravity,
         static_optimisation_equilibrium, zero_load_zero_force,
         fdk_ligament_energy_gradient, fdk_passive_flexion_sweep, fdk_left_mirrors_right,
         fdk_patella_passive_sweep, fdk_patella_left_mirrors_right,
         fdk_joint_agrees_with_alternation, fdk_analytic_jacobian]

def load_line_frontal_moment() -> list[CaseResult]:
    """The split's load line carries the frontal moment and mirrors with the knee (item 8)."""
    rng = np.random.default_rng(7)
    n = 200
    centres = np.array([[0.002, 0.008, -0.021], [-0.001, 0.0085, 0.024]])
    f = np.c_[rng.normal(0, 150, n), -rng.uniform(200, 3000, n), rng.normal(0, 100, n)]
    m = np.c_[rng.normal(0, 60, n), rng.normal(0, 5, n), rng.normal(0, 20, n)]
    med, lat, tot = split_compartments(np.c_[f, m], centres)
    line = load_line_z(med, lat, centres)
    m_c = m - np.cross([0.0, centres[:, 1].mean(), 0.0], f)
    inside = (med > 0) & (lat > 0)
    clipped_at = np.where(lat == 0, centres[0, 2], centres[1, 2])[~inside]
    flip = np.array([1.0, 1.0, -1.0])
    med_m, lat_m, _ = split_compartments(np.c_[f * flip, -m * flip], centres * flip)
    line_m = load_line_z(med_m, lat_m, centres * flip)
    return [
        check("msk load line: F z_F = M_x(c) (unclipped)", "max |F z_F - M_x| / max |M_x|", 0.0,
              float(np.abs(line * tot - m_c[:, 0])[inside].max() / np.abs(m_c[:, 0]).max()),
              1e-12, scale=1.0, note=f"{int(inside.sum())} of {n} reactions unclipped"),
        check("msk load line: at the loaded centre (clipped)", "max |z_F - z_c| [m]", 0.0,
              float(np.abs(line[~inside] - clipped_at).max()), 1e-12, scale=1.0,
              note=f"{int((~inside).sum())} clipped"),
        check("msk load line: mirrored knee keeps the split", "max |F_m(L) - F_m(R)| / F", 0.0,
              float(np.abs(np.c_[med_m - med, lat_m - lat]).max() / tot.max()), 1e-12,
              scale=1.0),
        check("msk load line: mirrored knee negates the line", "max |z_F(L) + z_F(R)| [m]", 0.0,
              float(np.abs(line_m + line).max()), 1e-12, scale=1.0),
    ]


def compliant_tendon_equilibrium() -> list[CaseResult]:
    """Fibre force = tendon force at the passive equilibrium; a slack tendon = a rigid one
    (item 9)."""
    n = 41
    f0, lopt, lts, alpha = 1000.0, 0.1, 0.25, 0.15
    length = lts + lopt * np.cos(alpha) * np.linspace(0.7, 1.6, n)  # rigid fibre 0.7-1.6 l_opt
    one = np.ones(n)
    compliant = MuscleArchitecture(f0 * one, lopt * one, lts * one, alpha * one, 10.0 * one,
                                   compliant_tendon=np.ones(n, bool))
    rigid = MuscleArchitecture(f0 * one, lopt * one, lts * one, alpha * one, 10.0 * one)
    l_norm, _, cos_a = fibre_state(compliant, length, np.zeros(n))
    fibre = passive_force_length(l_norm, compliant.curves) * cos_a
    tendon = tendon_force_length((length - l_norm * lopt * cos_a) / lts - 1.0, compliant.curves)
    slack = l_norm <= 1.0
    s_c, p_c = rigid_tendon_forces(compliant, length, np.zeros(n))
    s_r, p_r = rigid_tendon_forces(rigid, length, np.zeros(n))
    return [
        _margin_note(check("msk compliant tendon: fibre force = tendon force",
                           "max |f_P cos a - f_T| [F0]", 0.0, float(np.abs(fibre - tendon).max()),
                           1e-9, scale=1.0),
                     f"passive force up to {fibre.max():.3f} F0; bisection to 2^-50"),
        check("msk compliant tendon: slack tendon = rigid", "max |force_c - force_r| / F0", 0.0,
              float(np.abs(np.r_[s_c - s_r, p_c - p_r][np.r_[slack, slack]]).max() / f0), 1e-12,
              scale=1.0, note=f"{int(slack.sum())} of {n} lengths below l_opt"),
        check("msk compliant tendon: a stretched tendon lowers the passive force",
              "p_compliant < p_rigid where stretched", 1.0,
              float(np.all(p_c[~slack] < p_r[~slack])), 0.0),
    ]


def drifting_cycle(n: int = 101, period_s: float = 1.1, settings: FilterSettings | None = None):
    """One gait-like cycle, frames 0 and n-1 at the same phase: three harmonics (0.5, 0.2,
    0.05 rad) on a drift of 1.3 per cycle (as pelvis_tx [m]), and its exact zero-lag response
    to the Butterworth design of ``settings`` (default :class:`FilterSettings`): each harmonic
    times ``|H(f)|^2`` (filtfilt of a periodic signal in steady state), the drift unchanged.
    Returns (t, x, exact), (n,) each."""
    from scipy.signal import butter, freqz

    settings = settings or FilterSettings()
    t = np.linspace(0.0, period_s, n)
    fs = (n - 1) / period_s
    b, a = butter(settings.order, 2.0 * settings.cutoff_Hz / fs)
    x = 1.3 * t / period_s
    exact = x.copy()
    for k, amp in ((1, 0.5), (2, 0.2), (3, 0.05)):
        w = 2.0 * np.pi * k / period_s
        gain = np.abs(freqz(b, a, worN=[w / fs])[1][0]) ** 2
        x = x + amp * np.sin(w * t + 0.3 * k)
        exact = exact + gain * amp * np.sin(w * t + 0.3 * k)
    return t, x, exact


def periodic_filter_edges() -> list[CaseResult]:
    """Periodic edges give the exact steady-state response and its end accelerations
    (item 10)."""
    settings = FilterSettings(edges=FilterEdges.PERIODIC)
    t, x, exact = drifting_cycle(settings=settings)

    def acceleration(y):
        return np.gradient(np.gradient(y, t), t)

    periodic = low_pass(x, t, settings)
    ends = np.r_[0:2, -2:0]
    scale = float(np.abs(acceleration(exact)).max())
    reflected = float(np.abs(acceleration(low_pass(x, t, FilterSettings())) -
                             acceleration(exact))[ends].max())
    return [
        _margin_note(check("msk periodic filter: steady-state response",
                           "max |x_f - x_exact| [rad]", 0.0,
                           float(np.abs(periodic - exact).max()), 1e-9, scale=1.0),
                     "one period of extension: the filter's start transient has decayed"),
        _margin_note(check("msk periodic filter: end accelerations",
                           "max |a_f - a_exact| / max |a|", 0.0,
                           float(np.abs(acceleration(periodic) - acceleration(exact))[ends].max())
                           / scale, 1e-6, scale=1.0),
                     f"reflected edges: {reflected / scale:.2f}"),
    ]


# the muscle models' own cases (Hill curves, wrapping) live beside them
CASES += MUSCLE_CASES  # noqa: E305

# the rigid knee's load line, compliant tendons and periodic filter edges (items 8-10)
CASES += [load_line_frontal_moment, compliant_tendon_equilibrium, periodic_filter_edges]
