"""Force-dependent kinematics (FDK) of the knee: the secondary tibiofemoral DOFs solved per frame.

The primary motion of every frame comes from the trial (pelvis, hip, knee flexion, ankle). The
five secondary tibiofemoral DOFs ``s = (adduction, internal, anterior, superior, lateral)`` of
``cosim.core.frames.POSE_DOFS`` are solved so that their generalised forces balance
(quasi-statically: their own velocities and accelerations are neglected), and the muscle
recruitment balances the actuated primary DOFs at that knee pose.

Residual on the secondary DOFs, conjugate to the pose (femur in insert) coordinates::

    r(s) = S tau_tf(q(s); F, L(s)) - Q_c(s) - Q_reg(s)

* ``tau_tf`` = the tibiofemoral rows of ``pinocchio.rnea(q, v, a, f_ext)`` with the ground
  reaction, the muscle tensions ``F`` and the ligament tensions ``L(s)`` (Blankevoort 1991
  bundles, :mod:`cosim.msk.ligaments`) applied as external wrenches: the generalised force the
  joint would have to supply. ``S = diag(-1, 1, -1, -1, -1, -1)`` maps the model's joint
  coordinates to the pose (``q_tf = S pose``, :mod:`cosim.msk.model`), and, being its own
  inverse, the joint's generalised forces to the pose's.
* ``Q_c`` = the generalised contact force on the femur conjugate to the pose, from the contact
  stage on the current (possibly worn) insert: ``contact(pose).generalised_force``. The contact
  acts between femur and tibia, so its virtual work on the relative coordinate is the joint's.
* ``Q_reg = -K_reg (s - s_neutral)``: a small regularising spring towards the implant's neutral
  pose (``FdkSettings.regularisation_*``; defaults 200 N/m and 0.2 N m/rad) that keeps the
  Newton matrix regular where ligaments are slack and contact is light; its share of the load is
  reported per frame and must stay below 1 % (``regularisation_share``).

The seam to the contact stage is :class:`TibiofemoralContact`: any callable ``pose (6,) ->``
object with ``generalised_force`` (6,), ``force_medial_N``, ``force_lateral_N``,
``force_total_N``. ``cosim.contact.evaluate_contact`` bound to an implant and settings is one
(``functools.partial(evaluate_contact, implant, settings=ContactSettings())``); msk never imports
the contact stage (DESIGN.md).

Layout: :mod:`~cosim.msk.fdk.settings` (settings, frame status, the two contact seams),
:mod:`~cosim.msk.fdk.residual` (the workspace :class:`FdkKnee`: state, loads, residual,
recruitment), :mod:`~cosim.msk.fdk.solver` (the frame loop) and :mod:`~cosim.msk.fdk.result`
(typed results: :class:`Evaluation`, :class:`FrameSolve`, :class:`FdkResult`; and
:func:`equilibrium_loading`, the contact stage's input at the solved pose, so that the
tibiofemoral equilibrium is solved once). The analytic contacts of the verification cases and
tests are in :mod:`cosim.msk.verification`.

Solver (per frame, warm-started from the previous frame's pose and Newton matrix): a nested
scheme around the existing static optimisation.

1. recruitment: moment arms ``R`` at the current knee pose; static optimisation
   (:class:`cosim.msk.recruitment.optimisation.StaticOptimisation`) of the actuated DOFs against
   ``tau_act = RNEA(ground reaction + ligaments) - S Q_c`` (the contact's flexion moment);
2. with the muscle tensions held, Newton on ``r(s) = 0`` globalised by the potential energy
   (``r = dU/ds``: every load is conservative at held tensions), whose Jacobian is the
   contact's analytic stiffness plus a Broyden secant of the rest, carried from pass to pass
   and frame to frame and formed afresh (analytically where covered) only when a step finds
   no energy descent; then, if it has not converged, Levenberg-Marquardt
   (:mod:`cosim.core.least_squares`, the helper the contact pose solver uses too) from there;
3. repeat 1-2 until ``r`` evaluated with the *new* recruitment at the new pose meets the
   tolerance (default 1 N and 0.05 N m per DOF). Then both the secondary DOFs and the
   actuated primary DOFs are in equilibrium at the reported pose;
4. if the alternation does not settle (soft, lightly loaded swing frames, where a few newtons
   of muscle tension move the knee's IE rotation by degrees), LM on ``r(s, F_SO(s))`` with the
   recruitment re-solved inside every residual, its Jacobian thus holding dF/ds.

``FdkSettings(scheme="joint")`` replaces steps 1-3 by one QP per iteration in the activations,
the reserves and the secondary step, the linearised secondary equilibrium as its rows
(COMAK-style, :mod:`cosim.msk.fdk.joint`); it has the same solutions.

Each frame starts from the previous solution plus its last increment (a linear predictor). A
frame that fails is re-approached from the previous frame's pose in four flexion increments
(path following). Frames that still do not reach the tolerance keep their best iterate and are
reported with their status (never silently accepted). Without muscles
(``FdkSettings.muscles=False``) step 1 is skipped (a passive knee).

Patella. By default (``patellofemoral=None``) it stays on its kinematic track
(:func:`cosim.msk.model.patella_q`: constant patellar-tendon length, patellar flexion 0.7 x knee
flexion) with the quadriceps as a pulley, and MPFL and LPFL tensions are computed on that
track. Given a :class:`PatellofemoralContact` (the button on the trochlea, e.g.
``functools.partial(cosim.contact.evaluate_patellofemoral, button, trochlea, settings=...)``)
the patella is free: the quadriceps end on it, an inextensible patellar tendon joins it to the
tibial tuberosity (:func:`cosim.msk.model.with_patellar_tendon`) and its five coordinates
``xi`` (tendon direction, patellar rotations; :func:`cosim.msk.model.tendon_patella_q`) are
solved with the tibiofemoral ones, ``z = (s, xi)``, to the same tolerances (0.05 N m on each
``xi``, about 1 N at the tendon origin). The reduced residuals are ``(dq/dz)^T tau`` less the
contact and regularising forces::

    r_s  = [S tau_tf + (dq_pf/dpose)^T tau_pf]_s - Q_c - Q_reg
    r_xi = (dq_pf/dxi)^T tau_pf - Q_reg,xi          (Q_reg,xi towards the held track)

with the patellofemoral contact wrench applied in the RNEA on the patella and, opposite, on the
femur; the tendon tension is the constraint's multiplier, ``T = tau_pf[:3] . u``. The
recruitment's knee-flexion row is the reduced one at fixed ``xi``. The secondary solve is the
joint solve of all ten unknowns (``FdkSettings.block_sweeps`` block Gauss-Seidel sweeps,
patella then tibiofemoral, before it; default none); a constant
quadriceps tone (``FdkSettings.quadriceps_tone_N``) keeps the idle patella in the groove. Its
Jacobians are secant ones too, with the button's part exact (``-A^T K A`` from the contact's
analytic stiffness, :meth:`FdkKnee.patella_part`) like the tibiofemoral contact's; an
inherited Jacobian gets the quadriceps' part of the tension change since it was formed,
``sum dF_i d2L_i/dz2`` (:meth:`FdkKnee.tension_part`, :mod:`cosim.msk.fdk.path_hessians`),
since the quadriceps end on the patella.

References: Andersen MS et al. (2017) Introduction to force-dependent kinematics. J Biomech Eng
139:091001. Blankevoort L, Huiskes R (1991) J Biomech Eng 113:263-269. Zhang J et al. (seed 000).
"""

from cosim.msk.fdk.residual import FdkKnee, joint_line_height, patellar_geometry, quadriceps_preload
from cosim.msk.fdk.result import Evaluation, FdkResult, FrameSolve, equilibrium_loading
from cosim.msk.fdk.settings import (
    SECONDARY,
    DifferentiableContact,
    FdkFrameStatus,
    FdkScheme,
    FdkSettings,
    PatellofemoralContact,
    TibiofemoralContact,
)
from cosim.msk.fdk.solver import build_knee, fdk_knee_cycle, fdk_trial, passive_flexion

__all__ = [
    "SECONDARY",
    "DifferentiableContact",
    "Evaluation",
    "FdkFrameStatus",
    "FdkKnee",
    "FdkResult",
    "FdkScheme",
    "FdkSettings",
    "FrameSolve",
    "PatellofemoralContact",
    "TibiofemoralContact",
    "build_knee",
    "equilibrium_loading",
    "fdk_knee_cycle",
    "fdk_trial",
    "joint_line_height",
    "passive_flexion",
    "patellar_geometry",
    "quadriceps_preload",
]
