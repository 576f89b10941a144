"""Static optimisation (muscle recruitment) per frame, in CasADi.

For each frame, with moment arms ``R`` (k actuated DOFs x m muscles), maximum forces ``F0`` and
the inverse-dynamics generalised forces ``tau`` of the actuated DOFs, solve (Crowninshield &
Brand 1981; Anderson & Pandy 2001):

    minimise    sum_i w_i a_i^p  +  sum_j (r_j / r_opt_j)^2
    subject to  R diag(F0) a + r = tau,      0 <= a_i <= 1,

with muscle forces ``F = a F0`` (ideal force generators, :attr:`MuscleModel.IDEAL`), reserve
actuators ``r`` [N m] penalised with optimal torque ``r_opt``, and the criterion
(:class:`Recruitment`): ``p = 2`` with ``w = 1`` (sum of squared activations), ``p = 2`` with
``w`` proportional to the muscle volume (PCSA x optimal fibre length, i.e. F0 x l_opt,
normalised to mean 1; Happee 1994; :func:`cosim.msk.knee_cycle.volume_weights`), or
``p = 3`` (Crowninshield & Brand 1981). Per-muscle recruitment weights (as COMAK's, Smith
et al. 2016) multiply ``w``, and each reserve has its own ``r_opt_j``.

Hill muscles (:attr:`MuscleModel.RIGID_TENDON`, :mod:`cosim.msk.muscles.hill`): the tension is
``F = a s + p`` with a per-frame strength ``s`` (F0 scaled by force-length, force-velocity and
pennation) and passive force ``p``; :meth:`StaticOptimisation.solve` takes both and solves
``R diag(s) a + r = tau - R p``, which is the same problem with the columns of ``R`` scaled by
``s / F0``: the problem built once serves both models.

Solvers. The squared criteria are a strictly convex QP, solved exactly by the primal
active-set method of :func:`cosim.msk.recruitment.active_set.solve_recruitment_qp`, warm-started
from the previous frame's solution and its muscles at a bound (one or two ``k x k`` solves on most
gait
frames, inactive muscles at exactly zero force, equilibrium to round-off); the FDK knee uses
the same solver for its recruitment. The cubed criterion is solved by IPOPT (interior point,
constraint-violation tolerance 1e-10), through a ``casadi.Opti`` problem with parameters
(``R``, ``tau``) built once, turned into a function (``opti.to_function``) and warm-started
from the previous frame. (IPOPT on the squared criteria took 8 ms per frame against about
0.1 ms for the warm-started active set; CasADi's ``qrqp`` returned activations below their
bound on some gait frames, and qpOASES prints a licence banner that cannot be switched off in
the PyPI build.) A call that fails from the warm start is retried once from the cold start.
"""

import logging
from dataclasses import dataclass
from enum import Enum

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from cosim.msk.recruitment.active_set import solve_recruitment_qp

__all__ = ["FrameSolution", "MuscleModel", "Recruitment", "StaticOptimisation",
           "StaticOptimisationSettings"]

log = logging.getLogger(__name__)


class Recruitment(Enum):
    """Recruitment criterion of static optimisation."""

    ACTIVATION_SQUARED = "activation_squared"
    VOLUME_WEIGHTED_SQUARED = "volume_weighted_squared"
    ACTIVATION_CUBED = "activation_cubed"


class MuscleModel(Enum):
    """Force a muscle can exert in static optimisation."""

    IDEAL = "ideal"                # F = a F0
    RIGID_TENDON = "rigid_tendon"  # F = a s + p, rigid-tendon Hill curves (cosim.msk.muscles.hill)


@dataclass(frozen=True)
class StaticOptimisationSettings:
    """Settings of the static optimisation.

    Attributes
    ----------
    criterion : :class:`Recruitment` (default ACTIVATION_SQUARED).
    reserve_optimal_torque_Nm : ``r_opt`` of the reserve actuators [N m] (default 1).
    tolerance : solver tolerance used by IPOPT for the cubed criterion [-] (default 1e-10).
    muscle_model : :class:`MuscleModel` (default IDEAL); the caller computes the strengths of
        RIGID_TENDON (:func:`cosim.msk.muscles.hill.rigid_tendon_forces`) and passes them to
        :meth:`StaticOptimisation.solve`.
    """

    criterion: Recruitment = Recruitment.ACTIVATION_SQUARED
    reserve_optimal_torque_Nm: float = 1.0
    tolerance: float = 1e-10
    muscle_model: MuscleModel = MuscleModel.IDEAL


@dataclass(frozen=True)
class FrameSolution:
    """Solution of one frame: activations (m,), forces (m,) [N], reserves (k,) [N m], the
    equilibrium residual ``|R F + r - tau|_inf`` [N m] and the solver's success flag."""

    activation: NDArray[np.float64]
    force_N: NDArray[np.float64]
    reserve_Nm: NDArray[np.float64]
    residual_Nm: float
    success: bool


class StaticOptimisation:
    """A static-optimisation problem built once for ``k`` DOFs and ``m`` muscles.

    Parameters
    ----------
    max_force_N : (m,) maximum isometric forces F0 [N].
    n_dofs : number of actuated DOFs k.
    settings : :class:`StaticOptimisationSettings`.
    volume_weights : (m,) weights for VOLUME_WEIGHTED_SQUARED (mean 1); ignored otherwise.
    muscle_weights : (m,) per-muscle recruitment weights (COMAK-style) multiplying ``w`` of the
        criterion [-]; default 1.
    reserve_optimal_Nm : (k,) optimal torque ``r_opt`` per actuated DOF [N m]; default the
        settings' ``reserve_optimal_torque_Nm`` for all.

    Attributes
    ----------
    iterations : equality-constrained solves of the last squared-criterion call
        (:func:`cosim.msk.recruitment.active_set.solve_recruitment_qp`).
    """

    def __init__(self, max_force_N: ArrayLike, n_dofs: int,
                 settings: StaticOptimisationSettings = StaticOptimisationSettings(),
                 volume_weights: ArrayLike | None = None,
                 muscle_weights: ArrayLike | None = None,
                 reserve_optimal_Nm: ArrayLike | None = None):
        f0 = np.asarray(max_force_N, dtype=float)
        m, k = len(f0), int(n_dofs)
        self.settings, self.f0, self.k = settings, f0, k
        w = np.ones(m)
        if settings.criterion is Recruitment.VOLUME_WEIGHTED_SQUARED:
            if volume_weights is None:
                raise ValueError("VOLUME_WEIGHTED_SQUARED needs volume_weights")
            w = np.asarray(volume_weights, dtype=float)
        if muscle_weights is not None:
            w = w * np.asarray(muscle_weights, dtype=float)
        self._r_opt = np.broadcast_to(np.asarray(
            settings.reserve_optimal_torque_Nm if reserve_optimal_Nm is None
            else reserve_optimal_Nm, dtype=float), (k,)).copy()
        if w.shape != (m,) or not np.all(w > 0) or not np.all(self._r_opt > 0):
            raise ValueError(f"recruitment weights must be ({m},) positive and reserve optimal "
                             f"torques ({k},) positive")
        power = 3 if settings.criterion is Recruitment.ACTIVATION_CUBED else 2
        self._weights, self._power = w, power
        self.iterations = 0
        # cold start: the active set from all muscles at zero, IPOPT from the interior
        self._cold_a = np.zeros(m) if power == 2 else np.full(m, 0.05)
        self._a0, self._r0 = self._cold_a, np.zeros(k)
        if power == 2:  # squared criteria: the active-set QP, no interior-point problem
            return
        r_opt = ca.DM(self._r_opt)
        opti = ca.Opti()
        a = opti.variable(m)
        r = opti.variable(k)
        moment_arms = opti.parameter(k, m)
        tau = opti.parameter(k)
        opti.minimize(ca.dot(ca.DM(w), a ** power) + ca.sumsqr(r / r_opt))
        opti.subject_to(ca.mtimes(moment_arms, a * ca.DM(f0)) + r == tau)
        opti.subject_to(opti.bounded(0, a, 1))
        opti.solver("ipopt", {"print_time": False, "error_on_fail": False},
                    {"print_level": 0, "tol": settings.tolerance, "sb": "yes",
                     "constr_viol_tol": settings.tolerance, "warm_start_init_point": "yes",
                     "mu_init": 1e-3, "mu_min": 1e-14})
        self._fn = opti.to_function("static_optimisation", [moment_arms, tau, a, r], [a, r],
                                    ["moment_arms", "tau", "a0", "r0"], ["a", "r"])

    @property
    def weights(self) -> NDArray[np.float64]:
        """(m,) the criterion's weights ``w`` (per-muscle weights included) [-]."""
        return self._weights

    @property
    def reserve_optimal_Nm(self) -> NDArray[np.float64]:
        """(k,) optimal torques ``r_opt`` of the reserves [N m]."""
        return self._r_opt

    def _solve_once(self, r_mat, t, a0, r0):
        a, r = self._fn(r_mat, t, a0, r0)
        return np.asarray(a).ravel(), np.asarray(r).ravel()

    def solve(self, moment_arms: ArrayLike, tau: ArrayLike, strength_N: ArrayLike | None = None,
              passive_N: ArrayLike | None = None) -> FrameSolution:
        """Solve one frame, warm-started from the previous call.

        Parameters
        ----------
        moment_arms : (k, m) moment arms of the actuated DOFs [m or -].
        tau : (k,) generalised forces to balance [N m or N].
        strength_N : (m,) force at full activation ``s`` [N]; default F0 (ideal muscles).
        passive_N : (m,) passive force ``p`` [N], added to ``a s``; default 0.

        Returns
        -------
        :class:`FrameSolution` whose ``force_N`` is the tension ``a s + p``.
        """
        r_mat = np.asarray(moment_arms, dtype=float)
        t = np.asarray(tau, dtype=float)
        s = self.f0 if strength_N is None else np.asarray(strength_N, dtype=float)
        p = np.zeros_like(self.f0) if passive_N is None else np.asarray(passive_N, dtype=float)
        if s.shape != self.f0.shape or p.shape != self.f0.shape:
            raise ValueError(f"strength and passive force must be ({len(self.f0)},), got "
                             f"{s.shape} and {p.shape}")
        r_eff = r_mat * (s / self.f0)  # columns scaled: R diag(s) a = r_eff diag(F0) a
        t_eff = t - r_mat @ p
        b_mat = r_eff * self.f0
        starts = ((self._a0, self._r0), (self._cold_a, np.zeros(self.k)))
        for a0, r0 in starts:
            if self._power == 2:
                qp = solve_recruitment_qp(b_mat, t_eff, self._weights, self._r_opt, a0)
                a, r, converged = qp.activation, qp.reserve_Nm, qp.success
                self.iterations = qp.iterations
            else:
                a, r = self._solve_once(r_eff, t_eff, a0, r0)
                a, converged = np.clip(a, 0.0, 1.0), True
            force = a * s + p
            residual = float(np.max(np.abs(r_mat @ force + r - t))) if len(t) else 0.0
            ok = bool(converged and np.all(np.isfinite(a))
                      and residual <= 1e-6 * max(1.0, np.abs(t).max()))
            if ok:  # warm start the next frame; otherwise retry once from a cold start
                self._a0, self._r0 = a, r
                break
        return FrameSolution(a, force, r, residual, ok)
