"""Settings, frame status and the contact seams of the FDK knee (:mod:`cosim.msk.fdk`).

The unknowns of a frame are the five secondary tibiofemoral DOFs ``SECONDARY`` of the pose
(``cosim.core.frames.POSE_DOFS``; flexion is prescribed) and, with a free patella, its five
coordinates ``xi``. Residuals are met per DOF to ``FdkSettings.tolerance`` (1 N on the
translations, 0.05 N m on the rotations).
"""

from dataclasses import dataclass
from enum import Enum
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from cosim.core.errors import InputError, parse_enum
from cosim.msk.ligaments import LigamentSet, load_ligaments

__all__ = ["ROTATIONAL", "SECONDARY", "DifferentiableContact", "FdkFrameStatus", "FdkScheme",
           "FdkSettings", "PatellofemoralContact", "TibiofemoralContact"]

SECONDARY = np.array([1, 2, 3, 4, 5])  # adduction, internal, anterior, superior, lateral
ROTATIONAL = np.array([True, True, False, False, False])  # of SECONDARY


class TibiofemoralContact(Protocol):
    """Contact of the femoral component on the current insert at one pose.

    ``contact(pose)`` with ``pose`` (6,) the femur-in-insert pose (``POSE_DOFS``) returns an
    object with ``generalised_force`` (6,) [N m, N] (on the femur, conjugate to the pose),
    ``force_medial_N``, ``force_lateral_N`` and ``force_total_N`` [N], e.g. a
    ``cosim.contact.ContactResult``.
    """

    def __call__(self, pose: NDArray[np.float64]): ...


@runtime_checkable
class DifferentiableContact(Protocol):
    """A :class:`TibiofemoralContact` that also gives its stiffness: ``contact.with_jacobian(
    pose)`` returns ``(result, dQ/dpose (6, 6))``, the analytic Jacobian of the generalised
    force, e.g. ``cosim.contact.InsertContact``. The FDK's Jacobians then use it instead of
    finite differences of the contact."""

    def __call__(self, pose: NDArray[np.float64]): ...

    def with_jacobian(self, pose: NDArray[np.float64]) -> tuple[Any, NDArray[np.float64]]: ...


class PatellofemoralContact(Protocol):
    """Contact of the patellar button on the trochlea at one patella pose.

    ``contact(femur_M_patella)`` with the (4, 4) pose of the patella frame in the
    femoral-component frame returns an object with ``force_N`` (3,) [N] and ``moment_Nm`` (3,)
    [N m]: the femur's action on the patella in the femoral-component frame, the moment about
    the patella frame origin; and ``force_total_N`` [N], e.g. a
    ``cosim.contact.PatellofemoralResult``
    (``functools.partial(evaluate_patellofemoral, button, trochlea, settings=...)``).
    """

    def __call__(self, femur_M_patella: NDArray[np.float64]): ...



class FdkScheme(Enum):
    """How a frame couples the muscle recruitment with the secondary equilibrium."""

    ALTERNATION = "alternation"  # recruitment, then Newton at held tensions, repeated
    JOINT = "joint"  # one QP per iteration in (activations, reserves, step): cosim.msk.fdk.joint


class FdkFrameStatus(Enum):
    """Outcome of one frame's solve."""

    CONVERGED = "converged"
    MAX_ITERATIONS = "max_iterations"
    STALLED = "stalled"
    RECRUITMENT_FAILED = "recruitment_failed"


@dataclass(frozen=True)
class FdkSettings:
    """Settings of the FDK knee.

    Attributes
    ----------
    force_tolerance_N : largest residual force on the AP, IS, ML DOFs of a converged frame (1 N).
    moment_tolerance_Nm : same for VV and IE moments (0.05 N m).
    pose_tolerance_m, pose_tolerance_rad : a converged frame is also settled in its pose: the
        Newton step ``-J^-1 r`` that the frame's current Jacobian predicts from the converged
        residual is at most this on every solved translation / rotation (default 1e-6 m,
        0.01 deg; :func:`cosim.msk.fdk.convergence.settled`). The residual test alone leaves
        a soft DOF of stiffness ``k`` anywhere in ``|dz| <= tol / k``; the translations' bound
        binds on the stiff superior DOF, where it holds the contact force (measured: docs/fdk.md).
    max_iterations : Levenberg-Marquardt iterations of one solve of a frame, all recruitment
        passes together: the joint scheme's QP iterations, or the alternation's. A joint frame
        that is handed over gets up to this many in each of the two; the coupled fallback
        (``coupled_iterations``) and a failed frame's sub-stepped re-approach (each sub-step a
        solve of its own) come on top.
    max_recruitment_passes : static-optimisation / secondary-pose alternations per frame.
    recruitment_relaxation : from the second pass on, the secondary solve uses
        ``F + w (F_SO - F)`` (0 < w <= 1; default 1, no relaxation: on the generic cycle w = 0.5
        converged fewer frames, 87 against 101 of 101, the coupled fallback doing better);
        convergence is always checked with the recruitment ``F_SO`` at the current pose itself.
    coupled_iterations : LM iterations of the fallback that re-solves the recruitment inside
        every residual (frames where the alternation does not settle; 0 switches it off).
        Default 80: with the warm-started active-set recruitment the fallback is cheap, and on
        the generic cycle (held patella) 80 converge 101 of 101 frames against 100 with 30.
    regularisation_N_per_m, regularisation_Nm_per_rad : stiffness of the regularising spring
        towards the neutral pose (200 N/m, 0.2 N m/rad).
    max_step_m, max_step_rad : largest change of a secondary DOF per iteration (1 mm, 0.03 rad).
    fd_step_m, fd_step_rad : forward-difference steps of the Jacobian (1e-7 m, 1e-6 rad).
    energy_merit : the secondary solve with the tensions held is Newton globalised by the
        potential energy, whose gradient the residual is, before LM on ``|r|^2`` (default
        True; see :func:`cosim.msk.fdk.solver._energy_newton`: the least-squares merit has
        non-root local minima where a condyle lifts off); False: LM only.
    secant_jacobian : with a contact that gives its stiffness (``DifferentiableContact``), the
        Jacobian after an accepted step is the secant one: the contact's part exact, the rest
        (muscles, ligaments, dynamics) by Broyden's update, differenced again only when a step
        with it fails (default True; False: forward differences at every accepted step). With
        a free patella the button's part is exact too (its contact's analytic stiffness;
        :attr:`cosim.msk.fdk.FdkKnee.secant`: a button contact without one gets differenced
        Jacobians, since its few contact nodes make its stiffness jump, which a rank-one
        update does not follow).
    block_sweeps : with a free patella, patella / tibiofemoral Gauss-Seidel sweeps per secondary
        solve before the joint solve of all ten unknowns (default 0: the joint solve only; see
        :func:`cosim.msk.fdk.solver.solve_secondary`). With the differenced Jacobians of the
        free patella (both contacts linearised), generic frames 0-20 took 4.2 s of CPU with
        0 sweeps against 6.5 s with 1, and frames 58-74 took 12.0 s against 19.8 s, every
        frame converged in both. The sweeps helped the earlier Broyden / LM Jacobians, whose
        patellar part was noisy.
    quadriceps_tone_N : with a free patella, a constant total quadriceps tension [N] (shared in
        proportion to the maximum forces, :func:`quadriceps_preload`) added to the recruited
        tensions and seen by the recruitment as a passive load (default 50 N): without it the
        patella of a frame with idle quadriceps rests on the groove under its own weight
        (about 1 N), where the button contact is a node or two and its residual is not
        smooth at the 0.05 N m tolerance. Not applied on the held track.
    muscles : recruit muscles (False: a passive knee, muscle forces zero).
    ligaments : the bundles (None: the built-in set, :func:`cosim.msk.ligaments.load_ligaments`).
    excluded_ligaments : bundle or group names left out (e.g. ``("PCL",)`` for a
        posterior-stabilised knee).
    scheme : :class:`FdkScheme` (or its value): ``JOINT`` (default since session 9), the
        COMAK-style solve of :mod:`cosim.msk.fdk.joint` (the secondary equilibrium as rows of
        the recruitment QP, one QP per iteration; a frame that stalls is handed over to the
        alternation), or ``ALTERNATION``, recruitment and held-tension Newton in turn; the
        coupled fallback serves both (their convergence and cost measured: docs/fdk.md).
    joint_proximal_weight : the joint QP's cost ``1/2 W |d|^2`` of the secondary step ``d`` in
        units of the step caps, against the activations' ``sum w a^2`` (> 0; default 1e-3).
        At a converged state the step, and with it the term, is zero: the weight changes the
        path, not the solution. On the generic cycle (held patella, docs/fdk.md) 1e-3 took
        the fewest iterations of 1e-6 ... 0.1: a smaller price leaves the step to Newton
        alone and needs more fresh Jacobians, a larger one holds the pose back.
    joint_stall_iterations : a joint-scheme frame whose distance from converged (the largest
        residual in units of its tolerance, and, once within it, the predicted Newton step in
        units of the pose tolerance, :func:`cosim.msk.fdk.convergence.distance`) has not
        fallen below 0.9 x the best so far in this many iterations (the best kept across the
        switch of measure: no fresh window starts where the residual meets its tolerance), or
        whose steps find no energy descent twice, is handed over to the alternation from
        where it stands (the two have the same solutions; ``FdkResult.solver_counts
        ["handovers"]``; default 5).
    """

    force_tolerance_N: float = 1.0
    moment_tolerance_Nm: float = 0.05
    pose_tolerance_m: float = 1e-6
    pose_tolerance_rad: float = float(np.radians(0.01))
    max_iterations: int = 100
    max_recruitment_passes: int = 8
    recruitment_relaxation: float = 1.0
    coupled_iterations: int = 80
    regularisation_N_per_m: float = 200.0
    regularisation_Nm_per_rad: float = 0.2
    max_step_m: float = 1e-3
    max_step_rad: float = 0.03
    fd_step_m: float = 1e-7
    fd_step_rad: float = 1e-6
    energy_merit: bool = True
    secant_jacobian: bool = True
    block_sweeps: int = 0
    quadriceps_tone_N: float = 50.0
    muscles: bool = True
    ligaments: LigamentSet | None = None
    excluded_ligaments: tuple[str, ...] = ()
    scheme: FdkScheme = FdkScheme.JOINT
    joint_proximal_weight: float = 1e-3
    joint_stall_iterations: int = 5

    def __post_init__(self):
        if not isinstance(self.scheme, FdkScheme):
            object.__setattr__(self, "scheme", parse_enum(FdkScheme, self.scheme,
                                                          "FdkSettings.scheme", "scheme"))
        positive = ("force_tolerance_N", "moment_tolerance_Nm", "pose_tolerance_m",
                    "pose_tolerance_rad", "max_iterations",
                    "max_recruitment_passes", "recruitment_relaxation", "max_step_m",
                    "max_step_rad", "fd_step_m", "fd_step_rad", "joint_proximal_weight")
        for name in positive:
            if not getattr(self, name) > 0:
                raise InputError(f"must be > 0, got {getattr(self, name)!r}",
                                 f"FdkSettings.{name}")
        if self.joint_stall_iterations < 1:
            raise InputError(f"must be >= 1, got {self.joint_stall_iterations!r}",
                             "FdkSettings.joint_stall_iterations")
        if self.coupled_iterations < 0:
            raise InputError("must be >= 0", "FdkSettings.coupled_iterations")
        if self.quadriceps_tone_N < 0:
            raise InputError("must be >= 0", "FdkSettings.quadriceps_tone_N")
        if self.block_sweeps < 0:
            raise InputError("must be >= 0", "FdkSettings.block_sweeps")
        if self.recruitment_relaxation > 1:
            raise InputError("must be in (0, 1]", "FdkSettings.recruitment_relaxation")
        for name in ("regularisation_N_per_m", "regularisation_Nm_per_rad"):
            if not getattr(self, name) >= 0:
                raise InputError("must be >= 0", f"FdkSettings.{name}")

    @property
    def tolerance(self) -> NDArray[np.float64]:
        """(5,) residual tolerance per secondary DOF [N m, N m, N, N, N]."""
        return np.where(ROTATIONAL, self.moment_tolerance_Nm, self.force_tolerance_N)

    @property
    def regularisation(self) -> NDArray[np.float64]:
        """(5,) regularising stiffness per secondary DOF [N m/rad or N/m]."""
        return np.where(ROTATIONAL, self.regularisation_Nm_per_rad, self.regularisation_N_per_m)

    @property
    def max_step(self) -> NDArray[np.float64]:
        return np.where(ROTATIONAL, self.max_step_rad, self.max_step_m)

    @property
    def fd_step(self) -> NDArray[np.float64]:
        return np.where(ROTATIONAL, self.fd_step_rad, self.fd_step_m)

    def ligament_set(self) -> LigamentSet:
        base = self.ligaments if self.ligaments is not None else load_ligaments()
        return base.without(self.excluded_ligaments) if self.excluded_ligaments else base

