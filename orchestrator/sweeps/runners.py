"""What one run of a sweep executes, and the summary it returns.

The only runner is the orchestrator's study run (:func:`orchestrator.study.run_study`): the run
config is validated with the study schema, run into the run's folder (``results.h5`` there) and
summarised by :func:`study_summary`, whose keys the sweep's ``outputs`` select (``key:
fixed.wear_volume_mm3``). Datasets of ``results.h5`` can be selected directly as well
(``dataset: arms/fixed/epochs/000/contact/peak_pressure_Pa``).
"""

import logging
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import yaml

from cosim.core.errors import InputError
from cosim.core.frames import inverse_transform, pose_from_matrices
from cosim.wear.metrics import max_depth_mm, volume_mm3, wear_rate_mm3_per_Mc
from orchestrator.layout import (
    ARMS,
    CONTACT,
    CONTACT_CYCLE,
    EPOCHS,
    LOADING,
    MSK,
    SUMMARY,
    WEAR,
    arm_path,
    insert_path,
)
from orchestrator.sweeps.spec import RunnerName

__all__ = ["arm_summary_keys", "check_output_keys", "run_study_config", "runner_function",
           "study_summary"]

log = logging.getLogger(__name__)

_POSE_NAMES = (("flexion_deg", np.degrees), ("adduction_deg", np.degrees),
               ("internal_deg", np.degrees), ("anterior_mm", lambda x: 1e3 * x),
               ("superior_mm", lambda x: 1e3 * x), ("lateral_mm", lambda x: 1e3 * x))


def _arm_summary(f: h5py.File, arm: str) -> dict[str, Any]:
    """Reported quantities of one arm (units in the names)."""
    a = f[arm_path(arm)]
    labels = sorted(a[EPOCHS])
    first, last = a[EPOCHS][labels[0]], a[EPOCHS][labels[-1]]
    table = a[SUMMARY][...]
    areas = f[insert_path("node_areas_m2")][...]
    comp = f[insert_path("vertex_compartment")][...][f[insert_path("articular_nodes")][...]]
    out: dict[str, Any] = {name: float(table[name][-1]) for name in table.dtype.names}
    out["summary"] = {name: table[name] for name in table.dtype.names}
    cycles = float(last.attrs["cycles_end"])
    out["wear_rate_mm3_per_Mc"] = (wear_rate_mm3_per_Mc(out["wear_volume_mm3"], cycles)
                                   if cycles > 0 else 0.0)
    depth = last[WEAR]["cumulative_wear_depth_m"][...]
    out["max_wear_depth_mm"] = max_depth_mm(depth)
    creep = last[WEAR]["cumulative_creep_depth_m"][...]
    out["max_total_depth_mm"] = max_depth_mm(depth + creep)
    c = first[CONTACT]
    peak, mean = c["peak_pressure_Pa"][...], c["mean_pressure_Pa"][...]
    area = c["contact_area_m2"][...]
    out.update({
        "peak_pressure_MPa_frames": peak * 1e-6, "mean_pressure_MPa_frames": mean * 1e-6,
        "contact_area_mm2_frames": area * 1e6,
        "force_medial_N_frames": c["force_medial_N"][...],
        "force_lateral_N_frames": c["force_lateral_N"][...],
        "max_peak_pressure_MPa": float(peak.max()) * 1e-6,
        "max_mean_pressure_MPa": float(mean.max()) * 1e-6,
        "max_contact_area_mm2": float(area.max()) * 1e6,
    })
    pose = first[CONTACT_CYCLE]["pose"][...]
    for j, (name, conv) in enumerate(_POSE_NAMES):
        out[f"{name}_frames"] = conv(pose[:, j])
        out[f"{name.rsplit('_', 1)[0]}_range_{name.rsplit('_', 1)[1]}"] = float(
            np.ptp(conv(pose[:, j])))
    rig = _rig_pose(first[LOADING], c["femur_pose"][...])
    if rig is not None:  # simulator kinematics: the carriage in the tray, from the springs' rest
        for j, (name, conv) in enumerate(_POSE_NAMES):
            out[f"rig_{name}_frames"] = conv(rig[:, j])
            out[f"rig_{name.rsplit('_', 1)[0]}_range_{name.rsplit('_', 1)[1]}"] = float(
                np.ptp(conv(rig[:, j])))
    out.update(_not_converged(a[EPOCHS], labels))
    node_max = c["max_pressure_Pa"][...]
    for k, side in enumerate(("medial", "lateral")):
        mask = comp == k
        out[f"max_pressure_{side}_MPa"] = float(node_max[mask].max()) * 1e-6 if mask.any() \
            else 0.0
        out[f"wear_volume_{side}_mm3"] = volume_mm3(depth[mask], areas[mask])
        out[f"max_wear_depth_{side}_mm"] = max_depth_mm(depth[mask])
        if "pressure_Pa" in c:  # per-frame per-node history (output.node_history)
            hist = c["pressure_Pa"][...]
            out[f"peak_pressure_{side}_MPa_frames"] = (hist[:, mask].max(axis=1) * 1e-6
                                                      if mask.any() else np.zeros(len(hist)))
    return out


def _not_converged(epochs: h5py.Group, labels: list[str]) -> dict[str, Any]:
    """Frames whose solve missed its tolerance, summed over the arm's epochs: the contact pose
    solve (``contact_frames_not_converged``) and, for a musculoskeletal source, the msk / FDK
    knee (``load_frames_not_converged``); ``converged_frames``: the first epoch's contact
    frames, 1 converged, 0 not (so a sweep can flag or mask the kept iterates)."""
    out: dict[str, Any] = {}
    first = epochs[labels[0]]
    # for a simulator source the stored boundary cycle ("msk") is the contact solve itself
    own_load = first[MSK].attrs.get("source") != first[CONTACT_CYCLE].attrs.get("source")
    for key, dataset in (("contact", f"{CONTACT_CYCLE}/converged"), ("load", f"{MSK}/converged")):
        flags = [epochs[label][dataset][...].astype(bool) for label in labels
                 if dataset in epochs[label]]
        if flags and (key == "contact" or own_load):
            out[f"{key}_frames_not_converged"] = float(sum(int((~f).sum()) for f in flags))
    if f"{CONTACT_CYCLE}/converged" in first:
        out["converged_frames"] = first[CONTACT_CYCLE]["converged"][...].astype(float)
    return out


def arm_summary_keys() -> frozenset[str]:
    """Every key :func:`study_summary` can give per arm (some only for some studies: ``rig_*``
    for a simulator rig, ``load_frames_not_converged`` for an msk source, ``peak_pressure_<side>
    _MPa_frames`` with ``output.node_history``); what a sweep's output keys are checked against
    before anything runs."""
    from orchestrator.store import SUMMARY_COLUMNS

    pose = [f"{name}_frames" for name, _ in _POSE_NAMES] + [
        f"{name.rsplit('_', 1)[0]}_range_{name.rsplit('_', 1)[1]}" for name, _ in _POSE_NAMES]
    keys = {*SUMMARY_COLUMNS, "summary", "wear_rate_mm3_per_Mc", "max_wear_depth_mm",
            "max_total_depth_mm", "peak_pressure_MPa_frames", "mean_pressure_MPa_frames",
            "contact_area_mm2_frames", "force_medial_N_frames", "force_lateral_N_frames",
            "max_peak_pressure_MPa", "max_mean_pressure_MPa", "max_contact_area_mm2",
            *pose, *(f"rig_{k}" for k in pose), "contact_frames_not_converged",
            "load_frames_not_converged", "converged_frames"}
    for side in ("medial", "lateral"):
        keys |= {f"max_pressure_{side}_MPa", f"wear_volume_{side}_mm3",
                 f"max_wear_depth_{side}_mm", f"peak_pressure_{side}_MPa_frames"}
    return frozenset(keys)


def check_output_keys(outputs, runs) -> None:
    """Refuse an output ``key`` that no run's :func:`study_summary` can have: ``<arm>.<key>``
    with an arm the run does not compute, or an unknown key (listing the known ones).

    Raises
    ------
    InputError : naming the output and the run.
    """
    from orchestrator.store import SUMMARY_COLUMNS
    from orchestrator.sweeps.paths import split_path

    known = arm_summary_keys()
    for out in [*outputs.scalars, *outputs.frames]:
        if out.key is None:
            continue
        parts = split_path(out.key)
        for run in runs:
            arms = list(run.config.get("arms", ["coupled", "fixed"]))
            rest = parts[1:] if parts[0] in ("coupled", "fixed") else parts
            if parts[0] in ("coupled", "fixed") and parts[0] not in arms:
                raise InputError(f"key {out.key!r}: run {run.run_id} computes only the arm(s) "
                                 f"{', '.join(arms)}", f"output {out.name}")
            ok = (len(rest) == 1 and rest[0] in known) or (
                len(rest) == 2 and rest[0] == "summary" and rest[1] in SUMMARY_COLUMNS)
            if not ok:
                raise InputError(f"the run summary has no key {out.key!r}; keys are "
                                 f"[<arm>.]<key> with <arm> coupled or fixed and <key> one of "
                                 f"{', '.join(sorted(known))}", f"output {out.name}")


def _rig_pose(loading: h5py.Group, insert_m_femur: np.ndarray) -> np.ndarray | None:
    """(n, 6) pose of a simulator's carriage in its tray less the springs' neutral (the rig's
    own kinematics: ``anterior`` is minus the tray's AP displacement, ``internal`` the tray's
    IE rotation), or None when the loading has no simulator placements."""
    if "tray_M_insert" not in loading:
        return None
    t_m_i = loading["tray_M_insert"][...]
    f_m_c = loading["carriage_M_femoral"][...]
    t_m_f = t_m_i @ insert_m_femur @ inverse_transform(f_m_c)
    return pose_from_matrices(t_m_f) - loading["spring_neutral"][...]


def study_summary(results: str | Path) -> dict[str, Any]:
    """The reported quantities of a finished study, per arm, from its ``results.h5``.

    Keys per arm (``<arm>.<key>``): the last row of the arm's summary table (``wear_volume_mm3``,
    ``creep_volume_mm3``, ``worn_area_mm2``, ...), ``wear_rate_mm3_per_Mc``,
    ``max_wear_depth_mm`` (and ``_medial`` / ``_lateral``), ``wear_volume_<side>_mm3``,
    ``max_pressure_<side>_MPa``; first-epoch contact maxima ``max_peak_pressure_MPa``,
    ``max_mean_pressure_MPa``, ``max_contact_area_mm2``; per-frame arrays of the first epoch
    ``*_frames`` (pressures, area, compartment forces, the solved pose in degrees / mm, and with
    ``output.node_history`` the peak pressure per compartment); ``<dof>_range_<unit>``; for a
    simulator rig (seed 004) also ``rig_<dof>_<unit>_frames`` and ``rig_<dof>_range_<unit>``, the
    carriage in the tray from the springs' rest (the simulator's measured kinematics);
    ``contact_frames_not_converged`` (and ``load_frames_not_converged`` for an msk source) over
    all epochs, and ``converged_frames`` (first epoch, 1 / 0 per frame).
    The first arm's keys are also given at the top level.
    """
    with h5py.File(results, "r") as f:
        arms = sorted(f[ARMS]) if ARMS in f else []
        if not arms:
            raise InputError("the study stored no arm", str(results))
        out: dict[str, Any] = {arm: _arm_summary(f, arm) for arm in arms}
    out.update({k: v for k, v in out[arms[0]].items()})
    return out


def run_study_config(config: Mapping[str, Any], run_dir: Path,
                     base_dir: Path | None) -> dict[str, Any]:
    """Run one study config (plain dict) into ``run_dir`` and return :func:`study_summary`.

    A run folder that already holds a ``results.h5`` of the same config is resumed (so a run
    interrupted by a dead worker continues from its last finished epoch).
    """
    from orchestrator.config import parse_config
    from orchestrator.study import run_study

    text = yaml.safe_dump(dict(config), sort_keys=False)
    study = parse_config(text, f"{run_dir}/config.yaml", base_dir)
    (run_dir / "config.yaml").write_text(text, encoding="utf-8")
    results = run_dir / "results.h5"
    path = run_study(study, text, run_dir, resume=results.exists(), progress=False)
    return study_summary(path)


def runner_function(name: RunnerName):
    """The run function of a runner name (picklable: a module-level function)."""
    if name is RunnerName.STUDY:
        return run_study_config
    raise InputError(f"unknown runner {name!r}", "runner")  # pragma: no cover
