"""The study's stages, built from a :class:`~orchestrator.config.StudyConfig`.

This is the one place where configuration meets the stage libraries (``cosim.implant``,
``cosim.msk``, ``cosim.contact``, ``cosim.wear``): option mappings become the stages' settings
dataclasses (:func:`stage_options`, by :mod:`orchestrator.options`; unknown names rejected with
the allowed ones; also run when the config is read), and the load source of
:data:`orchestrator.load_sources.LOAD_SOURCES` becomes one callable
``loads(implant) -> (KneeLoading, KneeCycle | None)``. With the
force-dependent-kinematics knee the msk stage gets the contact stage's ``InsertContact`` of the
current implant, and the contact stage evaluates the pose the FDK solved
(``equilibrium_loading``): the stages never import each other, the orchestrator joins them.
"""

import dataclasses
import functools
import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from cosim import contact, implant, wear
from cosim.contact import ContactSettings
from cosim.core.data_dir import find_data_dir
from cosim.core.errors import InputError
from cosim.core.frames import POSE_DOFS, Side
from cosim.core.stage_data import ContactHistory, Damage, KneeCycle, KneeLoading
from cosim.implant.implant import Implant
from cosim.implant.insert import Insert
from cosim.msk.fdk import patellar_geometry
from cosim.msk.knee_cycle import split_centres
from cosim.msk.osim.muscles import subject_model_settings
from cosim.msk.subject.alignment import static_alignment
from cosim.msk.trials.generic_gait import generic_gait
from cosim.msk.trials.grand_challenge import load_grand_challenge_trial, load_opensim_trial
from cosim.msk.trials.marker_trial import MarkerTrialFiles, load_marker_trial
from cosim.msk.trials.readers.trc import read_trc
from cosim.wear import WearSettings
from orchestrator.config import (
    ImplantSource,
    KneeModel,
    LoadSource,
    PatellaModel,
    StudyConfig,
    TrialSource,
)
from orchestrator.load_sources import (
    LOAD_SOURCES,
    LoadSourceFn,
    MskLoads,
    SimulatorLoads,
    load_options,
)
from orchestrator.options import options_from
from orchestrator.subject_model import with_scaled_subject

__all__ = ["ComputeDamage", "SolveCycle", "StageOptions", "Stages", "build_stages",
           "stage_options"]

log = logging.getLogger(__name__)


def _replaced(obj, overrides: dict, source: str):
    """``dataclasses.replace`` of a (nested) frozen dataclass; a mapping for a dataclass field
    changes only the keys it names. Unknown names are listed with the allowed ones."""
    names = {f.name for f in dataclasses.fields(obj)}
    unknown = sorted(set(overrides) - names)
    if unknown:
        raise InputError(f"unknown parameter(s) {', '.join(unknown)}; allowed: "
                         f"{', '.join(sorted(names))}", source)
    changes = {}
    for name, value in overrides.items():
        current = getattr(obj, name)
        if isinstance(value, dict) and dataclasses.is_dataclass(current):
            value = _replaced(current, value, f"{source}.{name}")
        changes[name] = value
    try:
        return dataclasses.replace(obj, **changes)
    except (TypeError, ValueError) as exc:
        raise InputError(str(exc), source) from None


class SolveCycle(Protocol):
    """The contact stage: ``solve_cycle(implant, loading, settings, progress=, guesses=) ->
    (KneeCycle, history)``; ``guesses`` (n, 6) warm-start poses per frame, or None."""

    def __call__(self, implant: Implant, loading: KneeLoading, settings: ContactSettings,
                 progress: Any = None, guesses: Any = None
                 ) -> tuple[KneeCycle, ContactHistory]: ...


class ComputeDamage(Protocol):
    """The wear stage: the damage of the cycles from ``cycles_start`` to ``cycles_end``."""

    def __call__(self, insert: Insert, history: ContactHistory, cycles_start: float,
                 cycles_end: float, settings: WearSettings, creep_depth_before_m: Any = None
                 ) -> Damage: ...


@dataclass(frozen=True, eq=False)
class Stages:
    """The stages of one study, ready to run.

    Attributes
    ----------
    implant : the initial implant (right-knee form).
    loads : the load source, ``loads(implant) -> (KneeLoading, KneeCycle or None)``; the
        KneeCycle is the musculoskeletal boundary condition (None for simulator sources).
    solve_cycle : contact, ``solve_cycle(implant, loading, settings) -> (KneeCycle, history)``.
    contact_settings : the contact stage's settings.
    compute_damage : wear, ``compute_damage(insert, history, cycles_start, cycles_end, settings,
        creep_depth_before_m=)``.
    worn : surface update, ``worn(insert, damage) -> Insert``.
    wear_settings : the wear stage's settings.
    """

    implant: Implant
    loads: LoadSourceFn
    solve_cycle: SolveCycle
    contact_settings: ContactSettings
    compute_damage: ComputeDamage
    worn: Callable[[Insert, Damage], Insert]
    wear_settings: WearSettings


@dataclass(frozen=True)
class StageOptions:
    """The typed settings of a study's stages (the config's option mappings, checked).

    contact, wear : the contact and wear stages' settings.
    load : the load source's options (``LOAD_SOURCES[config.load.source].options_type``, or
        :class:`~orchestrator.load_sources.MskOptions`).
    """

    contact: ContactSettings
    wear: WearSettings
    load: Any


def stage_options(config: StudyConfig) -> StageOptions:
    """Every option mapping of ``config`` as the stages' typed settings.

    Raises
    ------
    InputError : ``source`` the dotted config path of the bad value.
    """
    cc = config.contact
    contact_settings = options_from(ContactSettings, {
        "law": cc.law,
        "elastic_modulus_Pa": cc.elastic_modulus_Pa, "poisson_ratio": cc.poisson_ratio,
        "friction_coefficient": cc.friction_coefficient, **cc.options}, "contact.options")
    wc = config.wear
    wear_settings = options_from(WearSettings, {
        "law": wc.law, "creep": wc.creep, "gait_frequency_Hz": wc.gait_frequency_Hz,
        **wc.options}, "wear.options")
    return StageOptions(contact_settings, wear_settings, load_options(config))


def implant_design(config: StudyConfig) -> implant.ImplantDesign:
    """The parametric design of ``implant.design`` with ``implant.design_overrides`` applied
    (no meshing: the config reader calls it to check the names and values)."""
    c = config.implant
    if c.design not in implant.DESIGNS:
        raise InputError(f"unknown design {c.design!r}; allowed: "
                         f"{', '.join(implant.DESIGNS)}", "implant.design")
    design = implant.DESIGNS[c.design]
    if c.design_overrides:
        design = _replaced(design, c.design_overrides, "implant.design_overrides")
    return design


def _implant(config: StudyConfig):
    c = config.implant
    side = Side.RIGHT if c.side == "auto" else Side(c.side)
    if c.source is ImplantSource.PARAMETRIC:
        return _with_neutral_pose(implant.build_implant(
            implant_design(config), element_size=c.element_size_m, side=side), c)
    paths = {"femoral_path": c.femoral_path, "insert_path": c.insert_path}
    articular = list(c.articular_paths)
    if c.paths_relative_to == "data_dir":
        root = find_data_dir(None)
        if root is None:
            raise InputError("no data directory: set --data-dir or COSIM_DATA_DIR",
                             "implant.paths_relative_to")
        paths = {k: root / p for k, p in paths.items()}
        articular = [root / p for p in articular]
    for name, path in [*paths.items(), *(("articular_paths", p) for p in articular)]:
        if not path.exists():
            raise InputError("file not found", f"implant.{name}: {path}")
    loaded = implant.load_implant(**paths, units=c.file_units,
                                  side=None if c.side == "auto" else side, frames=c.frames,
                                  femoral_origin=c.femoral_origin,
                                  grid_tolerance=c.distance_tolerance_m,
                                  articular_paths=articular or None,
                                  femoral_transform=c.femoral_transform,
                                  insert_transform=c.insert_transform)
    if (config.load.source is LoadSource.MSK and config.load.knee is KneeModel.FDK
            and c.frames == "fitted" and c.femoral_origin == "posterior_condyles"):
        log.warning("implant.femoral_origin: posterior_condyles with the FDK knee: the ligaments "
                    "are written for the parametric femur's origin; use distal_arc "
                    "(docs/implants.md)")
    if c.knee_side is not None and Side(c.knee_side) is not loaded.side:
        loaded = dataclasses.replace(loaded, side=Side(c.knee_side))  # the mirror-image design
    return _with_neutral_pose(loaded, c)


def _with_neutral_pose(built, c):
    """The implant with the DOFs of ``implant.neutral_pose`` replaced (right-knee form)."""
    if not c.neutral_pose:
        return built
    pose = [c.neutral_pose.get(dof, value) for dof, value in zip(POSE_DOFS, built.neutral_pose,
                                                                   strict=True)]
    return dataclasses.replace(built, neutral_pose=tuple(pose))


def _trial(config: StudyConfig, side: Side):
    """The gait trial of the patient's knee ``side`` (the implant's, after knee_side)."""
    s = config.subject
    if s.trial_source is TrialSource.GENERIC:
        return generic_gait(s.body_mass_kg, s.n_frames, side)
    if s.trial_source is TrialSource.OPENSIM:
        return _opensim_trial(s, side)
    root = find_data_dir(s.data_dir)
    if root is None or not root.is_dir():
        raise InputError("no data directory: set subject.data_dir, --data-dir or COSIM_DATA_DIR",
                         "subject.data_dir")
    trial = load_grand_challenge_trial(root, s.subject, s.trial, s.n_frames)
    if trial.side is not side:
        raise InputError(f"subject {s.subject}'s instrumented knee is {trial.side.value}, the "
                         f"implant's is {side.value}; set implant.side (or implant.knee_side for "
                         f"the mirror image of a design): {trial.side.value}", "implant.side")
    return trial


def _opensim_trial(s, side: Side):
    """A user's OpenSim trial: IK .mot, or markers solved by marker IK (subject.* paths)."""
    for name in ("ik_model_path", "markers_path", "ik_path", "grf_path", "external_loads_path"):
        path = getattr(s, name)
        if path is not None and not path.exists():
            raise InputError("file not found", f"subject.{name}: {path}")
    if s.ik_path is not None:
        return load_opensim_trial(s.ik_path, s.grf_path, s.external_loads_path, side,
                                  s.body_mass_kg, n_frames=s.n_frames,
                                  knee_flexion_negative=s.knee_flexion_negative)
    files = MarkerTrialFiles(s.ik_model_path or s.model, s.markers_path, s.grf_path,
                             s.external_loads_path,
                             lab_frame=s.lab_frame.value, hold=tuple(s.ik_hold),
                             coordinate_map=dict(s.coordinate_map))
    return load_marker_trial(files, side, s.body_mass_kg, n_frames=s.n_frames)


def _patellofemoral(config: StudyConfig, contact_settings):
    """The patellofemoral contact of a free patella (None: the held track). The button does
    not wear, so one binding serves every epoch."""
    if config.load.patella is not PatellaModel.FREE:
        return None
    if config.implant.source is not ImplantSource.PARAMETRIC:
        raise InputError("the free patella needs a parametric implant: the trochlear groove is "
                         "fitted to the model's patellar track, and a femoral STL is not placed "
                         "in that frame", "load.patella")
    button, trochlea = patellar_geometry()
    return functools.partial(contact.evaluate_patellofemoral, button, trochlea,
                             settings=contact_settings)


def _knee_frontal_offset(subject, side: Side) -> float:
    """The knee centre's frontal offset [m] of ``side``'s leg in ``subject.static_trial_path``."""
    path = subject.static_trial_path
    if not path.exists():
        raise InputError("file not found", f"subject.static_trial_path: {path}")
    return static_alignment(read_trc(path), side).knee_offset_m


def _load_source(config: StudyConfig, options: StageOptions, side: Side,
                 knee: Implant | None = None) -> LoadSourceFn:
    """The study's load source; ``knee``: the intact implant, whose split centres the rigid
    knee keeps in every epoch (``MskSettings.compartment_centres_m``)."""
    c = config.load
    if c.source is LoadSource.MSK:
        load, subject = options.load, {}
        if knee is not None:
            subject["compartment_centres_m"] = split_centres(knee, load.msk)
        if config.subject.model is not None:  # the subject model's muscles and geometry
            subject.update(subject_model_settings(config.subject.model, side))
        if config.subject.static_trial_path is not None:  # the subject's frontal alignment
            subject["knee_frontal_offset_m"] = _knee_frontal_offset(config.subject, side)
        if subject:
            load = load_options(config, subject)
        return MskLoads(load, _trial(config, side), options.contact,
                        _patellofemoral(config, options.contact))
    if c.source is LoadSource.CSV and not c.csv_path.exists():
        raise InputError("file not found", f"load.csv_path: {c.csv_path}")
    return SimulatorLoads(LOAD_SOURCES[c.source].driver, options.load)


def build_stages(config: StudyConfig, subject_dir: Path | None = None) -> Stages:
    """Build the implant, the load source and the contact and wear settings of a study.
    ``subject_dir``: where a scaled subject model is written
    (:func:`orchestrator.subject_model.with_scaled_subject`).

    Raises
    ------
    InputError : an option name or value is not accepted by its stage.
    """
    config = with_scaled_subject(config, subject_dir)
    options = stage_options(config)
    knee = _implant(config)
    return Stages(
        implant=knee,
        loads=_load_source(config, options, knee.side, knee),
        solve_cycle=contact.solve_cycle,
        contact_settings=options.contact,
        compute_damage=wear.compute_damage,
        worn=wear.worn,
        wear_settings=options.wear,
    )
