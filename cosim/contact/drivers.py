"""Knee-simulator drivers: :class:`~cosim.core.stage_data.KneeLoading` for the pose solver.

Boundary conditions (seeds 002-004; DESIGN.md "Knee simulator drivers"):

* **ISO 14243-1-style force control** (:func:`iso14243_1_loading`): flexion prescribed; axial
  force on the femur along -y, its line of action offset medially (default 7 % of the insert's
  medial-lateral width, seed 003; or the offset that gives a chosen medial share such as 60:40);
  AP force and IE torque on the tibia; soft-tissue springs with dead zones on AP and IE (seed 003:
  9.3 N/mm outside ±2.5 mm, 0.36 N m/° outside ±6°; seed 002: 10.4 N/mm, 0.30 N m/°);
  adduction (VV), AP, IE, superior and medial-lateral free.
* **ISO 14243-3-style displacement control** (:func:`iso14243_3_loading`): flexion, AP and IE
  prescribed; axial force with the same medial offset; VV, superior and ML free.
* **Activities** (:func:`activity_loading`): the force-control conditions with the authored
  stair-ascent, stair-descent and squat waveforms of :mod:`cosim.contact.waveforms`.
* **Stanmore-type rig** (:class:`StanmoreRig`, seed 004 Fig. 1 and table 1; any force-control
  driver with ``options.rig``): the femoral component mounted on a carriage that flexes about a
  fixed FE axis, the insert on a tray that turns about a fixed tibial IE axis, each with its
  alignment error (``femoral_alignment``, ``insert_alignment``: 6-vectors of
  :mod:`cosim.implant.alignment`), and the four-spring soft tissue
  (:func:`stanmore_soft_tissue`). See "Simulator frames" below.
* **Musculoskeletal cycles** (:func:`loading_from_knee_cycle`): flexion and ML (and AP, IE, or
  these against soft-tissue springs with ``soft_tissue``) from the
  msk model; the total compressive force on the load line of its medial / lateral split.

Sign conventions, and how the ISO quantities become generalised forces on the femur
(``cosim.core.frames``; the pose is the femur relative to the insert):

* AP force ``F_ap`` on the tibia, + anterior  ->  ``Q_anterior = -F_ap``;
  AP displacement ``d`` of the tibia, + anterior ->  ``anterior = neutral - d``.
* IE torque ``T`` on the tibia, + internal, and IE rotation ``θ`` of the tibia, + internal:
  the ``internal`` DOF of ``cosim.core.frames`` is tibial internal rotation (the femur turning
  about -y relative to the insert), so ``Q_internal = T`` and ``internal = neutral + θ``.
* Axial force ``F`` (compressive) at a line of action ``z_F`` ->  ``Q_superior = -F`` and
  ``Q_adduction = ω_adduction · ((z_F - t_z) e_z × (-F e_y))`` about the femoral origin ``t``.

Simulator frames (``options.rig``; the formulation of seed 004's Stanmore model). The pose
solved is that of the carriage frame F (origin on the femoral FE axis, z along it) in the tray
frame T (origin on the tibial IE axis, y along it, x anterior), and every load is a generalised
force conjugate to it, so the pose solver needs nothing else (:class:`~cosim.core.stage_data.
KneeLoading` carries ``tray_M_insert`` and ``carriage_M_femoral``; results come back in the
insert frame):

* ``carriage_M_femoral = Trans(-p_FE) · pose_matrix(femoral_alignment)``: the component's frame
  origin (for the parametric designs its flexion axis) sits at ``-p_FE`` from the FE axis,
  ``p_FE = (fe_axis_anterior_m, fe_axis_superior_m, 0)``, turned and shifted by its alignment;
* ``tray_M_insert = Trans(-p_IE) · pose_matrix(insert_alignment)``, ``p_IE = (ie_axis_anterior_m,
  0, ie_axis_lateral_m)``: the IE axis position in the nominal insert frame;
* flexion (prescribed) turns F about the FE axis; the femur is free in VV and IS, the tray in AP,
  ML and IE (seed 004 section 2.1), so AP, ML, IE, VV and IS of F in T are all free;
* axial force along -y of T (the tibial axis) on the carriage, at the medial offset; AP force on
  the tray along x through the IE axis (at the FE axis height), which on the femur is
  ``f = -F_ap e_x`` at ``p = (0, t_y, 0)``: ``Q_anterior = -F_ap`` and
  ``Q_j += ω_j · ((p - t) × f)`` (an IE moment ``-t_z F_ap`` when the IE axis is offset
  medial-laterally from the FE axis); IE torque about the IE axis, a couple: ``Q_internal = T``;
* the springs act on F in T with their neutral at the *nominal* placement (zero alignment): the
  springs are fixed to the machine, so a misaligned component starts off their neutral. For a
  tray at AP displacement u and IE rotation θ about the IE axis, the pose of F in T has
  ``anterior = q0 - u - z_F θ + O(θ²)`` and ``internal = q0 + θ``, where ``z_F =
  -ie_axis_lateral_m`` (0 nominally) is the FE axis's ML offset from the tray's pivot, so the
  four springs are diagonal springs on these two DOFs
  (:func:`four_spring_wrench` gives the exact wrench; the neglected terms reach 2 % at ±10°).
  The generalised forces are evaluated at each frame's initial pose (as the axial load's
  moment is), which neglects the change of the moment arms during the solve (a 1 mm ML shift
  under a 200 N AP force: 0.2 N m).
"""

import csv
import logging
from dataclasses import dataclass, fields
from enum import Enum
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cosim.contact.evaluate import dof_axes
from cosim.contact.waveforms import (
    Activity,
    Waveforms,
    activity_waveforms,
    iso14243_1_waveforms,
    iso14243_3_waveforms,
)
from cosim.core.errors import InputError
from cosim.core.frames import pose_from_matrix, pose_matrix
from cosim.core.stage_data import KneeCycle, KneeLoading
from cosim.implant.alignment import alignment_vector, placed_implant
from cosim.implant.contact_centres import CONTACT_DEPTH_M, compartment_contact_centres
from cosim.implant.implant import Implant
from cosim.implant.insert import LATERAL, MEDIAL

__all__ = ["ALIGNED", "SOFT_TISSUE_SEED002", "SOFT_TISSUE_SEED003", "ActivityOptions",
           "AxialLoadOptions", "CsvOptions", "ForceControlOptions", "Iso14243_1Options",
           "Iso14243_3Options", "SoftTissue", "SoftTissueModel",
           "StanmoreRig", "activity_loading", "axial_load_line", "contact_centres_z",
           "displacement_control_loading", "force_control_loading", "iso14243_1_loading",
           "four_spring_wrench", "iso14243_3_loading", "loading_from_csv",
           "loading_from_knee_cycle", "read_waveforms_csv", "stanmore_soft_tissue"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

FLEXION, ADDUCTION, INTERNAL, ANTERIOR, SUPERIOR, LATERAL_DOF = range(6)


@dataclass(frozen=True)
class SoftTissue:
    """Simulator soft-tissue restraint: linear springs outside a dead zone.

    ap_stiffness_N_per_m, ap_dead_zone_m : AP spring and its half-gap.
    ie_stiffness_Nm_per_rad, ie_dead_zone_rad : IE spring and its half-gap.
    """

    ap_stiffness_N_per_m: float
    ap_dead_zone_m: float
    ie_stiffness_Nm_per_rad: float
    ie_dead_zone_rad: float


SOFT_TISSUE_SEED003 = SoftTissue(9.3e3, 2.5e-3, 0.36 * 180 / np.pi, np.radians(6.0))
"""Seed 003 (ISO 14243-1:2009 values): 9.3 N/mm outside ±2.5 mm, 0.36 N m/° outside ±6°."""
SOFT_TISSUE_SEED002 = SoftTissue(10.4e3, 2.5e-3, 0.30 * 180 / np.pi, np.radians(6.0))
"""Seed 002: 10.4 N/mm and 0.30 N m/°; the seed gives no gap size, the ISO ±2.5 mm / ±6° is used."""


STANMORE_SPRING_STIFFNESS_N_PER_M = 5.21e3
"""Seed 004 table 1: spring constant K = 5.21 N/mm (sd 0.09 N/mm)."""
STANMORE_SPRING_OFFSET_M = 28.7e-3
"""Seed 004 table 1: ML position of the spring fixation ΔML = 28.7 mm (sd 0.5 mm)."""


class SoftTissueModel(Enum):
    """Named soft-tissue restraints (driver option ``soft_tissue``)."""

    SEED003 = "seed003"    # ISO 14243-1:2009 springs with dead zones (seed 003)
    SEED002 = "seed002"    # seed 002's springs
    STANMORE = "stanmore"  # four springs of constant K at ±ΔML (seed 004)
    NONE = "none"


def stanmore_soft_tissue(spring_stiffness_N_per_m: float = STANMORE_SPRING_STIFFNESS_N_PER_M,
                         spring_offset_m: float = STANMORE_SPRING_OFFSET_M) -> SoftTissue:
    """The Stanmore simulator's four-spring restraint as AP and IE stiffness (seed 004, Fig. 1).

    Four linear springs of constant K act along AP on the tray, two at ``z = +ΔML`` and two at
    ``z = -ΔML`` from the IE axis (one anterior and one posterior of the tray on each side,
    in parallel). A tray AP displacement u and IE rotation θ move the fixation points by
    ``u + z_i sin θ`` along AP (:func:`four_spring_wrench`), so at the neutral

        k_AP = Σ K = 4 K,    k_IE = Σ K z_i² = 4 K ΔML²,

    with no AP-IE coupling (Σ z_i = 0) and no dead zone. Seed 004 defaults (K = 5.21 N/mm,
    ΔML = 28.7 mm): k_AP = 20.84 N/mm, k_IE = 17.17 N m/rad = 0.300 N m/°, the IE value of
    seed 002's restraint (0.30 N m/°), with twice its AP value (10.4 N/mm).
    """
    k, d = float(spring_stiffness_N_per_m), float(spring_offset_m)
    if not (np.isfinite(k) and k > 0):
        raise InputError(f"must be positive, got {spring_stiffness_N_per_m!r}",
                         "spring_stiffness_N_per_m")
    if not (np.isfinite(d) and d > 0):
        raise InputError(f"must be positive, got {spring_offset_m!r}", "spring_offset_m")
    return SoftTissue(4.0 * k, 0.0, 4.0 * k * d * d, 0.0)


def four_spring_wrench(ap_displacement_m: ArrayLike, ie_rotation_rad: ArrayLike,
                       spring_stiffness_N_per_m: float = STANMORE_SPRING_STIFFNESS_N_PER_M,
                       spring_offset_m: float = STANMORE_SPRING_OFFSET_M,
                       axis_offset_m: float = 0.0) -> tuple[Array, Array]:
    """Exact force and moment of the four Stanmore springs on the tray (seed 004, Fig. 1).

    Springs of constant K along AP, fixed to the tray at ``z_i = axis_offset_m ± ΔML`` (two
    each) from the IE axis; the tray translates ``u`` along AP and turns ``θ`` about the IE axis
    (+y). A fixation point moves by ``u + z_i sin θ`` along AP and sits at ``z_i cos θ``, so

        F_x = -K Σ (u + z_i sin θ),    M_y = -K cos θ Σ z_i (u + z_i sin θ)   (about the IE axis).

    Parameters
    ----------
    ap_displacement_m, ie_rotation_rad : (n,) or scalars, tray AP displacement [m] and IE
        rotation [rad].
    spring_stiffness_N_per_m : K [N/m]; spring_offset_m : ΔML [m].
    axis_offset_m : ML offset of the springs' midline from the IE axis [m] (0 in the rig: it
        couples AP and IE by ``4 K axis_offset_m``).

    Returns
    -------
    (F_x [N], M_y [N m]), shaped like the inputs.
    """
    u = np.asarray(ap_displacement_m, dtype=float)
    th = np.asarray(ie_rotation_rad, dtype=float)
    k = float(spring_stiffness_N_per_m)
    z = float(axis_offset_m) + np.array([1.0, 1.0, -1.0, -1.0]) * float(spring_offset_m)
    stretch = u[..., None] + z * np.sin(th)[..., None]
    force = -k * stretch.sum(axis=-1)
    moment = -k * np.cos(th) * (z * stretch).sum(axis=-1)
    return force, moment


@dataclass(frozen=True)
class StanmoreRig:
    """A Stanmore-type force-controlled knee simulator (seed 004, Fig. 1 and table 1).

    Attributes
    ----------
    fe_axis_anterior_m, fe_axis_superior_m : position of the femoral FE axis in the femoral
        component frame [m]. Default 0, 0: through the component's frame origin, which for the
        parametric designs is their flexion axis (the centre of the distal sagittal arcs).
        Seed 004's rig had it 25.4 mm above its implant's distal condyles (table 1, FEax_IS;
        FEax_AP 0 mm), the same role for its component; the variability of table 1 is applied
        as ``femoral_alignment`` (anterior, superior).
    ie_axis_anterior_m, ie_axis_lateral_m : position of the tibial IE axis in the nominal
        insert frame [m]; seed 004 table 1: 7.62 mm (IEax_AP) and 0 mm (IEax_ML).
    spring_stiffness_N_per_m : K of each of the four springs [N/m]; seed 004: 5.21 N/mm.
    spring_offset_m : ML position ΔML of the spring fixation from the IE axis [m]; seed 004:
        28.7 mm.

    A config gives it as ``load.driver_options.rig: {name: value}`` (SI units; read by the
    orchestrator).
    """

    fe_axis_anterior_m: float = 0.0
    fe_axis_superior_m: float = 0.0
    ie_axis_anterior_m: float = 7.62e-3
    ie_axis_lateral_m: float = 0.0
    spring_stiffness_N_per_m: float = STANMORE_SPRING_STIFFNESS_N_PER_M
    spring_offset_m: float = STANMORE_SPRING_OFFSET_M

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, int | float) or not np.isfinite(v):
                raise InputError(f"must be a finite number, got {v!r}", f"rig.{f.name}")
        stanmore_soft_tissue(self.spring_stiffness_N_per_m, self.spring_offset_m)  # checks

    def soft_tissue(self) -> SoftTissue:
        """The four springs as AP / IE stiffness (:func:`stanmore_soft_tissue`)."""
        return stanmore_soft_tissue(self.spring_stiffness_N_per_m, self.spring_offset_m)

    def carriage_M_femoral(self, femoral_alignment: ArrayLike | None = None) -> Array:
        """(4, 4) the femoral component frame in the carriage frame (origin on the FE axis):
        ``Trans(-p_FE) · pose_matrix(femoral_alignment)``."""
        m = pose_matrix(alignment_vector(femoral_alignment, "femoral_alignment"))
        m[:3, 3] -= (self.fe_axis_anterior_m, self.fe_axis_superior_m, 0.0)
        return m

    def tray_M_insert(self, insert_alignment: ArrayLike | None = None) -> Array:
        """(4, 4) the insert frame in the tray frame (origin on the IE axis):
        ``Trans(-p_IE) · pose_matrix(insert_alignment)``."""
        m = pose_matrix(alignment_vector(insert_alignment, "insert_alignment"))
        m[:3, 3] -= (self.ie_axis_anterior_m, 0.0, self.ie_axis_lateral_m)
        return m


def _soft_tissue(value: "SoftTissue | SoftTissueModel", rig: "StanmoreRig | None"
                 ) -> SoftTissue | None:
    """The restraint of a driver's ``soft_tissue`` option: itself, or the named one (the
    Stanmore springs of ``rig``, or of the default rig)."""
    if isinstance(value, SoftTissue):
        return value
    if value is SoftTissueModel.STANMORE:
        return (rig or StanmoreRig()).soft_tissue()
    return {SoftTissueModel.SEED003: SOFT_TISSUE_SEED003,
            SoftTissueModel.SEED002: SOFT_TISSUE_SEED002,
            SoftTissueModel.NONE: None}[value]


ALIGNED = (0.0,) * 6
"""A component in its nominal place: the zero alignment 6-vector (``POSE_DOFS`` order)."""


@dataclass(frozen=True, kw_only=True)
class AxialLoadOptions:
    """Options of every simulator driver (config ``load.driver_options``, SI units).

    cycle_time_s : cycle period [s].
    medial_offset_m, medial_fraction : medial offset of the axial load (see
        :func:`axial_load_line`; default 7 % of the insert width).
    """

    cycle_time_s: float = 1.0
    medial_offset_m: float | None = None
    medial_fraction: float | None = None


@dataclass(frozen=True, kw_only=True)
class ForceControlOptions(AxialLoadOptions):
    """Options of force control (:func:`force_control_loading`).

    soft_tissue : AP / IE restraint, a :class:`SoftTissue` or a :class:`SoftTissueModel`
        (default seed 003 / ISO values; ``STANMORE``: the four springs of ``rig``).
    rig : a Stanmore-type rig (:class:`StanmoreRig`); None: the components' own frames.
    femoral_alignment, insert_alignment : (6,) component alignment in ``POSE_DOFS`` order
        [rad, m] (given by the study's ``implant`` section); without a rig the axes pass
        through the component origins.
    """

    soft_tissue: SoftTissue | SoftTissueModel = SoftTissueModel.SEED003
    rig: StanmoreRig | None = None
    femoral_alignment: tuple[float, ...] = ALIGNED
    insert_alignment: tuple[float, ...] = ALIGNED


@dataclass(frozen=True, kw_only=True)
class Iso14243_1Options(ForceControlOptions):
    """Options of :func:`iso14243_1_loading`: n_frames over the cycle (101 = 0..100 %),
    peak_axial_N the peak of the axial force curve [N]; the others of
    :class:`ForceControlOptions`."""

    n_frames: int = 101
    peak_axial_N: float = 2600.0


@dataclass(frozen=True, kw_only=True)
class Iso14243_3Options(AxialLoadOptions):
    """Options of :func:`iso14243_3_loading`: n_frames, peak_axial_N as
    :class:`Iso14243_1Options`; the others of :class:`AxialLoadOptions`."""

    n_frames: int = 101
    peak_axial_N: float = 2600.0


@dataclass(frozen=True, kw_only=True)
class ActivityOptions(ForceControlOptions):
    """Options of :func:`activity_loading`: the activity, n_frames, body_mass_kg (scales the
    authored forces in body weights) [kg]; the others of :class:`ForceControlOptions`."""

    activity: Activity = Activity.GAIT
    n_frames: int = 101
    body_mass_kg: float = 75.0


@dataclass(frozen=True, kw_only=True)
class CsvOptions(ForceControlOptions):
    """Options of :func:`loading_from_csv`: the table's path; the others of
    :class:`ForceControlOptions` (the rig and alignment for force-control tables only)."""

    path: Path


def contact_centres_z(implant: Implant, pose: ArrayLike | None = None,
                      depth_m: float = CONTACT_DEPTH_M) -> Array:
    """Medial-lateral position z of the medial and lateral contact centres [m], (2,): the z of
    :func:`cosim.implant.contact_centres.compartment_contact_centres` at ``pose`` (default
    ``implant.neutral_pose``), each compartment pressed ``depth_m`` into its closest node (the
    centres the rigid knee's split is computed about)."""
    return compartment_contact_centres(implant, pose, depth_m)[:, 2]


def axial_load_line(implant: Implant, medial_offset_m: float | None = None,
                    medial_fraction: float | None = None) -> float:
    """z of the axial load's line of action in the insert frame [m].

    ``medial_offset_m``: that far medial (-z) of the femoral origin of ``implant.neutral_pose``.
    ``medial_fraction``: where the static medial share would be that fraction,
    ``z = f z_medial + (1 - f) z_lateral`` with the compartment centres.
    Neither: 7 % of the insert's medial-lateral width medial of the origin (ISO 14243-1, seed 003).
    """
    z0 = implant.neutral_pose[LATERAL_DOF]
    if medial_offset_m is not None and medial_fraction is not None:
        raise InputError("give medial_offset_m or medial_fraction, not both", "axial load")
    if medial_fraction is not None:
        if not 0.0 <= medial_fraction <= 1.0:
            raise InputError(f"must be in [0, 1], got {medial_fraction}", "medial_fraction")
        zc = contact_centres_z(implant)
        return float(medial_fraction * zc[MEDIAL] + (1 - medial_fraction) * zc[LATERAL])
    if medial_offset_m is None:
        width = np.ptp(implant.insert.vertices[:, 2])
        medial_offset_m = 0.07 * width
    return float(z0 - medial_offset_m)


def _axial_generalised(pose: Array, force: Array, z_line: Array) -> tuple[Array, Array]:
    """(Q_adduction, Q_superior) per frame of a compressive force at z ``z_line``."""
    q_add = np.zeros(len(force))
    for i, q in enumerate(pose):  # per frame: the adduction axis depends on the IE angle
        omega = dof_axes(q)[0][ADDUCTION]
        r_z = z_line[i] - q[LATERAL_DOF]
        moment = np.array([r_z * force[i], 0.0, 0.0])  # (r_z e_z) × (-F e_y)
        q_add[i] = omega @ moment
    return q_add, -force


def _springs(soft: SoftTissue | None, neutral) -> tuple[Array, Array, Array]:
    k, w = np.zeros(6), np.zeros(6)
    if soft is not None:
        k[ANTERIOR], w[ANTERIOR] = soft.ap_stiffness_N_per_m, soft.ap_dead_zone_m
        k[INTERNAL], w[INTERNAL] = soft.ie_stiffness_Nm_per_rad, soft.ie_dead_zone_rad
    return k, w, np.asarray(neutral, dtype=float)


def _time(w: Waveforms, cycle_time_s: float) -> Array:
    if not cycle_time_s > 0:
        raise InputError(f"must be positive, got {cycle_time_s!r}", "cycle_time_s")
    return w.gait_percent / 100.0 * cycle_time_s


def _rotation_axes(pose: Array) -> Array:
    """(n, 3, 3) insert-frame axes ω_j of the rotational DOFs per frame (:func:`dof_axes`)."""
    b, g = -pose[:, 1], -pose[:, 2]
    omega = np.zeros((len(pose), 3, 3))
    omega[:, 0] = np.stack([np.sin(g) * np.cos(b), -np.sin(b), np.cos(g) * np.cos(b)], axis=1)
    omega[:, 1] = -np.stack([np.cos(g), np.zeros_like(g), -np.sin(g)], axis=1)
    omega[:, 2, 1] = -1.0
    return omega


def _rig_setup(implant: Implant, rig: StanmoreRig | None, femoral_alignment, insert_alignment):
    """(rig, placed implant, spring neutral, tray_M_insert, carriage_M_femoral) or Nones."""
    fa = alignment_vector(femoral_alignment, "femoral_alignment")
    ia = alignment_vector(insert_alignment, "insert_alignment")
    if rig is None and not (fa.any() or ia.any()):
        return None, implant, None, None, None
    geometry = rig if rig is not None else StanmoreRig(ie_axis_anterior_m=0.0)
    t_m_i, f_m_c = geometry.tray_M_insert(ia), geometry.carriage_M_femoral(fa)
    placed = placed_implant(implant, t_m_i, f_m_c)
    nominal = pose_from_matrix(geometry.tray_M_insert() @ pose_matrix(implant.neutral_pose)
                               @ np.linalg.inv(geometry.carriage_M_femoral()))
    return rig, placed, nominal, t_m_i, f_m_c


def force_control_loading(implant: Implant, w: Waveforms,
                          options: ForceControlOptions = ForceControlOptions(),
                          source: str = "iso14243-1") -> KneeLoading:
    """ISO 14243-1-style force control from any :class:`Waveforms` (see module doc).

    With ``options.rig`` or a non-zero ``options.femoral_alignment`` / ``insert_alignment``
    the loading is expressed in the simulator frames (module doc, "Simulator frames"); without
    them the result is exactly the loading of the components in their own frames.
    """
    n = len(w.gait_percent)
    o = options
    rig_obj, placed, nominal, t_m_i, f_m_c = _rig_setup(implant, o.rig, o.femoral_alignment,
                                                         o.insert_alignment)
    springs = _soft_tissue(o.soft_tissue, rig_obj)
    neutral = np.asarray(placed.neutral_pose, dtype=float)
    pose = np.tile(neutral, (n, 1))
    pose[:, FLEXION] = w.flexion_rad
    z_line = np.full(n, axial_load_line(placed, o.medial_offset_m, o.medial_fraction))
    gen = np.zeros((n, 6))
    gen[:, ADDUCTION], gen[:, SUPERIOR] = _axial_generalised(pose, w.axial_force_N, z_line)
    gen[:, ANTERIOR] = -w.ap_force_N
    gen[:, INTERNAL] = w.ie_torque_Nm
    if t_m_i is not None:  # AP force on the tray through the IE axis, at the FE axis height
        t = pose[:, 3:]
        f = np.zeros((n, 3))
        f[:, 0] = -w.ap_force_N
        arm = np.zeros((n, 3))
        arm[:, 0], arm[:, 2] = -t[:, 0], -t[:, 2]
        moment = np.cross(arm, f)
        gen[:, ADDUCTION] += np.einsum("ni,ni->n", _rotation_axes(pose)[:, 1], moment)
        gen[:, INTERNAL] += np.einsum("ni,ni->n", _rotation_axes(pose)[:, 2], moment)
    k, dz, q0 = _springs(springs, neutral if nominal is None else nominal)
    prescribed = np.zeros(6, dtype=bool)
    prescribed[FLEXION] = True
    return KneeLoading(_time(w, o.cycle_time_s), pose, prescribed, gen, k, dz, q0,
                       source if t_m_i is None else f"{source}+rig", t_m_i, f_m_c)


def displacement_control_loading(implant: Implant, w: Waveforms,
                                 options: AxialLoadOptions = AxialLoadOptions(),
                                 source: str = "iso14243-3") -> KneeLoading:
    """ISO 14243-3-style displacement control from any :class:`Waveforms` (module doc)."""
    n = len(w.gait_percent)
    neutral = np.asarray(implant.neutral_pose, dtype=float)
    pose = np.tile(neutral, (n, 1))
    pose[:, FLEXION] = w.flexion_rad
    pose[:, ANTERIOR] = neutral[ANTERIOR] - w.ap_displacement_m
    pose[:, INTERNAL] = neutral[INTERNAL] + w.ie_rotation_rad
    z_line = np.full(n, axial_load_line(implant, options.medial_offset_m,
                                        options.medial_fraction))
    gen = np.zeros((n, 6))
    gen[:, ADDUCTION], gen[:, SUPERIOR] = _axial_generalised(pose, w.axial_force_N, z_line)
    prescribed = np.zeros(6, dtype=bool)
    prescribed[[FLEXION, INTERNAL, ANTERIOR]] = True
    return KneeLoading(_time(w, options.cycle_time_s), pose, prescribed, gen, source=source)


def iso14243_1_loading(implant: Implant, options: Iso14243_1Options = Iso14243_1Options()
                       ) -> KneeLoading:
    """Force-controlled gait with the approximate ISO 14243-1 waveforms.

    ``implant`` gives the neutral pose (spring centres, initial guess) and the load line;
    ``options`` (:class:`Iso14243_1Options`) the frames, peak axial force, load offset,
    restraint, rig and alignment (:func:`force_control_loading`).
    """
    return force_control_loading(implant, iso14243_1_waveforms(options.n_frames,
                                                               options.peak_axial_N), options)


def iso14243_3_loading(implant: Implant, options: Iso14243_3Options = Iso14243_3Options()
                       ) -> KneeLoading:
    """Displacement-controlled gait with the approximate ISO 14243-3 waveforms (flexion, AP and
    IE prescribed; axial force applied with its medial offset; VV, superior and ML free)."""
    return displacement_control_loading(
        implant, iso14243_3_waveforms(options.n_frames, options.peak_axial_N), options)


def activity_loading(implant: Implant, options: ActivityOptions = ActivityOptions()
                     ) -> KneeLoading:
    """Force-controlled activity (``options.activity``: gait, stair ascent, stair descent,
    squat) with the approximate waveforms of :mod:`cosim.contact.waveforms`; rig and alignment
    as in :func:`force_control_loading`."""
    w = activity_waveforms(options.activity, options.n_frames, options.body_mass_kg)
    return force_control_loading(implant, w, options, source=options.activity.value)


_FORCE_COLUMNS = ("flexion_deg", "axial_force_N", "ap_force_N", "ie_torque_Nm")
_DISP_COLUMNS = ("flexion_deg", "axial_force_N", "ap_displacement_mm", "ie_rotation_deg")


def read_waveforms_csv(path: str | Path) -> Waveforms:
    """Read a simulator table (e.g. the exact ISO 14243 table a user owns) from CSV.

    Header row with these names (units in the names): ``gait_percent`` (0..100, one row per
    frame; a last row at 100 % repeats the first), ``flexion_deg``, ``axial_force_N``, and either
    ``ap_force_N`` + ``ie_torque_Nm`` (force control, part 1) or ``ap_displacement_mm`` +
    ``ie_rotation_deg`` (displacement control, part 3). Signs as in the module doc.
    """
    path = Path(path)
    try:
        with path.open(newline="") as fh:
            rows = list(csv.reader(row for row in fh if row.strip() and not row.startswith("#")))
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror}", str(path)) from None
    if len(rows) < 4:
        raise InputError("needs a header row and at least 3 data rows", str(path))
    header = [h.strip() for h in rows[0]]
    try:
        data = np.array([[float(v) for v in r] for r in rows[1:]])
    except ValueError as exc:
        raise InputError(f"non-numeric value ({exc})", str(path)) from None
    if data.shape[1] != len(header):
        raise InputError("rows and header have different numbers of columns", str(path))
    col = {h: data[:, i] for i, h in enumerate(header)}
    force = all(c in col for c in _FORCE_COLUMNS)
    disp = all(c in col for c in _DISP_COLUMNS)
    if "gait_percent" not in col or not (force or disp):
        raise InputError(f"needs columns gait_percent and {', '.join(_FORCE_COLUMNS)} or "
                         f"{', '.join(_DISP_COLUMNS)}; found {', '.join(header)}", str(path))
    pct = col["gait_percent"]
    if np.any(np.diff(pct) <= 0) or pct[0] < 0 or pct[-1] > 100:
        raise InputError("gait_percent must increase within 0..100", str(path))
    zeros = np.zeros(len(pct))
    return Waveforms(
        pct, np.radians(col["flexion_deg"]), col["axial_force_N"],
        col.get("ap_force_N", zeros), col.get("ie_torque_Nm", zeros),
        col["ap_displacement_mm"] * 1e-3 if disp else zeros,
        np.radians(col["ie_rotation_deg"]) if disp else zeros, name=str(path))


def loading_from_csv(implant: Implant, options: CsvOptions) -> KneeLoading:
    """:class:`KneeLoading` from the CSV table ``options.path`` (:func:`read_waveforms_csv`):
    displacement control when the table has displacement columns, force control otherwise (with
    the rig and alignment of :func:`force_control_loading`; refused for displacement control)."""
    path = Path(options.path)
    w = read_waveforms_csv(path)
    source = f"csv:{path.name}"
    if np.any(w.ap_displacement_m) or np.any(w.ie_rotation_rad):
        if options.rig is not None or np.any(options.femoral_alignment) or \
                np.any(options.insert_alignment):
            raise InputError("rig and component alignment apply to force control only",
                             str(path))
        return displacement_control_loading(implant, w, options, source=source)
    return force_control_loading(implant, w, options, source=source)


def loading_from_knee_cycle(cycle: KneeCycle, implant: Implant, *,
                            soft_tissue: SoftTissue | SoftTissueModel = SoftTissueModel.NONE
                            ) -> KneeLoading:
    """Contact boundary conditions of a musculoskeletal cycle (msk-driven epochs).

    Flexion and lateral follow ``cycle.pose``; superior and adduction are solved under the total
    compressive force ``F = F_m + F_l`` (or ``force_total_N`` where the split is zero) acting at
    the line ``z_F`` in the insert frame:

    * ``cycle.load_line_z_m`` where the cycle carries it (the rigid knee: the line between the
      compartment centres its split was computed about), so the contact carries the
      musculoskeletal model's frontal moment on any insert, worn or not;
    * otherwise (a cycle without it: a user's or a CSV cycle) ``z_F = (F_m z_m + F_l z_l) /
      (F_m + F_l)`` between the compartment contact centres ``z_m, z_l`` probed on this insert
      at each frame's pose (:func:`contact_centres_z`), the varus moment that reproduces the
      split about those centres. On a worn insert the probe lands in the wear scars and moves
      the line (docs/wear.md, "Coupled vs fixed").

    ``soft_tissue`` ``SoftTissueModel.NONE``: anterior and internal follow ``cycle.pose`` too
    (prescribed). A restraint (a :class:`SoftTissue` or a :class:`SoftTissueModel`):
    anterior and internal are solved as well, with no applied AP force or IE torque, against
    the restraint's springs about the cycle's AP / IE (ISO 14243-1 style), so the femur settles
    where the (worn) insert's conformity and the springs balance. It needs a cycle whose AP and
    IE are constant (the rigid knee holds them at the implant's neutral pose); an FDK cycle
    carries its own ligament equilibrium.
    """
    pose = np.array(cycle.pose, dtype=float)
    fm = np.maximum(np.asarray(cycle.force_medial_N, dtype=float), 0.0)
    fl = np.maximum(np.asarray(cycle.force_lateral_N, dtype=float), 0.0)
    split = fm + fl
    total = np.where(split > 0, split, np.maximum(np.asarray(cycle.force_total_N, float), 0.0))
    if not (np.all(np.isfinite(pose)) and np.all(np.isfinite(total))):
        raise InputError("pose and forces must be finite", f"KneeCycle({cycle.source})")
    if cycle.load_line_z_m is not None:
        z_line = np.asarray(cycle.load_line_z_m, dtype=float)
        if not np.all(np.isfinite(z_line)):
            raise InputError("load_line_z_m must be finite", f"KneeCycle({cycle.source})")
    else:
        zc = np.array([contact_centres_z(implant, q) for q in pose])  # (n, 2), per frame
        with np.errstate(invalid="ignore", divide="ignore"):
            z_line = np.where(split > 0, (fm * zc[:, MEDIAL] + fl * zc[:, LATERAL]) / split,
                              pose[:, LATERAL_DOF])
    gen = np.zeros_like(pose)
    gen[:, ADDUCTION], gen[:, SUPERIOR] = _axial_generalised(pose, total, z_line)
    prescribed = np.array([True, False, True, True, False, True])
    springs = _soft_tissue(soft_tissue, None)
    k, dz, q0 = _springs(None, np.zeros(6))
    if springs is not None:
        held = pose[:, [INTERNAL, ANTERIOR]]
        if np.ptp(held, axis=0).max() > 1e-12:
            raise InputError("a soft-tissue restraint needs a cycle with constant AP and IE "
                             "(the rigid knee); this one moves them", "soft_tissue")
        prescribed[[INTERNAL, ANTERIOR]] = False
        k, dz, q0 = _springs(springs, pose[0])
    return KneeLoading(np.asarray(cycle.time_s, dtype=float), pose, prescribed, gen, k, dz, q0,
                       source=f"msk:{cycle.source}" if cycle.source else "msk")
