"""One gait trial through the rigid-knee musculoskeletal model: joint moments, muscle forces and
the tibiofemoral boundary conditions (:class:`cosim.core.stage_data.KneeCycle`).

Per frame: states from the trial (:func:`cosim.msk.dynamics.right_leg_states`), inverse dynamics
``tau`` (RNEA with the ground reaction), moment arms ``R = -dL/dq``, static optimisation on the
actuated DOFs (:mod:`cosim.msk.recruitment.optimisation`), then a second RNEA with the muscle
tensions added as external wrenches on the segments they pull. Its spatial force across the
tibiofemoral joint,
``f_tf`` (the wrench the femur exerts on the tibia, insert frame), is the joint reaction: the
held secondary DOFs carry it. The total contact force is its compressive component along the
tibial axis, ``F = -f_y``; the medial / lateral split balances the varus-valgus moment about the
compartment centres ``c_m``, ``c_l``:

    F_m + F_l = F,      z_m F_m + z_l F_l = M_x(c),     M(c) = M(o) - c x f,

where ``c`` is at the articular height (Schipplein & Andriacchi 1991; Winby et al. 2009), each
clipped to ``[0, F]``. The centres (:class:`SplitCentres`, :func:`split_centres`) are by default
the condyles' contact centres on the intact insert at the neutral pose
(:func:`compartment_contact_centres`): the points where each compartment's resultant acts, so
that the contact stage, loaded on the same line, carries the same split; the compartments' area
centroids (:func:`compartment_centroids`), which average in the eminence flanks, sit nearer the
midline (docs/msk.md, "The split's centres"). The :class:`KneeCycle` carries the line of action
this split puts the total force on, ``z_F = (z_m F_m + z_l F_l) / F`` (:func:`load_line_z`;
``M_x(c) / F`` where the split is not clipped), about the same centres, so the contact stage
loads the insert with the same frontal moment instead of re-deriving it on the current, possibly
worn, insert. The patellofemoral force is the magnitude of the force across the patellofemoral
joint. With muscles applied, the actuated DOFs' RNEA output equals the reserves.
"""

import logging
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from cosim.core.arrays import freeze_arrays
from cosim.core.errors import InputError
from cosim.core.stage_data import KneeCycle
from cosim.implant.contact_centres import CONTACT_DEPTH_M, compartment_contact_centres
from cosim.implant.insert import LATERAL, MEDIAL
from cosim.msk.dynamics import FilterSettings, TrialStates, ground_wrench, right_leg_states
from cosim.msk.model import ACTUATED_COORDINATES, TIBIOFEMORAL_SIGN, LowerLimbModel, build_model
from cosim.msk.model_description import load_model_description
from cosim.msk.muscles.geometry import muscle_geometry, muscle_joint_forces
from cosim.msk.muscles.hill import rigid_tendon_forces
from cosim.msk.recruitment.optimisation import (
    MuscleModel,
    Recruitment,
    StaticOptimisation,
    StaticOptimisationSettings,
)
from cosim.msk.subject.alignment import aligned
from cosim.msk.trials.trial import GaitTrial

__all__ = ["CONTACT_DEPTH_M", "MskResult", "MskSettings", "SplitCentres", "analyse_trial",
           "axial_force_contributions", "compartment_centroids", "compartment_contact_centres",
           "knee_cycle", "load_line_z", "model_for_trial", "recruitment_vectors",
           "split_centres", "split_compartments", "volume_weights"]

log = logging.getLogger(__name__)

class SplitCentres(Enum):
    """The compartment centres the rigid knee splits its joint reaction about."""

    CONTACT = "contact"                # the condyles' contact centres (compartment_contact_centres)
    AREA_CENTROIDS = "area_centroids"  # the compartments' area centroids (compartment_centroids)


@dataclass(frozen=True)
class MskSettings:
    """Settings of the musculoskeletal stage.

    Attributes
    ----------
    filter : kinematics filter (:class:`FilterSettings`, default 6 Hz).
    optimisation : static optimisation settings.
    height_m : subject height for scaling [m]; None keeps the model's reference height.
    segment_lengths_m : explicit segment lengths (``femur``, ``tibia``, ``calcn``, ``pelvis``)
        [m], e.g. from a subject's scaled OpenSim model; override ``height_m`` per segment.
    joint_locations_m : explicit joint locations in the parent frame (right-leg form), e.g. a
        subject's hip centre ``{"hip": (x, y, z)}`` [m].
    model_path : model description YAML; None = the built-in generic model.
    osim_model_path : a subject's OpenSim model whose muscles (paths, wraps, parameters) replace
        the description's (:func:`cosim.msk.osim.muscles.with_osim_muscles`); None: the
        description's muscles.
    femoral_alignment, insert_alignment : (6,) component alignment poses (``POSE_DOFS`` order,
        [rad, m]) of :func:`cosim.msk.model.build_model`; default aligned.
    knee_frontal_offset_m : the subject's knee centre medial (+, valgus) or lateral (-, varus)
        of the hip-ankle line [m] (:func:`cosim.msk.subject.alignment.static_alignment` of a static
        trial); the model's knee is moved by it, hip and ankle stay (0: straight leg).
    recruitment_weights : muscle name -> recruitment weight multiplying the criterion's ``w_i``
        (COMAK-style, > 0; unnamed muscles 1) [-].
    reserve_optimal_torques_Nm : actuated coordinate -> its reserve's optimal torque ``r_opt``
        [N m] (unnamed: ``optimisation.reserve_optimal_torque_Nm``).
    actuated : coordinates balanced by muscles and reserves (default
        :data:`~cosim.msk.model.ACTUATED_COORDINATES`: hip 3, knee flexion, ankle); the other
        coordinates are held and carry their generalised force as a joint reaction.
    split_centres : the compartment centres of the medial / lateral split
        (:class:`SplitCentres`, default the condyles' contact centres).
    compartment_centres_m : ((3,), (3,)) medial and lateral centres of the split, insert frame
        [m], used instead of ``split_centres`` of the insert given (a study passes those of its
        intact insert, so a worn one does not move them); None: from the insert.
    """

    filter: FilterSettings = FilterSettings()
    optimisation: StaticOptimisationSettings = StaticOptimisationSettings()
    height_m: float | None = None
    segment_lengths_m: dict[str, float] = field(default_factory=dict)
    joint_locations_m: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    model_path: str | Path | None = None
    osim_model_path: str | Path | None = None
    knee_frontal_offset_m: float = 0.0
    recruitment_weights: dict[str, float] = field(default_factory=dict)
    reserve_optimal_torques_Nm: dict[str, float] = field(default_factory=dict)
    actuated: tuple[str, ...] = ACTUATED_COORDINATES
    femoral_alignment: tuple[float, ...] = (0.0,) * 6
    insert_alignment: tuple[float, ...] = (0.0,) * 6
    split_centres: SplitCentres = SplitCentres.CONTACT
    compartment_centres_m: tuple[tuple[float, float, float], ...] | None = None

    def __post_init__(self):
        if self.compartment_centres_m is not None:
            c = np.asarray(self.compartment_centres_m, dtype=float)
            if c.shape != (2, 3) or not np.all(np.isfinite(c)) or c[0, 2] == c[1, 2]:
                raise ValueError("compartment_centres_m must be two finite (x, y, z) points "
                                 f"(medial, lateral) at different z, got "
                                 f"{self.compartment_centres_m!r}")
            object.__setattr__(self, "compartment_centres_m", tuple(map(tuple, c.tolist())))


@dataclass(frozen=True)
class MskResult:
    """Everything the rigid-knee model computes for one trial (right-leg form).

    Attributes
    ----------
    time_s : (n,) [s]; gait_percent : (n,).
    pose : (n, 6) tibiofemoral pose (``POSE_DOFS``) [rad, m].
    q : (n, nq) states [rad, m]; tau : (n, nv) inverse-dynamics generalised forces [N m, N].
    activation : (n, m) [-]; muscle_force_N : (n, m) [N].
    reserve_Nm : (n, k) reserve actuator torques of the actuated DOFs [N m].
    equilibrium_residual_Nm : (n,) max |R F + r - tau| over the actuated DOFs [N m].
    tibiofemoral_wrench : (n, 6) force [N] and moment about the insert origin [N m] of the
        femur on the tibia, insert frame.
    force_medial_N, force_lateral_N, force_total_N : (n,) compressive contact forces [N].
    patellofemoral_force_N : (n,) [N].
    converged : (n,) solver success.
    body_weight_N : [N].
    """

    time_s: NDArray
    gait_percent: NDArray
    pose: NDArray
    q: NDArray
    tau: NDArray
    activation: NDArray
    muscle_force_N: NDArray
    reserve_Nm: NDArray
    equilibrium_residual_Nm: NDArray
    tibiofemoral_wrench: NDArray
    force_medial_N: NDArray
    force_lateral_N: NDArray
    force_total_N: NDArray
    patellofemoral_force_N: NDArray
    converged: NDArray
    body_weight_N: float
    muscle_names: tuple[str, ...] = ()

    def __post_init__(self):
        freeze_arrays(self)

    @property
    def force_magnitude_N(self) -> NDArray:
        """(n,) magnitude of the tibiofemoral reaction force [N] (as the eTibia reports it)."""
        return np.linalg.norm(self.tibiofemoral_wrench[:, :3], axis=1)


def compartment_centroids(insert) -> NDArray[np.float64]:
    """(2, 3) area centroids of the MEDIAL (row 0) and LATERAL (row 1) articular nodes [m]."""
    out = np.zeros((2, 3))
    for row, label in ((0, MEDIAL), (1, LATERAL)):
        sel = insert.compartment == label
        w = insert.node_areas[sel]
        out[row] = (insert.node_positions[sel] * w[:, None]).sum(0) / w.sum()
    return out


def split_centres(implant, settings: MskSettings) -> NDArray[np.float64]:
    """(2, 3) medial / lateral centres of the split [m]: ``settings.compartment_centres_m``, or
    those of ``settings.split_centres`` on ``implant``'s insert."""
    if settings.compartment_centres_m is not None:
        return np.array(settings.compartment_centres_m)
    if settings.split_centres is SplitCentres.AREA_CENTROIDS:
        return compartment_centroids(implant.insert)
    return compartment_contact_centres(implant)


def split_compartments(wrench: ArrayLike, centres: ArrayLike):
    """Medial / lateral / total compressive force from joint-reaction wrenches.

    Parameters
    ----------
    wrench : (n, 6) force and moment about the insert origin, femur on tibia, insert frame.
    centres : (2, 3) medial and lateral compartment centres, insert frame [m].

    Returns
    -------
    (medial, lateral, total) : three (n,) arrays [N], see the module docstring.
    """
    w = np.atleast_2d(np.asarray(wrench, dtype=float))
    c = np.asarray(centres, dtype=float)
    f, m_o = w[:, :3], w[:, 3:]
    point = np.array([0.0, c[:, 1].mean(), 0.0])
    m_c = m_o - np.cross(point, f)
    total = np.maximum(-f[:, 1], 0.0)
    z_m, z_l = c[0, 2], c[1, 2]
    lateral = np.clip((m_c[:, 0] - z_m * total) / (z_l - z_m), 0.0, total)
    return total - lateral, lateral, total


def load_line_z(medial_N: ArrayLike, lateral_N: ArrayLike, centres: ArrayLike) -> NDArray:
    """(n,) z of the line of action of the split's resultant [m]:

        z_F = (z_m F_m + z_l F_l) / (F_m + F_l),

    ``z_m, z_l`` the z of the medial and lateral ``centres`` ((2, 3), insert frame [m]) the
    split (:func:`split_compartments`) was computed about; the centres' midpoint where both
    forces vanish (no axial load, so no moment).
    """
    fm = np.asarray(medial_N, dtype=float)
    fl = np.asarray(lateral_N, dtype=float)
    z_m, z_l = np.asarray(centres, dtype=float)[:, 2]
    total = fm + fl
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, (z_m * fm + z_l * fl) / total, 0.5 * (z_m + z_l))


def model_for_trial(trial: GaitTrial, neutral_pose: ArrayLike,
                    settings: MskSettings = MskSettings()) -> LowerLimbModel:
    """The generic model scaled to the trial's body mass (and settings' height / lengths), with
    the subject model's muscles and the frontal alignment where the settings give them."""
    d = load_model_description(settings.model_path)
    d = d.scaled(trial.body_mass_kg, settings.height_m, settings.segment_lengths_m or None,
                 settings.joint_locations_m or None)
    if settings.osim_model_path is not None:
        from cosim.msk.osim.muscles import with_osim_muscles
        from cosim.msk.osim.reader import read_osim

        d = with_osim_muscles(d, read_osim(settings.osim_model_path), trial.side, neutral_pose)
    if settings.knee_frontal_offset_m:
        d = aligned(d, settings.knee_frontal_offset_m)
    return build_model(d, neutral_pose, settings.femoral_alignment, settings.insert_alignment)


def volume_weights(lm: LowerLimbModel) -> NDArray:
    """(m,) muscle volume weights, mean 1: ``V ~ F0 l_opt`` (PCSA x optimal fibre length), or
    ``F0 x`` muscle-tendon length at the neutral pose where the description gives no fibre
    lengths."""
    fiber = np.array([m.optimal_fiber_length_m for m in lm.description.muscles])
    if not np.all(np.isfinite(fiber)):
        from cosim.msk.muscles.geometry import muscle_lengths

        log.info("no optimal fibre lengths in %s: volume ~ F0 x path length",
                 lm.description.source)
        fiber = muscle_lengths(lm, lm.neutral_q())
    v = lm.max_force_N * fiber
    return v / v.mean()


def recruitment_vectors(lm: LowerLimbModel, settings: MskSettings):
    """``(muscle_weights (m,), reserve_optimal_Nm (k,))`` of :class:`StaticOptimisation` from
    the settings' per-muscle weights and per-coordinate reserves (names checked)."""
    for given, known, what, key in ((settings.recruitment_weights, lm.muscle_names, "muscle",
                                     "recruitment_weights"),
                                    (settings.reserve_optimal_torques_Nm, settings.actuated,
                                     "actuated coordinate", "reserve_optimal_torques_Nm")):
        unknown = sorted(set(given) - set(known))
        if unknown:
            raise InputError(f"no {what} {unknown} in {lm.description.source}", key)
        bad = sorted(k for k, v in given.items()
                     if not (isinstance(v, int | float) and np.isfinite(v) and v > 0))
        if bad:
            raise InputError(f"must be > 0 for {bad}", key)
    weights = np.array([float(settings.recruitment_weights.get(n, 1.0))
                        for n in lm.muscle_names])
    r_opt = np.array([float(settings.reserve_optimal_torques_Nm.get(
        c, settings.optimisation.reserve_optimal_torque_Nm)) for c in settings.actuated])
    return weights, r_opt


def analyse_trial(trial: GaitTrial, neutral_pose: ArrayLike, centres: ArrayLike,
                  settings: MskSettings = MskSettings(),
                  model: LowerLimbModel | None = None,
                  states: TrialStates | None = None) -> MskResult:
    """Inverse dynamics + static optimisation + joint reaction of one trial.

    Parameters
    ----------
    trial : the gait cycle (either side; a left one is mirrored to the right model).
    neutral_pose : (6,) tibiofemoral pose of the rigid knee's secondary DOFs [rad, m].
    centres : (2, 3) medial / lateral compartment centres, insert frame [m].
    model : a prebuilt model (default :func:`model_for_trial`).
    states : precomputed states (default from the trial).
    """
    lm = model if model is not None else model_for_trial(trial, neutral_pose, settings)
    st = states if states is not None else right_leg_states(lm, trial, None, settings.filter)
    n, m = len(st.q), lm.n_muscles
    act = lm.indices(settings.actuated)
    weights = volume_weights(lm) \
        if settings.optimisation.criterion is Recruitment.VOLUME_WEIGHTED_SQUARED else None
    so = StaticOptimisation(lm.max_force_N, len(act), settings.optimisation, weights,
                            *recruitment_vectors(lm, settings))
    arch = lm.architecture if settings.optimisation.muscle_model is MuscleModel.RIGID_TENDON \
        else None
    data = lm.model.createData()
    tau = np.zeros((n, lm.nq))
    a_out, f_out = np.zeros((n, m)), np.zeros((n, m))
    res, eq = np.zeros((n, len(act))), np.zeros(n)
    wrench, pf = np.zeros((n, 6)), np.zeros(n)
    ok = np.zeros(n, dtype=bool)
    jt, jp = lm.joint_ids["tibiofemoral"], lm.joint_ids["patellofemoral"]
    warm: dict = {}   # ellipsoid wraps start from the previous frame's path
    for i in range(n):
        geo = muscle_geometry(lm, data, st.q[i], jacobians=True, warm=warm)
        grf = ground_wrench(lm, data, st.grf_force_N[i], st.grf_point_m[i], st.grf_torque_Nm[i])
        tau[i] = pin.rnea(lm.model, data, st.q[i], st.v[i], st.a[i],
                          [pin.Force(w[:3], w[3:]) for w in grf])
        strength = passive = None
        if arch is not None:  # Hill muscles: dL/dt = -r^T v
            strength, passive = rigid_tendon_forces(arch, geo.lengths,
                                                    -geo.moment_arms.T @ st.v[i])
        sol = so.solve(geo.moment_arms[act], tau[i, act], strength, passive)
        a_out[i], f_out[i], res[i], eq[i], ok[i] = (sol.activation, sol.force_N,
                                                    sol.reserve_Nm, sol.residual_Nm, sol.success)
        ext = grf + muscle_joint_forces(lm, data, geo, sol.force_N)
        pin.rnea(lm.model, data, st.q[i], st.v[i], st.a[i],
                 [pin.Force(w[:3], w[3:]) for w in ext])
        f_tf = data.f[jt]
        wrench[i] = np.hstack([f_tf.linear, f_tf.angular])
        pf[i] = np.linalg.norm(data.f[jp].linear)
    med, lat, tot = split_compartments(wrench, centres)
    if not ok.all():
        log.warning("%s: static optimisation failed in %d of %d frames", trial.name,
                    int((~ok).sum()), n)
    pose = st.q[:, lm.tibiofemoral] * TIBIOFEMORAL_SIGN
    return MskResult(st.time_s - st.time_s[0], np.asarray(trial.gait_percent), pose, st.q, tau,
                     a_out, f_out, res, eq, wrench, med, lat, tot, pf, ok, trial.body_weight_N,
                     lm.muscle_names)


def knee_cycle(trial: GaitTrial, implant, settings: MskSettings = MskSettings()) -> KneeCycle:
    """Tibiofemoral boundary conditions of a trial for the contact stage from the rigid knee.

    The pose has the trial's knee flexion and the implant's neutral pose in the other DOFs;
    forces from :func:`analyse_trial`, split about the centres of :func:`split_centres`, and the
    load line of that split (:func:`load_line_z`, the same centres). The force-dependent-kinematics
    knee, which solves the secondary DOFs against a contact model, is
    :func:`cosim.msk.fdk.fdk_knee_cycle` (it builds on this module, not the reverse).

    Parameters
    ----------
    trial : gait cycle; implant : ``cosim.implant.Implant`` (right-knee form) of the same side
        as the trial's instrumented leg (else :class:`InputError`).
    """
    if trial.side is not implant.side:
        raise InputError(f"the trial's instrumented leg is {trial.side.value} but the implant "
                         f"is a {implant.side.value} knee", f"knee_cycle({trial.name!r})")
    neutral = np.asarray(implant.neutral_pose, dtype=float)
    centres = split_centres(implant, settings)
    result = analyse_trial(trial, neutral, centres, settings)
    return KneeCycle(
        time_s=result.time_s, pose=result.pose, force_medial_N=result.force_medial_N,
        force_lateral_N=result.force_lateral_N, force_total_N=result.force_total_N,
        patellofemoral_force_N=result.patellofemoral_force_N, ligament_forces_N={},
        residual=np.linalg.norm(result.reserve_Nm, axis=1), converged=result.converged,
        source="msk-static-optimisation",
        muscle_forces_N=dict(zip(result.muscle_names, result.muscle_force_N.T, strict=True)),
        muscle_activations=dict(zip(result.muscle_names, result.activation.T, strict=True)),
        load_line_z_m=load_line_z(result.force_medial_N, result.force_lateral_N, centres))


def axial_force_contributions(trial: GaitTrial, neutral_pose: ArrayLike, result: MskResult,
                              frame: int, settings: MskSettings = MskSettings()) -> dict:
    """Split the compressive tibiofemoral force of one frame into its sources.

    The joint reaction is linear in the muscle tensions, so ``F = F_ext + sum_i F_i`` where
    ``F_ext`` is the reaction with the ground reaction, gravity and inertia only and ``F_i`` the
    change that muscle ``i``'s tension adds.

    Returns
    -------
    ``{"external": F_ext, <muscle>: F_i, ...}`` [N] (muscles with a tension above 1 N).
    """
    lm = model_for_trial(trial, neutral_pose, settings)
    st = right_leg_states(lm, trial, None, settings.filter)
    data = lm.model.createData()
    jt = lm.joint_ids["tibiofemoral"]
    q, v, a = st.q[frame], st.v[frame], st.a[frame]
    geo = muscle_geometry(lm, data, q, jacobians=False)
    grf = ground_wrench(lm, data, st.grf_force_N[frame], st.grf_point_m[frame],
                        st.grf_torque_Nm[frame])

    def axial(wrenches) -> float:
        pin.rnea(lm.model, data, q, v, a, [pin.Force(w[:3], w[3:]) for w in wrenches])
        return float(-data.f[jt].linear[1])

    base = axial(grf)
    out = {"external": base}
    for k, name in enumerate(lm.muscle_names):
        f = np.zeros(lm.n_muscles)
        f[k] = result.muscle_force_N[frame, k]
        if f[k] > 1.0:
            out[name] = axial(grf + muscle_joint_forces(lm, data, geo, f)) - base
    return out
