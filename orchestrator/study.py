"""The epoch loop of a study: coupled and fixed arms, checkpointed after every epoch.

DESIGN.md, "The epoch loop"::

    for arm in arms:
        insert = initial insert
        for epoch in schedule:
            loads = load_source(insert) if arm is coupled or epoch is first else loads of epoch 0
            cycle, history = contact(implant with insert, loads)
            check(loads, cycle, history)      # orchestrator.validity: stop, do not store
            damage = wear(insert, history, epoch start, epoch end)
            insert = worn(insert, damage)
            store(epoch)                      # atomic: a killed run loses only this epoch

Both arms start from the same insert and loads, so their first epoch is the same computation: it
is run once and stored in both arms. Resuming reads, per arm, the last stored epoch's surface,
cumulative wear and (fixed arm) the epoch-0 loading from ``results.h5``, all stored in float64, so
a resumed run gives the same numbers as an uninterrupted one.

Schedule options (``orchestrator.schedule``, docs/wear.md): ``schedule.change_tolerance`` makes the
schedule error-controlled (``AdaptiveEpochs``: each epoch's length from the change of the per-node
wear rate between epochs, boundaries shared by the arms; with wear sub-steps the change the new
loads make on the epoch-start surface, one extra contact cycle per recomputed load);
``schedule.wear_substep_cycles`` repeats
contact, wear and surface update in sub-steps of an epoch under the epoch's loads, and
``schedule.creep_substeps_per_decade`` adds sub-steps log-spaced in time for the creep law.
"""

import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from cosim import __version__
from cosim.core.errors import InputError
from cosim.core.frames import POSE_DOFS
from cosim.core.stage_data import Damage, KneeCycle, KneeLoading
from cosim.implant.insert import Insert
from cosim.msk.trials.readers.opensim_files import write_cycle_files
from cosim.wear.creep import creep_onset_cycles
from cosim.wear.damage import accumulated_damage
from orchestrator.config import Arm, ConvergenceConfig, StudyConfig, config_differences
from orchestrator.inputs import input_differences, input_digest
from orchestrator.layout import LOADING, MSK, RESULTS_FILE, WEAR
from orchestrator.outdir import output_lock, prepare_output_dir
from orchestrator.paraview import write_vtu_from_store
from orchestrator.schedule import (
    AdaptiveEpochs,
    Epoch,
    epoch_boundaries,
    epochs,
    substep_boundaries,
)
from orchestrator.stages import Stages, build_stages
from orchestrator.store import (
    EpochRecord,
    append_epoch,
    completed_epochs,
    create_store,
    read_epoch_group,
    read_initial_mesh,
    read_knee_cycle,
    read_knee_loading,
    read_meta,
    read_state,
    remove_stale_temporaries,
)
from orchestrator.validity import check_contact, check_convergence, check_loading

__all__ = ["ArmState", "run_epoch", "run_study", "study_epochs"]

log = logging.getLogger(__name__)

#: config fields that may differ on resume (they do not change the numbers of stored epochs;
#: the convergence allowance only decides whether an epoch is accepted)
RESUME_FREE = ("arms", "convergence")


@dataclass(frozen=True, eq=False)
class ArmState:
    """Where an arm stands between epochs.

    Attributes
    ----------
    insert : the current (worn) insert.
    cumulative_wear_depth_m, cumulative_creep_depth_m : (k,) totals since cycle 0 [m].
    cumulative_wear_volume_m3, cumulative_creep_volume_m3 : totals since cycle 0 [m^3].
    """

    insert: Insert
    cumulative_wear_depth_m: np.ndarray
    cumulative_creep_depth_m: np.ndarray
    cumulative_wear_volume_m3: float = 0.0
    cumulative_creep_volume_m3: float = 0.0

    @classmethod
    def initial(cls, insert: Insert) -> "ArmState":
        k = insert.n_nodes
        return cls(insert, np.zeros(k), np.zeros(k))


def study_epochs(config: StudyConfig) -> list[Epoch]:
    """The epochs of the config's schedule."""
    s = config.schedule
    return epochs(epoch_boundaries(s.initial_epochs_cycles, s.step_cycles, s.end_cycles,
                                   s.boundaries_cycles))


def _schedule(config: StudyConfig, insert0: Insert) -> list[Epoch] | AdaptiveEpochs:
    """The fixed schedule, or the error-controlled one when ``schedule.change_tolerance`` is set
    (``orchestrator.schedule.AdaptiveEpochs``)."""
    s = config.schedule
    if s.change_tolerance is None:
        return study_epochs(config)
    return AdaptiveEpochs(insert0.node_areas, s.change_tolerance, s.initial_epochs_cycles,
                          s.end_cycles, s.min_epoch_cycles, s.max_epoch_cycles,
                          held_loads=s.wear_substep_cycles is not None,
                          measure=s.change_measure, compartments=insert0.compartment)


def _wear_per_cycle(stages: Stages, insert: Insert, loading: KneeLoading, cycles: float,
                    history=None) -> np.ndarray:
    """Per-node wear depth of one cycle at ``cycles`` on ``insert`` under ``loading`` [m]
    (the contact cycle solved unless its ``history`` is given); a measurement for the epoch
    controller, so unconverged frames are not refused here."""
    if history is None:
        _, history = stages.solve_cycle(stages.implant.with_insert(insert), loading,
                                        stages.contact_settings)
    return np.asarray(stages.compute_damage(insert, history, cycles, cycles + 1.0,
                                            stages.wear_settings).wear_depth_m)


def _observe(schedule: AdaptiveEpochs, stages: Stages, arm: str, epoch: Epoch, insert: Insert,
             loading: KneeLoading, previous: KneeLoading | None, recomputed: bool,
             history=None, damage=None) -> None:
    """Give the controller an arm's epoch: its damage, or with ``held_loads`` its epoch-start
    wear on ``insert`` under its ``loading`` and, when the loads were recomputed, under the
    ``previous`` epoch's."""
    if not schedule.held_loads:
        schedule.observe(epoch.index, arm, damage.wear_depth_m, damage.cycles)
        return
    n = epoch.cycles_start
    schedule.observe(epoch.index, arm, _wear_per_cycle(stages, insert, loading, n, history), 1.0)
    if recomputed and previous is not None and epoch.index > 0:
        schedule.observe_held(epoch.index, arm, _wear_per_cycle(stages, insert, previous, n), 1.0)


def _lowered_poses(pose, pressure_Pa, areas_m2, part: Damage) -> np.ndarray:
    """Warm-start poses (n, 6) for the next sub-step's contact cycle: the solved poses with the
    femur lowered by the depth the sub-step removed under its contact, ``Δy_i = Σ_j p_ij A_j
    d_j / Σ_j p_ij A_j`` (``d`` = wear + creep depth [m], ``p`` the frame's node pressures
    [Pa]), so that each frame starts at about its old penetration (0 where out of contact)."""
    w = np.asarray(pressure_Pa, dtype=float) * np.asarray(areas_m2, dtype=float)
    depth = np.asarray(part.wear_depth_m, dtype=float) + np.asarray(part.creep_depth_m, float)
    total = w.sum(axis=1)
    shift = np.divide(w @ depth, total, out=np.zeros(len(total)), where=total > 0)
    out = np.array(pose, dtype=float)
    out[:, POSE_DOFS.index("superior")] -= shift
    return out


def run_epoch(stages: Stages, state: ArmState, epoch: Epoch,
              fixed: tuple[KneeLoading, KneeCycle | None] | None = None, progress: bool = False,
              convergence: ConvergenceConfig | None = None, arm: str = "",
              substep_cycles: float | None = None,
              creep_substeps_per_decade: float | None = None) -> tuple[EpochRecord, ArmState]:
    """One epoch: load source (unless ``fixed`` loads are given), contact, wear, surface update.

    After each stage its result is checked (:mod:`orchestrator.validity`): a tensile axial load,
    no contact at all, a penetration beyond the insert thickness, or more unconverged frames
    than ``convergence`` allows raise a :class:`~cosim.core.errors.CosimError` naming ``arm``
    and the epoch; nothing of the epoch is returned then.

    Parameters
    ----------
    stages : the study's stages.
    state : the arm before the epoch.
    epoch : its boundaries.
    fixed : (loading, boundary cycle) to reuse instead of running the load source (fixed arm).
    progress : show a tqdm bar over the contact frames (only when stderr is a terminal).
    convergence : the unconverged frames allowed (default: the config's defaults).
    arm : the arm(s) the epoch is run for, for the error messages.
    substep_cycles : None (one contact cycle for the epoch) or the longest wear sub-step: the
        epoch is split into ``ceil(n / substep_cycles)`` equal sub-steps, each a contact cycle on
        the current surface under the epoch's loads, its wear and the surface update; the record
        keeps the first sub-step's contact (the epoch start) and the accumulated damage.
    creep_substeps_per_decade : None, or further sub-step boundaries log-spaced this many per
        decade of cycles from the creep onset (``orchestrator.schedule.substep_boundaries``;
        none when the wear settings have creep off).

    Returns
    -------
    The record to store and the arm's state after the epoch.
    """
    implant = stages.implant.with_insert(state.insert)
    convergence = convergence or ConvergenceConfig()
    where = (f"arm {arm}, " if arm else "") + (f"epoch {epoch.label} ({epoch.cycles_start / 1e6:g}"
                                               f"-{epoch.cycles_end / 1e6:g} Mc)")
    wall = {}
    t0 = time.perf_counter()
    if fixed is None:
        loading, boundary = stages.loads(implant)
        check_loading(loading, where)
        if boundary is not None:
            check_convergence(boundary, convergence, "msk / FDK knee of the load source", where)
    else:
        loading, boundary = fixed
    t1 = time.perf_counter()
    wall["loads_s"] = t1 - t0
    ws = stages.wear_settings
    onset = creep_onset_cycles(ws.gait_frequency_Hz, ws.creep_constants) if ws.creep else 0.0
    bounds = substep_boundaries(epoch.cycles_start, epoch.cycles_end, substep_cycles,
                                creep_substeps_per_decade if ws.creep else None, onset)
    n_sub = len(bounds) - 1
    wall["contact_s"] = wall["wear_s"] = 0.0
    new_insert, creep_before = state.insert, state.cumulative_creep_depth_m
    parts, guesses = [], None
    with tqdm(total=loading.n_frames * n_sub, desc="contact frames", unit="frame", leave=False,
              disable=None if progress else True) as frames:
        for n0, n1 in zip(bounds[:-1], bounds[1:], strict=True):
            t2 = time.perf_counter()
            solved_k, history_k = stages.solve_cycle(stages.implant.with_insert(new_insert),
                                                     loading, stages.contact_settings,
                                                     progress=frames.update, guesses=guesses)
            check_contact(history_k, stages.contact_settings, where)
            check_convergence(solved_k, convergence, "contact pose solve", where)
            t3 = time.perf_counter()
            part = stages.compute_damage(new_insert, history_k, float(n0), float(n1),
                                         stages.wear_settings, creep_depth_before_m=creep_before)
            guesses = _lowered_poses(solved_k.pose, history_k.pressure_Pa,
                                     new_insert.node_areas, part)
            new_insert = stages.worn(new_insert, part)
            creep_before = creep_before + np.asarray(part.creep_depth_m)
            wall["contact_s"] += t3 - t2
            wall["wear_s"] += time.perf_counter() - t3
            if not parts:
                solved, history = solved_k, history_k
            parts.append(part)
    damage = parts[0] if n_sub == 1 else accumulated_damage(parts, state.insert.node_areas)
    n_conv = int(np.sum(solved.converged))
    if n_conv < solved.n_frames:
        log.warning("%s: contact pose solve converged in %d of %d frames (within the "
                    "convergence allowance)", where, n_conv, solved.n_frames)
    new_state = ArmState(
        new_insert,
        state.cumulative_wear_depth_m + np.asarray(damage.wear_depth_m),
        state.cumulative_creep_depth_m + np.asarray(damage.creep_depth_m),
        state.cumulative_wear_volume_m3 + float(damage.wear_volume_m3),
        state.cumulative_creep_volume_m3 + float(damage.creep_volume_m3))
    record = EpochRecord(
        index=epoch.index, cycles_start=epoch.cycles_start, cycles_end=epoch.cycles_end,
        loading=loading, boundary_cycle=boundary if boundary is not None else solved,
        solved_cycle=solved, history=history, damage=damage,
        cumulative_wear_depth_m=new_state.cumulative_wear_depth_m,
        cumulative_creep_depth_m=new_state.cumulative_creep_depth_m,
        cumulative_wear_volume_m3=new_state.cumulative_wear_volume_m3,
        cumulative_creep_volume_m3=new_state.cumulative_creep_volume_m3,
        vertices=np.asarray(new_insert.vertices), loads_recomputed=fixed is None,
        stage_wall_s=wall)
    return record, new_state


def _check_resume(results: Path, config: StudyConfig, inputs: dict) -> None:
    """Refuse to resume when the config (but for RESUME_FREE) or an input file's content (or the
    data directory) differs from the stored run's."""
    meta = read_meta(results)
    if meta["inputs"] is None:
        log.warning("%s stores no input-file hashes (written by an older cosim): the input "
                    "files cannot be compared", results)
    else:
        changed = input_differences(meta["inputs"], inputs)
        if changed:
            raise InputError("cannot resume: input files changed since the stored run\n  "
                             + "\n  ".join(changed) + "\n(stored != now)", str(results))
    stored = meta["config"]
    now = config.normalised()
    for key in RESUME_FREE:
        stored.pop(key, None)
        now.pop(key, None)
    diff = config_differences(stored, now, defaults=StudyConfig().normalised())
    if diff:
        raise InputError("cannot resume: the config differs from the stored one in\n  "
                         + "\n  ".join(diff) + "\n(stored != given)", str(results))


def _check_initial_insert(results: Path, insert0: Insert) -> None:
    """Refuse to resume when the config now builds another initial insert (e.g. the implant code
    changed between the runs): the stored epochs would not continue this geometry."""
    stored_v, stored_f = read_initial_mesh(results)
    if (stored_v.shape != insert0.vertices.shape or stored_f.shape != insert0.faces.shape
            or not np.array_equal(stored_v, insert0.vertices)
            or not np.array_equal(stored_f, insert0.faces)):
        raise InputError("cannot resume: the config now builds a different initial insert than "
                         "the stored one (was cosim or an input file changed?)", str(results))


def _restore(results: Path, arm: str, insert0: Insert, done: list[int]) -> ArmState:
    if not done:
        return ArmState.initial(insert0)
    s = read_state(results, arm, done[-1])
    return ArmState(insert0.with_vertices(s["vertices"]), s["cumulative_wear_depth_m"],
                    s["cumulative_creep_depth_m"], s["cumulative_wear_volume_m3"],
                    s["cumulative_creep_volume_m3"])


def _stored_fixed_loads(results: Path, arms: list[str]):
    """The epoch-0 loading and boundary cycle of any arm that has epoch 0, or None."""
    for arm in arms:
        if 0 in completed_epochs(results, arm):
            g = read_epoch_group(results, arm, 0)
            return read_knee_loading(g[LOADING]), read_knee_cycle(g[MSK])
    return None


def run_study(config: StudyConfig, config_text: str, out_dir: str | Path, resume: bool = False,
              arms: list[Arm] | None = None, progress: bool = True,
              stages: Stages | None = None) -> Path:
    """Run (or resume) every arm of a study; results go to ``out_dir/results.h5``.

    Parameters
    ----------
    config, config_text : the validated config and the text it came from (stored).
    out_dir : output directory; nothing is written outside it. It is locked for the run: a
        second run on it at the same time is refused (InputError).
    resume : continue a stored run; refused when the config differs (the differing fields are
        listed). Without it, an existing ``results.h5`` is an error.
    arms : the arms to run (default: ``config.arms``).
    progress : tqdm bars on stderr (only when it is a terminal).
    stages : prebuilt stages (default: built from the config).

    Returns
    -------
    The path of ``results.h5``.
    """
    out_dir = prepare_output_dir(out_dir)
    with output_lock(out_dir):
        return _run_locked(config, config_text, out_dir, resume, arms, progress, stages)


def _run_locked(config: StudyConfig, config_text: str, out_dir: Path, resume: bool,
                arms: list[Arm] | None, progress: bool, stages: Stages | None) -> Path:
    """:func:`run_study` while this process holds the output directory's lock."""
    results = out_dir / RESULTS_FILE
    arm_names = [a.value for a in (arms or config.arms)]
    vtu = out_dir / "vtu"
    for folder in (out_dir, vtu, *(vtu / name for name in arm_names)):
        for stale in remove_stale_temporaries(folder) if folder.is_dir() else ():
            log.info("removed %s, left by a killed run", stale)
    if results.exists() and not resume:
        raise InputError("results already exist: pass --resume to continue them, or choose "
                         "another output directory", str(results))
    resuming = resume and results.exists()
    inputs = input_digest(config)
    if resuming:
        _check_resume(results, config, inputs)
    stages = stages or build_stages(config, out_dir / "subject")
    insert0 = stages.implant.insert
    if resuming:
        _check_initial_insert(results, insert0)
        log.info("resuming %s", results)
        if config.output.vtu:
            write_vtu_from_store(results, out_dir)
    else:
        create_store(results, config_text, config.normalised(), insert0, inputs)
    schedule = _schedule(config, insert0)
    adaptive = isinstance(schedule, AdaptiveEpochs)
    log.info("cosim %s: study %r, arms %s, %s epochs to %g Mc, insert %d articular nodes, load "
             "source %s -> %s", __version__, config.name, ", ".join(arm_names),
             "error-controlled" if adaptive else len(schedule), config.schedule.end_cycles / 1e6
             if adaptive else schedule[-1].cycles_end / 1e6, insert0.n_nodes,
             config.load.source.value, out_dir)
    done = {arm: completed_epochs(results, arm) for arm in arm_names}
    state = {arm: _restore(results, arm, insert0, done[arm]) for arm in arm_names}
    fixed_loads = _stored_fixed_loads(results, sorted(set(arm_names) | {"coupled", "fixed"}))
    previous = {arm: read_knee_loading(read_epoch_group(results, arm, done[arm][-1])[LOADING])
                for arm in arm_names if adaptive and schedule.held_loads and done[arm]}
    n_todo = None if adaptive else sum(len(schedule) - len(done[a]) for a in arm_names)
    bar = tqdm(total=n_todo, desc="epochs", unit="epoch",
               disable=None if progress else True)
    t_start = time.perf_counter()
    try:
        for epoch in schedule:
            todo = [a for a in arm_names if epoch.index not in done[a]]
            if adaptive:  # the controller sees every arm's damage, stored or computed
                _observe_stored(schedule, stages, results, insert0, epoch,
                                [a for a in arm_names if a not in todo])
            if epoch.index == 0 and todo:
                # both arms share epoch 0: same insert, same loads
                record, new = run_epoch(stages, state[todo[0]], epoch, fixed_loads, progress,
                                        config.convergence, " and ".join(todo),
                                        config.schedule.wear_substep_cycles,
                                        config.schedule.creep_substeps_per_decade)
                record = replace(record, loads_recomputed=True)
                fixed_loads = (record.loading, record.boundary_cycle)
                for arm in todo:
                    _finish(results, out_dir, config, arm, record, bar)
                    if adaptive:
                        _observe(schedule, stages, arm, epoch, state[arm].insert, record.loading,
                                 None, True, record.history, record.damage)
                        previous[arm] = record.loading
                    state[arm] = new
                continue
            for arm in todo:
                reuse = fixed_loads if arm == Arm.FIXED.value else None
                before = state[arm].insert
                record, state[arm] = run_epoch(stages, state[arm], epoch, reuse, progress,
                                               config.convergence, arm,
                                               config.schedule.wear_substep_cycles,
                                               config.schedule.creep_substeps_per_decade)
                _finish(results, out_dir, config, arm, record, bar)
                if adaptive:
                    _observe(schedule, stages, arm, epoch, before, record.loading,
                             previous.get(arm), record.loads_recomputed, record.history,
                             record.damage)
                    previous[arm] = record.loading
    finally:
        bar.close()
    log.info("study finished in %.1f s: %s", time.perf_counter() - t_start, results)
    return results


def _observe_stored(schedule: AdaptiveEpochs, stages: Stages, results: Path, insert0: Insert,
                    epoch: Epoch, arms: list[str]) -> None:
    """On resume, give the controller the stored damage of ``epoch`` (same float64 values as
    when it was computed, so the resumed schedule continues with the same boundaries); with
    ``held_loads``, the epoch-start wear under its stored loads and the previous epoch's,
    recomputed on its stored start surface (the same to the contact solve's rounding)."""
    for arm in arms:
        g = read_epoch_group(results, arm, epoch.index)
        if not schedule.held_loads:
            w = g[WEAR]
            schedule.observe(epoch.index, arm, w["wear_depth_m"], float(w["@cycles"]))
            continue
        insert, previous = insert0, None
        if epoch.index > 0:
            insert = insert0.with_vertices(read_state(results, arm, epoch.index - 1)["vertices"])
            previous = read_knee_loading(read_epoch_group(results, arm, epoch.index - 1)[LOADING])
        _observe(schedule, stages, arm, epoch, insert, read_knee_loading(g[LOADING]), previous,
                 bool(g["@loads_recomputed"]))


def _finish(results: Path, out_dir: Path, config: StudyConfig, arm: str, record: EpochRecord,
            bar) -> None:
    append_epoch(results, arm, record, node_history=config.output.node_history)
    if config.output.opensim:
        write_cycle_files(record.boundary_cycle, out_dir / "opensim", f"{arm}_{record.label}")
    if config.output.vtu:
        write_vtu_from_store(results, out_dir, arms=[arm], labels=[record.label])
    log.info("%s epoch %s (%.3g-%.3g Mc): wear %.3f mm3, creep %.3f mm3, stages %s", arm,
             record.label, record.cycles_start / 1e6, record.cycles_end / 1e6,
             record.cumulative_wear_volume_m3 * 1e9, record.cumulative_creep_volume_m3 * 1e9,
             {k: round(v, 3) for k, v in record.stage_wall_s.items()})
    bar.set_postfix_str(f"{arm} {record.cycles_end / 1e6:g} Mc")
    bar.update(1)
