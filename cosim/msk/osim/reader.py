"""Read an OpenSim ``.osim`` model into plain frozen records (OpenSim 3.x and 4.x layouts).

What is read: bodies (mass, centre of mass, inertia about the centre of mass in the body
frame), joints (type, parent and child body, the joint frames in each body, coordinates with
default values, ranges and locks, a CustomJoint's spatial transform), coordinate coupler
constraints, markers, muscles (type, maximum isometric force, optimal fibre length, tendon
slack length, pennation angle, maximum contraction velocity, path points including conditional
and moving ones, the wrap objects each path uses with their point range), the bodies' wrap
objects (type, placement in the body, radius, length or dimensions, quadrant) and
``Blankevoort1991Ligament`` s (linear stiffness, slack length, path). Contact meshes and
controllers are not read.

Conventions (OpenSim): a frame ``orientation`` is a body-fixed X-Y-Z Euler sequence,
``R = Rx(a) Ry(b) Rz(c)``. A joint places its child by
``parent_M_child = parent_M_P * P_M_C(q) * inv(child_M_C)`` with P, C the joint frames in
the parent and child bodies. ``P_M_C(q)`` per type: Weld identity; Pin rotation about the
joint z; Slider translation along x; Universal rotations about x then y; Ball and Gimbal
body-fixed x-y-z rotations; Free body-fixed x-y-z rotations then translation in P; Custom: the
three rotation axes applied in order about the axis of each in the frame rotated by the
previous ones (``R = R(a1, f1) R(a2, f2) R(a3, f3)``) and the translation ``sum f_j(q) a_j``
expressed in P (Seth et al., OpenSim 4 API; Sherman et al., Simbody ``FunctionBased``
mobiliser). :meth:`OsimModel.body_transforms` evaluates this forward kinematics at any
coordinate values (coupler constraints applied), by default at the model's default pose;
:meth:`OsimModel.path_length` sums straight segments between the active path points
(wrapping surfaces are *not* applied: paths with wrap objects are flagged).

Mapping onto Pinocchio joints (:attr:`OsimJoint.pinocchio`): Weld -> fixed frame, Pin ->
revolute about z, Slider -> prismatic along x, Universal / Gimbal -> composite of revolutes,
Ball -> spherical, Free -> free flyer (different rotation parametrisation). A CustomJoint maps
onto a composite (prismatic along the translation axes, then revolutes about the rotation axes)
only when every transform function is ``+-1 * q`` of a single coordinate used once, or a
constant. A spline, a multiplier, a scaled linear function or a coordinate driving several
axes (the knee of gait2392 / Rajagopal models, whose tibia translates and rotates with the
knee angle) has no Pinocchio joint: :attr:`OsimJoint.unmapped_reason` says why, and
:attr:`OsimModel.unmapped` lists them all.
"""

import logging
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from cosim.core.arrays import readonly
from cosim.core.errors import InputError
from cosim.msk.osim.functions import FunctionKind, OsimFunction, parse_function

__all__ = [
    "OsimBody",
    "OsimCoordinate",
    "OsimCoupler",
    "OsimJoint",
    "OsimLigament",
    "OsimMarker",
    "OsimModel",
    "OsimMuscle",
    "OsimWrapObject",
    "PathPoint",
    "PathPointKind",
    "TransformAxis",
    "euler_xyz_matrix",
    "read_osim",
]

log = logging.getLogger(__name__)

GROUND = "ground"


def _rot(axis: NDArray[np.float64], angle: float) -> NDArray[np.float64]:
    """Rotation matrix about a unit ``axis`` by ``angle`` [rad] (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k)
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * kx + (1.0 - np.cos(angle)) * kx @ kx


def euler_xyz_matrix(angles) -> NDArray[np.float64]:
    """Body-fixed X-Y-Z Euler angles [rad] -> rotation matrix ``Rx(a) Ry(b) Rz(c)``."""
    a, b, c = (float(v) for v in angles)
    e = np.eye(3)
    return _rot(e[0], a) @ _rot(e[1], b) @ _rot(e[2], c)


def _transform(rotation=None, translation=None) -> NDArray[np.float64]:
    m = np.eye(4)
    if rotation is not None:
        m[:3, :3] = rotation
    if translation is not None:
        m[:3, 3] = translation
    return m


def _inverse(m: NDArray[np.float64]) -> NDArray[np.float64]:
    r, p = m[:3, :3], m[:3, 3]
    return _transform(r.T, -r.T @ p)


@dataclass(frozen=True)
class OsimBody:
    """A rigid body: mass [kg], centre of mass (3,) [m] and inertia (3, 3) [kg m^2] about the
    centre of mass, body frame."""

    name: str
    mass_kg: float
    com_m: NDArray[np.float64]
    inertia_kg_m2: NDArray[np.float64]

    def __post_init__(self):
        object.__setattr__(self, "com_m", readonly(self.com_m, float))
        object.__setattr__(self, "inertia_kg_m2", readonly(self.inertia_kg_m2, float))


@dataclass(frozen=True)
class OsimCoordinate:
    """A generalised coordinate; values in rad (rotational) or m (translational)."""

    name: str
    joint: str
    default_value: float
    range: tuple[float, float]
    locked: bool
    clamped: bool
    motion_type: str  # "rotational", "translational" or "coupled"


@dataclass(frozen=True)
class TransformAxis:
    """One axis of a CustomJoint's spatial transform: ``f(coordinates)`` about / along
    ``axis`` (unit (3,), joint frame)."""

    name: str
    is_rotation: bool
    coordinates: tuple[str, ...]
    axis: NDArray[np.float64]
    function: OsimFunction

    def __post_init__(self):
        a = np.asarray(self.axis, dtype=float)
        norm = np.linalg.norm(a)
        object.__setattr__(self, "axis", readonly(a / norm if norm > 0 else a))

    def value(self, q: dict[str, float]) -> float:
        """The rotation [rad] or translation [m] at coordinate values ``q``."""
        if not self.coordinates:
            return float(self.function(0.0))
        if len(self.coordinates) > 1:
            raise InputError(f"transform axis {self.name!r} depends on several coordinates "
                             f"{self.coordinates}: multivariate functions are not supported")
        return float(self.function(q[self.coordinates[0]]))


@dataclass(frozen=True)
class OsimJoint:
    """A joint: type (the OpenSim element name), bodies, joint frames and coordinates.

    parent_M_frame, child_M_frame : (4, 4) placement of the joint frames P and C in the parent
    and child body frames. spatial_transform : six TransformAxis for a CustomJoint (three
    rotations then three translations), empty otherwise. pinocchio : the Pinocchio joint it
    maps onto, or None; unmapped_reason : why not.
    """

    name: str
    type: str
    parent: str
    child: str
    parent_M_frame: NDArray[np.float64]
    child_M_frame: NDArray[np.float64]
    coordinates: tuple[OsimCoordinate, ...]
    spatial_transform: tuple[TransformAxis, ...] = ()
    reverse: bool = False

    def __post_init__(self):
        object.__setattr__(self, "parent_M_frame", readonly(self.parent_M_frame, float))
        object.__setattr__(self, "child_M_frame", readonly(self.child_M_frame, float))

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.coordinates)

    def frame_transform(self, q: dict[str, float]) -> NDArray[np.float64]:
        """``P_M_C(q)``: the child joint frame in the parent joint frame (4, 4)."""
        names = self.coordinate_names
        v = [q[n] for n in names]
        e = np.eye(3)
        t = self.type
        if t == "WeldJoint":
            m = np.eye(4)
        elif t == "PinJoint":
            m = _transform(_rot(e[2], v[0]))
        elif t == "SliderJoint":
            m = _transform(translation=v[0] * e[0])
        elif t == "UniversalJoint":
            m = _transform(_rot(e[0], v[0]) @ _rot(e[1], v[1]))
        elif t in ("BallJoint", "GimbalJoint"):
            m = _transform(euler_xyz_matrix(v[:3]))
        elif t == "FreeJoint":
            m = _transform(euler_xyz_matrix(v[:3]), v[3:6])
        elif t == "CustomJoint":
            r = np.eye(3)
            p = np.zeros(3)
            for ax in self.spatial_transform:
                if ax.is_rotation:
                    r = r @ _rot(ax.axis, ax.value(q))
                else:
                    p = p + ax.value(q) * ax.axis
            m = _transform(r, p)
        else:
            raise InputError(f"joint {self.name!r}: kinematics of {t} are not implemented")
        return _inverse(m) if self.reverse else m

    @cached_property
    def _mapping(self) -> tuple[str | None, str]:
        simple = {"WeldJoint": "fixed frame", "PinJoint": "JointModelRZ",
                  "SliderJoint": "JointModelPX",
                  "UniversalJoint": "JointModelComposite(RX, RY)",
                  "GimbalJoint": "JointModelComposite(RX, RY, RZ)",
                  "BallJoint": "JointModelSpherical (quaternion, not XYZ angles)",
                  "FreeJoint": "JointModelFreeFlyer (quaternion, not XYZ angles)"}
        if self.reverse:
            return None, "reversed joint (child -> parent transform)"
        if self.type in simple:
            return simple[self.type], ""
        if self.type != "CustomJoint":
            return None, f"{self.type} has no Pinocchio counterpart here"
        used: dict[str, int] = {}
        parts = []
        problems = []
        order = ([a for a in self.spatial_transform if not a.is_rotation]
                 + [a for a in self.spatial_transform if a.is_rotation])
        for ax in order:
            f = ax.function
            if not ax.coordinates or f.kind is FunctionKind.CONSTANT:
                if abs(ax.value({})) > 0:
                    parts.append(f"fixed {'rotation' if ax.is_rotation else 'offset'}")
                continue
            for c in ax.coordinates:
                used[c] = used.get(c, 0) + 1
            if not f.is_linear_identity:
                problems.append(f"{ax.name} = {f.kind.value}({', '.join(ax.coordinates)})")
                continue
            kind = "RevoluteUnaligned" if ax.is_rotation else "PrismaticUnaligned"
            parts.append(f"{kind}({ax.coordinates[0]}, axis {np.round(ax.axis, 6).tolist()})")
        shared = [c for c, n in used.items() if n > 1]
        if shared:
            problems.append(f"coordinates {shared} drive several axes")
        if problems:
            return None, "coupled CustomJoint: " + "; ".join(problems)
        return "JointModelComposite(" + ", ".join(parts) + ")", ""

    @property
    def pinocchio(self) -> str | None:
        """The Pinocchio joint this maps onto (a description), or None."""
        return self._mapping[0]

    @property
    def unmapped_reason(self) -> str:
        """Empty when :attr:`pinocchio` is set; otherwise why the joint does not map."""
        return self._mapping[1]


@dataclass(frozen=True)
class OsimCoupler:
    """``CoordinateCouplerConstraint``: ``dependent = f(independent)``."""

    name: str
    dependent: str
    independent: tuple[str, ...]
    function: OsimFunction


class PathPointKind(Enum):
    FIXED = "PathPoint"
    CONDITIONAL = "ConditionalPathPoint"   # active only while a coordinate lies in a range
    MOVING = "MovingPathPoint"             # location is a function of coordinates


@dataclass(frozen=True)
class PathPoint:
    """One point of a muscle or ligament path, in the frame of ``body`` [m].

    Conditional points carry ``coordinate`` and ``range``; moving points the functions
    ``moving`` = (fx, fy, fz) of ``moving_coordinates`` (None components keep ``location``).
    """

    name: str
    body: str
    location_m: NDArray[np.float64]
    kind: PathPointKind = PathPointKind.FIXED
    coordinate: str = ""
    range: tuple[float, float] = (-np.inf, np.inf)
    moving: tuple[OsimFunction | None, OsimFunction | None, OsimFunction | None] = (None,) * 3
    moving_coordinates: tuple[str, str, str] = ("", "", "")
    frame_M: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))

    def __post_init__(self):
        object.__setattr__(self, "location_m", readonly(self.location_m, float))
        object.__setattr__(self, "frame_M", readonly(self.frame_M, float))

    def active(self, q: dict[str, float]) -> bool:
        """Whether the point is part of the path at coordinates ``q``."""
        if self.kind is not PathPointKind.CONDITIONAL:
            return True
        return self.range[0] <= q[self.coordinate] <= self.range[1]

    def location(self, q: dict[str, float]) -> NDArray[np.float64]:
        """Location in the body frame [m] at coordinates ``q`` (3,)."""
        loc = np.array(self.location_m, dtype=float)
        if self.kind is PathPointKind.MOVING:
            for k in range(3):
                if self.moving[k] is not None:
                    loc[k] = float(self.moving[k](q[self.moving_coordinates[k]]))
        return self.frame_M[:3, :3] @ loc + self.frame_M[:3, 3]


@dataclass(frozen=True)
class OsimWrapObject:
    """A wrap object fixed to ``body``: ``type`` the OpenSim element (``WrapCylinder``,
    ``WrapSphere``, ``WrapEllipsoid``, ``WrapTorus``), ``body_M_wrap`` (4, 4) its frame in the
    body (a cylinder's and a torus' axis is the frame's z), ``radius_m`` (cylinder, sphere;
    torus: ``outer_radius``, its ring), ``inner_radius_m`` (torus: its tube), ``length_m``
    (cylinder), ``dimensions_m`` (3,) (ellipsoid radii), ``quadrant`` (``all``,
    ``+x``, ``-y``, ...) and ``active``."""

    name: str
    type: str
    body: str
    body_M_wrap: NDArray[np.float64]
    radius_m: float = 0.0
    length_m: float = 0.0
    dimensions_m: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    quadrant: str = "all"
    active: bool = True
    inner_radius_m: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "body_M_wrap", readonly(self.body_M_wrap, float))
        object.__setattr__(self, "dimensions_m", readonly(self.dimensions_m, float))


@dataclass(frozen=True)
class _PathOwner:
    path: tuple[PathPoint, ...]
    wrap_objects: tuple[str, ...]
    #: per wrap object, the 1-based (first, last) path points it may act between; (-1, -1): all
    wrap_ranges: tuple[tuple[int, int], ...] = ()

    @property
    def has_conditional_or_moving_points(self) -> bool:
        return any(p.kind is not PathPointKind.FIXED for p in self.path)

    @property
    def bodies(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(p.body for p in self.path))


@dataclass(frozen=True)
class OsimMuscle(_PathOwner):
    """A muscle-tendon unit. Forces in N, lengths in m, pennation in rad."""

    name: str = ""
    type: str = ""
    max_isometric_force_N: float = 0.0
    optimal_fiber_length_m: float = 0.0
    tendon_slack_length_m: float = 0.0
    pennation_angle_rad: float = 0.0
    max_contraction_velocity: float = 10.0  # optimal fibre lengths per second
    compliant_tendon: bool = True  # False: a RigidTendonMuscle or ignore_tendon_compliance
    passive_strain: float = float("nan")  # fibre strain at which the passive force is F0


@dataclass(frozen=True)
class OsimLigament(_PathOwner):
    """A ``Blankevoort1991Ligament``: linear stiffness [N per unit strain], slack length [m]."""

    name: str = ""
    linear_stiffness_N: float = 0.0
    slack_length_m: float = 0.0


@dataclass(frozen=True)
class OsimMarker:
    """A marker fixed in ``body`` at ``location_m`` (3,) [m] (body frame)."""

    name: str
    body: str
    location_m: NDArray[np.float64]

    def __post_init__(self):
        object.__setattr__(self, "location_m", readonly(self.location_m, float))


@dataclass(frozen=True)
class OsimModel:
    """A plain description of an OpenSim model (see the module docstring)."""

    name: str
    source: str
    version: int
    bodies: dict[str, OsimBody]
    joints: tuple[OsimJoint, ...]
    couplers: tuple[OsimCoupler, ...]
    markers: dict[str, OsimMarker]
    muscles: dict[str, OsimMuscle]
    ligaments: dict[str, OsimLigament]
    gravity_m_s2: NDArray[np.float64] = field(default_factory=lambda: np.array([0, -9.80665, 0]))
    wrap_objects: dict[str, OsimWrapObject] = field(default_factory=dict)

    @property
    def coordinates(self) -> dict[str, OsimCoordinate]:
        return {c.name: c for j in self.joints for c in j.coordinates}

    @property
    def unmapped(self) -> tuple[str, ...]:
        """One line per joint that does not map onto a Pinocchio joint."""
        return tuple(f"{j.name}: {j.unmapped_reason}" for j in self.joints if j.pinocchio is None)

    @property
    def total_mass_kg(self) -> float:
        return float(sum(b.mass_kg for b in self.bodies.values()))

    def default_coordinates(self) -> dict[str, float]:
        """Default value of every coordinate [rad or m]."""
        return {c.name: c.default_value for c in self.coordinates.values()}

    def _complete(self, q: dict[str, float] | None) -> dict[str, float]:
        values = self.default_coordinates()
        if q is not None:
            unknown = sorted(set(q) - set(values))
            if unknown:
                raise InputError(f"unknown coordinates {unknown}", self.source)
            values.update({k: float(v) for k, v in q.items()})
        for c in self.couplers:
            if len(c.independent) == 1 and c.independent[0] in values:
                values[c.dependent] = float(c.function(values[c.independent[0]]))
        return values

    def body_transforms(self, q: dict[str, float] | None = None) -> dict[str, NDArray[np.float64]]:
        """``ground_M_body`` (4, 4) of every body at coordinates ``q`` (defaults for the rest;
        coordinate couplers applied)."""
        values = self._complete(q)
        placed = {GROUND: np.eye(4)}
        pending = list(self.joints)
        while pending:
            progress = False
            for j in list(pending):
                if j.parent in placed:
                    placed[j.child] = (placed[j.parent] @ j.parent_M_frame
                                       @ j.frame_transform(values) @ _inverse(j.child_M_frame))
                    pending.remove(j)
                    progress = True
            if not progress:
                raise InputError("joints do not form a tree from ground: cannot place "
                                 f"{sorted(j.child for j in pending)}", self.source)
        return placed

    def path_points_in_ground(self, owner: _PathOwner, q: dict[str, float] | None = None,
                              transforms: dict | None = None) -> NDArray[np.float64]:
        """(k, 3) ground positions [m] of the active points of a muscle or ligament path."""
        values = self._complete(q)
        tf = self.body_transforms(values) if transforms is None else transforms
        pts = []
        for p in owner.path:
            if not p.active(values):
                continue
            if p.body not in tf:
                raise InputError(f"path point {p.name!r} is on unknown body {p.body!r}",
                                 self.source)
            m = tf[p.body]
            pts.append(m[:3, :3] @ p.location(values) + m[:3, 3])
        return np.array(pts)

    def path_length(self, owner: _PathOwner, q: dict[str, float] | None = None,
                    transforms: dict | None = None) -> float:
        """Length [m] of the straight segments between the active points (no wrapping)."""
        pts = self.path_points_in_ground(owner, q, transforms)
        return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))

    def marker_positions(self, q: dict[str, float] | None = None) -> dict[str, NDArray]:
        """Ground positions (3,) [m] of all markers."""
        tf = self.body_transforms(q)
        return {k: tf[m.body][:3, :3] @ m.location_m + tf[m.body][:3, 3]
                for k, m in self.markers.items()}


# ---------------------------------------------------------------------------------------------
# XML parsing


def _vec(elem, tag: str, n: int, source: str, default=None) -> NDArray[np.float64]:
    child = elem.find(tag)
    if child is None or child.text is None or not child.text.strip():
        if default is not None:
            return np.asarray(default, dtype=float)
        raise InputError(f"<{elem.tag} name={elem.get('name')!r}> has no <{tag}>", source)
    try:
        v = np.array([float(x) for x in child.text.split()])
    except ValueError:
        raise InputError(f"<{elem.tag} name={elem.get('name')!r}><{tag}> is not numeric",
                         source) from None
    if len(v) != n:
        raise InputError(f"<{elem.tag} name={elem.get('name')!r}><{tag}> has {len(v)} values, "
                         f"expected {n}", source)
    return v


def _num(elem, tag: str, source: str, default: float | None = None) -> float:
    return float(_vec(elem, tag, 1, source, None if default is None else [default])[0])


#: muscle type -> (tag of the fibre strain at which the passive force reaches F0, its default)
_PASSIVE_STRAIN = {
    "Millard2012EquilibriumMuscle": ("FiberForceLengthCurve/strain_at_one_norm_force", 0.7),
    "Thelen2003Muscle": ("FmaxMuscleStrain", 0.6)}


def _passive_strain(elem, source: str) -> float:
    """A Millard or Thelen muscle's passive-curve strain at F0 (the file's or the type's
    default); NaN for other types."""
    tag, default = _PASSIVE_STRAIN.get(elem.tag, (None, float("nan")))
    return default if tag is None else _num(elem, tag, source, default)


def _txt(elem, tag: str, default: str = "") -> str:
    child = elem.find(tag)
    return default if child is None or child.text is None else child.text.strip()


def _last(path: str) -> str:
    return path.rstrip("/").split("/")[-1]


def _inertia(elem, source: str) -> NDArray[np.float64]:
    if elem.find("inertia") is not None:
        xx, yy, zz, xy, xz, yz = _vec(elem, "inertia", 6, source)
    else:
        xx, yy, zz, xy, xz, yz = (_num(elem, f"inertia_{k}", source, 0.0)
                                  for k in ("xx", "yy", "zz", "xy", "xz", "yz"))
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _frame_matrix(elem, source: str) -> NDArray[np.float64]:
    return _transform(euler_xyz_matrix(_vec(elem, "orientation", 3, source, [0, 0, 0])),
                      _vec(elem, "translation", 3, source, [0, 0, 0]))


class _Frames:
    """Resolves OpenSim 4 frame references to (body, body_M_frame)."""

    def __init__(self, bodies: set[str], source: str):
        self.bodies = bodies | {GROUND}
        self.source = source
        self.offsets: dict[str, tuple[str, NDArray[np.float64]]] = {}

    def add(self, elem, owner_body: str | None, local: dict | None = None):
        parent = _txt(elem, "socket_parent", "..")
        target = self.offsets if local is None else local
        target[elem.get("name", "")] = (parent, owner_body, _frame_matrix(elem, self.source))

    def resolve(self, ref: str, local: dict | None = None, owner_body: str | None = None,
                depth: int = 0) -> tuple[str, NDArray[np.float64]]:
        if depth > 20:
            raise InputError(f"frame reference loop at {ref!r}", self.source)
        name = _last(ref)
        if ref in ("..", "") and owner_body is not None:
            return owner_body, np.eye(4)
        if local is not None and name in local:
            parent, body, m = local[name]
            b, pm = self.resolve(parent, local, body, depth + 1)
            return b, pm @ m
        if name in self.bodies:
            return name, np.eye(4)
        if name in self.offsets:
            parent, body, m = self.offsets[name]
            b, pm = self.resolve(parent, None, body, depth + 1)
            return b, pm @ m
        raise InputError(f"unknown frame {ref!r}", self.source)


def _coordinate(elem, joint: str, source: str, motion: str | None = None) -> OsimCoordinate:
    rng = _vec(elem, "range", 2, source, [-np.inf, np.inf])
    return OsimCoordinate(
        name=elem.get("name", ""), joint=joint,
        default_value=_num(elem, "default_value", source, 0.0),
        range=(float(rng[0]), float(rng[1])),
        locked=_txt(elem, "locked", "false").lower() == "true",
        clamped=_txt(elem, "clamped", "false").lower() == "true",
        motion_type=_txt(elem, "motion_type", motion or ""),
    )


def _spatial_transform(joint_elem, source: str) -> tuple[TransformAxis, ...]:
    st = joint_elem.find("SpatialTransform")
    if st is None:
        raise InputError(f"CustomJoint {joint_elem.get('name')!r} has no SpatialTransform",
                         source)
    axes = []
    for ta in st.findall("TransformAxis"):
        name = ta.get("name", "")
        fn_elem = ta.find("function")
        if fn_elem is None:  # OpenSim 4: <LinearFunction name="function">
            fn_elem = next((c for c in ta if c.get("name") == "function"), None)
        fn = (parse_function(fn_elem, f"{source}: {joint_elem.get('name')}/{name}")
              if fn_elem is not None else OsimFunction(FunctionKind.CONSTANT, np.zeros(1)))
        axes.append(TransformAxis(name, name.startswith("rotation"),
                                  tuple(_txt(ta, "coordinates").split()),
                                  _vec(ta, "axis", 3, source), fn))
    if len(axes) != 6:
        raise InputError(f"CustomJoint {joint_elem.get('name')!r}: {len(axes)} transform axes, "
                         "expected 6", source)
    return tuple(axes)


def _motion_types(axes: tuple[TransformAxis, ...]) -> dict[str, str]:
    kinds: dict[str, set[bool]] = {}
    for ax in axes:
        for c in ax.coordinates:
            kinds.setdefault(c, set()).add(ax.is_rotation)
    return {c: ("coupled" if len(k) > 1 or any(
        ax.coordinates == (c,) and not ax.function.is_linear_identity for ax in axes)
        else "rotational" if True in k else "translational") for c, k in kinds.items()}


def _joint_coordinates(elem, name: str, source: str, axes) -> tuple[OsimCoordinate, ...]:
    holder = elem.find("coordinates")
    if holder is None:
        holder = elem.find("CoordinateSet/objects")
    if holder is None:
        return ()
    motion = _motion_types(axes) if axes else {}
    return tuple(_coordinate(c, name, source, motion.get(c.get("name", "")))
                 for c in holder.findall("Coordinate"))


def _path(elem, source: str, frames: "_Frames | None") -> tuple[tuple[PathPoint, ...],
                                                                 tuple[str, ...]]:
    gp = elem.find("GeometryPath")
    if gp is None:
        raise InputError(f"<{elem.tag} name={elem.get('name')!r}> has no GeometryPath", source)
    holder = gp.find("PathPointSet/objects")
    points = []
    for p in list(holder) if holder is not None else []:
        if not isinstance(p.tag, str) or p.tag not in {k.value for k in PathPointKind}:
            if isinstance(p.tag, str):
                raise InputError(f"{elem.get('name')!r}: unsupported path point <{p.tag}>",
                                 source)
            continue
        kind = PathPointKind(p.tag)
        ref = _txt(p, "socket_parent_frame") or _txt(p, "body")
        if frames is not None:
            body, frame_m = frames.resolve(ref)
        else:
            body, frame_m = _last(ref), np.eye(4)
        loc = _vec(p, "location", 3, source, [0, 0, 0])
        kw = {}
        if kind is PathPointKind.CONDITIONAL:
            rng = _vec(p, "range", 2, source)
            kw = {"coordinate": _last(_txt(p, "socket_coordinate") or _txt(p, "coordinate")),
                  "range": (float(rng[0]), float(rng[1]))}
        elif kind is PathPointKind.MOVING:
            fns, crd = [], []
            for axis in "xyz":
                f_elem = p.find(f"{axis}_location")
                fns.append(parse_function(f_elem, source) if f_elem is not None else None)
                crd.append(_last(_txt(p, f"socket_{axis}_coordinate")
                                 or _txt(p, f"{axis}_coordinate")))
            kw = {"moving": tuple(fns), "moving_coordinates": tuple(crd)}
        points.append(PathPoint(p.get("name", ""), body, loc, kind, frame_M=frame_m, **kw))
    path_wraps = list(gp.iter("PathWrap"))
    wraps = tuple(_txt(w, "wrap_object") for w in path_wraps)
    ranges = tuple(tuple(int(v) for v in _vec(w, "range", 2, source, [-1, -1]))
                   for w in path_wraps)
    if len(points) < 2:
        raise InputError(f"{elem.get('name')!r}: path has {len(points)} points, need 2", source)
    return tuple(points), wraps, ranges


#: read so that a path using one gets a clear error (cosim wraps the first four)
_WRAP_TYPES = ("WrapCylinder", "WrapSphere", "WrapEllipsoid", "WrapTorus", "WrapCylinderObst",
               "WrapSphereObst", "WrapDoubleCylinderObst")


def _wrap_objects(body_elem, body: str, source: str, frames) -> list[OsimWrapObject]:
    """The wrap objects of one body (``WrapObjectSet``; OpenSim 4 may hang them on frames)."""
    out = []
    for w in body_elem.iter():
        if w.tag not in _WRAP_TYPES:
            continue
        rot = euler_xyz_matrix(_vec(w, "xyz_body_rotation", 3, source, [0, 0, 0]))
        m = _transform(rot, _vec(w, "translation", 3, source, [0, 0, 0]))
        owner = body
        frame_ref = _txt(w, "socket_frame")
        if frames is not None and frame_ref:
            owner, frame_m = frames.resolve(frame_ref)
            m = frame_m @ m
        radius = _num(w, "radius", source, 0.0) if w.find("radius") is not None else 0.0
        inner = 0.0
        if w.tag == "WrapTorus":
            radius = _num(w, "outer_radius", source, 0.0)
            inner = _num(w, "inner_radius", source, 0.0)
        out.append(OsimWrapObject(
            w.get("name", ""), w.tag, owner, m, radius,
            _num(w, "length", source, 0.0) if w.find("length") is not None else 0.0,
            _vec(w, "dimensions", 3, source, [0, 0, 0]),
            _txt(w, "quadrant", "all") or "all",
            _txt(w, "active", "true").lower() != "false", inner))
    return out


def read_osim(path) -> OsimModel:
    """Read an ``.osim`` file (OpenSim 3 ``Version="3xxxx"`` or 4 ``"4xxxx"``).

    Raises
    ------
    InputError : missing file, invalid XML, a required field missing (named with its element),
        an unsupported function or path point type, or joints that do not form a tree.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError("file not found", str(p))
    src = str(p)
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as exc:
        raise InputError(f"not valid XML ({exc})", src) from None
    model = root.find("Model")
    if model is None:
        raise InputError("no <Model> element", src)
    version = int(root.get("Version", "0") or 0)
    bodies: dict[str, OsimBody] = {}
    body_elems = model.findall("BodySet/objects/Body")
    for b in body_elems:
        name = b.get("name", "")
        if name == GROUND:
            continue
        bodies[name] = OsimBody(name, _num(b, "mass", src, 0.0),
                                _vec(b, "mass_center", 3, src, [0, 0, 0]), _inertia(b, src))
    frames = _Frames(set(bodies), src)
    joints: list[OsimJoint] = []
    if version >= 40000:
        for b in body_elems:
            for f in b.iter("PhysicalOffsetFrame"):
                frames.add(f, b.get("name"))
        for f in model.findall("components/PhysicalOffsetFrame"):
            frames.add(f, None)
        joint_set = model.find("JointSet/objects")
        for j in list(joint_set) if joint_set is not None else []:
            if not isinstance(j.tag, str):
                continue
            name = j.get("name", "")
            local: dict = {}
            for f in j.findall("frames/PhysicalOffsetFrame"):
                local[f.get("name", "")] = (_txt(f, "socket_parent"), None,
                                            _frame_matrix(f, src))
            parent, p_m = frames.resolve(_txt(j, "socket_parent_frame"), local)
            child, c_m = frames.resolve(_txt(j, "socket_child_frame"), local)
            axes = _spatial_transform(j, src) if j.tag == "CustomJoint" else ()
            joints.append(OsimJoint(name, j.tag, parent, child, p_m, c_m,
                                    _joint_coordinates(j, name, src, axes), axes,
                                    _txt(j, "reverse", "false").lower() == "true"))
    else:
        for b in body_elems:
            holder = b.find("Joint")
            inner = [c for c in (holder if holder is not None else []) if isinstance(c.tag, str)]
            if not inner:
                continue
            j = inner[0]
            name = j.get("name", "")
            p_m = _transform(euler_xyz_matrix(_vec(j, "orientation_in_parent", 3, src, [0] * 3)),
                             _vec(j, "location_in_parent", 3, src, [0] * 3))
            c_m = _transform(euler_xyz_matrix(_vec(j, "orientation", 3, src, [0] * 3)),
                             _vec(j, "location", 3, src, [0] * 3))
            axes = _spatial_transform(j, src) if j.tag == "CustomJoint" else ()
            joints.append(OsimJoint(name, j.tag, _txt(j, "parent_body"), b.get("name", ""),
                                    p_m, c_m, _joint_coordinates(j, name, src, axes), axes,
                                    _txt(j, "reverse", "false").lower() == "true"))
    couplers = []
    for c in model.iter("CoordinateCouplerConstraint"):
        if _txt(c, "isDisabled", "false").lower() == "true":
            continue
        fn = c.find("coupled_coordinates_function")
        couplers.append(OsimCoupler(c.get("name", ""), _txt(c, "dependent_coordinate_name"),
                                    tuple(_txt(c, "independent_coordinate_names").split()),
                                    parse_function(fn, src)))
    markers = {}
    for m in model.iter("Marker"):
        ref = _txt(m, "socket_parent_frame") or _txt(m, "body")
        body, fm = frames.resolve(ref) if version >= 40000 else (_last(ref), np.eye(4))
        loc = _vec(m, "location", 3, src)
        markers[m.get("name", "")] = OsimMarker(m.get("name", ""), body,
                                                fm[:3, :3] @ loc + fm[:3, 3])
    fr = frames if version >= 40000 else None
    muscles, ligaments = {}, {}
    force_set = model.find("ForceSet/objects")
    for f in list(force_set) if force_set is not None else []:
        if not isinstance(f.tag, str):
            continue
        name = f.get("name", "")
        if f.tag.endswith("Muscle") and f.find("GeometryPath") is not None:
            path_pts, wraps, ranges = _path(f, src, fr)
            muscles[name] = OsimMuscle(
                path_pts, wraps, ranges, name=name, type=f.tag,
                max_isometric_force_N=_num(f, "max_isometric_force", src),
                optimal_fiber_length_m=_num(f, "optimal_fiber_length", src),
                tendon_slack_length_m=_num(f, "tendon_slack_length", src),
                pennation_angle_rad=_num(f, "pennation_angle_at_optimal", src, 0.0),
                max_contraction_velocity=_num(f, "max_contraction_velocity", src, 10.0),
                compliant_tendon=f.tag != "RigidTendonMuscle" and _txt(
                    f, "ignore_tendon_compliance", "false").lower() != "true",
                passive_strain=_passive_strain(f, src))
        elif f.tag == "Blankevoort1991Ligament":
            path_pts, wraps, ranges = _path(f, src, fr)
            ligaments[name] = OsimLigament(path_pts, wraps, ranges, name=name,
                                           linear_stiffness_N=_num(f, "linear_stiffness", src),
                                           slack_length_m=_num(f, "slack_length", src))
    gravity = _vec(model, "gravity", 3, src, [0.0, -9.80665, 0.0])
    wrap_objects = {w.name: w for b in body_elems if b.get("name", "") != GROUND
                    for w in _wrap_objects(b, b.get("name", ""), src, fr)}
    out = OsimModel(model.get("name", p.stem), src, version, bodies, tuple(joints),
                    tuple(couplers), markers, muscles, ligaments, gravity, wrap_objects)
    for line in out.unmapped:
        log.info("%s: no Pinocchio joint for %s", p.name, line)
    return out
