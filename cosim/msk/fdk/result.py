"""Results of the FDK knee (:mod:`cosim.msk.fdk`): one evaluation, one frame, one cycle, and the
contact stage's input at the solved equilibrium."""

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cosim.core.arrays import freeze_arrays
from cosim.core.errors import InputError
from cosim.core.stage_data import KneeCycle, KneeLoading
from cosim.msk.fdk.settings import FdkFrameStatus
from cosim.msk.ligaments import LigamentState
from cosim.msk.recruitment.optimisation import FrameSolution

__all__ = ["Evaluation", "FdkResult", "FrameSolve", "equilibrium_loading"]

_LOADED = np.array([1, 4])  # adduction and superior: load-controlled in the contact stage


@dataclass(frozen=True)
class Evaluation:
    """The residual and its parts at one knee state, muscle tensions given.

    Attributes
    ----------
    residual : (5,) or (10,) unbalanced generalised forces on the solved unknowns (tibiofemoral
        [N m, N m, N, N, N], then the patellar ones [N m]).
    contact : the tibiofemoral contact result (:class:`~cosim.msk.fdk.TibiofemoralContact`).
    pf_contact : the patellofemoral contact result, or None on the held track.
    ligaments : :class:`~cosim.msk.ligaments.LigamentState`.
    regularisation : (5,) regularising generalised force on the secondary DOFs [N m, N].
    patella_regularisation : (5,) that on the patellar coordinates [N m], or None.
    tau : (nv,) RNEA generalised forces with every load applied [N m, N].
    patellofemoral_force_N : the contact force with a free patella, the joint reaction on the
        held track [N].
    patellar_tendon_N : tendon tension [N] (NaN on the held track).
    q : (nq,) model state.
    recruitment : the recruitment solved at this state (the coupled fallback) or None.
    """

    residual: NDArray[np.float64]
    contact: Any
    pf_contact: Any
    ligaments: LigamentState
    regularisation: NDArray[np.float64]
    patella_regularisation: NDArray[np.float64] | None
    tau: NDArray[np.float64]
    patellofemoral_force_N: float
    patellar_tendon_N: float
    q: NDArray[np.float64]
    recruitment: FrameSolution | None = None

    def badness(self, tolerance: NDArray[np.float64]) -> float:
        """max |r_i| / tol_i: at most 1 on a converged frame."""
        return float(np.max(np.abs(self.residual) / tolerance))


@dataclass(frozen=True)
class FrameSolve:
    """One frame's solve: the state ``z`` (pose (6,), then the patellar coordinates (5,) with a
    free patella), its :class:`Evaluation`, the recruitment (None without muscles), LM
    iterations, recruitment passes and the :class:`~cosim.msk.fdk.FdkFrameStatus`."""

    z: NDArray[np.float64]
    evaluation: Evaluation
    recruitment: FrameSolution | None
    iterations: int
    passes: int
    status: FdkFrameStatus

    @property
    def converged(self) -> bool:
        return self.status is FdkFrameStatus.CONVERGED


@dataclass(frozen=True)
class FdkResult:
    """The FDK knee over one cycle (right-leg form).

    Attributes
    ----------
    time_s, gait_percent : (n,).
    pose : (n, 6) solved femur-in-insert pose (``POSE_DOFS``) [rad, m].
    q : (n, nq) model states at the solution [rad, m].
    activation, muscle_force_N : (n, m) [-], [N]; reserve_Nm : (n, k) reserves of the actuated
        DOFs [N m].
    ligament_names : (b,); ligament_force_N, ligament_strain : (n, b) [N], [-].
    force_medial_N, force_lateral_N, force_total_N : (n,) tibiofemoral contact forces from the
        contact model at the solved pose [N].
    patellofemoral_force_N : (n,) force across the patellofemoral joint [N].
    residual : (n, 5) secondary residual ``r`` (adduction, internal [N m]; anterior, superior,
        lateral [N]).
    regularisation : (n, 5) the regularising generalised force at the solution [N m, N].
    regularisation_share : (n,) |regularising force| / (|contact force| + |ligament forces|)
        over the translational DOFs [-] (must stay < 0.01).
    iterations : (n,) LM iterations; recruitment_passes : (n,).
    status : (n,) :class:`FdkFrameStatus`; converged : (n,) status is CONVERGED.
    body_weight_N : [N]; timing_s : seconds spent in ``contact`` (tibiofemoral),
        ``contact_pf`` (patellofemoral), ``ligaments``, ``recruitment``, ``dynamics`` (RNEA,
        kinematics, muscle paths, the patella map) and ``total`` (wall), and ``cpu``: the
        process CPU time of the cycle [s].
    patella_free : whether the five patellofemoral DOFs were solved (a patellofemoral contact
        was given) or the patella rode the held track.
    patella_q : (n, 6) patellofemoral joint coordinates at the solution (``pf_anterior,
        pf_superior, pf_lateral`` [m]: the patella frame origin in the femoral knee frame;
        ``pf_flexion, pf_tilt, pf_rotation`` [rad]).
    patella_xi : (n, 5) the solved patellar coordinates (tendon angles a, b; patellar flexion,
        tilt, rotation) [rad] (NaN on the held track).
    patella_residual : (n, 5) residual generalised forces on ``patella_xi`` [N m] (0 on the held
        track).
    patella_regularisation : (n, 5) the patella's regularising generalised force [N m].
    patellar_tendon_N : (n,) patellar-tendon tension [N] (NaN on the held track).
    patellofemoral_peak_pressure_Pa, patellofemoral_area_m2 : (n,) button contact statistics
        (0 on the held track; NaN when the contact result does not report them).
    contact_generalised_force : (n, 6) the tibiofemoral contact's generalised force on the
        femur at the solution, conjugate to the pose [N m, N] (what
        :func:`equilibrium_loading` hands the contact stage).
    solver_counts : events of the cycle's solve: ``differenced_jacobians`` (forward-difference
        Jacobians formed), ``analytic_jacobians`` (analytic ones formed afresh,
        :meth:`FdkKnee.analytic_jacobian`), ``coupled_fallbacks`` (frames that reached the
        coupled LM), ``handovers`` (joint-scheme frames that stalled and were handed over to
        the alternation), ``unsettled`` (frames reported converged on the residual alone: it
        met the tolerance, but no step settled the pose, :mod:`cosim.msk.fdk.convergence`).
    carried_jacobian : the Newton matrices the solve held after its first frame, per block:
        ``(dr/dz less the contacts' part, the tensions it was formed with or None)``; a later
        solve of the same frames (the next epoch's) starts from them
        (``fdk_trial(start_jacobian=...)``) instead of differencing one.
    """

    time_s: NDArray
    gait_percent: NDArray
    pose: NDArray
    q: NDArray
    activation: NDArray
    muscle_force_N: NDArray
    reserve_Nm: NDArray
    ligament_names: tuple[str, ...]
    ligament_force_N: NDArray
    ligament_strain: NDArray
    force_medial_N: NDArray
    force_lateral_N: NDArray
    force_total_N: NDArray
    patellofemoral_force_N: NDArray
    residual: NDArray
    regularisation: NDArray
    regularisation_share: NDArray
    iterations: NDArray
    recruitment_passes: NDArray
    status: tuple[FdkFrameStatus, ...]
    converged: NDArray
    body_weight_N: float
    timing_s: dict = field(default_factory=dict)
    patella_free: bool = False
    patella_q: NDArray | None = None
    patella_xi: NDArray | None = None
    patella_residual: NDArray | None = None
    patella_regularisation: NDArray | None = None
    patellar_tendon_N: NDArray | None = None
    patellofemoral_peak_pressure_Pa: NDArray | None = None
    patellofemoral_area_m2: NDArray | None = None
    contact_generalised_force: NDArray | None = None
    solver_counts: dict = field(default_factory=dict)
    carried_jacobian: dict = field(default_factory=dict)

    def __post_init__(self):
        freeze_arrays(self)

    def knee_cycle(self, source: str = "fdk") -> KneeCycle:
        """The contact stage's input: pose, forces, ligament forces per bundle, residual norm."""
        return KneeCycle(
            time_s=self.time_s, pose=self.pose, force_medial_N=self.force_medial_N,
            force_lateral_N=self.force_lateral_N, force_total_N=self.force_total_N,
            patellofemoral_force_N=self.patellofemoral_force_N,
            ligament_forces_N={n: self.ligament_force_N[:, i]
                               for i, n in enumerate(self.ligament_names)},
            residual=np.linalg.norm(np.hstack([self.residual, self.patella_residual])
                                    if self.patella_residual is not None else self.residual,
                                    axis=1),
            converged=self.converged, source=source)


def equilibrium_loading(result: FdkResult) -> KneeLoading:
    """The contact stage's boundary conditions of an FDK cycle: its equilibrium, not a second one.

    Flexion, internal rotation, anterior and lateral follow the solved pose; adduction and
    superior start at it and carry the load the contact carried there,
    ``generalised_force = -Q_c`` (:attr:`FdkResult.contact_generalised_force`). On the insert
    the FDK solved against (same contact settings), the contact stage's pose solve starts in
    equilibrium and takes no iteration: its pose and forces are the FDK's. On a worn insert
    (the fixed arm reusing epoch 0's loading) the femur settles into the wear under the same
    load, as a fixed load should. (``cosim.contact.loading_from_knee_cycle``, which the rigid
    knee keeps, solves superior and adduction under the total force on the load line the rigid
    knee's split was computed about, ``KneeCycle.load_line_z_m``: another load model.)
    """
    if result.contact_generalised_force is None:
        raise InputError("the result holds no contact generalised force",
                         "equilibrium_loading(result)")
    n = len(result.time_s)
    gen = np.zeros((n, 6))
    gen[:, _LOADED] = -np.asarray(result.contact_generalised_force)[:, _LOADED]
    prescribed = np.ones(6, dtype=bool)
    prescribed[_LOADED] = False
    return KneeLoading(np.asarray(result.time_s, dtype=float),
                       np.asarray(result.pose, dtype=float), prescribed, gen, source="msk:fdk")
