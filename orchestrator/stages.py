"""The study's stages, built from a :class:`~orchestrator.config.StudyConfig`.

This is the one place where configuration meets the stage libraries (``cosim.implant``,
``cosim.msk``, ``cosim.contact``, ``cosim.wear``): config enums become the stages' enums, option
dicts become settings dataclasses (unknown names rejected with the allowed ones), and the load
source becomes one callable ``loads(implant) -> (KneeLoading, KneeCycle | None)``. With the
force-dependent-kinematics knee the msk stage gets the contact stage's ``InsertContact`` of the
current implant, and the contact stage evaluates the pose the FDK solved
(``equilibrium_loading``): the stages never import each other, the orchestrator joins them.
"""

import dataclasses
import functools
import inspect
import logging
import typing
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

from cosim import contact, implant, wear
from cosim.core.data_dir import find_data_dir
from cosim.core.errors import InputError
from cosim.core.frames import POSE_DOFS, Side
from cosim.core.stage_data import KneeCycle, KneeLoading
from cosim.msk.fdk import FdkSettings, equilibrium_loading, fdk_trial, patellar_geometry
from cosim.msk.generic_gait import generic_gait
from cosim.msk.grand_challenge import load_grand_challenge_trial, load_opensim_trial
from cosim.msk.knee_cycle import MskSettings, knee_cycle
from cosim.msk.marker_trial import MarkerTrialFiles, load_marker_trial
from cosim.msk.osim_muscles import subject_model_settings
from orchestrator.config import (
    ImplantSource,
    KneeModel,
    LoadSource,
    PatellaModel,
    StudyConfig,
    TrialSource,
)

__all__ = ["LoadSourceFn", "Stages", "build_stages"]

log = logging.getLogger(__name__)

LoadSourceFn = Callable[[object], tuple[KneeLoading, KneeCycle | None]]


def _settings(cls, values: dict, source: str):
    """``cls(**values)`` for a settings dataclass; unknown names listed with the allowed ones.

    A string for an Enum-valued field becomes that Enum's member; a mapping for a field whose
    default is a dataclass (nested constants) becomes that dataclass, checked the same way.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise InputError(f"unknown setting(s) {', '.join(unknown)}; allowed: "
                         f"{', '.join(sorted(fields))}", source)
    converted = {}
    hints = _type_hints(cls)
    for name, value in values.items():
        f = fields[name]
        _check_type(value, hints.get(name), f"{source}.{name}")
        default = (f.default if f.default is not dataclasses.MISSING
                   else f.default_factory() if f.default_factory is not dataclasses.MISSING
                   else None)
        if isinstance(default, Enum) and isinstance(value, str):
            value = _enum_member(type(default), value, f"{source}.{name}")
        elif dataclasses.is_dataclass(default) and isinstance(value, dict):
            value = _settings(type(default), value, f"{source}.{name}")
        converted[name] = value
    try:
        return cls(**converted)
    except (TypeError, ValueError) as exc:
        raise InputError(str(exc), source) from None


#: plain field types whose option values are checked before the settings are built
_PLAIN_TYPES = {int: "an integer", float: "a number", bool: "true or false", str: "a string"}


def _type_hints(cls) -> dict:
    try:
        return typing.get_type_hints(cls)
    except (NameError, TypeError):  # unresolvable annotations: the constructor checks them
        return {}


def _check_type(value, hint, source: str) -> None:
    """Refuse an option value of the wrong plain type (``max_iterations: 'many'``) by name; an
    integer is a number, a boolean is neither."""
    if hint not in _PLAIN_TYPES:
        return
    ok = (isinstance(value, bool) if hint is bool
          else isinstance(value, int | float) and not isinstance(value, bool) if hint is float
          else isinstance(value, hint) and not isinstance(value, bool) if hint is int
          else isinstance(value, hint))
    if not ok:
        raise InputError(f"must be {_PLAIN_TYPES[hint]} (got {value!r})", source)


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


def _enum_member(enum_cls, value: str, source: str):
    """The member of a stage enum whose value or name matches the config value."""
    for m in enum_cls:
        if str(m.value).lower() == value.lower() or m.name.lower() == value.lower():
            return m
    raise InputError(f"{value!r} is not one of {[m.value for m in enum_cls]}", source)


def _call(fn, available: dict, options: dict, source: str):
    """Call ``fn`` with the ``options`` (checked against its signature) and those of the
    ``available`` context values (implant, n_frames, ...) its signature accepts."""
    sig = inspect.signature(fn)
    params = sig.parameters
    takes_kwargs = any(p.kind is p.VAR_KEYWORD for p in params.values())
    unknown = [k for k in options if k not in params and not takes_kwargs]
    if unknown:
        allowed = [k for k, p in params.items() if p.kind in (p.POSITIONAL_OR_KEYWORD,
                                                                p.KEYWORD_ONLY)]
        raise InputError(f"unknown option(s) {', '.join(unknown)} of {fn.__name__}; allowed: "
                         f"{', '.join(allowed)}", source)
    kwargs = {k: v for k, v in available.items() if k in params and k not in options}
    kwargs.update(options)
    return fn(**kwargs)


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

    implant: object
    loads: LoadSourceFn
    solve_cycle: Callable
    contact_settings: object
    compute_damage: Callable
    worn: Callable
    wear_settings: object


def _implant(config: StudyConfig):
    c = config.implant
    side = Side.RIGHT if c.side == "auto" else Side(c.side)
    if c.source is ImplantSource.PARAMETRIC:
        if c.design not in implant.DESIGNS:
            raise InputError(f"unknown design {c.design!r}; allowed: "
                             f"{', '.join(implant.DESIGNS)}", "implant.design")
        design = implant.DESIGNS[c.design]
        if c.design_overrides:
            design = _replaced(design, c.design_overrides, "implant.design_overrides")
        return _with_neutral_pose(
            implant.build_implant(design, element_size=c.element_size_m, side=side), c)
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
    loaded = _call(implant.load_implant, {"element_size": c.element_size_m},
                   {**paths, "units": c.file_units, "side": None if c.side == "auto" else side,
                    "frames": c.frames, "articular_paths": articular or None,
                    "femoral_transform": c.femoral_transform,
                    "insert_transform": c.insert_transform}, "implant")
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
        return _call(generic_gait, {"side": side},
                     {"body_mass_kg": s.body_mass_kg, "n_frames": s.n_frames}, "subject")
    if s.trial_source is TrialSource.OPENSIM:
        return _opensim_trial(s, side)
    root = find_data_dir(s.data_dir)
    if root is None or not root.is_dir():
        raise InputError("no data directory: set subject.data_dir, --data-dir or COSIM_DATA_DIR",
                         "subject.data_dir")
    trial = _call(load_grand_challenge_trial, {},
                  {"data_dir": root, "subject": s.subject, "trial": s.trial,
                   "n_frames": s.n_frames}, "subject")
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


def _load_source(config: StudyConfig, contact_settings, side: Side) -> LoadSourceFn:
    c = config.load
    options = dict(c.driver_options)
    femoral_alignment, insert_alignment = config.implant.alignment_vectors()
    aligned = any(femoral_alignment) or any(insert_alignment)
    for name in ("femoral_alignment", "insert_alignment"):
        if name in options:
            raise InputError(f"give the component alignment as implant.{name}",
                             f"load.driver_options.{name}")
    if c.source is LoadSource.MSK:
        options.update(femoral_alignment=femoral_alignment, insert_alignment=insert_alignment)
        if config.subject.model is not None:  # muscles and geometry of the subject's model
            subject_model = subject_model_settings(config.subject.model, side)
            options = {**subject_model, **options}
        msk_settings = _settings(MskSettings, options, "load.driver_options")
        fdk_settings = (_settings(FdkSettings, c.fdk_options, "load.fdk_options")
                        if c.knee is KneeModel.FDK else None)
        trial = _trial(config, side)
        patellofemoral = _patellofemoral(config, contact_settings)

        def msk_loads(current):
            if fdk_settings is None:
                cycle = knee_cycle(trial, current, msk_settings)
                return contact.loading_from_knee_cycle(cycle, current), cycle
            # the FDK's equilibrium is the contact stage's input: evaluated, not solved again
            knee_contact = contact.InsertContact(current, contact_settings)
            result = fdk_trial(trial, current, knee_contact, fdk_settings, msk_settings,
                               patellofemoral=patellofemoral)
            return equilibrium_loading(result), result.knee_cycle()

        return msk_loads

    driver_name = {LoadSource.ISO14243_1: "iso14243_1_loading",
                   LoadSource.ISO14243_3: "iso14243_3_loading",
                   LoadSource.ACTIVITY: "activity_loading",
                   LoadSource.CSV: "loading_from_csv"}[c.source]
    driver = getattr(contact, driver_name)
    context = {"n_frames": c.n_frames}
    if aligned:
        if "femoral_alignment" not in inspect.signature(driver).parameters:
            raise InputError(f"load source {c.source.value!r} does not take a component "
                             "alignment (force-controlled simulator drivers and msk do)",
                             "implant.femoral_alignment / insert_alignment")
        context.update(femoral_alignment=femoral_alignment, insert_alignment=insert_alignment)
    if c.source is LoadSource.ACTIVITY:
        options.setdefault("name", c.activity)
    if c.source is LoadSource.CSV:
        if not c.csv_path.exists():
            raise InputError("file not found", f"load.csv_path: {c.csv_path}")
        options.setdefault("path", c.csv_path)

    def driver_loads(current):
        return _call(driver, {**context, "implant": current}, options, "load.driver_options"), None

    return driver_loads


def build_stages(config: StudyConfig) -> Stages:
    """Build the implant, the load source and the contact and wear settings of a study.

    Raises
    ------
    InputError : an option name or value is not accepted by its stage.
    """
    cc = config.contact
    contact_settings = _settings(contact.ContactSettings, {
        "law": cc.law.value,
        "elastic_modulus_Pa": cc.elastic_modulus_Pa, "poisson_ratio": cc.poisson_ratio,
        "friction_coefficient": cc.friction_coefficient, **cc.options}, "contact.options")

    wc = config.wear
    wear_values = {"law": wc.law.value, "creep": wc.creep,
                   "gait_frequency_Hz": wc.gait_frequency_Hz, **wc.options}
    wear_settings = _settings(wear.WearSettings, wear_values, "wear.options")

    knee = _implant(config)
    return Stages(
        implant=knee,
        loads=_load_source(config, contact_settings, knee.side),
        solve_cycle=contact.solve_cycle,
        contact_settings=contact_settings,
        compute_damage=wear.compute_damage,
        worn=wear.worn,
        wear_settings=wear_settings,
    )
