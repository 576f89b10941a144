"""Muscles of a subject's OpenSim model on the cosim lower limb (``subject.model: PATH.osim``).

:func:`with_osim_muscles` replaces the muscles of a (scaled) :class:`ModelDescription` by those
of one leg of an :class:`~cosim.msk.osim.reader.OsimModel`: path points, cylinder, sphere, ellipsoid
and torus wrap objects, F0, optimal fibre length, tendon slack length, pennation, maximum
contraction velocity, tendon compliance and the passive curve's strain at F0, as the file gives
them (no further scaling).

Mapping. OpenSim bodies map onto cosim segments by name (``pelvis``; ``femur_<s>``, ``patella_
<s>``, ``tibia_<s>``, ``talus_<s>``, ``calcn_<s>``; ``toes_<s>`` onto the calcaneus with the
metatarsophalangeal joint at 0). A point (or wrap frame) is placed in ground at the OpenSim
model's zero pose (every coordinate 0, couplers applied), mirrored ``z -> -z`` for a left leg,
and expressed in its cosim segment at the cosim model's neutral pose (zero angles, the implant's
neutral knee, held patella); both poses are the anatomical position, so a subject-scaled cosim
model (same segment lengths and hip centre) receives the points where the subject model has
them. A wrap object becomes one :class:`~cosim.msk.model_description.WrapDescription` per path
piece of its point range (``range -1 -1``: all pieces), grouped, so that only the piece with the
smallest length increase wraps (OpenSim's rule); a cylinder's axis is its frame's z, its
``quadrant`` (``+x`` ... ``-z``) the side the path passes on. Muscle names lose the side suffix.

Reported, not silently dropped (:class:`OsimMuscleMapping`): muscles of the leg with points on
a body that has no cosim segment. Refused with one :class:`InputError` naming the muscle and
the file: a torus without radii or with a quadrant, a wrap object that is not in the file, a
conditional or moving point on a coordinate other than the leg's hip, knee angle, ankle and
subtalar (or a moving point on several), a conditional point ending a path or next to a
wrapped piece (:func:`cosim.msk.model.build_model`). Conditional and moving points keep their
coordinate ranges and functions: a moving point's function of ``s`` gives its location in its
OpenSim body, carried into the cosim segment by the same zero-pose placement as a fixed point.

Potential pitfalls: OpenSim cylinders are finite, these are infinite; where the subject model's
knee translates with flexion (e.g. the walker knee), the cosim knee rotates its tibial points
about its own axis, so knee moment arms differ somewhat away from extension (at full extension
the knee-flexion moment arms of GC5's quadriceps are 50 mm here against OpenSim's 42-49 mm,
docs/msk.md). The held patella follows a circle about the flexion axis
(:func:`fit_patellar_track` fits it to the subject model's patella where that moves with the
knee angle); a patella with its own held coordinates (DM.osim) keeps the description's track.
A conditional or moving point on the knee angle takes it positive in flexion (the
Rajagopal / GC5 convention of the trial loaders); a model whose knee angle is negative in
flexion (gait2392) would have its ranges and functions read with the wrong sign. The points'
Pinocchio OP_FRAMEs stay at a moving point's zero-pose location.
"""

import logging
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from cosim.core.errors import InputError
from cosim.core.frames import Side
from cosim.msk.model_description import (
    SEGMENT_NAMES,
    ModelDescription,
    MuscleDescription,
    PointKinematics,
    WrapDescription,
    WrapKind,
)
from cosim.msk.osim.reader import OsimModel, PathPointKind

__all__ = ["OsimMuscleMapping", "PatellarTrackFit", "fit_patellar_track", "osim_muscles",
           "subject_model_settings", "with_osim_muscles"]

log = logging.getLogger(__name__)

_QUADRANT_AXIS = {"x": 0, "y": 1, "z": 2}
_WRAP_KIND = {"WrapCylinder": WrapKind.CYLINDER, "WrapSphere": WrapKind.SPHERE,
              "WrapEllipsoid": WrapKind.ELLIPSOID, "WrapTorus": WrapKind.TORUS}


@dataclass(frozen=True)
class OsimMuscleMapping:
    """What :func:`osim_muscles` took: ``muscles`` (cosim descriptions) and ``unmapped``
    (one line per muscle of the leg left out, with the reason)."""

    muscles: tuple[MuscleDescription, ...]
    unmapped: tuple[str, ...]


def _segment_of(body: str, suffix: str) -> str | None:
    if body == "pelvis":
        return "pelvis"
    for seg in SEGMENT_NAMES:
        if body == f"{seg}_{suffix}":
            return seg
    return "calcn" if body == f"toes_{suffix}" else None


def _leg_at_zero_pose(osim: OsimModel, side: Side):
    """``(suffix, mirror, zero, ground_M_body)`` of one leg of ``osim``: the side suffix, the
    (3, 3) reflection ``z -> -z`` of a left leg (identity for a right one), every coordinate at
    0 and each body's (4, 4) ``ground_M_body`` at that zero pose."""
    zero = {name: 0.0 for name in osim.coordinates}
    return ("r" if side is Side.RIGHT else "l",
            np.diag([1.0, 1.0, 1.0 if side is Side.RIGHT else -1.0]), zero,
            osim.body_transforms(zero))


def _neutral_kinematics(description: ModelDescription, neutral_pose):
    """The muscle-free cosim model of ``description`` and its Pinocchio data after the forward
    kinematics of its neutral pose."""
    from cosim.msk.model import build_model

    lm = build_model(replace(description, muscles=()), neutral_pose)
    data = lm.model.createData()
    pin.forwardKinematics(lm.model, data, lm.neutral_q())
    return lm, data


def _cosim_frames(description: ModelDescription, neutral_pose) -> dict[str, np.ndarray]:
    """``ground_M_segment`` (4, 4) of every cosim segment at the neutral pose."""
    lm, data = _neutral_kinematics(description, neutral_pose)
    joint_of = {j.child: j.name for j in description.joints}
    out = {}
    for seg in SEGMENT_NAMES:
        m = data.oMi[lm.joint_ids[joint_of[seg]]] * lm.segment_placements[seg]
        out[seg] = m.homogeneous
    return out


def _cosim_coordinate(name: str, suffix: str, where: str) -> tuple[str, float]:
    """``(cosim coordinate, ds/dq)`` of an OpenSim leg coordinate (its value ``s``)."""
    from cosim.msk.model import TIBIOFEMORAL_SIGN

    for leg in ("hip_flexion", "hip_adduction", "hip_rotation", "ankle_angle",
                "subtalar_angle"):
        if name == f"{leg}_{suffix}":
            return leg, 1.0
    if name == f"knee_angle_{suffix}":   # OpenSim's knee angle is the pose's flexion
        return "knee_flexion", float(TIBIOFEMORAL_SIGN[0])
    raise InputError(f"a path point depends on coordinate {name!r}, which has no cosim "
                     "coordinate (hip, knee angle, ankle and subtalar of the leg only)", where)


def _kinematics(point, seg: str, suffix: str, ground_m_body, ground_m_segment, mirror,
                where: str) -> PointKinematics | None:
    """The conditional or moving behaviour of an OpenSim path point in its cosim segment."""
    if point.kind is PathPointKind.FIXED:
        return None
    if point.kind is PathPointKind.CONDITIONAL:
        coordinate, scale = _cosim_coordinate(point.coordinate, suffix, where)
        return PointKinematics(coordinate, scale, tuple(float(v) for v in point.range))
    used = {c for c, f in zip(point.moving_coordinates, point.moving, strict=True)
            if f is not None}
    if len(used) != 1:
        raise InputError(f"moving path point {point.name!r} depends on {sorted(used)}: one "
                         "coordinate for all its components is supported", where)
    coordinate, scale = _cosim_coordinate(used.pop(), suffix, where)
    # segment <- ground (mirrored) <- body <- point frame_M: x_seg = matrix @ g + offset
    rot_s = ground_m_segment[:3, :3].T
    body_r, body_t = ground_m_body[:3, :3], ground_m_body[:3, 3]
    frame_r, frame_t = point.frame_M[:3, :3], point.frame_M[:3, 3]
    matrix = rot_s @ mirror @ body_r @ frame_r
    offset = rot_s @ (mirror @ (body_r @ frame_t + body_t) - ground_m_segment[:3, 3])
    return PointKinematics(coordinate, scale, functions=tuple(point.moving),
                           constants=np.asarray(point.location_m, float), matrix=matrix,
                           offset_m=offset)


def osim_muscles(osim: OsimModel, side: Side, description: ModelDescription,
                 neutral_pose=(0.0,) * 6) -> OsimMuscleMapping:
    """The muscles of one leg of ``osim`` as cosim muscle descriptions (module docstring).

    Parameters
    ----------
    osim : the subject's model (:func:`cosim.msk.osim.reader.read_osim`); side : the leg to take.
    description : the cosim description (already scaled to the subject) they will join.
    neutral_pose : (6,) the implant's neutral tibiofemoral pose [rad, m].
    """
    suffix, mirror, zero, ground_m_body = _leg_at_zero_pose(osim, side)
    seg_frames = _cosim_frames(description, neutral_pose)
    values = osim._complete(zero)

    def to_segment(seg: str, ground_point):
        m = seg_frames[seg]
        return m[:3, :3].T @ (mirror @ ground_point - m[:3, 3])

    def direction(seg: str, ground_vector):
        return seg_frames[seg][:3, :3].T @ (mirror @ ground_vector)

    muscles, unmapped = [], []
    for name, mus in osim.muscles.items():
        if not name.endswith(f"_{suffix}"):
            continue
        where = f"{osim.source}: muscle {name!r}"
        segs = [_segment_of(p.body, suffix) for p in mus.path]
        if None in segs:
            missing = sorted({p.body for p, s in zip(mus.path, segs, strict=True) if s is None})
            unmapped.append(f"{name}: bodies {missing} have no cosim segment")
            continue
        points = np.array([to_segment(s, ground_m_body[p.body][:3, :3] @ p.location(values)
                                      + ground_m_body[p.body][:3, 3])
                           for p, s in zip(mus.path, segs, strict=True)])
        kinematics = tuple(_kinematics(p, s, suffix, ground_m_body[p.body], seg_frames[s],
                                       mirror, where)
                           for p, s in zip(mus.path, segs, strict=True))
        wraps = []
        for wrap_name, (first, last) in zip(mus.wrap_objects, mus.wrap_ranges or
                                            [(-1, -1)] * len(mus.wrap_objects), strict=True):
            obj = osim.wrap_objects.get(wrap_name)
            if obj is None:
                raise InputError(f"wrap object {wrap_name!r} is not in the file", where)
            if not obj.active:
                continue
            if obj.type not in _WRAP_KIND:
                raise InputError(f"wrap object {wrap_name!r} is a {obj.type}: only cylinders, "
                                 "spheres, ellipsoids and tori are supported", where)
            if obj.type == "WrapTorus" and not 0.0 < obj.inner_radius_m < obj.radius_m:
                raise InputError(f"wrap object {wrap_name!r} is a WrapTorus: it needs 0 < "
                                 f"inner_radius < outer_radius, got {obj.inner_radius_m!r}, "
                                 f"{obj.radius_m!r}", where)
            if obj.type == "WrapTorus" and obj.quadrant.strip().lower() not in ("all", ""):
                raise InputError(f"wrap object {wrap_name!r} is a WrapTorus with quadrant "
                                 f"{obj.quadrant!r}: only 'all' is supported", where)
            seg = _segment_of(obj.body, suffix)
            if seg is None:
                unmapped.append(f"{name}: wrap {wrap_name!r} on body {obj.body!r} (no cosim "
                                "segment), path kept without it")
                continue
            g_m_w = ground_m_body[obj.body] @ obj.body_M_wrap
            centre = to_segment(seg, g_m_w[:3, 3])
            kind = _WRAP_KIND[obj.type]
            axis = (direction(seg, g_m_w[:3, 2])
                    if kind in (WrapKind.CYLINDER, WrapKind.TORUS) else None)
            semi_axes = radius = None
            if kind is WrapKind.ELLIPSOID:  # columns: the frame's axes times the radii
                semi_axes = np.column_stack([direction(seg, g_m_w[:3, i]) * obj.dimensions_m[i]
                                             for i in range(3)])
                radius = float(np.max(obj.dimensions_m))
            ring = 0.0
            if kind is WrapKind.TORUS:   # cosim's radius is the tube's, the ring's apart
                radius, ring = obj.inner_radius_m, obj.radius_m
            side_dir = None
            if obj.quadrant.lower() not in ("all", ""):
                q = obj.quadrant.strip().lower()
                sign = -1.0 if q.startswith("-") else 1.0
                side_dir = direction(seg, sign * g_m_w[:3, _QUADRANT_AXIS[q[-1]]])
            n_pieces = len(points) - 1
            lo, hi = (1, n_pieces + 1) if first < 1 or last < 1 else (first, last)
            pieces = range(max(lo, 1) - 1, min(hi, n_pieces + 1) - 1)
            for piece in pieces:
                wraps.append(WrapDescription(
                    kind, seg, centre, obj.radius_m if radius is None else radius, piece, axis,
                    side_dir, group=wrap_name, semi_axes_m=semi_axes, ring_radius_m=ring))
        muscles.append(MuscleDescription(
            name[: -len(suffix) - 1], mus.max_isometric_force_N, tuple(segs), points,
            mus.optimal_fiber_length_m, mus.pennation_angle_rad, mus.tendon_slack_length_m,
            mus.max_contraction_velocity, tuple(wraps),
            kinematics if any(k is not None for k in kinematics) else (),
            compliant_tendon=mus.compliant_tendon, passive_strain=mus.passive_strain))
    if not muscles:
        raise InputError(f"no muscle of the {side.value} leg (suffix _{suffix}) could be "
                         "mapped", osim.source)
    for line in unmapped:
        log.warning("%s: %s", osim.source, line)
    return OsimMuscleMapping(tuple(muscles), tuple(unmapped))


def subject_model_settings(path, side: Side) -> dict:
    """``MskSettings`` keywords for a subject model: its muscles (``osim_model_path``), its
    segment lengths (:func:`cosim.msk.subject.osim_settings.subject_settings_from_osim`) and the
    centres of its hip, knee, ankle and subtalar joints (the parent joint frames' origins at the
    zero pose,
    mirrored for a left leg) as the cosim joint locations, so that the cosim segments rotate
    about the subject model's joint centres. Raises :class:`InputError` for a missing or
    unreadable file or a missing joint."""
    from cosim.msk.osim.reader import read_osim
    from cosim.msk.subject.osim_settings import subject_settings_from_osim

    osim = read_osim(path)
    out = subject_settings_from_osim(osim, side)
    suffix, mirror, _, ground = _leg_at_zero_pose(osim, side)

    def centre(child: str) -> np.ndarray:
        joint = next((j for j in osim.joints if j.child == child), None)
        if joint is None:
            raise InputError(f"no joint with child body {child!r}", osim.source)
        return mirror @ (ground[joint.parent] @ joint.parent_M_frame)[:3, 3]

    hip, knee = centre(f"femur_{suffix}"), centre(f"tibia_{suffix}")
    ankle, subtalar = centre(f"talus_{suffix}"), centre(f"calcn_{suffix}")
    # every cosim segment frame is parallel to ground at the zero pose: a joint's location in
    # its parent is the difference of the two joint centres
    locations = {"hip": hip, "tibiofemoral": knee - hip, "patellofemoral": knee - hip,
                 "ankle": ankle - knee, "subtalar": subtalar - ankle}
    out["joint_locations_m"] = {k: tuple(float(v) for v in x) for k, x in locations.items()}
    return {"osim_model_path": str(path), **out}


@dataclass(frozen=True)
class PatellarTrackFit:
    """The held patellar track fitted to a subject model's patella (:func:`fit_patellar_track`):
    ``inferior_pole_m`` (3,) tendon origin at extension, femoral knee frame [m];
    ``flexion_ratio`` [-]; ``rms_m``, ``max_m``: point-position error of the fit [m]."""

    inferior_pole_m: np.ndarray
    flexion_ratio: float
    rms_m: float
    max_m: float


#: knee angles over which the held patellar track is fitted to the subject's [rad]
TRACK_ANGLES_RAD = np.radians(np.arange(0.0, 90.01, 5.0))
#: index of 60 deg in TRACK_ANGLES_RAD, where a patella that moves with the knee angle is told
#: from one that does not
_MOVED_AT = int(np.argmin(np.abs(TRACK_ANGLES_RAD - np.radians(60.0))))


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def fit_patellar_track(osim: OsimModel, side: Side, description: ModelDescription,
                       neutral_pose=(0.0,) * 6) -> PatellarTrackFit | None:
    """The held patellar track (:func:`cosim.msk.model.patella_q`) that best follows the
    patella of ``osim`` as its knee angle goes 0 to 90 deg (hip and ankle at 0).

    The held track moves a patellar point with frame coordinates ``u`` to
    ``x(th) = Rz(-th) p0 + Rz(-r th) u`` in the femoral knee frame (the patellar frame's origin
    ``p0`` rides a circle about the flexion axis, the patella turns by ``r`` times the knee
    flexion). The subject model's patella moves its points by its own joint's functions of the
    knee angle (e.g. GC5's coupled patellofemoral joint). ``p0`` (sagittal x, y; z kept) and
    ``r`` minimise the squared distance between the two over :data:`TRACK_ANGLES_RAD`, for the
    leg's muscle points on the patella and the patella's origin, all placed at the zero pose
    and mirrored like the muscles. None when the model has no patella of that leg or its
    patella does not move with the knee angle (less than 1 mm at 60 deg; e.g. DM.osim's held
    6-DOF patella): the description's track stays.
    """
    from scipy.optimize import least_squares

    suffix, mirror, zero, _ = _leg_at_zero_pose(osim, side)
    body, knee = f"patella_{suffix}", f"knee_angle_{suffix}"
    if body not in osim.bodies or knee not in osim.coordinates:
        return None
    local = [p.location(osim._complete(zero)) for m in osim.muscles.values()
             if m.name.endswith(f"_{suffix}") for p in m.path if p.body == body]
    local = np.array(local + [np.zeros(3)])
    lm, data = _neutral_kinematics(description, neutral_pose)
    pf = lm.joint_ids["patellofemoral"]
    # ground_M_knee frame: the patellofemoral joint's frame at zero patellar coordinates
    f_frame = (data.oMi[lm.model.parents[pf]] * lm.model.jointPlacements[pf]).homogeneous

    def in_knee(ground_m_patella):
        g = (ground_m_patella[:3, :3] @ local.T).T + ground_m_patella[:3, 3]
        return (f_frame[:3, :3].T @ (mirror @ g.T - f_frame[:3, 3:4])).T

    targets = [in_knee(osim.body_transforms({**zero, knee: float(th)})[body])
               for th in TRACK_ANGLES_RAD]
    x0 = targets[0]
    if np.abs(targets[_MOVED_AT] - x0).max() < 1e-3:
        return None
    z0 = float(description.patella_inferior_pole_m[2])

    def residual(v):
        p0 = np.array([v[0], v[1], z0])
        return np.concatenate([((_rz(-th) @ p0) + (_rz(-v[2] * th) @ (x0 - p0).T).T - x).ravel()
                               for th, x in zip(TRACK_ANGLES_RAD, targets, strict=True)])

    start = [*description.patella_inferior_pole_m[:2], description.patella_flexion_ratio]
    sol = least_squares(residual, start, xtol=1e-12, ftol=1e-12)
    err = np.linalg.norm(sol.fun.reshape(-1, 3), axis=1)
    return PatellarTrackFit(np.array([sol.x[0], sol.x[1], z0]), float(sol.x[2]),
                            float(np.sqrt(np.mean(err ** 2))), float(err.max()))


def with_osim_muscles(description: ModelDescription, osim: OsimModel, side: Side,
                      neutral_pose=(0.0,) * 6) -> ModelDescription:
    """``description`` with the muscles of one leg of ``osim`` (see :func:`osim_muscles`) and,
    where the subject model's patella moves with its knee angle, the held patellar track
    fitted to it (:func:`fit_patellar_track`; logged), so that the knee-crossing muscles
    travel with flexion as on the subject's own knee."""
    fit = fit_patellar_track(osim, side, description, neutral_pose)
    if fit is not None:
        log.info("%s: held patellar track fitted to its patella over 0-90 deg knee flexion: "
                 "tendon origin (%.1f, %.1f, %.1f) mm, flexion ratio %.3f; point error rms %.1f "
                 "mm, max %.1f mm", osim.source, *(1e3 * fit.inferior_pole_m),
                 fit.flexion_ratio, 1e3 * fit.rms_m, 1e3 * fit.max_m)
        description = replace(description, patella_inferior_pole_m=fit.inferior_pole_m,
                              patella_flexion_ratio=fit.flexion_ratio)
    mapping = osim_muscles(osim, side, description, neutral_pose)
    return replace(description, muscles=mapping.muscles,
                   source=f"{description.source} + muscles of {osim.source}")
