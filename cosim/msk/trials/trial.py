"""One gait cycle of one subject: joint coordinates and the ground reaction on one foot.

A :class:`GaitTrial` is what the trial readers (:mod:`cosim.msk.trials.grand_challenge`,
:mod:`cosim.msk.trials.generic_gait`) hand to the musculoskeletal model. Everything is SI (rad,
m, N, N m, s) and in the OpenSim ground frame: x forward (walking direction), y up, z to the right.

Coordinate names follow OpenSim gait2392 / Rajagopal models:

``pelvis_tilt, pelvis_list, pelvis_rotation`` [rad], ``pelvis_tx, pelvis_ty, pelvis_tz`` [m],
and for ``<s>`` in ``r``, ``l``: ``hip_flexion_<s>, hip_adduction_<s>, hip_rotation_<s>,
knee_angle_<s>, ankle_angle_<s>, subtalar_angle_<s>`` [rad]. Signs follow the Rajagopal (2016)
model: hip flexion, knee flexion and ankle dorsiflexion are positive (gait2392 files, whose
``knee_angle`` is negative in flexion, are negated by their reader so every trial agrees).
"""

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from cosim.core.arrays import readonly
from cosim.core.errors import InputError
from cosim.core.frames import Side

__all__ = ["COORDINATE_NAMES", "ForeignContact", "GaitTrial", "other_side", "side_suffix"]

_PELVIS = ("pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty", "pelvis_tz")
_LEG = ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "ankle_angle",
        "subtalar_angle")

#: The coordinates every :class:`GaitTrial` carries (rad for rotations, m for translations).
COORDINATE_NAMES: tuple[str, ...] = _PELVIS + tuple(
    f"{name}_{s}" for s in ("r", "l") for name in _LEG
)


def side_suffix(side: Side) -> str:
    """OpenSim coordinate suffix of a leg: ``"r"`` or ``"l"``."""
    return "r" if side is Side.RIGHT else "l"


def other_side(side: Side) -> Side:
    """The other leg: the contralateral foot of a trial's instrumented one."""
    return Side.LEFT if side is Side.RIGHT else Side.RIGHT


@dataclass(frozen=True)
class ForeignContact:
    """A time span in which a plate applied to the instrumented foot is also touched by the
    other foot (:mod:`cosim.msk.trials.foot_contact`): the plate's name, the other foot, the
    first and last flagged marker frames [s] and the other foot's markers found on the plate."""

    plate: str
    foot: Side
    start_s: float
    end_s: float
    markers: tuple[str, ...]


@dataclass(frozen=True)
class GaitTrial:
    """One gait cycle (heel strike to heel strike of the instrumented leg), SI units.

    Attributes
    ----------
    name : trial name (e.g. ``"PS_ngait_og_ss1"`` or ``"generic"``).
    side : the instrumented leg, whose ground reaction is given.
    body_mass_kg : body mass [kg].
    time_s : (n,) time [s], strictly increasing.
    coordinates : joint coordinates, each (n,), names in :data:`COORDINATE_NAMES` (extra
        coordinates such as ``mtp_angle_r`` may be present) [rad or m].
    grf_force_N : (n, 3) ground reaction force on the instrumented foot, ground frame [N].
    grf_point_m : (n, 3) its point of application (centre of pressure), ground frame [m]; rows
        where the foot is off the ground hold the last valid point (the force there is zero).
    grf_torque_Nm : (n, 3) free torque about that point, ground frame [N m].
    gait_percent : (n,) percentage of the gait cycle, 0 at heel strike, 100 at the next one.
    notes : how the trial was made (events found, filter); not compared for equality.
    foreign_contact : (n,) bool, True at frames where a plate applied to the instrumented foot
        is also touched by the other foot (its ground reaction is then not the limb's own;
        :mod:`cosim.msk.trials.foot_contact`); None when the trial could not be checked (no
        plate geometry or no markers of the other foot).
    foreign_contacts : the flagged time spans, in the source's time [s].
    """

    name: str
    side: Side
    body_mass_kg: float
    time_s: NDArray[np.float64]
    coordinates: dict[str, NDArray[np.float64]]
    grf_force_N: NDArray[np.float64]
    grf_point_m: NDArray[np.float64]
    grf_torque_Nm: NDArray[np.float64]
    gait_percent: NDArray[np.float64]
    notes: str = field(default="", compare=False)
    foreign_contact: NDArray[np.bool_] | None = None
    foreign_contacts: tuple[ForeignContact, ...] = ()

    def __post_init__(self):
        src = f"GaitTrial {self.name!r}"
        if not isinstance(self.side, Side):
            raise InputError(f"side must be a Side, got {self.side!r}", src)
        if not (np.isfinite(self.body_mass_kg) and self.body_mass_kg > 0):
            raise InputError(f"body_mass_kg must be positive, got {self.body_mass_kg}", src)
        t = readonly(self.time_s, float)
        n = t.shape[0] if t.ndim == 1 else -1
        if t.ndim != 1 or n < 2:
            raise InputError(f"time_s must be (n,) with n >= 2, got shape {t.shape}", src)
        if np.any(np.diff(t) <= 0):
            raise InputError("time_s must be strictly increasing", src)
        object.__setattr__(self, "time_s", t)
        missing = [c for c in COORDINATE_NAMES if c not in self.coordinates]
        if missing:
            raise InputError(f"missing coordinates {missing}", src)
        coords = {}
        for key, value in self.coordinates.items():
            a = readonly(value, float)
            if a.shape != (n,):
                raise InputError(f"coordinate {key!r} has shape {a.shape}, expected ({n},)", src)
            if not np.all(np.isfinite(a)):
                raise InputError(f"coordinate {key!r} has non-finite values", src)
            coords[key] = a
        object.__setattr__(self, "coordinates", coords)
        for key, shape in (("grf_force_N", (n, 3)), ("grf_point_m", (n, 3)),
                           ("grf_torque_Nm", (n, 3)), ("gait_percent", (n,))):
            a = readonly(getattr(self, key), float)
            if a.shape != shape:
                raise InputError(f"{key} has shape {a.shape}, expected {shape}", src)
            if not np.all(np.isfinite(a)):
                raise InputError(f"{key} has non-finite values", src)
            object.__setattr__(self, key, a)
        object.__setattr__(self, "body_mass_kg", float(self.body_mass_kg))
        if self.foreign_contact is not None:
            f = readonly(self.foreign_contact)
            if f.shape != (n,) or f.dtype != bool:
                raise InputError(f"foreign_contact must be a ({n},) bool array, got "
                                 f"{f.dtype} {f.shape}", src)
            object.__setattr__(self, "foreign_contact", f)

    @property
    def n_frames(self) -> int:
        """Number of frames n."""
        return int(self.time_s.shape[0])

    @property
    def own_grf(self) -> NDArray[np.bool_]:
        """(n,) True where the ground reaction is the instrumented foot's alone (all frames
        when the trial was not checked: ``foreign_contact`` None)."""
        if self.foreign_contact is None:
            return np.ones(self.n_frames, dtype=bool)
        return ~self.foreign_contact

    @property
    def suffix(self) -> str:
        """OpenSim suffix of the instrumented leg (``"r"`` / ``"l"``)."""
        return side_suffix(self.side)

    @property
    def body_weight_N(self) -> float:
        """Body weight m g [N] with g = 9.80665 m/s^2."""
        return self.body_mass_kg * 9.80665

    def coordinate(self, name: str) -> NDArray[np.float64]:
        """One coordinate history (n,) [rad or m]; a clear error when it is absent."""
        try:
            return self.coordinates[name]
        except KeyError:
            raise InputError(f"no coordinate {name!r}; has {sorted(self.coordinates)}",
                             f"GaitTrial {self.name!r}") from None
