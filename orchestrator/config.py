"""The study configuration: one YAML file per study, validated against a typed schema.

Every field carries its unit in its name (``element_size_m``, ``elastic_modulus_Pa``) and is
described with its default in ``docs/configuration.md`` (generated from this schema by
:func:`describe_schema`). Unknown keys are rejected. YAML is read with a safe loader
(``yaml.SafeLoader`` that also refuses duplicate keys): a config cannot construct Python objects
or execute code. Relative paths resolve from the folder of the config file.

A bad field is reported as an :class:`~cosim.core.errors.InputError` whose message names the file,
the line, the dotted path of the field and what is allowed, e.g.::

    configs/demo.yaml:12: wear.law: Input should be 'archard', 'archard_sarkar' or
    'cross_shear_area' (got 'archard2')
"""

import json
import math
from enum import Enum, StrEnum
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from cosim.contact.settings import ContactLaw
from cosim.contact.waveforms import Activity
from cosim.core.errors import InputError
from cosim.core.frames import POSE_DOFS
from cosim.implant.distance_grid import DEFAULT_TOLERANCE
from cosim.wear.settings import WearLaw
from orchestrator.schedule import MAX_EPOCHS, ChangeMeasure, n_epochs

__all__ = [
    "Arm",
    "ContactConfig",
    "ConvergenceConfig",
    "ImplantConfig",
    "ImplantSource",
    "KneeModel",
    "LabFrame",
    "LoadConfig",
    "LoadSource",
    "OutputConfig",
    "ScheduleConfig",
    "StudyConfig",
    "SubjectConfig",
    "TrialSource",
    "WearConfig",
    "config_differences",
    "describe_schema",
    "load_config",
    "parse_config",
    "read_text",
    "read_yaml",
]


class Arm(StrEnum):
    """Study arm. ``coupled`` re-runs the load source on the worn insert every epoch; ``fixed``
    keeps the epoch-0 loads and motions (contact and wear still use the worn surface)."""

    COUPLED = "coupled"
    FIXED = "fixed"


class ImplantSource(StrEnum):
    PARAMETRIC = "parametric"
    FILES = "files"


class LoadSource(StrEnum):
    """Where the boundary conditions of each cycle come from."""

    ISO14243_1 = "iso14243_1"  # simulator, force control (contact drivers)
    ISO14243_3 = "iso14243_3"  # simulator, displacement control (contact drivers)
    ACTIVITY = "activity"      # simulator waveforms of a daily activity (contact drivers)
    CSV = "csv"                # user table of the simulator inputs (contact drivers)
    MSK = "msk"                # musculoskeletal model driven by a gait trial


class KneeModel(StrEnum):
    """The knee of the musculoskeletal load source."""

    RIGID = "rigid"  # secondary DOFs held at the implant's neutral pose (cosim.msk.knee_cycle)
    FDK = "fdk"      # force-dependent kinematics on the current insert (cosim.msk.fdk)


class PatellaModel(StrEnum):
    """The patella of the FDK knee."""

    HELD = "held"  # kinematic track: constant tendon length, patellar flexion 0.7 x knee flexion
    FREE = "free"  # five patellofemoral DOFs solved against the button-on-groove contact


class TrialSource(StrEnum):
    GENERIC = "generic"                  # cosim.msk.trials.generic_gait, authored by cosim
    GRAND_CHALLENGE = "grand_challenge"  # a Grand Challenge trial from the data directory
    OPENSIM = "opensim"                  # the user's own OpenSim files (IK .mot or markers)


class LabFrame(StrEnum):
    """The lab frame of marker / C3D plate files (cosim.msk.trials.readers.markers.LAB_FRAMES)."""

    Y_UP = "y_up"  # OpenSim: y up (TRC files written for OpenSim)
    Z_UP = "z_up"  # z up (most C3D files)


def _finite_values(v, path: str = ""):
    """Refuse inf / NaN anywhere in an options mapping (one clear error naming the key)."""
    if isinstance(v, dict):
        for k, x in v.items():
            _finite_values(x, f"{path}.{k}" if path else str(k))
    elif isinstance(v, float) and not math.isfinite(v):
        raise ValueError(f"must be finite: {path} (got {v!r})")
    return v


class _Section(BaseModel):
    # allow_inf_nan=False: every float field must be finite (.inf / .nan in YAML are refused)
    model_config = ConfigDict(extra="forbid", frozen=True, use_enum_values=False,
                              allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _finite_options(cls, v, info):
        ann = cls.model_fields[info.field_name].annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            return v  # a section: its own fields are checked
        return _finite_values(v) if isinstance(v, dict) else v


class ImplantConfig(_Section):
    """The implant: a parametric design or a pair of STL files."""

    source: ImplantSource = Field(
        ImplantSource.PARAMETRIC,
        description="'parametric' (cosim.implant.build_implant from a preset design) or 'files' "
                    "(femoral and insert STL files).")
    design: str = Field(
        "cr_conforming",
        description="Parametric preset, a key of cosim.implant.DESIGNS (cr_conforming, "
                    "cr_unconstrained, medial_pivot, flat_on_flat, curved_on_curved).")
    design_overrides: dict[str, float | str | dict[str, float]] = Field(
        default_factory=dict,
        description="Parameters of the preset to change, by ImplantDesign field name, SI units "
                    "(e.g. {min_thickness: 0.008}; a mapping changes a nested part, e.g. "
                    "{medial: {sagittal_conformity: 0.8}}). Default: none.")
    element_size_m: float = Field(
        1e-3, gt=0, le=0.02,
        description="Target edge length of the parametric insert mesh [m]; a CAD insert "
                    "(source: files) keeps the mesh of its file.")
    side: str = Field(
        "right", pattern="^(right|left|auto)$",
        description="Knee side. A left knee is mirrored to a right one on input. 'auto' (source: "
                    "files with frames: fitted) detects it from the femoral flanges.")
    knee_side: str | None = Field(
        None, pattern="^(right|left)$",
        description="The patient's knee when it is not the implant's own side (source: files): "
                    "the mirror image of the design is implanted, so the right-knee-form "
                    "geometry is the one read and only the side changes (e.g. the right DM "
                    "components on PS's left knee). Default: the implant's side.")
    femoral_path: Path | None = Field(
        None, description="Femoral component STL (source: files), relative to the config file "
                          "(or to the data directory, see paths_relative_to).")
    insert_path: Path | None = Field(
        None, description="Tibial insert STL (source: files), relative like femoral_path.")
    articular_paths: list[Path] = Field(
        default_factory=list,
        description="Articular-surface STL files of the insert (source: files), relative like "
                    "femoral_path; default none: the proximal-facing faces are detected.")
    paths_relative_to: str = Field(
        "config", pattern="^(config|data_dir)$",
        description="What relative implant paths start from: 'config' (the config file's "
                    "folder) or 'data_dir' (the reference data directory: --data-dir or "
                    "COSIM_DATA_DIR).")
    frames: str = Field(
        "file", pattern="^(file|fitted)$",
        description="Frames of the implant files (source: files): 'file' (the file coordinates "
                    "are the femoral and insert frames) or 'fitted' (flexion axis, dwell points "
                    "and insert base fitted to the geometry, cosim.implant.landmarks).")
    femoral_origin: str = Field(
        "posterior_condyles", pattern="^(posterior_condyles|distal_arc)$",
        description="Origin of the fitted femoral frame (frames: fitted): 'posterior_condyles' "
                    "(on the axis of the posterior condyles, where a knee simulator flexes the "
                    "component) or 'distal_arc' (the distal arc centres, the parametric femur's "
                    "own origin, in which the FDK knee's ligament attachments are written: use "
                    "it with load.source: msk; docs/implants.md).")
    femoral_transform: list[list[float]] | None = Field(
        None, description="4 x 4 rigid transform from the femoral file to the femoral frame [m] "
                          "(source: files); with frames: fitted it replaces the femoral fit. "
                          "Default: none.")
    insert_transform: list[list[float]] | None = Field(
        None, description="4 x 4 rigid transform from the insert file to the insert frame [m], "
                          "as femoral_transform. Default: none.")
    file_units: str = Field(
        "m", pattern="^(m|mm)$", description="Length unit of the STL files (source: files).")
    distance_tolerance_m: float = Field(
        DEFAULT_TOLERANCE, gt=0,
        description="Interpolation error allowed across a kink (a facet edge) of the femoral "
                    "component's distance grid (source: files) [m]. The default keeps the JW "
                    "and DM femurs within 5 um of the exact distance in the band; a larger one "
                    "fills the grid faster in the first cycle and errs more (docs/implants.md, "
                    "'Accuracy of the distance grid').")
    femoral_alignment: dict[str, float] = Field(
        default_factory=dict,
        description="Alignment error of the femoral component on its mount (seed 004 table 1), "
                    "by DOF name of cosim.core.frames.POSE_DOFS: flexion, adduction, internal "
                    "[rad]; anterior, superior, lateral [m]; the pose of the component frame in "
                    "its nominal place. Used by the simulator drivers (relative to the rig's FE "
                    "axis) and by the msk model (in the femoral bone frame). Default: none "
                    "(aligned, all 0).")
    insert_alignment: dict[str, float] = Field(
        default_factory=dict,
        description="Alignment error of the insert on the tray / tibia, same names and units "
                    "(e.g. {flexion: 0.0087} is 0.5 deg of tilt, {adduction: ...} varus-valgus). "
                    "Used by the simulator drivers (relative to the rig's IE axis) and the msk "
                    "model. Default: none (aligned).")

    neutral_pose: dict[str, float] = Field(
        default_factory=dict,
        description="The implant's neutral pose (the femur on the insert: spring centres of "
                    "the simulator drivers, first guess of the pose solves, secondary DOFs of "
                    "a rigid knee) by DOF name of cosim.core.frames.POSE_DOFS [rad, m], in "
                    "the right-knee form cosim computes in; the DOFs given replace the "
                    "implant's own (full extension, touching both compartments), the others "
                    "are kept. Rotations within +-90 deg, translations within +-0.1 m. "
                    "Default: none.")

    @field_validator("femoral_alignment", "insert_alignment")
    @classmethod
    def _alignment(cls, v):
        dofs = POSE_DOFS
        unknown = sorted(set(v) - set(dofs))
        if unknown:
            raise ValueError(f"unknown DOF name(s) {', '.join(unknown)}; allowed: "
                             f"{', '.join(dofs)}")
        return v  # (finite: checked for every options mapping by _Section)

    @field_validator("neutral_pose")
    @classmethod
    def _neutral_pose(cls, v):
        unknown = sorted(set(v) - set(POSE_DOFS))
        if unknown:
            raise ValueError(f"unknown DOF name(s) {', '.join(unknown)}; allowed: "
                             f"{', '.join(POSE_DOFS)}")
        for name, value in v.items():
            limit, unit = (math.pi / 2, "rad") if name in POSE_DOFS[:3] else (0.1, "m")
            if not abs(value) <= limit:
                raise ValueError(f"{name}: {value!r} {unit} is outside +-{limit:.4g} {unit}")
        return v

    def alignment_vectors(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(femoral, insert) alignment 6-vectors in POSE_DOFS order [rad, m]."""
        dofs = POSE_DOFS
        return tuple(tuple(float(a.get(d, 0.0)) for d in dofs)
                     for a in (self.femoral_alignment, self.insert_alignment))

    @model_validator(mode="after")
    def _files_given(self):
        if self.source is ImplantSource.FILES and (self.femoral_path is None
                                                   or self.insert_path is None):
            raise ValueError("source 'files' needs femoral_path and insert_path")
        if self.side == "auto" and (self.source is not ImplantSource.FILES
                                    or self.frames != "fitted"):
            raise ValueError("side 'auto' needs source 'files' and frames 'fitted'")
        if self.femoral_origin != "posterior_condyles" and self.frames != "fitted":
            raise ValueError("femoral_origin needs frames 'fitted'")
        return self


class SubjectConfig(_Section):
    """The subject and gait trial that drive the musculoskeletal load source (load.source: msk)."""

    trial_source: TrialSource = Field(
        TrialSource.GENERIC,
        description="'generic' (cosim.msk.trials.generic_gait, built in), 'grand_challenge' (a "
                    "trial "
                    "of the Grand Challenge data in data_dir: subjects PS, DM, JW) or 'opensim' "
                    "(your own files: ik_model_path or model with markers_path, or ik_path; "
                    "grf_path and external_loads_path).")
    subject: str = Field("PS", description="Grand Challenge subject: PS (instrumented LEFT "
                         "knee), DM (RIGHT), JW (RIGHT) (grand_challenge).")
    trial: str = Field("ss1", description="Trial of the subject, e.g. ss1 for PS, og1 for DM, "
                       "og3 for JW (grand_challenge).")
    data_dir: Path | None = Field(
        None, description="Reference data directory; default: the COSIM_DATA_DIR environment "
                          "variable or the --data-dir option. Relative to the config file.")
    body_mass_kg: float = Field(75.0, gt=0, le=400, description="Body mass of the subject [kg] "
                                "(generic, opensim).")
    n_frames: int = Field(101, ge=11, le=2001, description="Frames of the gait cycle the trial "
                          "is resampled to.")
    model: Path | None = Field(
        None, description="The subject's scaled OpenSim model (.osim): its muscles (paths, "
                          "cylinder / sphere wraps, F0, fibre and tendon slack lengths, "
                          "pennation) replace the generic ones and its segment lengths and hip "
                          "centre scale the model (cosim.msk.osim.muscles). Relative to the "
                          "config file. Default: none (the generic muscles).")
    scale_setup_path: Path | None = Field(
        None, description="OpenSim ScaleTool setup .xml: subject.model (then a generic model) "
                          "is scaled by its measurements from its static marker file (relative "
                          "to the setup; lab_frame) and its mass, written to "
                          "DIR/subject/<model>_scaled.osim and used as the subject model "
                          "(orchestrator.subject_model). Relative to the config file. Default: "
                          "none (subject.model as it is).")

    static_trial_path: Path | None = Field(
        None, description="Static marker trial (.trc, lab y up) of the subject: the knee "
                          "centre's offset from the hip-ankle line of the trial's leg "
                          "(cosim.msk.subject.alignment.static_alignment; Harrington 2007 hip "
                          "centres, "
                          "epicondyle and malleolus midpoints) moves the model's knee "
                          "(knee_frontal_offset_m, docs/msk.md) unless load.driver_options "
                          "gives it. Relative to the config file. Default: none (the model's "
                          "straight leg).")
    ik_model_path: Path | None = Field(
        None, description="OpenSim model .osim with the marker set that marker IK solves "
                          "(opensim with markers_path). Default: subject.model.")
    markers_path: Path | None = Field(None, description="Markers .trc or .c3d, solved by marker "
                                      "IK on ik_model_path (opensim).")
    ik_path: Path | None = Field(None, description="Inverse-kinematics .mot instead of markers "
                                 "(opensim).")
    grf_path: Path | None = Field(None, description="Ground reactions .mot / .sto (opensim; "
                                  "omit with a .c3d markers_path to use its force plates).")
    external_loads_path: Path | None = Field(None, description="ExternalLoads .xml naming the "
                                             "body each plate of grf_path loads (opensim).")
    lab_frame: LabFrame = Field(LabFrame.Y_UP, description="Lab frame of the marker / C3D "
                                "files: y_up (OpenSim) or z_up (opensim).")
    ik_hold: list[str] = Field(default_factory=list, description="Model coordinates held at "
                               "their defaults during marker IK, e.g. the secondary knee "
                               "coordinates of a 6-DOF knee (opensim).")
    coordinate_map: dict[str, str] = Field(
        default_factory=dict, description="Trial coordinate name -> model coordinate name "
        "(leading '-' negates), for models not named like Rajagopal / gait2392 (opensim).")
    knee_flexion_negative: bool = Field(False, description="The IK file's knee_angle is "
                                        "negative in flexion (gait2392) (opensim with ik_path).")

    @model_validator(mode="after")
    def _opensim_files(self):
        if self.scale_setup_path is not None and self.model is None:
            raise ValueError("scale_setup_path needs model (the generic .osim to scale)")
        if self.trial_source is TrialSource.OPENSIM:
            if (self.ik_path is None) == (self.markers_path is None):
                raise ValueError("trial_source 'opensim' needs exactly one of ik_path and "
                                 "markers_path")
            if self.markers_path is not None and self.ik_model_path is None \
                    and self.model is None:
                raise ValueError("markers_path needs ik_model_path or model (the .osim for "
                                 "marker IK)")
            if (self.grf_path is None) != (self.external_loads_path is None):
                raise ValueError("grf_path and external_loads_path go together")
            if self.grf_path is None and (self.ik_path is not None or str(
                    self.markers_path).lower().endswith(".trc")):
                raise ValueError("without grf_path the force plates come from a .c3d "
                                 "markers_path")
        return self


class LoadConfig(_Section):
    """The load source: what gives the contact stage its boundary conditions each cycle."""

    source: LoadSource = Field(
        LoadSource.ISO14243_1,
        description="iso14243_1 (force control), iso14243_3 (displacement control), activity, "
                    "csv (contact drivers) or msk (musculoskeletal model + subject).")
    activity: Activity = Field(Activity.GAIT, description="Activity of source 'activity' "
                               "(cosim.contact.Activity): gait, stair_ascent, stair_descent or "
                               "squat.")
    csv_path: Path | None = Field(None, description="Input table for source 'csv', relative to "
                                  "the config file.")
    n_frames: int = Field(101, ge=11, le=2001,
                          description="Frames per cycle of the simulator drivers.")
    driver_options: dict[str, float | int | bool | str | dict[str, float]] = Field(
        default_factory=dict,
        description="Options of the load source by field name of its options type "
                    "(orchestrator.load_sources.LOAD_SOURCES: cosim.contact Iso14243_1Options, "
                    "Iso14243_3Options, ActivityOptions, CsvOptions; cosim.msk MskSettings for "
                    "source msk), SI units; checked when the config is read. Default: none "
                    "(the driver's own defaults).")
    knee: KneeModel = Field(
        KneeModel.RIGID,
        description="Knee of source msk: 'rigid' (secondary DOFs at the implant's neutral pose, "
                    "so the loads do not depend on wear) or 'fdk' (force-dependent kinematics: "
                    "the five secondary tibiofemoral DOFs solved against ligaments and the "
                    "contact on the current, worn insert — the coupling of the reference study).")
    fdk_options: dict[str, float | int | bool | str | dict[str, float]] = Field(
        default_factory=dict,
        description="FdkSettings fields (tolerances, iteration limits, regularisation) for "
                    "knee 'fdk', by name. Default: none.")
    patella: PatellaModel = Field(
        PatellaModel.HELD,
        description="Patella of knee 'fdk': 'held' (kinematic track, quadriceps as a pulley) or "
                    "'free' (the 11-DOF knee: the five patellofemoral DOFs solved on an "
                    "inextensible patellar tendon against the dome button on the trochlear "
                    "groove of cosim.msk.fdk.patellar_geometry; parametric implants only; about "
                    "4 times the CPU per cycle of the held track: measured in docs/fdk.md). "
                    "Default: held.")

    @model_validator(mode="after")
    def _csv_given(self):
        if self.source is LoadSource.CSV and self.csv_path is None:
            raise ValueError("source 'csv' needs csv_path")
        if self.patella is PatellaModel.FREE and self.knee is not KneeModel.FDK:
            raise ValueError("patella 'free' needs knee 'fdk'")
        return self


class ContactConfig(_Section):
    """Elastic-foundation contact (seed 001 eq. 1)."""

    law: ContactLaw = Field(ContactLaw.LINEAR, description="Elastic-foundation law "
                            "(cosim.contact.ContactLaw): 'linear' or 'log'.")
    elastic_modulus_Pa: float = Field(463e6, ge=1e6, le=1e12,
                                      description="UHMWPE Young's modulus [Pa], 1 MPa to 1 TPa.")
    poisson_ratio: float = Field(0.46, ge=0, lt=0.5, description="UHMWPE Poisson ratio [-].")
    friction_coefficient: float = Field(0.04, ge=0, le=1, description="Friction coefficient "
                                        "UHMWPE on CoCr [-].")
    options: dict[str, float | int | bool | str | dict[str, float]] = Field(
        default_factory=dict,
        description="Other ContactSettings fields (tolerances, iteration limits) by name. "
                    "Default: none.")


class WearConfig(_Section):
    """Wear law, constants and creep (seed 000 eqs. 2 and 4)."""

    law: WearLaw = Field(WearLaw.CROSS_SHEAR_AREA,
                         description="Wear law (cosim.wear.WearLaw): 'archard', "
                                     "'archard_sarkar' or 'cross_shear_area'.")
    creep: bool = Field(True, description="Add creep (seed 000 eq. 4) to the surface update.")
    gait_frequency_Hz: float = Field(1.0, gt=0, le=10, description="Cycles per second, for the "
                                     "creep time [Hz].")
    options: dict[str, float | int | bool | str | dict[str, float]] = Field(
        default_factory=dict,
        description="Other WearSettings fields by name, SI units, e.g. archard_k_m3_per_Nm, "
                    "area_law: {a, b, c}, creep_constants: {c0_per_MPa, ...}, cross_shear: "
                    "work_components | projected_sliding. Default: none (the wear stage's "
                    "documented defaults).")


class ScheduleConfig(_Section):
    """Epoch boundaries in gait cycles. Either an explicit list or the generated form:
    ``initial_epochs_cycles`` from 0, then ``step_cycles`` epochs, the last clipped at
    ``end_cycles``. Default (the reference study): 0, 0.5, 1, 3, 5, ..., 29, 30 Mc."""

    boundaries_cycles: list[float] | None = Field(
        None, description="Explicit epoch boundaries [cycles], starting at 0, increasing. "
                          "Overrides the generated form.")
    initial_epochs_cycles: list[float] = Field(
        default_factory=lambda: [0.5e6, 0.5e6],
        description="Lengths of the first epochs [cycles]. Default [0.5e6, 0.5e6].")
    step_cycles: float = Field(2e6, gt=0, description="Length of the later epochs [cycles].")
    end_cycles: float = Field(30e6, gt=0, description="Total number of cycles.")
    change_tolerance: float | None = Field(
        None, gt=0, le=1,
        description="Error-controlled epochs: after the initial epochs, each epoch's length is "
                    "chosen so that the per-node wear per cycle changes by about this fraction "
                    "across it; with wear_substep_cycles, the change the new loads make on the "
                    "epoch-start surface (orchestrator.schedule.AdaptiveEpochs; step_cycles is "
                    "then unused). Default: none (the fixed schedule).")
    change_measure: ChangeMeasure = Field(
        ChangeMeasure.NODE_WEAR,
        description="What change_tolerance bounds: node_wear, the area-weighted node-wise "
                    "relative change of the wear per cycle; compartment_volume, the relative "
                    "change of the medial and lateral wear volume per cycle, without the "
                    "node-wise measure's edge-flicker floor under FDK loads "
                    "(orchestrator.schedule; docs/wear.md). Default: node_wear.")
    wear_substep_cycles: float | None = Field(
        None, gt=0,
        description="Longest wear sub-step [cycles]: each epoch's loads are computed once and "
                    "its cycles are split into equal sub-steps of at most this length, each a "
                    "contact cycle on the current surface, its wear and the surface update. "
                    "Default: none (one contact cycle per epoch).")
    creep_substeps_per_decade: float | None = Field(
        None, gt=0,
        description="Creep sub-steps: each epoch is also split at cycle counts log-spaced this "
                    "many per decade from the creep onset (seed 000 eq. 4 grows with log time), "
                    "each sub-step a contact cycle on the current surface under the epoch's "
                    "loads, so that no step creeps deeper than the contact's elastic approach "
                    "(docs/wear.md). Default: none.")
    min_epoch_cycles: float = Field(1e5, gt=0, description="Shortest error-controlled epoch "
                                    "[cycles].")
    max_epoch_cycles: float = Field(5e6, gt=0, description="Longest error-controlled epoch "
                                    "[cycles].")

    @field_validator("boundaries_cycles")
    @classmethod
    def _increasing(cls, v):
        if v is None:
            return v
        if len(v) < 2 or v[0] != 0 or any(b <= a for a, b in zip(v, v[1:], strict=False)):
            raise ValueError("must start at 0 and increase strictly, at least 2 values")
        return v

    @model_validator(mode="after")
    def _adaptive(self):
        if self.change_tolerance is not None:
            if self.boundaries_cycles is not None:
                raise ValueError("give either boundaries_cycles or change_tolerance")
            if self.min_epoch_cycles > self.max_epoch_cycles:
                raise ValueError("min_epoch_cycles must not exceed max_epoch_cycles")
        return self

    @field_validator("initial_epochs_cycles")
    @classmethod
    def _positive(cls, v):
        if any(x <= 0 for x in v):
            raise ValueError("epoch lengths must be positive")
        return v

    @model_validator(mode="after")
    def _not_too_many(self):
        n = n_epochs(self.initial_epochs_cycles, self.step_cycles, self.end_cycles,
                     self.boundaries_cycles)
        if n > MAX_EPOCHS:
            raise ValueError(f"{n:.3g} epochs, more than the {MAX_EPOCHS} allowed: choose a "
                             "larger step_cycles (or fewer boundaries_cycles)")
        return self


class ConvergenceConfig(_Section):
    """How many frames of a cycle each solving stage (the contact pose solve, and the msk / FDK
    knee of an msk load source) may leave unconverged before the study stops with an error naming
    the epoch, arm, frames and residuals (the finished epochs stay stored; continue with --resume
    after changing these fields). Stance frames carry the load that wears the insert: none may
    fail by default; a few lightly loaded swing frames may."""

    stance_end_fraction: float = Field(
        0.6, gt=0, le=1, description="Cycle fraction where stance ends (toe-off, about 60 % of "
                                     "gait and of the ISO 14243 cycles); frames before it are "
                                     "stance, the others swing [-].")
    max_unconverged_stance_frames: int = Field(
        0, ge=0, description="Unconverged stance frames allowed per stage and epoch.")
    max_unconverged_swing_fraction: float = Field(
        0.1, ge=0, le=1, description="Share of the swing frames that may be unconverged per "
                                     "stage and epoch (0.1: 4 of the 41 swing frames of a "
                                     "101-frame cycle) [-].")


class OutputConfig(_Section):
    """What is written besides results.h5."""

    vtu: bool = Field(True, description="Write the insert with per-node fields per epoch as VTU "
                      "(meshio) plus a .pvd time series for ParaView.")
    node_history: bool = Field(False, description="Also store per-frame per-node pressure of "
                               "each epoch in results.h5 (large).")
    opensim: bool = Field(True, description="Write OpenSim files per epoch and arm: "
                          "opensim/<arm>_<epoch>_knee_forces.sto (medial, lateral, total, "
                          "patellofemoral and ligament forces [N]) and _knee_pose.mot of the "
                          "load source's cycle, and for a musculoskeletal cycle "
                          "_muscle_forces.sto [N] and _activations.sto [-].")


class StudyConfig(_Section):
    """One study: implant, subject, load source, contact, wear, schedule, arms, outputs, seed."""

    name: str = Field("study", description="Label of the study in reports.")
    seed: int = Field(0, ge=0, description="Seed of every random draw of the study.")
    implant: ImplantConfig = Field(default_factory=ImplantConfig, description="The implant.")
    subject: SubjectConfig = Field(default_factory=SubjectConfig, description="The subject.")
    load: LoadConfig = Field(default_factory=LoadConfig, description="The load source.")
    contact: ContactConfig = Field(default_factory=ContactConfig, description="Contact model.")
    wear: WearConfig = Field(default_factory=WearConfig, description="Wear model.")
    schedule: ScheduleConfig = Field(default_factory=ScheduleConfig, description="Epochs.")
    arms: list[Arm] = Field(default_factory=lambda: [Arm.COUPLED, Arm.FIXED],
                            description="Arms to run: coupled, fixed or both.")
    output: OutputConfig = Field(default_factory=OutputConfig, description="Outputs.")
    convergence: ConvergenceConfig = Field(default_factory=ConvergenceConfig,
                                           description="Unconverged frames allowed.")

    @field_validator("arms")
    @classmethod
    def _arms(cls, v):
        if not v or len(set(v)) != len(v):
            raise ValueError("give each arm once, at least one")
        return v

    def normalised(self) -> dict[str, Any]:
        """Plain JSON-able dict of every field (defaults included): what resume compares."""
        return json.loads(self.model_dump_json())


# ---------------------------------------------------------------------------------------------
class _StrictSafeLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses a key given twice in one mapping (PyYAML would silently
    keep the last one)."""

    def construct_mapping(self, node, deep=False):
        seen = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} given twice (first on line {seen[key]})",
                    key_node.start_mark)
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep)


def read_yaml(text: str, source: str = "<yaml>") -> Any:
    """Parse YAML text with the safe loader that refuses duplicate keys (study configs, sweep
    specifications and their base configs all use it).

    Raises
    ------
    InputError : naming ``source``: a syntax error or a key given twice.
    """
    try:
        return yaml.load(text, Loader=_StrictSafeLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as exc:
        raise InputError(f"not valid YAML: {exc}", source) from None


def _yaml_line(text: str, loc: tuple) -> int | None:
    """1-based line of the YAML node at ``loc`` (the deepest existing ancestor), or None."""
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return None
    line = None
    for key in loc:
        if node is None:
            break
        line = node.start_mark.line + 1
        if isinstance(node, yaml.MappingNode):
            match = [(k, v) for k, v in node.value if k.value == str(key)]
            if not match:
                return line
            line = match[0][0].start_mark.line + 1
            node = match[0][1]
        elif isinstance(node, yaml.SequenceNode) and isinstance(key, int) and key < len(node.value):
            node = node.value[key]
            line = node.start_mark.line + 1
        else:
            break
    return line


def _resolve_paths(config: StudyConfig, base: Path) -> StudyConfig:
    """Make relative paths absolute from ``base`` (the config file's folder)."""

    def fix(p):
        return None if p is None else (p if p.is_absolute() else (base / p).resolve())

    c = config.implant
    if c.paths_relative_to == "config":  # else resolved against the data directory at run time
        c = c.model_copy(update={"femoral_path": fix(c.femoral_path),
                                 "insert_path": fix(c.insert_path),
                                 "articular_paths": [fix(p) for p in c.articular_paths]})
    implant = c
    subject = config.subject.model_copy(update={
        k: fix(getattr(config.subject, k)) for k in ("data_dir", "model", "scale_setup_path",
                                                     "static_trial_path", "ik_model_path",
                                                     "markers_path", "ik_path", "grf_path",
                                                     "external_loads_path")})
    load = config.load.model_copy(update={"csv_path": fix(config.load.csv_path)})
    return config.model_copy(update={"implant": implant, "subject": subject, "load": load})


def _is_union_tag(part) -> bool:
    return part in ("float", "int", "bool", "str") or str(part).startswith("dict[")


def _union_collapsed(errors: list[dict]) -> list[dict]:
    """One error per option value of a union type (``float | int | bool | str | dict``): pydantic
    reports one per member; keep the most specific (deepest) and drop the member names."""
    best: dict[tuple, dict] = {}
    for err in errors:
        loc = tuple(p for p in err["loc"] if not _is_union_tag(p))
        if loc not in best or len(err["loc"]) > len(best[loc]["loc"]):
            best[loc] = err
    return [{**err, "loc": loc} for loc, err in best.items()
            if not any(other[:len(loc)] == loc and len(other) > len(loc) for other in best)]


def parse_config(text: str, source: str = "<config>", base: Path | None = None) -> StudyConfig:
    """Validate YAML text into a :class:`StudyConfig`.

    Parameters
    ----------
    text : YAML text (safe loader).
    source : file name used in error messages.
    base : folder that relative paths resolve from (default: the current folder).

    Raises
    ------
    InputError : YAML syntax error, or one line per bad field: ``file:line: path: problem``.
    """
    data = read_yaml(text, source)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise InputError("the top level must be a mapping of sections", source)
    try:
        config = StudyConfig.model_validate(data)
    except ValidationError as exc:
        lines = []
        for err in _union_collapsed(exc.errors()):
            loc = tuple(err["loc"])
            path = ".".join(str(p) for p in loc) or "(top level)"
            line = _yaml_line(text, loc)
            where = f"{source}:{line}" if line else source
            msg = err["msg"]
            if err["type"] == "extra_forbidden":
                parent = StudyConfig
                for p in loc[:-1]:
                    field = parent.model_fields.get(str(p))
                    ann = getattr(field, "annotation", None)
                    parent = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
                    if parent is None:
                        break
                allowed = sorted(parent.model_fields) if parent is not None else []
                msg = "unknown key" + (f"; allowed: {', '.join(allowed)}" if allowed else "")
            elif "input" in err and not isinstance(err["input"], dict | list):
                msg += f" (got {err['input']!r})"
            msg = msg.removeprefix("Value error, ")
            lines.append(f"{where}: {path}: {msg}")
        if len(lines) == 1:
            raise InputError(f"invalid configuration: {lines[0]}") from None
        raise InputError(f"invalid configuration ({len(lines)} problems):\n  "
                         + "\n  ".join(lines)) from None
    config = _resolve_paths(config, base or Path.cwd())
    _check_stage_options(config, text, source)
    return config


def _check_stage_options(config: StudyConfig, text: str, source: str) -> None:
    """Build the stages' typed options once (``orchestrator.stages.stage_options``) and the
    parametric design with its overrides, so that a bad option or design parameter is reported
    when the config is read: ``file:line: path: problem``."""
    from orchestrator.stages import implant_design, stage_options  # the stages import this

    try:
        stage_options(config)
        if config.implant.source is ImplantSource.PARAMETRIC:
            implant_design(config)
    except InputError as exc:
        path = exc.source or "(top level)"
        message = str(exc).removeprefix(f"{exc.source}: ") if exc.source else str(exc)
        line = _yaml_line(text, tuple(path.split(".")))
        where = f"{source}:{line}" if line else source
        raise InputError(f"invalid configuration: {where}: {path}: {message}") from None


def load_config(path: str | Path) -> tuple[StudyConfig, str]:
    """Read and validate a study file; returns the config and its text (stored with results)."""
    path = Path(path)
    text = read_text(path, "the config")
    return parse_config(text, str(path), path.resolve().parent), text


def read_text(path: Path, what: str) -> str:
    """The UTF-8 text of ``path``; an unreadable or non-UTF-8 file is an InputError naming it
    (``what`` says which file it is, e.g. "the config")."""
    try:
        return Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot read {what}: {exc.strerror}", str(path)) from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} is not UTF-8 text (byte {exc.object[exc.start]:#04x} at "
                         f"offset {exc.start})", str(path)) from None


def config_differences(a: dict, b: dict, prefix: str = "",
                       defaults: dict | None = None) -> list[str]:
    """Dotted paths where two normalised configs differ, with both values, e.g.
    ``wear.law: 'archard' != 'cross_shear_area'``.

    ``defaults``: the normalised default config; a key that ``a`` (a stored config, written
    before the key existed) lacks is no difference while ``b`` holds its default there.
    """
    out = []
    defaults = defaults if isinstance(defaults, dict) else {}
    for key in sorted(set(a) | set(b)):
        path = f"{prefix}{key}"
        va, vb = a.get(key, "<absent>"), b.get(key, "<absent>")
        if key not in a and key in defaults and vb == defaults[key]:
            continue
        if isinstance(va, dict) and isinstance(vb, dict):
            out.extend(config_differences(va, vb, path + ".", defaults.get(key)))
        elif va != vb:
            out.append(f"{path}: {va!r} != {vb!r}")
    return out


def describe_schema(model: type[BaseModel] = StudyConfig, prefix: str = "") -> list[tuple]:
    """Rows (dotted key, type, default, description) of every field, for the documentation."""
    rows = []
    for name, field in model.model_fields.items():
        ann = field.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            rows.extend(describe_schema(ann, f"{prefix}{name}."))
            continue
        default = field.get_default(call_default_factory=True)
        if isinstance(default, Enum):
            default = default.value
        if isinstance(default, list):
            default = [d.value if isinstance(d, Enum) else d for d in default]
        type_name = ann.__name__ if isinstance(ann, type) else str(ann).replace("typing.", "")
        if isinstance(ann, type) and issubclass(ann, Enum):
            type_name = " / ".join(repr(m.value) for m in ann)
        rows.append((f"{prefix}{name}", type_name, default, field.description or ""))
    return rows
