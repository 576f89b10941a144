"""Force plates and feet: C3D plates as an OpenSim-style force table, plates assigned to the
foot standing on them, and the checks that an assignment is physical.

C3D plates (through ezc3d's ``extract_forceplat_data``, which applies each plate's corners,
origin and calibration matrix): the force on the subject [N], the centre of pressure [mm] and
the free moment ``Tz`` [N mm] about it, all in the lab frame; here turned to the model's ground
frame (``ground_R_lab``, :data:`cosim.msk.trials.readers.markers.LAB_FRAMES`) and to SI, as columns
``plate<k>_v{x,y,z}`` [N], ``plate<k>_p{x,y,z}`` [m], ``plate<k>_torque_{x,y,z}`` [N m].

Assignment (no ExternalLoads file): over the samples where a plate's vertical force is at
least ``threshold_N``, the median horizontal distance from its centre of pressure to the
nearest marker of each foot (the model markers on ``calcn``, ``talus``, ``toes``, placed by
the IK) picks the foot; a plate that never loads is applied to ``ground`` (loads nothing).

Checks (:func:`check_plates_under_feet`, any assignment): a plate applied to a foot must load
(vertical force reaching the threshold), its centre of pressure must lie under that foot
(median distance to the foot's nearest marker at most ``max_distance_m``, default 0.15 m: a
foot is about 0.25 m long and its markers sit at heel, midfoot and toes) and its free moment
must be about the vertical (horizontal components at most 1 N m + 1 mm x |F|: a centre of
pressure on the plate surface leaves no horizontal couple).
"""

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from cosim.core.errors import InputError
from cosim.msk.subject.ik import IkResult
from cosim.msk.subject.ik_model import IkModel
from cosim.msk.trials.readers._text import existing_file
from cosim.msk.trials.readers.external_loads import ExternalForceSpec, ExternalLoads, applied_wrench
from cosim.msk.trials.readers.markers import LAB_FRAMES
from cosim.msk.trials.readers.storage import MotionTable

__all__ = ["FootTracks", "check_plates_under_feet", "foot_marker_tracks", "plates_from_c3d",
           "step_body_mass_kg"]

_FOOT_BODIES = ("calcn", "talus", "toes")


@dataclass(frozen=True)
class FootTracks:
    """Model foot markers placed by the IK: ``positions[s]`` (n, k, 3) [m], ground frame, for
    ``s`` in ``"r"``, ``"l"``, named by ``names[s]``; ``time_s`` (n,) [s]."""

    source: str
    time_s: NDArray[np.float64]
    positions: dict[str, NDArray[np.float64]]
    names: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def at(self, suffix: str, t: NDArray[np.float64]) -> NDArray[np.float64]:
        """(m, k, 3) positions of one foot's markers at times ``t`` (linear interpolation)."""
        p = self.positions[suffix]
        flat = p.reshape(len(self.time_s), -1)
        out = np.stack([np.interp(t, self.time_s, flat[:, j]) for j in range(flat.shape[1])],
                       axis=1)
        return out.reshape(len(t), *p.shape[1:])


def foot_marker_tracks(model: IkModel, result: IkResult) -> FootTracks:
    """The model markers on each foot's bodies at every IK frame."""
    body_of = {n: m.body for n, m in model.osim.markers.items()}
    positions, names = {}, {}
    for s in ("r", "l"):
        idx = np.array([k for k, n in enumerate(model.marker_names)
                        if body_of[n] in {f"{b}_{s}" for b in _FOOT_BODIES}], dtype=np.int64)
        if not len(idx):
            raise InputError(f"the model has no markers on the {s} foot bodies "
                             f"{[f'{b}_{s}' for b in _FOOT_BODIES]}", model.osim.source)
        positions[s] = np.stack([model.marker_positions(c, idx) for c in result.values])
        names[s] = tuple(model.marker_names[k] for k in idx)
    return FootTracks(result.source, result.time_s, positions, names)


def _foot_of(body: str) -> str | None:
    for b in _FOOT_BODIES:
        for s in ("r", "l"):
            if body == f"{b}_{s}":
                return s
    return None


def _distances(tracks: FootTracks, suffix: str, t, point) -> NDArray[np.float64]:
    """(m,) horizontal distance from each point to the nearest marker of one foot [m]."""
    feet = tracks.at(suffix, t)
    d = feet[:, :, [0, 2]] - point[:, None, [0, 2]]
    return np.sqrt((d ** 2).sum(axis=2)).min(axis=1)


def _loaded(table: MotionTable, spec: ExternalForceSpec, threshold_N: float, step: int = 10):
    force, point, torque = applied_wrench(table, spec)
    on = np.flatnonzero(force[:, 1] >= threshold_N)[::step]
    return table.time_s[on], force[on], point[on], torque[on]


def plates_from_c3d(path, lab_frame, tracks: FootTracks, threshold_N: float = 20.0
                    ) -> tuple[MotionTable, ExternalLoads, NDArray[np.float64]]:
    """The force plates of a C3D file as a ground-frame force table, their assignment to
    the feet (module docstring) and their outlines: (plates, 4, 3) corners, ground frame [m].
    ``lab_frame``: a key of ``LAB_FRAMES`` or a (3, 3) ``ground_R_lab``."""
    import ezc3d

    p = existing_file(path, (".c3d",))
    src = str(p)
    r = LAB_FRAMES[lab_frame] if isinstance(lab_frame, str) else np.asarray(lab_frame, float)
    try:
        c = ezc3d.c3d(src, extract_forceplat_data=True)
    except Exception as exc:  # ezc3d raises plain RuntimeErrors for corrupt files
        raise InputError(f"cannot read C3D force plates ({exc})", src) from None
    plates = c["data"].get("platform", [])
    if not plates:
        raise InputError("no force plates in the C3D file", src)
    rate = float(c["parameters"]["ANALOG"]["RATE"]["value"][0])
    units = {"N": 1.0, "Nmm": 1e-3, "Nm": 1.0, "mm": 1e-3, "m": 1.0}
    cols, specs, corners = {}, [], []
    n = None
    for k, plate in enumerate(plates, start=1):
        try:
            fs, ps = units[plate["unit_force"]], units[plate["unit_position"]]
            ms = units[plate["unit_moment"].replace(".", "")]
        except KeyError as exc:
            raise InputError(f"plate {k}: unknown unit {exc}", src) from None
        force = (r @ (np.asarray(plate["force"]) * fs)).T
        point = (r @ (np.asarray(plate["center_of_pressure"]) * ps)).T
        torque = (r @ (np.asarray(plate["Tz"]) * ms)).T
        lab_corners = np.asarray(plate["corners"], dtype=float)  # (3, 4) in the file's unit
        centre = r @ (lab_corners.mean(axis=1) * ps)
        corners.append(lab_corners.T * ps)
        bad = ~np.all(np.isfinite(point), axis=1) | (force[:, 1] < threshold_N)
        point[bad] = centre
        torque[~np.isfinite(torque)] = 0.0
        n = len(force)
        for a, axis in enumerate("xyz"):
            cols[f"plate{k}_v{axis}"] = force[:, a]
            cols[f"plate{k}_p{axis}"] = point[:, a]
            cols[f"plate{k}_torque_{axis}"] = torque[:, a]
    table = MotionTable(src, np.arange(n) / rate, cols, in_degrees=False)
    for k in range(1, len(plates) + 1):
        spec = ExternalForceSpec(f"plate{k}", "ground", "ground", "ground", f"plate{k}_v",
                                 f"plate{k}_p", f"plate{k}_torque_")
        t, _, point, _ = _loaded(table, spec, threshold_N)
        body = "ground"
        if len(t):
            med = {s: float(np.median(_distances(tracks, s, t, point))) for s in ("r", "l")}
            body = f"calcn_{min(med, key=med.get)}"
        specs.append(ExternalForceSpec(spec.name, body, "ground", "ground",
                                       spec.force_identifier, spec.point_identifier,
                                       spec.torque_identifier))
    return table, ExternalLoads(src, tuple(specs), p.name, None), np.stack(corners) @ r.T


def check_plates_under_feet(table: MotionTable, loads: ExternalLoads, tracks: FootTracks,
                            threshold_N: float = 20.0, max_distance_m: float = 0.15) -> None:
    """Raise :class:`InputError` naming the file and the plate when a plate applied to a foot
    never loads, carries its centre of pressure away from that foot, or has a horizontal free
    moment (module docstring)."""
    for spec in loads.forces:
        s = _foot_of(spec.applied_to_body) if spec.loads_a_body else None
        if s is None:
            continue
        t, force, point, torque = _loaded(table, spec, threshold_N)
        where = f"{loads.source} (plate {spec.name!r} on {spec.applied_to_body})"
        if not len(t):
            raise InputError(f"the plate never loads a foot: its vertical force stays below "
                             f"{threshold_N:g} N in {table.source}", where)
        lo, hi = max(t[0], tracks.time_s[0]), min(t[-1], tracks.time_s[-1])
        inside = (t >= lo) & (t <= hi)
        if not inside.any():
            raise InputError(f"the plate loads only outside the marker data "
                             f"[{tracks.time_s[0]:.3f}, {tracks.time_s[-1]:.3f}] s", where)
        d = float(np.median(_distances(tracks, s, t[inside], point[inside])))
        if d > max_distance_m:
            raise InputError(f"the centre of pressure is not under the "
                             f"{'right' if s == 'r' else 'left'} foot: median "
                             f"distance {d:.3f} m from its nearest marker (limit "
                             f"{max_distance_m:g} m)", where)
        horizontal = np.linalg.norm(torque[:, [0, 2]], axis=1)
        limit = 1.0 + 1e-3 * np.linalg.norm(force, axis=1)
        if np.any(horizontal > limit):
            k = int(np.argmax(horizontal - limit))
            raise InputError(f"the free moment has a horizontal part of {horizontal[k]:.2f} "
                             f"N m at {t[k]:.3f} s: the torque must be about the vertical at "
                             "the centre of pressure", where)


def step_body_mass_kg(table: MotionTable, loads: ExternalLoads, threshold_N: float = 20.0,
                      g_mps2: float = 9.80665, min_contact_s: float = 0.02
                      ) -> tuple[float, tuple[float, float]]:
    """Body mass [kg] from the plates: the mean total vertical ground reaction over one step
    divided by g, and the step (t_a, t_b) [s] used.

    Over a step (heel strike of one foot at t_a to heel strike of the other at t_b) the
    centre of mass's vertical velocity repeats, so ``mean(F_y) = m g``. The step must be
    fully measured: the first foot on a plate from t_a, the other foot's previous plate
    contact spanning t_a (it then swings until it lands on a plate at t_b). Loadings shorter
    than ``min_contact_s`` (threshold crossings of noise) are not contacts.
    """
    contacts = []   # (foot, start, end) of each contiguous loading of a plate by a foot
    total = np.zeros(table.n_rows)
    for spec in loads.forces:
        s = _foot_of(spec.applied_to_body) if spec.loads_a_body else None
        fy = applied_wrench(table, spec)[0][:, 1]
        if s is None:
            continue
        total += fy
        on = np.concatenate([[False], fy >= threshold_N, [False]]).astype(int)
        starts, ends = np.flatnonzero(np.diff(on) == 1), np.flatnonzero(np.diff(on) == -1) - 1
        contacts += [(s, float(table.time_s[a]), float(table.time_s[b]))
                     for a, b in zip(starts, ends, strict=True)
                     if table.time_s[b] - table.time_s[a] >= min_contact_s]
    for foot_a, t_a, _ in sorted(contacts, key=lambda c: c[1]):
        later = [c for c in contacts if c[0] != foot_a and c[1] > t_a]
        before = [c for c in contacts if c[0] != foot_a and c[1] <= t_a <= c[2]]
        if later and before:
            t_b = min(c[1] for c in later)
            keep = (table.time_s >= t_a) & (table.time_s < t_b)
            return float(total[keep].mean() / g_mps2), (t_a, t_b)
    raise InputError("no fully measured step on the plates (heel strike of one foot on a "
                     "plate while the other foot is on a plate, then the other foot's next "
                     "strike on a plate): give the body mass", loads.source)
