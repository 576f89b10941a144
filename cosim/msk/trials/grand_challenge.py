"""Grand Challenge (``kneeloads``) trials -> one gait cycle of the instrumented leg.

Subject PS (5th competition; Fregly et al., J Orthop Res 30(4):503-513, 2012): male, 75 kg,
instrumented LEFT knee. Per trial the data directory holds an inverse-kinematics ``.mot``
(120 Hz, degrees), a ground-reaction ``.mot`` (1200 Hz, three plates, N / m / N m, OpenSim
ground frame: x forward, y up, z right) and an ``ExternalLoads`` ``.xml`` naming the body each
plate loads. The loader

1. reads the three files and keeps the plates that the XML applies to a foot body of the
   instrumented side (``calcn_l`` / ``talus_l`` / ``toes_l``); plates applied to ``ground`` load
   no model body (in the PS files those are the contralateral foot's plates);
2. combines those plates into one foot wrench (force, moment about the ground origin), filters
   force and moment with a zero-lag low-pass Butterworth filter (:class:`GrfFilter`), sets them
   to zero where the raw vertical force is below the contact threshold (removing filter ringing
   into swing), and recomputes the centre of pressure on the plate surface and the free torque;
3. detects the gait cycle (:func:`detect_gait_events`): heel strike = the vertical force of the
   instrumented foot rising through ``threshold_N``; the next heel strike from the plates when
   a second stance is recorded, otherwise from the kinematics (see below);
4. resamples coordinates (cubic spline of the 120 Hz kinematics) and ground reaction (linear
   interpolation of the filtered 1200 Hz signal) to ``n_frames`` equally spaced instants.

What the PS data hold (investigated for ss1, ss3, ss8, ss9, ss11): every trial starts with the
left foot already touching plate 1 (33-50 N at the first sample, rising at about 4 kN/s: the
contact began at most about 10 ms earlier), left toe-off at 0.69-0.71 s, the right foot on
plates 2 (until 0.12-0.16 s) and 3 (from 0.54-0.57 s); the second left heel strike is not on
a plate, and the files end 1.07-1.10 s after the first. So the first heel strike is the first
sample, and the second one comes from the kinematics:

* *Foot-forward event* (after Zeni et al., Gait Posture 27:710-714, 2008, who use the heel
  marker's maximum anterior distance from the sacrum): the maximum, after toe-off, of the
  sagittal anterior distance of the ankle from the hip, ``x = sin(th) + sin(th - knee)``
  with ``th = pelvis_tilt + hip_flexion`` (equal thigh and shank lengths; only the timing is
  used). This event precedes force-plate contact by a subject- and trial-specific lag, so:
* *Bias from the contralateral foot*: the same event of the other leg is compared with that
  foot's force onset on its own plate in the same trial (PS: 29-57 ms), and the lag is added.
* When the instrumented leg's foot-forward maximum lies beyond the data, the cycle time is
  estimated from step symmetry: ``T = 2 (t_contralateral_strike - t_first_strike)``.

In four PS trials the estimated second strike falls 10-55 ms after the last sample (ss9: just
before it), i.e. the files were cut at about the next strike; the cycle then ends at the last
sample common to both tables and the shortfall is logged and kept in ``GaitTrial.notes``
(refused when above ``max_truncation`` of the cycle). The toe-off of the instrumented foot
lands at 64-66 % of the cycle, where the measured eTibia force drops to its swing level.
"""

import logging
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline
from scipy.signal import argrelmax, butter, sosfiltfilt

from cosim.core.data_dir import DATA_DIR_ENV, find_data_dir
from cosim.core.errors import InputError
from cosim.core.frames import Side
from cosim.msk.trials.foot_contact import (
    DEFAULT_RULE,
    ForeignContactRule,
    contact_spans,
    lab_to_ground,
    other_foot_on_plate,
    plate_of_points,
)
from cosim.msk.trials.readers.external_loads import applied_wrench, read_external_loads
from cosim.msk.trials.readers.storage import MotionTable, coordinates_in_si, read_mot
from cosim.msk.trials.trial import (
    COORDINATE_NAMES,
    ForeignContact,
    GaitTrial,
    other_side,
    side_suffix,
)

__all__ = [
    "GRAND_CHALLENGE_SUBJECTS",
    "FootWrench",
    "GaitEvents",
    "GrandChallengeSubject",
    "GrfFilter",
    "HeelStrikeSource",
    "combine_plate_wrenches",
    "detect_gait_events",
    "foot_forward_distance",
    "grand_challenge_events",
    "grand_challenge_trial_files",
    "load_grand_challenge_trial",
    "load_opensim_trial",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GrandChallengeSubject:
    """Where one subject's files are (paths relative to the data directory, ``{trial}`` is the
    full trial name) and what is known about the subject.

    Subjects with an IK ``.mot`` (``ik``) are read as tables; the others (``markers`` set) go
    through marker IK on ``model`` (:mod:`cosim.msk.trials.marker_trial`), with ``kinetics`` +
    ``external_loads`` or, when those are empty, the C3D plates of the marker file.
    ``body_mass_kg`` None: from the plates over one step. ``plates_c3d`` (the C3D file with the
    plates' corners) and ``foot_markers`` (a marker table in the ground frame and time of the
    IK, e.g. the TRC) with ``foot_marker_names`` (per suffix, the markers on that foot) turn on
    the check that the instrumented foot's plates are not touched by the other foot
    (:mod:`cosim.msk.trials.foot_contact`).
    """

    name: str
    side: Side
    body_mass_kg: float | None
    trial_prefix: str
    ik: str
    kinetics: str
    external_loads: str
    model: str = ""
    markers: str = ""
    lab_frame: str = "y_up"
    walk_along_x: bool = False
    hold: tuple[str, ...] = ()
    place_markers: bool = False
    landmarks: tuple[str, ...] = ()
    coordinate_map: dict[str, str] = field(default_factory=dict)
    hip_clusters: tuple[tuple[str, ...], ...] = ()
    plates_c3d: str = ""
    foot_markers: str = ""
    foot_marker_names: dict[str, tuple[str, ...]] = field(default_factory=dict)


def _dm_coordinates() -> dict[str, str]:
    """GaitTrial name -> DM.osim coordinate (same signs: flexion, dorsiflexion positive)."""
    out = {"pelvis_rotation": "pelvis_rot"}
    for s in ("r", "l"):
        out.update({f"hip_flexion_{s}": f"hip_flex_{s}", f"hip_adduction_{s}": f"hip_add_{s}",
                    f"hip_rotation_{s}": f"hip_rot_{s}", f"knee_angle_{s}": f"knee_flex_{s}",
                    f"ankle_angle_{s}": f"ankle_flex_{s}",
                    f"subtalar_angle_{s}": f"subt_angle_{s}"})
    return out


def _ps_foot_markers() -> dict[str, tuple[str, ...]]:
    """The foot markers of PS's TRC files, per side (heel, hindfoot, midfoot, toe markers)."""
    names = ("Heel", "Hindfoot", "MidfootMedial", "MidfootLateral", "MidfootSuperior", "Toe",
             "ToeMedial", "ToeLateral")
    return {s: tuple(f"{s.upper()}{n}" for n in names) for s in ("r", "l")}


#: The Grand Challenge subjects this loader knows (see the data directory's README).
#: PS (5th competition): 75 kg, instrumented LEFT knee, IK tables shipped; the C3D plates and
#: the TRC's foot markers check that no right-foot marker stands on the left foot's plate.
#: DM (6th): 69.98 kg (DM.osim), RIGHT knee; markers (TRC) on DM.osim, whose 6-DOF
#: tibiofemoral and patellofemoral coordinates are held at their defaults (markers do not
#: resolve them).
#: JW (4th): RIGHT knee (the measured contact loads span a right heel strike to the next one,
#: on plates 2 and 3 of og3); C3D markers and plates, no model of JW and no static trial:
#: PS's GC5.osim with JW's cluster markers placed on the trial (pelvis, heel and toe markers
#: kept as landmarks) and the hip centres moved to JW's functional ones (SCoRE, pelvis to thigh
#: clusters); body mass from the plates over one step.
GRAND_CHALLENGE_SUBJECTS: dict[str, GrandChallengeSubject] = {
    "PS": GrandChallengeSubject(
        "PS", Side.LEFT, 75.0, "PS_ngait_og_",
        "kneeloads/PS/ik/{trial}_kinematics.mot",
        "kneeloads/PS/grf/{trial}_kinetics.mot",
        "kneeloads/PS/grf/{trial}_External_Forces.xml",
        plates_c3d="kneeloads/PS/c3d/{trial}.c3d", foot_markers="kneeloads/PS/trc/{trial}.trc",
        foot_marker_names=_ps_foot_markers(),
    ),
    "DM": GrandChallengeSubject(
        "DM", Side.RIGHT, 69.98, "DM_ngait_", "",
        "kneeloads/DM/motion/{trial}_grf.sto",
        "kneeloads/DM/motion/{trial}_external_loads.xml",
        model="kneeloads/DM/DM.osim", markers="kneeloads/DM/motion/{trial}_new.trc",
        hold=("knee_add_r", "knee_rot_r", "knee_tx_r", "knee_ty_r", "knee_tz_r", "pf_flex_r",
              "pf_rot_r", "pf_tilt_r", "pf_tx_r", "pf_ty_r", "pf_tz_r", "pf_l_r3", "pf_l_tx",
              "pf_l_ty"),
        coordinate_map=_dm_coordinates(),
    ),
    "JW": GrandChallengeSubject(
        "JW", Side.RIGHT, None, "jw_ngait_", "", "", "",
        model="kneeloads/PS/model/GC5.osim", markers="kneeloads/JW/gait/{trial}.c3d",
        lab_frame="z_up", walk_along_x=True, place_markers=True,
        landmarks=("RAsis", "LAsis", "RPsis", "LPsis", "Sacral", "RHeel", "LHeel", "RToe",
                   "LToe"),
        hip_clusters=(("RAsis", "LAsis", "RPsis", "LPsis"),
                      ("RThighSuperior", "RThighInferior", "RThighLateral"),
                      ("LThighSuperior", "LThighInferior", "LThighLateral")),
    ),
}


@dataclass(frozen=True)
class GrfFilter:
    """Zero-lag low-pass Butterworth filter of the ground reaction.

    A Butterworth filter of ``order`` (default 2) run forward and backward
    (``scipy.signal.sosfiltfilt``): no phase lag, twice the order in attenuation, gain
    1/2 (-6 dB) at ``cutoff_Hz``. Default 15 Hz keeps the impact transient's main content
    (most gait GRF power lies below 10-15 Hz) while removing plate noise; set ``cutoff_Hz`` to
    the kinematics cutoff (6 Hz in the PS ExternalLoads files) for inverse dynamics with
    matched filtering (Kristianslund et al., J Biomech 45:666-671, 2012). ``cutoff_Hz=None``
    disables filtering.
    """

    cutoff_Hz: float | None = 15.0
    order: int = 2

    def apply(self, signal: NDArray[np.float64], rate_Hz: float) -> NDArray[np.float64]:
        """Filter along axis 0; ``signal`` (n, ...) sampled at ``rate_Hz``."""
        if self.cutoff_Hz is None:
            return np.array(signal, dtype=float)
        if not 0 < self.cutoff_Hz < rate_Hz / 2:
            raise InputError(f"cutoff {self.cutoff_Hz} Hz must lie in (0, {rate_Hz / 2:g}) Hz",
                             "GrfFilter")
        sos = butter(self.order, self.cutoff_Hz, fs=rate_Hz, output="sos")
        return sosfiltfilt(sos, signal, axis=0)


@dataclass(frozen=True)
class FootWrench:
    """Ground reaction on one foot, ground frame, time series.

    force_N (n, 3) [N]; point_m (n, 3) centre of pressure on the plate surface [m] (NaN where
    the vertical force is below the contact threshold); torque_Nm (n, 3) free torque about it
    [N m]; moment_Nm (n, 3) moment about the ground origin, ``p x F + T`` [N m].
    """

    time_s: NDArray[np.float64]
    force_N: NDArray[np.float64]
    point_m: NDArray[np.float64]
    torque_Nm: NDArray[np.float64]
    moment_Nm: NDArray[np.float64]


def combine_plate_wrenches(forces, points, torques, floor_y: float, threshold_N: float = 20.0):
    """One wrench from several plates loading the same foot.

    Parameters
    ----------
    forces, points, torques : sequences of (n, 3) force [N], point [m], torque [N m] per plate,
        ground frame.
    floor_y : height of the plate surface [m]; the combined centre of pressure lies on it.
    threshold_N : below this vertical force the centre of pressure is undefined (NaN).

    Returns
    -------
    (force, point, torque, moment) : each (n, 3). ``moment = sum(p_i x F_i + T_i)`` about the
    ground origin; the point ``p = (px, floor_y, pz)`` is where the moment of the total force
    has no horizontal component: ``pz = (h Fz - Mx) / Fy``, ``px = (Mz + h Fx) / Fy`` with
    ``h = floor_y``; the free torque is ``T = M - p x F`` (vertical only for a floor point).
    """
    force = np.sum(forces, axis=0)
    moment = np.sum([np.cross(p, f) + t for f, p, t in zip(forces, points, torques,
                                                            strict=True)], axis=0)
    point, torque = point_and_free_torque(force, moment, floor_y, threshold_N)
    return force, point, torque, moment


def point_and_free_torque(force, moment, floor_y: float, threshold_N: float):
    """Centre of pressure on the floor ``y = floor_y`` and free torque (see
    :func:`combine_plate_wrenches`); NaN point and zero torque where ``Fy < threshold_N``."""
    fx, fy, fz = force[:, 0], force[:, 1], force[:, 2]
    loaded = fy >= threshold_N
    safe = np.where(loaded, fy, 1.0)
    point = np.stack([(moment[:, 2] + floor_y * fx) / safe,
                      np.full_like(fy, floor_y),
                      (floor_y * fz - moment[:, 0]) / safe], axis=1)
    torque = moment - np.cross(point, force)
    point[~loaded] = np.nan
    torque[~loaded] = 0.0
    return point, torque


def foot_forward_distance(coords: dict[str, NDArray[np.float64]], suffix: str):
    """Sagittal anterior distance of the ankle from the hip per unit segment length (n,).

    ``x = sin(th) + sin(th - knee)``, ``th = pelvis_tilt + hip_flexion_<s>``,
    ``knee = knee_angle_<s>`` (flexion positive) [rad]; a planar two-segment leg with equal
    thigh and shank lengths. Its maximum in late swing is the kinematic foot-forward event.
    """
    th = coords["pelvis_tilt"] + coords[f"hip_flexion_{suffix}"]
    return np.sin(th) + np.sin(th - coords[f"knee_angle_{suffix}"])


class HeelStrikeSource(Enum):
    """How a heel strike was found."""

    FORCE_PLATE = "force_plate"          # vertical force rising through the threshold
    FIRST_SAMPLE = "first_sample"        # foot already loading at the first sample
    KINEMATIC = "kinematic"              # foot-forward event + contralateral lag
    STEP_SYMMETRY = "step_symmetry"      # 2 x (contralateral strike - first strike)


@dataclass(frozen=True)
class GaitEvents:
    """Gait events of the instrumented foot [s] and how they were found.

    ``heel_strike_2_s`` is the end of the cycle used; ``estimated_heel_strike_2_s`` the
    estimate before truncation to the data (equal when not truncated).
    """

    heel_strike_1_s: float
    toe_off_s: float
    heel_strike_2_s: float
    estimated_heel_strike_2_s: float
    source_1: HeelStrikeSource
    source_2: HeelStrikeSource
    contralateral_lag_s: float | None

    @property
    def truncated_s(self) -> float:
        return self.estimated_heel_strike_2_s - self.heel_strike_2_s

    @property
    def stance_percent(self) -> float:
        return 100.0 * (self.toe_off_s - self.heel_strike_1_s) / (
            self.heel_strike_2_s - self.heel_strike_1_s)


def _onsets(t, fy, threshold_N, min_duration_s=0.02):
    """Times where fy rises through threshold (linear interpolation) and stays up for at least
    ``min_duration_s``; and the times it falls through it. Returns (on_times, off_times,
    loaded_at_start)."""
    above = fy >= threshold_N
    d = np.diff(above.astype(int))
    ups, downs = np.flatnonzero(d == 1), np.flatnonzero(d == -1)

    def cross(k):
        return t[k] + (threshold_N - fy[k]) * (t[k + 1] - t[k]) / (fy[k + 1] - fy[k])

    on = [cross(k) for k in ups
          if np.all(above[k + 1: k + 1 + max(1, int(min_duration_s / (t[1] - t[0])))])]
    off = [cross(k) for k in downs]
    return np.array(on), np.array(off), bool(above[0])


def detect_gait_events(t_grf, fy_foot, contra_fy, t_kin, coords, suffix, threshold_N=20.0,
                       source="trial") -> GaitEvents:
    """Heel strike, toe-off and next heel strike of the instrumented foot.

    Parameters
    ----------
    t_grf : (m,) time of the force table [s]; fy_foot (m,) raw vertical force of the
        instrumented foot [N]; contra_fy : list of (m,) vertical forces of the other plates.
    t_kin : (n,) time of the kinematics [s]; coords : SI coordinates (n,) each; suffix : ``"l"``
        or ``"r"``.
    threshold_N : contact threshold [N].

    The rules are described in the module docstring. ``heel_strike_2_s`` is not clipped to the
    data here (the caller truncates).
    """
    on, off, at_start = _onsets(t_grf, fy_foot, threshold_N)
    if at_start:
        hs1, src1 = float(t_grf[0]), HeelStrikeSource.FIRST_SAMPLE
        if fy_foot[0] > 0.5 * np.max(fy_foot):
            # mid-stance at the start: the cycle starts at the next strike
            if not len(on):
                raise InputError("no heel strike found: the instrumented foot is loaded at "
                                 "the first sample and never lifts and lands again", source)
            hs1, src1, on = float(on[0]), HeelStrikeSource.FORCE_PLATE, on[1:]
    elif len(on):
        hs1, src1, on = float(on[0]), HeelStrikeSource.FORCE_PLATE, on[1:]
    else:
        raise InputError(f"no heel strike found: the vertical force of the instrumented foot "
                         f"never exceeds {threshold_N:g} N", source)
    off_after = off[off > hs1]
    if not len(off_after):
        raise InputError("no toe-off found after the first heel strike", source)
    to = float(off_after[0])
    later = on[on > to]
    if len(later):
        return GaitEvents(hs1, to, float(later[0]), float(later[0]), src1,
                          HeelStrikeSource.FORCE_PLATE, None)
    # kinematics: contralateral lag between the foot-forward event and force onset
    other = "r" if suffix == "l" else "l"
    x_ins, x_con = foot_forward_distance(coords, suffix), foot_forward_distance(coords, other)
    peaks_con = t_kin[argrelmax(x_con)[0]]
    contra_on = np.sort(np.concatenate([_onsets(t_grf, f, threshold_N)[0] for f in contra_fy]
                                       or [np.empty(0)]))
    lag = None
    contra_strike = None
    for tc in contra_on:
        before = peaks_con[(peaks_con <= tc) & (peaks_con > tc - 0.15)]
        if hs1 < tc < to and len(before):
            lag, contra_strike = float(tc - before[-1]), float(tc)
            break
    if contra_strike is None:
        mid = contra_on[(contra_on > hs1) & (contra_on < to)]
        contra_strike = float(mid[0]) if len(mid) else None
    k_peaks = argrelmax(x_ins)[0]
    peaks = t_kin[k_peaks][t_kin[k_peaks] > to + 0.1]
    if len(peaks) and lag is not None:
        hs2 = float(peaks[0] + lag)
        src2 = HeelStrikeSource.KINEMATIC
    elif contra_strike is not None:
        hs2 = hs1 + 2.0 * (contra_strike - hs1)
        src2 = HeelStrikeSource.STEP_SYMMETRY
    else:
        raise InputError("no heel strike found: no second stance on the plates, and neither a "
                         "foot-forward event nor a contralateral strike to estimate it", source)
    return GaitEvents(hs1, to, hs2, hs2, src1, src2, lag)


def _trial_name(subject: GrandChallengeSubject, trial: str) -> str:
    return trial if trial.startswith(subject.trial_prefix) else subject.trial_prefix + trial


def grand_challenge_trial_files(root: Path, subject: str, trial: str) -> dict[str, Path]:
    """Every file a trial reads, by kind (``ik``, ``kinetics``, ``external_loads``, ``model``,
    ``markers``, ``plates_c3d``, ``foot_markers``; only those the subject has), in the data
    directory ``root``."""
    subj = GRAND_CHALLENGE_SUBJECTS[subject]
    name = _trial_name(subj, trial)
    kinds = ("ik", "kinetics", "external_loads", "model", "markers", "plates_c3d", "foot_markers")
    return {k: root / getattr(subj, k).format(trial=name) for k in kinds if getattr(subj, k)}


def _foot_bodies(suffix: str) -> tuple[str, ...]:
    return tuple(f"{b}_{suffix}" for b in ("calcn", "talus", "toes"))


def _foot_wrench(table: MotionTable, specs, floor_y: float, filt: GrfFilter,
                 threshold_N: float, raw_fy: NDArray[np.float64]) -> FootWrench:
    forces, points, torques = zip(*(applied_wrench(table, s) for s in specs), strict=True)
    force, _, _, moment = combine_plate_wrenches(forces, points, torques, floor_y, threshold_N)
    rate = table.rate_Hz
    force, moment = filt.apply(force, rate), filt.apply(moment, rate)
    off = raw_fy < threshold_N
    force[off] = 0.0
    moment[off] = 0.0
    point, torque = point_and_free_torque(force, moment, floor_y, threshold_N)
    return FootWrench(table.time_s, force, point, torque, moment)


def _held(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Replace NaN rows by the last valid row before them (the first valid row at the start)."""
    valid = ~np.isnan(points[:, 0])
    if not valid.any():
        return np.zeros_like(points)
    idx = np.where(valid, np.arange(len(points)), 0)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.flatnonzero(valid)[0])
    idx[:first] = first
    return points[idx]


@dataclass(frozen=True)
class _OtherFoot:
    """The other-foot check at the marker frames: times [s], flagged frames, spans."""

    time_s: NDArray[np.float64]
    flagged: NDArray[np.bool_]
    contacts: tuple[ForeignContact, ...]


@dataclass(frozen=True)
class _Prepared:
    name: str
    side: Side
    body_mass_kg: float
    ik: MotionTable
    kin: MotionTable
    coords: dict
    specs: tuple
    raw_fy: NDArray[np.float64]
    floor_y: float
    events: GaitEvents
    notes: str = ""   # appended to GaitTrial.notes (e.g. the IK of a marker trial)
    other_foot: _OtherFoot | None = None   # None: not checked


def _cropped(table: MotionTable, t0: float, t1: float) -> MotionTable:
    """The rows of ``table`` with t0 <= time <= t1 (a small tolerance at both ends)."""
    eps = 1e-9
    keep = (table.time_s >= t0 - eps) & (table.time_s <= t1 + eps)
    if keep.sum() < 2:
        raise InputError(f"fewer than 2 rows inside the kinematics time span [{t0:g}, {t1:g}] s",
                         table.source)
    return MotionTable(table.source, table.time_s[keep],
                       {k: v[keep] for k, v in table.columns.items()}, table.in_degrees,
                       table.header)


def _prepare_tables(name: str, side: Side, body_mass_kg: float, ik: MotionTable,
                    kin: MotionTable, xml, threshold_N: float, max_truncation: float,
                    knee_flexion_negative: bool = False) -> _Prepared:
    """Find the gait cycle of one trial from its tables (see the module docstring)."""
    ik.require(COORDINATE_NAMES)
    coords = coordinates_in_si(ik)
    if knee_flexion_negative:
        for sfx in ("r", "l"):
            coords[f"knee_angle_{sfx}"] = -coords[f"knee_angle_{sfx}"]
    kin = _cropped(kin, float(ik.time_s[0]), float(ik.time_s[-1]))
    s = side_suffix(side)
    feet = _foot_bodies(s)
    specs = tuple(f for f in xml.forces if f.loads_a_body and f.applied_to_body in feet)
    if not specs:
        raise InputError(f"no ExternalForce is applied to the {side.value} foot "
                         f"{feet}", xml.source)
    others = [f for f in xml.forces if f not in specs]
    fy_of = {f.name: applied_wrench(kin, f)[0][:, 1] for f in xml.forces}
    raw_fy = np.sum([fy_of[f.name] for f in specs], axis=0)
    loaded_y = np.concatenate([applied_wrench(kin, f)[1][fy_of[f.name] >= threshold_N, 1]
                               for f in specs])
    if not len(loaded_y):
        raise InputError(f"no heel strike found: the vertical force on the {side.value} "
                         f"foot never reaches {threshold_N:g} N", kin.source)
    floor_y = float(np.median(loaded_y))
    events = detect_gait_events(kin.time_s, raw_fy, [fy_of[f.name] for f in others],
                                ik.time_s, coords, s, threshold_N, kin.source)
    t_end = min(float(ik.time_s[-1]), float(kin.time_s[-1]))
    t_start = max(float(ik.time_s[0]), float(kin.time_s[0]))
    hs1 = max(events.heel_strike_1_s, t_start)
    hs2 = events.heel_strike_2_s
    if hs2 > t_end:
        short = (hs2 - t_end) / (hs2 - hs1)
        if short > max_truncation:
            raise InputError(f"no heel strike found in the data: the next strike is estimated "
                             f"at {hs2:.3f} s, {100 * short:.1f} % of the cycle after the last "
                             f"sample ({t_end:.3f} s)", kin.source)
        log.warning("%s: next heel strike estimated at %.3f s, after the data end %.3f s; "
                    "cycle truncated by %.0f ms (%.1f %%)", name, hs2, t_end,
                    1e3 * (hs2 - t_end), 100 * short)
        hs2 = t_end
    events = GaitEvents(hs1, events.toe_off_s, hs2, events.estimated_heel_strike_2_s,
                        events.source_1, events.source_2, events.contralateral_lag_s)
    return _Prepared(name, side, body_mass_kg, ik, kin, coords, specs, raw_fy, floor_y, events)


def _other_foot_check(pre: _Prepared, c3d_path: Path, markers_path: Path,
                      names: dict[str, tuple[str, ...]], rule: ForeignContactRule,
                      threshold_N: float) -> _OtherFoot | None:
    """Flag the marker frames where a marker of the other foot stands on a plate applied to
    the instrumented foot (:mod:`cosim.msk.trials.foot_contact`); None (logged) without ezc3d."""
    from cosim.msk.trials.readers.c3d import read_c3d
    from cosim.msk.trials.readers.trc import read_trc

    try:
        import ezc3d  # noqa: F401
    except ImportError:
        log.warning("%s: the other-foot check needs the optional package ezc3d (the plates' "
                    "corners are in %s); not checked", pre.name, c3d_path)
        return None
    c3d, table = read_c3d(c3d_path), read_trc(markers_path)
    ik_t = pre.ik.time_s
    if table.n_frames != len(ik_t) or np.abs(table.time_s - ik_t).max() > 0.5 / table.rate_Hz:
        raise InputError(f"the marker table's {table.n_frames} frames are not the times of the "
                         f"kinematics {pre.ik.source} ({len(ik_t)} rows)", table.source)
    if not len(c3d.plate_corners_m):
        raise InputError("no FORCE_PLATFORM:CORNERS: the plates' outlines are unknown",
                         str(c3d_path))
    r, t, _ = lab_to_ground(c3d.markers, table)
    other = side_suffix(other_side(pre.side))
    present = [n for n in names.get(other, ()) if n in table.markers]
    if not present:
        raise InputError(f"none of the other foot's markers {list(names.get(other, ()))} is "
                         "in the file", table.source)
    return _flag_other_foot(pre, c3d.plate_corners_m @ r.T + t, table.time_s,
                           np.stack([table.markers[n] for n in present], axis=1), present,
                           rule, threshold_N, str(c3d_path))


def _flag_other_foot(pre: _Prepared, corners_m, time_s, markers_m, names, rule: ForeignContactRule,
                    threshold_N: float, plates_source: str) -> _OtherFoot:
    """The other-foot check of a prepared trial: ``corners_m`` (plates, 4, 3) plate outlines and
    ``markers_m`` (n, k, 3) the other foot's markers (``names``) at the kinematics' times
    ``time_s``, both in the ground frame [m]; each plate applied to the instrumented foot is the
    outline holding its centres of pressure wherever it carries at least 10 % of its peak
    vertical force. Spans are logged."""
    foot = other_side(pre.side)
    corners_m, p = np.asarray(corners_m, float), np.asarray(markers_m, float)
    ev = pre.events
    in_cycle = (time_s >= ev.heel_strike_1_s) & (time_s <= ev.heel_strike_2_s)
    flagged = np.zeros(len(time_s), dtype=bool)
    contacts: list[ForeignContact] = []
    for spec in pre.specs:
        force, point, _ = applied_wrench(pre.kin, spec)
        # the centre of pressure is noisy at light load (JW og3: 25-59 N outside plate 2)
        loaded = force[:, 1] >= max(threshold_N, 0.1 * force[:, 1].max())
        k = plate_of_points(corners_m, point[loaded])
        if k is None:
            raise InputError(f"the centre of pressure of {spec.name!r} does not stay on one "
                             f"plate outline of {plates_source}", pre.kin.source)
        fy = np.interp(time_s, pre.kin.time_s, force[:, 1], left=0.0, right=0.0)
        hits = other_foot_on_plate(time_s, p, fy, corners_m[k], pre.floor_y, rule,
                                   threshold_N) & in_cycle[:, None]
        flagged |= hits.any(axis=1)
        contacts += contact_spans(time_s, hits, tuple(names), spec.name, foot)
    cycle = ev.heel_strike_2_s - ev.heel_strike_1_s
    for c in contacts:
        log.warning("%s: plate %r of the %s foot is also touched by the %s foot from %.3f to "
                    "%.3f s (%.1f-%.1f %% of the cycle; markers %s): those frames' ground "
                    "reaction is not the limb's own", pre.name, c.plate, pre.side.value,
                    foot.value, c.start_s, c.end_s,
                    100 * (c.start_s - ev.heel_strike_1_s) / cycle,
                    100 * (c.end_s - ev.heel_strike_1_s) / cycle, ", ".join(c.markers))
    return _OtherFoot(np.asarray(time_s, float), flagged, tuple(contacts))


def _prepare(data_dir, subject: str, trial: str, threshold_N: float,
             max_truncation: float, rule: ForeignContactRule | None = None) -> _Prepared:
    """Read one Grand Challenge trial's three files and find its gait cycle; with ``rule``,
    flag the frames where the other foot stands on the instrumented foot's plates."""
    if subject not in GRAND_CHALLENGE_SUBJECTS:
        raise InputError(f"unknown subject {subject!r}; known: {sorted(GRAND_CHALLENGE_SUBJECTS)}",
                         "load_grand_challenge_trial")
    subj = GRAND_CHALLENGE_SUBJECTS[subject]
    name = _trial_name(subj, trial)
    root = find_data_dir(data_dir)
    if root is None:
        raise InputError(f"no data directory: pass data_dir or set {DATA_DIR_ENV}",
                         "load_grand_challenge_trial")
    if subj.markers:
        # marker subjects: IK first (imported here: cosim.msk.trials.marker_trial builds on this
        # module)
        from cosim.msk.trials.marker_trial import MarkerTrialFiles, prepare_marker_trial

        paths = grand_challenge_trial_files(root, subject, trial)
        files = MarkerTrialFiles(paths["model"], paths["markers"], paths.get("kinetics"),
                                 paths.get("external_loads"), None, subj.lab_frame,
                                 subj.walk_along_x, None, subj.hold, subj.place_markers,
                                 subj.landmarks, subj.coordinate_map, subj.hip_clusters)
        return prepare_marker_trial(files, subj.side, subj.body_mass_kg, name, threshold_N,
                                    max_truncation, other_foot=rule)[0]
    paths = grand_challenge_trial_files(root, subject, trial)
    ik, kin = read_mot(paths["ik"]), read_mot(paths["kinetics"])
    xml = read_external_loads(paths["external_loads"])
    pre = _prepare_tables(name, subj.side, subj.body_mass_kg, ik, kin, xml, threshold_N,
                          max_truncation)
    if rule is None or not (subj.plates_c3d and subj.foot_markers):
        return pre
    other = _other_foot_check(pre, paths["plates_c3d"], paths["foot_markers"],
                              subj.foot_marker_names, rule, threshold_N)
    return replace(pre, other_foot=other)


def _build_trial(pre: _Prepared, n_frames: int, grf_filter: GrfFilter,
                 threshold_N: float) -> GaitTrial:
    """Filter, resample and package a prepared trial."""
    if n_frames < 2:
        raise InputError(f"n_frames must be at least 2, got {n_frames}", "n_frames")
    events, specs, floor_y = pre.events, pre.specs, pre.floor_y
    hs1, hs2 = events.heel_strike_1_s, events.heel_strike_2_s
    wrench = _foot_wrench(pre.kin, specs, floor_y, grf_filter, threshold_N, pre.raw_fy)
    t = np.linspace(hs1, hs2, n_frames)
    coords_out = {k: CubicSpline(pre.ik.time_s, v)(t) for k, v in pre.coords.items()}

    def lin(a):
        return np.stack([np.interp(t, wrench.time_s, a[:, k]) for k in range(3)], axis=1)

    force = lin(wrench.force_N)
    moment = lin(wrench.moment_Nm)
    point, torque = point_and_free_torque(force, moment, floor_y, threshold_N)
    notes = (f"{pre.name}: heel strike {hs1:.4f} s ({events.source_1.value}), toe-off "
             f"{events.toe_off_s:.4f} s ({events.stance_percent:.1f} %), next heel strike "
             f"{events.estimated_heel_strike_2_s:.4f} s ({events.source_2.value}"
             + (f", contralateral lag {1e3 * events.contralateral_lag_s:.0f} ms"
                if events.contralateral_lag_s is not None else "")
             + f"), cycle end {hs2:.4f} s"
             + (f" (truncated by {1e3 * events.truncated_s:.0f} ms)" if events.truncated_s > 0
                else "")
             + f"; plates {[f.name for f in specs]} on the {pre.side.value} foot; GRF "
             f"Butterworth order {grf_filter.order} zero-lag, cutoff {grf_filter.cutoff_Hz} Hz"
             + pre.notes)
    foreign, contacts = None, ()
    if pre.other_foot is not None:
        of = pre.other_foot
        nearest = np.abs(of.time_s[None, :] - t[:, None]).argmin(axis=1)
        foreign, contacts = of.flagged[nearest], of.contacts
        notes += "; other foot on the plates: " + (
            ", ".join(f"{c.plate} {c.start_s:.3f}-{c.end_s:.3f} s ({', '.join(c.markers)})"
                      for c in contacts) or "never") + f" ({int(foreign.sum())} frames flagged)"
    log.info(notes)
    return GaitTrial(name=pre.name, side=pre.side, body_mass_kg=pre.body_mass_kg, time_s=t,
                     coordinates=coords_out, grf_force_N=force, grf_point_m=_held(point),
                     grf_torque_Nm=torque, gait_percent=np.linspace(0.0, 100.0, n_frames),
                     notes=notes, foreign_contact=foreign, foreign_contacts=contacts)


def grand_challenge_events(data_dir=None, subject: str = "PS", trial: str = "ss1",
                           threshold_N: float = 20.0, max_truncation: float = 0.08) -> GaitEvents:
    """The gait events :func:`load_grand_challenge_trial` uses for one trial (``heel_strike_2_s``
    already truncated to the data; ``estimated_heel_strike_2_s`` before truncation)."""
    return _prepare(data_dir, subject, trial, threshold_N, max_truncation).events


def load_grand_challenge_trial(data_dir=None, subject: str = "PS", trial: str = "ss1",
                               n_frames: int = 101, threshold_N: float = 20.0,
                               grf_filter: GrfFilter = GrfFilter(),
                               max_truncation: float = 0.08,
                               other_foot: ForeignContactRule = DEFAULT_RULE
                               ) -> GaitTrial:
    """One gait cycle of the instrumented leg of a Grand Challenge trial.

    Parameters
    ----------
    data_dir : the reference data directory (holding ``kneeloads/``); None uses the
        environment variable ``COSIM_DATA_DIR``.
    subject : a key of :data:`GRAND_CHALLENGE_SUBJECTS` (``"PS"``, ``"DM"``, ``"JW"``).
    trial : ``"ss1"`` or the full name ``"PS_ngait_og_ss1"`` (DM: ``"og1"``, JW: ``"og3"``).
    n_frames : frames of the resampled cycle (0 to 100 % inclusive).
    threshold_N : vertical force above which the foot is in contact [N].
    grf_filter : the ground-reaction filter (:class:`GrfFilter`).
    max_truncation : largest fraction of the cycle by which the estimated second heel strike
        may lie beyond the data (the cycle then ends at the last sample).
    other_foot : the rule of the other-foot check (:mod:`cosim.msk.trials.foot_contact`), run
        for subjects with plate corners and foot markers (PS).

    Returns
    -------
    GaitTrial : coordinates in rad / m, ground reaction on the instrumented foot in the OpenSim
    ground frame, ``side`` = the instrumented leg; ``notes`` records the events found;
    ``foreign_contact`` the frames whose ground reaction also holds the other foot (None: not
    checked).
    """
    if n_frames < 2:
        raise InputError(f"n_frames must be at least 2, got {n_frames}", "n_frames")
    pre = _prepare(data_dir, subject, trial, threshold_N, max_truncation, other_foot)
    return _build_trial(pre, n_frames, grf_filter, threshold_N)


def load_opensim_trial(ik_path, grf_path, external_loads_path, side: Side, body_mass_kg: float,
                       name: str | None = None, n_frames: int = 101, threshold_N: float = 20.0,
                       grf_filter: GrfFilter = GrfFilter(), max_truncation: float = 0.08,
                       knee_flexion_negative: bool = False) -> GaitTrial:
    """One gait cycle from any OpenSim IK ``.mot`` + ground-reaction ``.mot``/``.sto`` +
    ExternalLoads ``.xml`` (a user's own subject), by the same rules as the Grand Challenge
    loader.

    Parameters
    ----------
    ik_path, grf_path, external_loads_path : the three files.
    side : the leg whose cycle (heel strike to heel strike) and ground reaction are wanted.
    body_mass_kg : body mass [kg].
    name : trial name (default: the IK file's stem).
    knee_flexion_negative : True for models whose ``knee_angle`` is negative in flexion
        (gait2392): the knee angles are negated so that flexion is positive as in
        :class:`~cosim.msk.trials.trial.GaitTrial`.
    Other parameters as :func:`load_grand_challenge_trial`.
    """
    ik, kin, xml = read_mot(ik_path), read_mot(grf_path), read_external_loads(external_loads_path)
    pre = _prepare_tables(name or Path(ik_path).stem, side, body_mass_kg, ik, kin, xml,
                          threshold_N, max_truncation, knee_flexion_negative)
    return _build_trial(pre, n_frames, grf_filter, threshold_N)
