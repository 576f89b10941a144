"""A gait cycle from a marker trial: inverse kinematics on an OpenSim model, then the ground
reaction and the gait events by the rules of :mod:`cosim.msk.trials.grand_challenge`.

Steps (:func:`load_marker_trial`):

1. read the model (``.osim``) and build its Pinocchio IK model (:mod:`cosim.msk.subject.ik_model`);
2. read the markers (``.trc`` / ``.c3d``), turn the lab frame to the model's ground frame
   (:func:`cosim.msk.trials.readers.markers.read_markers`), rename labels by the marker map;
3. marker IK (:func:`cosim.msk.subject.ik.solve_ik`), coordinates listed in ``hold`` held at their
   defaults (e.g. the secondary knee coordinates of a 6-DOF knee, which markers do not
   resolve); with ``hip_clusters`` the model's hip centres are then moved to the trial's
   functional ones (:func:`cosim.msk.subject.joint_centres.functional_hip_locations`) and the IK
   repeated; with ``place_markers`` the markers are placed on the trial and the IK repeated;
4. rename the model's coordinates to the :data:`~cosim.msk.trials.trial.COORDINATE_NAMES` of a
   :class:`~cosim.msk.trials.trial.GaitTrial` (``coordinate_map``: trial name -> model name, a
   leading ``-`` negates, e.g. gait2392's knee);
5. ground reaction: the plates of an ExternalLoads ``.xml`` on a ``.mot`` / ``.sto`` force
   table, or, without one, C3D force plates assigned to the feet by their centre of pressure
   (:mod:`cosim.msk.trials.plates`); either way every plate applied to a foot is checked to carry
   its centre of pressure under that foot's markers;
6. gait events, filtering and resampling exactly as for the Grand Challenge ``.mot`` trials.
"""

import logging
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from cosim.core.errors import InputError
from cosim.core.frames import Side
from cosim.msk.osim.reader import OsimModel, read_osim
from cosim.msk.subject.ik import IkResult, IkSettings, solve_ik
from cosim.msk.subject.ik_model import IkModel, build_ik_model
from cosim.msk.subject.joint_centres import functional_hip_locations
from cosim.msk.subject.scaling import placed_markers
from cosim.msk.trials.foot_contact import DEFAULT_RULE, ForeignContactRule
from cosim.msk.trials.grand_challenge import (
    GrfFilter,
    _build_trial,
    _flag_other_foot,
    _prepare_tables,
)
from cosim.msk.trials.plates import (
    check_plates_under_feet,
    foot_marker_tracks,
    plates_from_c3d,
    step_body_mass_kg,
)
from cosim.msk.trials.readers.external_loads import read_external_loads
from cosim.msk.trials.readers.markers import (
    LAB_FRAMES,
    heading_rotation,
    read_marker_map,
    read_markers,
    relabelled,
    rotated_markers,
)
from cosim.msk.trials.readers.storage import MotionTable, read_mot
from cosim.msk.trials.readers.trc import MarkerData
from cosim.msk.trials.trial import COORDINATE_NAMES, GaitTrial, other_side, side_suffix

__all__ = ["MarkerTrialFiles", "ik_coordinate_table", "load_marker_trial", "marker_trial_ik",
           "prepare_marker_trial"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MarkerTrialFiles:
    """The files of a marker trial and how to read them.

    Attributes
    ----------
    model : OpenSim model ``.osim`` (scaled to the subject, with its marker set).
    markers : ``.trc`` or ``.c3d`` marker file.
    grf : ``.mot`` / ``.sto`` ground-reaction table; None: the force plates of the C3D file
        ``markers`` (or of ``plates_c3d``).
    external_loads : ExternalLoads ``.xml`` assigning the plates of ``grf``; None: plates
        assigned to the feet from their centre of pressure.
    plates_c3d : C3D file holding the force plates when it differs from ``markers``.
    lab_frame : the lab frame of the marker and plate files (``"y_up"``, ``"z_up"``).
    walk_along_x : turn the ground frame about the vertical so that the subject walks along
        +x (:func:`~cosim.msk.trials.readers.markers.heading_rotation`), for models whose pelvis
        rotation is clamped; markers and plates are turned alike.
    marker_map : optional YAML marker map (markers, weights, labels, fixed coordinates).
    hold : coordinates held at their model defaults during IK.
    place_markers : register the model's markers on this trial (no static trial: a model
        whose markers were placed on another subject), IK, place, IK again
        (:func:`cosim.msk.subject.scaling.placed_markers`).
    landmarks : markers not moved by the placement (anatomical landmarks anchoring the
        segment frames).
    hip_clusters : ``(pelvis, right thigh, left thigh)`` marker names: move the model's hip
        centres to the functional ones of this trial (a model of another subject, no static
        trial); empty: the model's hips.
    coordinate_map : GaitTrial coordinate name -> model coordinate name (``-`` prefix
        negates); names absent from the map are taken as they are.
    """

    model: Path
    markers: Path
    grf: Path | None = None
    external_loads: Path | None = None
    plates_c3d: Path | None = None
    lab_frame: str = "y_up"
    walk_along_x: bool = False
    marker_map: Path | None = None
    hold: tuple[str, ...] = ()
    place_markers: bool = False
    landmarks: tuple[str, ...] = ()
    coordinate_map: dict[str, str] = field(default_factory=dict)
    hip_clusters: tuple[tuple[str, ...], ...] = ()


def _with_functional_hips(model: IkModel, result: IkResult, markers: MarkerData,
                          clusters: tuple[tuple[str, ...], ...]) -> OsimModel:
    """``model.osim`` with its ``hip_r`` / ``hip_l`` centres in the pelvis moved to the
    trial's functional hip centres (pelvis poses from ``result``)."""
    if len(clusters) != 3:
        raise InputError("hip_clusters needs three marker lists: pelvis, right thigh, left "
                         "thigh", markers.source)
    jid, j_M_b = model.body_joint["pelvis"]
    frames = np.searchsorted(markers.time_s, result.time_s - 1e-9)
    ground_M_pelvis = np.full((markers.n_frames, 4, 4), np.nan)
    for f, c in zip(frames, result.values, strict=True):
        pin.forwardKinematics(model.model, model.data, model.axis_values(c))
        ground_M_pelvis[f] = model.data.oMi[jid].homogeneous @ j_M_b
    hips = {j.name[-1]: j for j in model.osim.joints if j.name in ("hip_r", "hip_l")}
    if set(hips) != {"r", "l"} or any(j.parent != "pelvis" for j in hips.values()):
        raise InputError("hip_clusters needs joints hip_r and hip_l on the pelvis",
                         model.osim.source)
    located, rms = functional_hip_locations(
        markers, ground_M_pelvis, {s: j.parent_M_frame[:3, 3] for s, j in hips.items()},
        clusters[0], {"r": clusters[1], "l": clusters[2]})
    joints = []
    for j in model.osim.joints:
        side = j.name[-1] if j.name in ("hip_r", "hip_l") else None
        if side is not None:
            frame = np.array(j.parent_M_frame)
            log.info("%s: functional hip centre %s (SCoRE residual %.1f mm): moved by %s mm in "
                     "the pelvis frame", markers.source, j.name, 1e3 * rms[side],
                     np.round(1e3 * (located[side] - frame[:3, 3]), 1).tolist())
            frame[:3, 3] = located[side]
            j = replace(j, parent_M_frame=frame)
        joints.append(j)
    return replace(model.osim, joints=tuple(joints))


def marker_trial_ik(files: MarkerTrialFiles, model: IkModel | None = None
                    ) -> tuple[IkModel, IkResult, np.ndarray]:
    """Steps 1-3 of the module docstring: the IK model, the IK of the whole marker file and
    the rotation ``ground_R_lab`` (3, 3) applied to the files' lab frame."""
    model = model or build_ik_model(read_osim(files.model))
    markers = read_markers(files.markers, files.lab_frame)
    ground_R_lab = LAB_FRAMES[files.lab_frame]
    if files.walk_along_x:
        turn = heading_rotation(markers)
        markers = rotated_markers(markers, turn)
        ground_R_lab = turn @ ground_R_lab
    fixed = {n: float(model.default_values[model.index(n)]) for n in files.hold}
    settings = IkSettings(fixed_coordinates=fixed)
    if files.marker_map is not None:
        mm = read_marker_map(files.marker_map)
        markers = relabelled(markers, mm.labels)
        settings = IkSettings(markers=mm.markers, weights=mm.weights,
                              fixed_coordinates={**fixed, **mm.fixed_coordinates})
    result = solve_ik(model, markers, settings)
    if files.hip_clusters:
        model = build_ik_model(_with_functional_hips(model, result, markers, files.hip_clusters))
        result = solve_ik(model, markers, settings)
    if files.place_markers:
        first = 1e3 * result.marker_rms_m.mean()
        model = build_ik_model(placed_markers(model, result, markers, files.landmarks))
        result = solve_ik(model, markers, settings)
        log.info("%s: markers placed on the trial (landmarks kept: %s); IK marker RMS %.1f -> "
                 "%.1f mm", markers.source, list(files.landmarks), first,
                 1e3 * result.marker_rms_m.mean())
    log.info("%s: IK of %d frames, marker RMS mean %.1f mm (worst frame %.1f mm)",
             markers.source, len(result.time_s), 1e3 * result.marker_rms_m.mean(),
             1e3 * result.marker_rms_m.max())
    return model, result, ground_R_lab


def ik_coordinate_table(result: IkResult, coordinate_map: dict[str, str]) -> MotionTable:
    """The IK coordinates as a radian :class:`MotionTable` named as a GaitTrial needs (step 4).

    Raises :class:`InputError` naming the marker file when a needed coordinate is neither in
    the model nor mapped.
    """
    values = result.coordinates
    cols = {}
    for name in COORDINATE_NAMES:
        target = coordinate_map.get(name, name)
        sign = -1.0 if target.startswith("-") else 1.0
        target = target.lstrip("-")
        if target not in values:
            raise InputError(f"the model has no coordinate {target!r} for the trial coordinate "
                             f"{name!r}: add it to coordinate_map", result.source)
        cols[name] = sign * values[target]
    for name, v in values.items():
        cols.setdefault(name, v)
    return MotionTable(result.source, result.time_s, cols, in_degrees=False)


def _plates(files: MarkerTrialFiles, model: IkModel, result: IkResult, ground_R_lab,
            threshold_N: float):
    """(force table, ExternalLoads, foot tracks, plate corners) of the trial, each foot plate
    checked under its foot; the corners (plates, 4, 3) [m], ground frame, of C3D plates (None
    for a ground-reaction table, which has no plate geometry)."""
    tracks = foot_marker_tracks(model, result)
    corners = None
    if files.grf is not None:
        if files.walk_along_x:
            raise InputError("walk_along_x turns the markers only: not usable with a "
                             "ground-reaction table", str(files.grf))
        if files.external_loads is None:
            raise InputError("a ground-reaction table needs its ExternalLoads .xml "
                             "(external_loads)", str(files.grf))
        table, xml = read_mot(files.grf), read_external_loads(files.external_loads)
    else:
        table, xml, corners = plates_from_c3d(files.plates_c3d or files.markers, ground_R_lab,
                                              tracks, threshold_N)
    check_plates_under_feet(table, xml, tracks, threshold_N)
    return table, xml, tracks, corners


def prepare_marker_trial(files: MarkerTrialFiles, side: Side, body_mass_kg: float | None,
                         name: str | None = None, threshold_N: float = 20.0,
                         max_truncation: float = 0.08, model: IkModel | None = None,
                         other_foot: ForeignContactRule | None = None):
    """IK, ground reaction and gait events of a marker trial; returns the prepared trial of
    :mod:`cosim.msk.trials.grand_challenge` and the IK result. ``body_mass_kg`` None: from the
    plates over one step (:func:`cosim.msk.trials.plates.step_body_mass_kg`). With
    ``other_foot`` and the plates from a C3D file (their corners), the frames where the other
    foot's model markers stand on the instrumented foot's plates are flagged
    (:mod:`cosim.msk.trials.foot_contact`)."""
    model, result, ground_R_lab = marker_trial_ik(files, model)
    ik = ik_coordinate_table(result, files.coordinate_map)
    table, xml, tracks, corners = _plates(files, model, result, ground_R_lab, threshold_N)
    if body_mass_kg is None:
        body_mass_kg, step = step_body_mass_kg(table, xml, threshold_N)
        log.info("%s: body mass %.1f kg from the vertical ground reaction over the step "
                 "%.3f-%.3f s", table.source, body_mass_kg, *step)
    pre = _prepare_tables(name or Path(files.markers).stem, side, body_mass_kg, ik, table, xml,
                          threshold_N, max_truncation)
    rms = result.marker_rms_m
    notes = (f"; IK on {Path(files.model).name}: {len(result.marker_names)} markers, RMS mean "
             f"{1e3 * np.mean(rms):.1f} mm, max {1e3 * np.max(rms):.1f} mm, "
             f"{int(result.converged.sum())}/{len(rms)} frames converged; body mass "
             f"{body_mass_kg:.1f} kg")
    pre = replace(pre, notes=pre.notes + notes)
    if other_foot is not None and corners is not None:
        other = side_suffix(other_side(side))
        pre = replace(pre, other_foot=_flag_other_foot(
            pre, corners, tracks.time_s, tracks.positions[other], tracks.names[other],
            other_foot, threshold_N, table.source))
    return pre, result


def load_marker_trial(files: MarkerTrialFiles, side: Side, body_mass_kg: float | None,
                      name: str | None = None, n_frames: int = 101, threshold_N: float = 20.0,
                      grf_filter: GrfFilter | None = None, max_truncation: float = 0.08,
                      model: IkModel | None = None,
                      other_foot: ForeignContactRule = DEFAULT_RULE) -> GaitTrial:
    """One gait cycle of the ``side`` leg from a marker trial (module docstring).

    Parameters
    ----------
    files : the trial's files (:class:`MarkerTrialFiles`).
    side : the leg whose cycle and ground reaction are wanted.
    body_mass_kg : [kg]; None: from the plates (:func:`prepare_marker_trial`).
    name : trial name (default: the marker file's stem).
    grf_filter : default :class:`~cosim.msk.trials.grand_challenge.GrfFilter` ().
    model : a prebuilt IK model of ``files.model`` (reuse across trials).
    other_foot : the rule of the other-foot check, run when the plates come from a C3D file.
    Other parameters as :func:`cosim.msk.trials.grand_challenge.load_grand_challenge_trial`.
    """
    if n_frames < 2:
        raise InputError(f"n_frames must be at least 2, got {n_frames}", "n_frames")
    pre, _ = prepare_marker_trial(files, side, body_mass_kg, name, threshold_N, max_truncation,
                                  model, other_foot)
    return _build_trial(pre, n_frames, grf_filter or GrfFilter(), threshold_N)


def main(argv=None) -> int:
    """CLI: ``python -m cosim.msk.trials.marker_trial MODEL.osim MARKERS.trc|.c3d -o IK.mot``:
    marker IK of a whole file, written as an OpenSim coordinates ``.mot``; prints the marker RMS."""
    import argparse
    import sys

    from cosim.msk.trials.readers.opensim_files import write_ik_mot

    parser = argparse.ArgumentParser(prog="python -m cosim.msk.trials.marker_trial",
                                     description=main.__doc__.splitlines()[0])
    parser.add_argument("model", help="OpenSim model .osim with its marker set")
    parser.add_argument("markers", help=".trc or .c3d marker file")
    parser.add_argument("-o", "--output", required=True, help="IK .mot to write")
    parser.add_argument("--lab-frame", default="y_up", choices=sorted(LAB_FRAMES))
    parser.add_argument("--walk-along-x", action="store_true",
                        help="turn the heading so that the subject walks along +x")
    parser.add_argument("--marker-map", default=None, help="YAML marker map")
    parser.add_argument("--hold", nargs="*", default=(), help="coordinates held at defaults")
    args = parser.parse_args(argv)
    files = MarkerTrialFiles(Path(args.model), Path(args.markers), lab_frame=args.lab_frame,
                             walk_along_x=args.walk_along_x,
                             marker_map=Path(args.marker_map) if args.marker_map else None,
                             hold=tuple(args.hold))
    try:
        model, result, _ = marker_trial_ik(files)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    trans = [c.name for c in model.osim.coordinates.values()
             if c.motion_type == "translational"]
    path = write_ik_mot(args.output, result, trans)
    print(f"{len(result.time_s)} frames, {len(result.marker_names)} markers, marker RMS mean "
          f"{1e3 * result.marker_rms_m.mean():.1f} mm (max frame "
          f"{1e3 * result.marker_rms_m.max():.1f} mm), {int(result.converged.sum())} converged;"
          f" wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
