"""The Pinocchio lower-limb model built from a :class:`ModelDescription`.

Kinematic tree (right leg; a left leg is solved as its mirror image, see :func:`right_leg_trial`
in :mod:`cosim.msk.knee_cycle`)::

    ground -(pelvis: Tx Ty Tz Rz Rx Ry)- pelvis -(hip: Rz Rx Ry)- femur
        femur -(tibiofemoral: Rz Rx Ry T3, one JointModelComposite)- tibia (insert frame)
            tibia -(ankle: revolute, Inman axis)- talus -(subtalar)- calcn
        femur -(patellofemoral: T3 Rz Rx Ry)- patella

The pelvis joint is a 6-DOF floating joint written as translation + body-fixed Z-X-Y Euler
angles (OpenSim's ``ground_pelvis``), so that ``q`` and ``v`` have the same size and trial
coordinates apply directly.

Tibiofemoral joint. Its composite gives ``femur_M_insert = Rz(q0) Rx(q1) Ry(q2) T(q3:6)``. With
the pose of ``cosim.core.frames`` (``insert_M_femur = [R, t]``, ``R = Ry(-int) Rx(-add)
Rz(flex)``), the inverse is ``R^T T(-t)`` with ``R^T = Rz(-flex) Rx(add) Ry(int)``, hence
``q_tf = S pose`` with ``S = diag(-1, 1, 1, -1, -1, -1)`` (:func:`tibiofemoral_q`); the
generalised forces conjugate to the pose are ``S tau_tf``. The child frame of the joint is the
insert frame; the tibia segment's own frame (where its inertia and muscle points are written)
coincides with the femoral knee frame at the implant's neutral pose.

Patellofemoral joint: translation of the patella frame origin (the patellar tendon origin at the
inferior pole) in the femoral knee frame, then patellar flexion, tilt and spin. In this model its
six coordinates are held by :func:`patella_q` (tendon origin riding the tibial rotation, so the
patellar tendon keeps its length; patellar flexion = ratio x knee flexion) and the quadriceps
pass over the patella as a frictionless pulley to the tibial tuberosity.

Free patella (:func:`with_patellar_tendon`, used by the FDK knee with patellofemoral contact):
the quadriceps paths end on the patella and their shared last segment, patella frame origin ->
tibial tuberosity, becomes an inextensible patellar tendon of the length it has at the neutral
configuration. The patella then has five coordinates ``xi`` (:func:`tendon_patella_q`): the
tendon direction in the insert (tibia joint) frame, ``w = (sin a cos b, cos a cos b, sin b)``
(a: sagittal angle from superior towards anterior, b: towards lateral), and the three patellar
rotations of the joint, the flexion counted from the held track's (``pf_flexion = xi_2 - k
theta``, k the patellar flexion ratio, theta the knee flexion), tilt and rotation as in the
6-coordinate joint. At fixed ``xi`` a change of knee flexion therefore moves the patella as the
held track does: with the tibia about the flexion axis and flexing by k theta, i.e. along the
trochlea, so that the patellofemoral contact does almost no work on the knee-flexion
coordinate (the quadriceps' moment arm seen by the recruitment is the mechanism's). The tendon
origin is ``p = K_M_insert (x_tub + L w)`` with ``K_M_insert`` the insert frame in the
patellofemoral joint's parent (femoral knee) frame; its tension is the constraint's Lagrange
multiplier, recovered from the joint force (``T = tau_pf[:3] . u``, u the unit vector from the
tendon origin to the tuberosity).
"""

import logging
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from cosim.core.errors import InputError
from cosim.core.frames import (
    inverse_transform,
    pose_matrices,
    pose_matrix,
    tibial_point_derivatives,
)
from cosim.msk.model_description import (
    JointType,
    ModelDescription,
    WrapKind,
    load_model_description,
)

__all__ = [
    "ACTUATED_COORDINATES",
    "GRAVITY_MPS2",
    "TIBIOFEMORAL_SIGN",
    "LowerLimbModel",
    "PatellarTendon",
    "WrapGeometry",
    "build_model",
    "patella_q",
    "tendon_coordinates",
    "tendon_patella_q",
    "tibiofemoral_q",
    "with_patellar_tendon",
]

log = logging.getLogger(__name__)

GRAVITY_MPS2 = 9.80665

#: Coordinates balanced by muscles (and reserve actuators) in static optimisation by default:
#: hip (3), knee flexion, ankle and subtalar. (The subtalar joint was held while the generic
#: peroneus longus path inverted it; with the evertors behind the lateral malleolus balancing
#: it changes the PS ss1 knee force RMSE by -0.02 BW, docs/msk.md.)
ACTUATED_COORDINATES = ("hip_flexion", "hip_adduction", "hip_rotation", "knee_flexion",
                        "ankle_angle", "subtalar_angle")

#: ``q_tf = TIBIOFEMORAL_SIGN * pose`` (see the module docstring).
TIBIOFEMORAL_SIGN = np.array([-1.0, 1.0, 1.0, -1.0, -1.0, -1.0])

_AXES = {"x": pin.JointModelRX, "y": pin.JointModelRY, "z": pin.JointModelRZ}


def _composite(parts: str) -> pin.JointModelComposite:
    joint = pin.JointModelComposite()
    for p in parts:
        joint.addJoint(pin.JointModelTranslation() if p == "t" else _AXES[p]())
    return joint


def tibiofemoral_q(pose: ArrayLike) -> NDArray[np.float64]:
    """Tibiofemoral joint coordinates from ``POSE_DOFS`` poses: (..., 6) -> (..., 6)."""
    return np.asarray(pose, dtype=float) * TIBIOFEMORAL_SIGN


def patella_q(flexion: ArrayLike, inferior_pole_m: ArrayLike, ratio: float) -> NDArray:
    """Held patellofemoral coordinates for knee flexion angles.

    ``p(θ) = Rz(-θ) p0`` (the tendon origin rotates with the tibia about the flexion axis, so its
    distance to the tibial tuberosity is constant) and patellar flexion ``-ratio θ`` about the
    femoral z axis (joint rotation sign), no tilt or spin.

    Parameters
    ----------
    flexion : (n,) knee flexion [rad].
    inferior_pole_m : (3,) tendon origin at full extension, femoral knee frame [m].
    ratio : patellar flexion / knee flexion [-].

    Returns
    -------
    (n, 6) ``pf_anterior, pf_superior, pf_lateral, pf_flexion, pf_tilt, pf_rotation``.
    """
    th = np.atleast_1d(np.asarray(flexion, dtype=float))
    p0 = np.asarray(inferior_pole_m, dtype=float)
    c, s = np.cos(th), np.sin(th)
    q = np.zeros((len(th), 6))
    q[:, 0] = c * p0[0] + s * p0[1]
    q[:, 1] = -s * p0[0] + c * p0[1]
    q[:, 2] = p0[2]
    q[:, 3] = -ratio * th
    return q


@dataclass(frozen=True)
class PatellarTendon:
    """The inextensible patellar tendon of the free-patella model.

    Attributes
    ----------
    tuberosity_m : (3,) tibial attachment in the insert (tibia joint) frame [m].
    length_m : tendon length, patella frame origin to the tuberosity [m].
    knee_M_insert0 : (4, 4) constant part of the insert placement in the patellofemoral joint's
        parent frame: ``K = placement_pf^-1 placement_tf`` (``K_M_insert = K pose_matrix^-1``).
    """

    tuberosity_m: NDArray[np.float64]
    length_m: float
    knee_M_insert0: NDArray[np.float64]


@dataclass(frozen=True)
class WrapGeometry:
    """A wrapping surface of the built model (see :class:`~cosim.msk.model_description.
    WrapDescription`), in the frame of the Pinocchio joint carrying it.

    Attributes
    ----------
    kind : :class:`~cosim.msk.model_description.WrapKind`; joint : Pinocchio joint id.
    centre_m : (3,) [m]; axis, side : (3,) unit vectors or None; radius_m [m];
    semi_axes_m : (3, 3) an ellipsoid's semi-axis vectors (columns) or None [m];
    ring_radius_m : a torus' ring radius (``radius_m`` its tube, ``axis`` its symmetry axis).
    segment : index of the straight path segment (``segment_from`` / ``segment_to``) it wraps.
    group : ``"<muscle index>:<group>"`` for grouped wraps (see ``WrapDescription.group``), "".
    """

    kind: WrapKind
    joint: int
    centre_m: NDArray[np.float64]
    radius_m: float
    segment: int
    axis: NDArray[np.float64] | None = None
    side: NDArray[np.float64] | None = None
    group: str = ""
    semi_axes_m: NDArray[np.float64] | None = None
    ring_radius_m: float = 0.0

    @cached_property
    def basis(self) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
        """Two unit vectors completing a cylinder's axis to a frame (joint frame), or None."""
        if self.axis is None:
            return None
        from cosim.msk.muscles.wrapping import cylinder_basis

        return cylinder_basis(self.axis)


@dataclass(frozen=True, eq=False)
class LowerLimbModel:
    """An immutable Pinocchio model with the muscle-path tables of one description.

    Attributes
    ----------
    description : the (scaled) description it was built from.
    model : the ``pinocchio.Model`` (gravity along ground -y).
    coordinate_names : (nq,) name of each generalised coordinate (nq == nv).
    neutral_pose : (6,) the implant's neutral tibiofemoral pose used to place the insert frame.
    point_joint : (P,) Pinocchio joint id carrying each muscle path point.
    point_local : (P, 3) path points in their joint frame [m].
    segment_from, segment_to : (S,) point indices of each straight path segment.
    segment_muscle : (S,) muscle index of each segment.
    max_force_N : (m,) maximum isometric forces [N].
    joint_ids : joint name -> Pinocchio id of the joint (and of its child body).
    segment_placements : segment name -> ``joint_M_segment``, the segment (bone) frame in its
        joint's frame (identity except the tibia, and the components' alignment).
    patellar_tendon : the free patella's tendon (:func:`with_patellar_tendon`) or None.
    wraps : :class:`WrapGeometry` of the wrapped path segments.
    point_kinematics : ``(point, PointKinematics, coordinate index, joint_M_segment)`` of the
        conditional and moving path points (:class:`~cosim.msk.model_description.
        PointKinematics`).
    """

    description: ModelDescription
    model: pin.Model
    coordinate_names: tuple[str, ...]
    neutral_pose: NDArray[np.float64]
    point_joint: NDArray[np.int64]
    point_local: NDArray[np.float64]
    segment_from: NDArray[np.int64]
    segment_to: NDArray[np.int64]
    segment_muscle: NDArray[np.int64]
    max_force_N: NDArray[np.float64]
    joint_ids: dict[str, int] = field(default_factory=dict)
    segment_placements: dict[str, pin.SE3] = field(default_factory=dict)
    patellar_tendon: PatellarTendon | None = None
    wraps: tuple[WrapGeometry, ...] = ()
    point_kinematics: tuple = ()

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def muscle_names(self) -> tuple[str, ...]:
        return self.description.muscle_names

    @property
    def n_muscles(self) -> int:
        return len(self.max_force_N)

    def index(self, coordinate: str) -> int:
        """Index of a coordinate in ``q`` / ``v`` / ``tau``."""
        try:
            return self.coordinate_names.index(coordinate)
        except ValueError:
            raise InputError(f"no coordinate {coordinate!r}", "LowerLimbModel") from None

    def indices(self, coordinates) -> NDArray[np.int64]:
        return np.array([self.index(c) for c in coordinates], dtype=np.int64)

    @cached_property
    def actuated(self) -> NDArray[np.int64]:
        """Indices of :data:`ACTUATED_COORDINATES`."""
        return self.indices(ACTUATED_COORDINATES)

    @cached_property
    def architecture(self):
        """Hill parameters of the muscles (:func:`cosim.msk.muscles.hill.muscle_architecture`;
        derived tendon slack lengths computed once per model)."""
        from cosim.msk.muscles.hill import muscle_architecture

        return muscle_architecture(self)

    @cached_property
    def tibiofemoral(self) -> NDArray[np.int64]:
        """Indices of the six tibiofemoral coordinates."""
        return self.indices(self.description.joint("tibiofemoral").coordinates)

    @cached_property
    def patellofemoral(self) -> NDArray[np.int64]:
        return self.indices(self.description.joint("patellofemoral").coordinates)

    @cached_property
    def segment_matrix(self) -> NDArray[np.float64]:
        """(m, S) 0/1 matrix summing path segments into muscles."""
        out = np.zeros((self.n_muscles, len(self.segment_muscle)))
        out[self.segment_muscle, np.arange(len(self.segment_muscle))] = 1.0
        return out

    def neutral_q(self) -> NDArray[np.float64]:
        """(nq,) standing pose: zero angles, the neutral knee, held patella."""
        q = np.zeros(self.nq)
        q[self.tibiofemoral] = tibiofemoral_q(self.neutral_pose)
        q[self.patellofemoral] = self.held_patella(np.array([self.neutral_pose[0]]))[0]
        return q

    def held_patella(self, flexion: ArrayLike) -> NDArray[np.float64]:
        """(n, 6) held patellofemoral coordinates for knee flexion angles [rad]."""
        d = self.description
        return patella_q(flexion, d.patella_inferior_pole_m, d.patella_flexion_ratio)


def with_patellar_tendon(lm: LowerLimbModel) -> LowerLimbModel:
    """The model with a free patella: muscle segments from the patella to the tibia (the
    quadriceps' pulley through to the tuberosity) removed, the patellar tendon recorded.

    Raises :class:`InputError` if no muscle runs from the patella to the tibia, if those
    segments do not share one tuberosity point or if their patellar point is not the patella
    frame origin (the model's definition of the tendon origin).
    """
    if lm.patellar_tendon is not None:
        return lm
    pat, tib = lm.joint_ids["patellofemoral"], lm.joint_ids["tibiofemoral"]
    ja, jb = lm.point_joint[lm.segment_from], lm.point_joint[lm.segment_to]
    tendon = (ja == pat) & (jb == tib)
    src = f"{lm.description.source} (patellar tendon)"
    if not tendon.any():
        raise InputError("no muscle path runs from the patella to the tibia", src)
    tub = lm.point_local[lm.segment_to[tendon]]
    origin = lm.point_local[lm.segment_from[tendon]]
    if not np.allclose(tub, tub[0], rtol=0, atol=1e-9):
        raise InputError("the quadriceps end on different tibial points", src)
    if not np.allclose(origin, 0.0, rtol=0, atol=1e-9):
        raise InputError("the quadriceps' last patellar point is not the patella frame origin "
                         "(the inferior pole)", src)
    model = lm.model
    k = (model.jointPlacements[pat].inverse() * model.jointPlacements[tib]).homogeneous
    data = model.createData()
    pin.forwardKinematics(model, data, lm.neutral_q())
    length = float(np.linalg.norm(data.oMi[tib].act(tub[0]) - data.oMi[pat].translation))
    keep = ~tendon
    if any(tendon[w.segment] for w in lm.wraps):
        raise InputError("a wrap on the patellar tendon segment", src)
    new_index = np.cumsum(keep) - 1
    wraps = tuple(replace(w, segment=int(new_index[w.segment])) for w in lm.wraps)
    return replace(lm, segment_from=lm.segment_from[keep], segment_to=lm.segment_to[keep],
                   segment_muscle=lm.segment_muscle[keep], wraps=wraps,
                   patellar_tendon=PatellarTendon(np.array(tub[0]), length, k))


def _tendon_direction(xi: NDArray) -> tuple[NDArray, NDArray]:
    """(n, 3) w(a, b) and (n, 3, 2) its derivatives."""
    a, b = xi[:, 0], xi[:, 1]
    ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
    w = np.empty((len(a), 3))
    w[:, 0], w[:, 1], w[:, 2] = sa * cb, ca * cb, sb
    dw = np.zeros((len(a), 3, 2))
    dw[:, 0, 0], dw[:, 1, 0] = ca * cb, -sa * cb
    dw[:, 0, 1], dw[:, 1, 1], dw[:, 2, 1] = -sa * sb, -ca * sb, cb
    return w, dw


def tendon_patella_q(lm: LowerLimbModel, pose: ArrayLike, xi: ArrayLike,
                     derivatives: bool = False):
    """Patellofemoral coordinates of the free patella (module docstring).

    Parameters
    ----------
    lm : a model with a patellar tendon (:func:`with_patellar_tendon`).
    pose : (n, 6) or (6,) tibiofemoral poses (``POSE_DOFS``) [rad, m].
    xi : (n, 5) or (5,) tendon angles a, b, patellar flexion from the held track's, tilt,
        rotation [rad].
    derivatives : also return ``dq/dxi`` (n, 6, 5) and ``dq/dpose`` (n, 6, 6), both
        analytic (:func:`cosim.core.frames.tibial_point_derivatives`).

    Returns
    -------
    (n, 6) ``pf_anterior .. pf_rotation`` [m, rad] (and the derivatives).
    """
    tendon = lm.patellar_tendon
    if tendon is None:
        raise InputError("the model has no patellar tendon (see with_patellar_tendon)",
                         "tendon_patella_q")
    pose = np.atleast_2d(np.asarray(pose, dtype=float))
    xi = np.atleast_2d(np.asarray(xi, dtype=float))
    k = tendon.knee_M_insert0

    ratio = lm.description.patella_flexion_ratio
    w, dw = _tendon_direction(xi)
    insert_m_femur = pose_matrices(pose)
    m = k @ inverse_transform(insert_m_femur)
    x = tendon.tuberosity_m + tendon.length_m * w
    p = np.einsum("nij,nj->ni", m[:, :3, :3], x) + m[:, :3, 3]
    q = np.concatenate([p, xi[:, 2:5]], axis=1)
    q[:, 3] -= ratio * pose[:, 0]
    if not derivatives:
        return q
    n = len(pose)
    dxi = np.zeros((n, 6, 5))
    dxi[:, :3, :2] = tendon.length_m * np.einsum("nij,njk->nik", m[:, :3, :3], dw)
    dxi[:, 3:, 2:] = np.eye(3)
    dpose = np.zeros((n, 6, 6))
    dpose[:, :3, :] = tibial_point_derivatives(pose, x[:, None], k)[1][:, 0]
    dpose[:, 3, 0] = -ratio
    return q, dxi, dpose


def tendon_coordinates(lm: LowerLimbModel, pose: ArrayLike, q_pf: ArrayLike) -> NDArray:
    """(n, 5) ``xi`` whose tendon direction points at the patella origin of ``q_pf`` (n, 6)
    (the inverse of :func:`tendon_patella_q` on the tendon sphere)."""
    tendon = lm.patellar_tendon
    pose = np.atleast_2d(np.asarray(pose, dtype=float))
    q_pf = np.atleast_2d(np.asarray(q_pf, dtype=float))
    m = tendon.knee_M_insert0 @ np.linalg.inv(pose_matrices(pose))
    local = np.einsum("nji,nj->ni", m[:, :3, :3], q_pf[:, :3] - m[:, :3, 3])
    d = local - tendon.tuberosity_m
    w = d / np.linalg.norm(d, axis=1)[:, None]
    xi = np.concatenate([np.arctan2(w[:, 0], w[:, 1])[:, None],
                         np.arcsin(np.clip(w[:, 2], -1, 1))[:, None], q_pf[:, 3:6]], axis=1)
    xi[:, 2] += lm.description.patella_flexion_ratio * pose[:, 0]
    return xi


def build_model(description: ModelDescription | None = None,
                neutral_pose: ArrayLike = (0.0,) * 6,
                femoral_alignment: ArrayLike | None = None,
                insert_alignment: ArrayLike | None = None) -> LowerLimbModel:
    """Build the Pinocchio model.

    Parameters
    ----------
    description : a (scaled) model description; default the built-in generic model.
    neutral_pose : (6,) femur-in-insert pose (``POSE_DOFS``) at which the tibia segment frame
        coincides with the femoral knee frame, normally ``Implant.neutral_pose`` [rad, m].
    femoral_alignment : (6,) pose (``POSE_DOFS`` order and convention: flexion, adduction,
        internal rotation [rad]; anterior, superior, lateral translation [m]) of the femoral
        component frame in the femoral knee (bone) frame; default aligned (zeros). The
        tibiofemoral joint's parent frame is the component frame.
    insert_alignment : (6,) pose of the insert frame in its nominal place on the tibia, same
        convention; default aligned. Muscles, ligaments and inertia stay on the bones, contact
        follows the components (seed 004, table 1: component alignment).
    """
    d = description if description is not None else load_model_description()
    neutral = np.asarray(neutral_pose, dtype=float)
    if neutral.shape != (6,) or not np.all(np.isfinite(neutral)):
        raise InputError(f"neutral_pose must be 6 finite values, got {neutral_pose!r}",
                         "build_model")
    align = {}
    for name, value in (("femoral_alignment", femoral_alignment),
                        ("insert_alignment", insert_alignment)):
        v = np.zeros(6) if value is None else np.asarray(value, dtype=float)
        if v.shape != (6,) or not np.all(np.isfinite(v)):
            raise InputError(f"must be 6 finite values, got {value!r}", f"build_model.{name}")
        m = pose_matrix(v)
        align[name] = pin.SE3(m[:3, :3], m[:3, 3])
    model = pin.Model()
    model.name = d.name
    model.gravity = pin.Motion(np.array([0.0, -GRAVITY_MPS2, 0.0]), np.zeros(3))
    insert_m_femur = pose_matrix(neutral)
    # joint frame <- segment frame (identity except the tibia, whose joint frame is the insert)
    joint_m_segment = {name: pin.SE3.Identity() for name in d.segments}
    joint_m_segment["tibia"] = align["insert_alignment"].inverse() * pin.SE3(
        insert_m_femur[:3, :3], insert_m_femur[:3, 3])
    joint_of = {"ground": 0}
    names: list[str] = []
    for j in d.joints:
        placement = joint_m_segment.get(j.parent, pin.SE3.Identity()) * pin.SE3(
            np.eye(3), j.location_m)
        if j.kind == JointType.TIBIOFEMORAL_6DOF:
            placement = placement * align["femoral_alignment"]
        if j.kind == JointType.FLOATING_ZXY:
            jm = _composite("tzxy")
        elif j.kind == JointType.SPHERICAL_ZXY:
            jm = _composite("zxy")
        elif j.kind == JointType.TIBIOFEMORAL_6DOF:
            jm = _composite("zxyt")
        elif j.kind == JointType.PATELLOFEMORAL:
            jm = _composite("tzxy")
        else:
            axis = joint_m_segment.get(j.parent, pin.SE3.Identity()).rotation @ j.axis
            jm = pin.JointModelRevoluteUnaligned(axis)
        jid = model.addJoint(joint_of[j.parent], jm, placement, j.name)
        joint_of[j.child] = jid
        names.extend(j.coordinates)
        seg = d.segments[j.child]
        inertia = pin.Inertia(seg.mass_kg, seg.com_m, seg.inertia_kgm2)
        model.appendBodyToJoint(jid, inertia, joint_m_segment[j.child])
    if model.nq != len(names) or model.nv != model.nq:
        raise InputError(f"model has nq={model.nq}, nv={model.nv} for {len(names)} coordinates",
                         d.source)
    # muscle path points: joint-frame positions for the vectorised path code, and OP_FRAMEs
    # named "<muscle>_<index>" for users of frame Jacobians (e.g. the FDK knee)
    point_joint, point_local, seg_from, seg_to, seg_muscle = [], [], [], [], []
    wraps, kinematic = [], []
    for k, m in enumerate(d.muscles):
        start = len(point_joint)
        for w in m.wraps:
            place = joint_m_segment[w.segment]
            wraps.append(WrapGeometry(
                w.kind, joint_of[w.segment], place.act(w.centre_m), w.radius_m,
                len(seg_from) + w.point_index,
                None if w.axis is None else place.rotation @ w.axis,
                None if w.side is None else place.rotation @ w.side,
                f"{k}:{w.group}" if w.group else "",
                None if w.semi_axes_m is None else place.rotation @ w.semi_axes_m,
                w.ring_radius_m))
        for i, (s, p) in enumerate(zip(m.segments, m.points_m, strict=True)):
            local = joint_m_segment[s].act(p)
            point_joint.append(joint_of[s])
            point_local.append(local)
            parent_frame = model.getFrameId(model.names[joint_of[s]], pin.FrameType.JOINT)
            model.addFrame(pin.Frame(f"{m.name}_{i}", joint_of[s], parent_frame,
                                     pin.SE3(np.eye(3), local), pin.FrameType.OP_FRAME))
        kinematic.extend(_point_kinematics(m, start, names, joint_m_segment, d.source))
        for i in range(start, len(point_joint) - 1):
            seg_from.append(i)
            seg_to.append(i + 1)
            seg_muscle.append(k)
    log.debug("built %s: nq=%d, %d muscles, %d path points", d.name, model.nq, len(d.muscles),
              len(point_joint))
    return LowerLimbModel(
        d, model, tuple(names), neutral, np.array(point_joint, dtype=np.int64),
        np.array(point_local), np.array(seg_from, dtype=np.int64),
        np.array(seg_to, dtype=np.int64), np.array(seg_muscle, dtype=np.int64),
        np.array([m.max_force_N for m in d.muscles]),
        {j.name: joint_of[j.child] for j in d.joints}, dict(joint_m_segment), None,
        tuple(wraps), tuple(kinematic))


def _point_kinematics(m, start: int, names: list[str], joint_m_segment: dict, source) -> list:
    """``(point, kinematics, coordinate index, joint_M_segment)`` of muscle ``m``'s conditional
    and moving points (its first point at index ``start``); a conditional end point, or a wrap
    on a piece next to a conditional point, is refused."""
    out = []
    wrapped = {w.point_index for w in m.wraps} | {w.point_index + 1 for w in m.wraps}
    for i, kin in enumerate(m.point_kinematics):
        if kin is None:
            continue
        where = f"muscle {m.name!r} point {i}"
        if kin.coordinate not in names:
            raise InputError(f"{where}: no coordinate {kin.coordinate!r}", source)
        conditional = np.isfinite(kin.active_range).any()
        if conditional and (i in (0, len(m.points_m) - 1) or i in wrapped):
            raise InputError(f"{where}: a conditional point must not end the path or bound a "
                             "wrapped piece", source)
        out.append((start + i, kin, names.index(kin.coordinate), joint_m_segment[m.segments[i]]))
    return out
