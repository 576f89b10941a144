"""Config -> stage settings: enums, nested constants, design overrides, unknown names."""

import numpy as np
import pytest

from cosim.core.errors import InputError
from cosim.core.frames import Side
from orchestrator.config import parse_config
from orchestrator.stages import build_stages

BASE = "implant: {element_size_m: 0.005}\nload: {n_frames: 21}\n"


def test_settings_follow_the_config():
    from cosim.contact import ContactLaw
    from cosim.wear import CrossShearDefinition, WearLaw

    s = build_stages(parse_config(BASE + """
contact: {law: log, elastic_modulus_Pa: 5.0e8, options: {max_iterations: 7}}
wear:
  law: archard_sarkar
  creep: false
  gait_frequency_Hz: 0.5
  options: {cross_shear: projected_sliding, area_law: {a: 2.0e-9}, archard_k_m3_per_Nm: 1.0e-16}
"""))
    c, w = s.contact_settings, s.wear_settings
    assert c.law is ContactLaw.LOG and c.elastic_modulus_Pa == 5e8 and c.max_iterations == 7
    assert w.law is WearLaw.ARCHARD_SARKAR and w.creep is False and w.gait_frequency_Hz == 0.5
    assert w.cross_shear is CrossShearDefinition.PROJECTED_SLIDING
    assert w.area_law.a == 2e-9 and w.archard_k_m3_per_Nm == 1e-16


def test_unknown_stage_option_lists_the_allowed_names():
    with pytest.raises(InputError) as err:
        build_stages(parse_config(BASE + "contact: {options: {max_iteratons: 7}}\n"))
    assert "contact.options" in str(err.value) and "max_iterations" in str(err.value)
    with pytest.raises(InputError, match="not one of"):
        build_stages(parse_config(BASE + "wear: {options: {cross_shear: sideways}}\n"))


@pytest.mark.parametrize("options, message", [
    ("contact: {options: {max_iterations: many}}", "contact.options.max_iterations: must be an "
                                                   "integer (got 'many')"),
    ("contact: {options: {max_iterations: 7.5}}", "max_iterations: must be an integer"),
    ("contact: {options: {friction_in_equilibrium: 1}}", "must be true or false (got 1)"),
    ("wear: {options: {contact_pressure_Pa: low}}",
     "wear.options.contact_pressure_Pa: must be a number (got 'low')"),
])
def test_a_stage_option_of_the_wrong_type_is_named(options, message):
    with pytest.raises(InputError) as err:
        build_stages(parse_config(BASE + options + "\n"))
    assert message in str(err.value)


def test_design_overrides_change_only_the_named_parameters():
    from cosim.implant import DESIGNS

    s = build_stages(parse_config("""
load: {n_frames: 21}
implant:
  element_size_m: 0.005
  design: medial_pivot
  design_overrides: {min_thickness: 0.01, lateral: {coronal_conformity: 0.5}}
"""))
    d, preset = s.implant.design, DESIGNS["medial_pivot"]
    assert d.min_thickness == 0.01 and d.lateral.coronal_conformity == 0.5
    assert d.lateral.sagittal_conformity == preset.lateral.sagittal_conformity
    assert d.medial == preset.medial
    with pytest.raises(InputError, match=r"study.yaml:2: implant.design_overrides: unknown "
                                         r"parameter\(s\) thickness; allowed: .*min_thickness"):
        parse_config("implant:\n  design_overrides: {thickness: 1.0}\n", "study.yaml")
    with pytest.raises(InputError, match="study.yaml:1: implant.design: unknown design 'nope'"):
        parse_config("implant: {design: nope}\n", "study.yaml")


def test_driver_options_are_the_drivers_typed_options():
    """``load.driver_options`` becomes the driver's options dataclass when the config is read:
    a misspelt name or a value of the wrong type is an error naming file, line and path."""
    from cosim.contact import Iso14243_1Options

    implant = "implant: {element_size_m: 0.005}\n"
    s = build_stages(parse_config(implant + "load: {n_frames: 21, driver_options: "
                                            "{peak_axial_N: 1000.0}}\n"))
    assert s.loads.options == Iso14243_1Options(n_frames=21, peak_axial_N=1000.0)
    loading, cycle = s.loads(s.implant)
    assert cycle is None and loading.n_frames == 21
    assert -loading.generalised_force[:, 4].min() == pytest.approx(1000.0, rel=0.05)
    with pytest.raises(InputError, match=r"study.yaml:3: load.driver_options.peak_axial: "
                                         r"unknown setting\(s\) peak_axial; allowed: .*"
                                         r"peak_axial_N"):
        parse_config(implant + "load:\n  driver_options: {peak_axial: 1.0}\n", "study.yaml")
    with pytest.raises(InputError) as refused:  # the implant section gives the alignment
        parse_config(implant + "load:\n  driver_options: {peak_axial: 1.0}\n", "study.yaml")
    assert "peak_axial_N" in str(refused.value) and "alignment" not in str(refused.value)
    with pytest.raises(InputError, match=r"study.yaml:4: load.driver_options.soft_tissue: "
                                         r"'stanmoor' is not one of"):
        parse_config(implant + "load:\n  driver_options:\n    soft_tissue: stanmoor\n",
                     "study.yaml")


def test_fdk_knee_gets_the_contact_of_the_current_insert(monkeypatch):
    """knee 'fdk': the msk stage receives the contact (``InsertContact``) of the implant it is given
    (the worn one in later epochs), and the rigid knee receives no contact at all."""
    import orchestrator.load_sources as stages_module
    from cosim.contact import InsertContact

    seen = []

    def fake_fdk(trial, implant, contact, fdk_settings, settings, frames=None,
                 joint_line_y_m=None, patellofemoral=None, start_pose=None,
                 start_jacobian=None):
        seen.append((implant, contact, fdk_settings))
        raise RuntimeError("stop after the call")

    def fake_rigid(trial, implant, settings):
        seen.append((implant, None, None))
        raise RuntimeError("stop after the call")

    monkeypatch.setattr(stages_module, "fdk_trial", fake_fdk)
    monkeypatch.setattr(stages_module, "knee_cycle", fake_rigid)
    text = ("implant: {element_size_m: 0.005}\nsubject: {n_frames: 11}\n"
            "load: {source: msk, knee: %s}\n")
    given = []
    for knee in ("fdk", "rigid"):
        s = build_stages(parse_config(text % knee))
        worn = s.implant.with_insert(s.implant.insert.with_vertices(s.implant.insert.vertices))
        given.append(worn)
        with pytest.raises(RuntimeError, match="stop after the call"):
            s.loads(worn)
    (imp_fdk, contact_fdk, fdk_settings), (imp_rigid, contact_rigid, rigid_settings) = seen
    assert imp_fdk is given[0] and imp_rigid is given[1]
    assert contact_rigid is None and rigid_settings is None
    assert isinstance(contact_fdk, InsertContact) and contact_fdk.implant is given[0]
    assert fdk_settings is not None
    pose = np.array(imp_fdk.neutral_pose) - [0, 0, 0, 0, 1e-4, 0]  # pressed 0.1 mm
    assert contact_fdk(pose).force_total_N > 0


def test_free_patella_binds_the_patellofemoral_contact(monkeypatch):
    """load.patella 'free': the FDK knee gets ``evaluate_patellofemoral`` on the default button
    and fitted groove with the study's contact settings; 'held' (default) passes none."""
    import orchestrator.load_sources as stages_module
    from cosim.contact import evaluate_patellofemoral

    seen = []

    def fake_fdk(trial, implant, contact, fdk_settings, settings, frames=None,
                 joint_line_y_m=None, patellofemoral=None, start_pose=None,
                 start_jacobian=None):
        seen.append(patellofemoral)
        raise RuntimeError("stop after the call")

    monkeypatch.setattr(stages_module, "fdk_trial", fake_fdk)
    text = ("implant: {element_size_m: 0.005}\nsubject: {n_frames: 11}\n"
            "contact: {elastic_modulus_Pa: 600.0e6}\n"
            "load: {source: msk, knee: fdk%s}\n")
    for patella in (", patella: free", ""):
        s = build_stages(parse_config(text % patella))
        with pytest.raises(RuntimeError, match="stop after the call"):
            s.loads(s.implant)
    free, held = seen
    assert held is None
    assert free.func is evaluate_patellofemoral
    assert free.keywords["settings"].elastic_modulus_Pa == 600.0e6
    button, trochlea = free.args
    assert button.n_nodes > 0 and hasattr(trochlea, "signed_distance")


def test_free_patella_needs_the_fdk_knee_and_a_parametric_implant(tmp_path):
    with pytest.raises(InputError, match="patella 'free' needs knee 'fdk'"):
        parse_config("load: {source: msk, patella: free}\n")
    for name in ("f.stl", "i.stl"):
        (tmp_path / name).write_text("solid x\nendsolid x\n")
    text = (f"implant: {{source: files, femoral_path: {tmp_path / 'f.stl'}, "
            f"insert_path: {tmp_path / 'i.stl'}}}\n"
            "load: {source: msk, knee: fdk, patella: free}\n")
    from orchestrator.stages import _load_source, stage_options  # no STL is read

    config = parse_config(text)
    with pytest.raises(InputError, match="free patella needs a parametric implant"):
        _load_source(config, stage_options(config), Side.RIGHT)


def test_config_law_names_are_the_stage_enums():
    """``contact.law``, ``wear.law`` and ``load.activity`` are typed with the stages' own
    enums: every member a stage defines is a config value, and it reaches the stage's settings
    as that member."""
    from cosim.contact import Activity, ContactLaw
    from cosim.wear import WearLaw
    from orchestrator.config import ContactConfig, LoadConfig, WearConfig

    assert ContactConfig.model_fields["law"].annotation is ContactLaw
    assert WearConfig.model_fields["law"].annotation is WearLaw
    assert LoadConfig.model_fields["activity"].annotation is Activity
    for contact_law in ContactLaw:
        for wear_law in WearLaw:
            s = build_stages(parse_config(BASE + f"contact: {{law: {contact_law.value}}}\n"
                                                 f"wear: {{law: {wear_law.value}}}\n"))
            assert s.contact_settings.law is contact_law and s.wear_settings.law is wear_law
    with pytest.raises(InputError, match="wear.law: Input should be 'archard'"):
        parse_config("wear: {law: archard2}\n")


def test_every_load_source_is_a_driver_with_a_frozen_options_type():
    """The registry covers every ``load.source``; the simulator drivers share one signature."""
    import dataclasses
    import inspect

    from orchestrator.config import LoadSource
    from orchestrator.load_sources import LOAD_SOURCES

    assert set(LOAD_SOURCES) == set(LoadSource)
    for source, entry in LOAD_SOURCES.items():
        assert dataclasses.is_dataclass(entry.options_type), source
        assert entry.options_type.__dataclass_params__.frozen, source
        if source is not LoadSource.MSK:
            assert list(inspect.signature(entry.driver).parameters) == ["implant", "options"]


def test_config_values_fill_the_driver_options(tmp_path):
    """load.activity, load.n_frames and load.csv_path fill the options of those names; the
    restraint and the rig given by name and mapping arrive as typed objects."""
    from cosim.contact import (
        Activity,
        ActivityOptions,
        CsvOptions,
        SoftTissueModel,
        StanmoreRig,
        activity_loading,
    )

    s = build_stages(parse_config(
        "implant: {element_size_m: 0.005, insert_alignment: {flexion: 0.01}}\n"
        "load: {source: activity, activity: squat, n_frames: 11, driver_options: "
        "{soft_tissue: seed002, rig: {spring_offset_m: 0.03}, body_mass_kg: 80}}\n"))
    expected = ActivityOptions(activity=Activity.SQUAT, n_frames=11, body_mass_kg=80,
                               soft_tissue=SoftTissueModel.SEED002,
                               rig=StanmoreRig(spring_offset_m=0.03),
                               insert_alignment=(0.01, 0.0, 0.0, 0.0, 0.0, 0.0))
    assert s.loads.options == expected
    loading, _ = s.loads(s.implant)
    assert loading.source == "squat+rig" and loading.n_frames == 11
    assert np.array_equal(loading.generalised_force,
                          activity_loading(s.implant, expected).generalised_force)
    table = tmp_path / "t.csv"
    table.write_text("gait_percent,flexion_deg,axial_force_N,ap_force_N,ie_torque_Nm\n"
                     "0,0,500,0,0\n50,30,1500,0,0\n100,0,500,0,0\n")
    options = build_stages(parse_config(f"implant: {{element_size_m: 0.005}}\nload: "
                                        f"{{source: csv, csv_path: {table}}}\n")).loads.options
    assert options == CsvOptions(path=table)


def test_msk_soft_tissue_restraint_is_checked_when_the_config_is_read():
    """``load.driver_options.soft_tissue`` belongs to the rigid knee's contact hand-off: it
    arrives typed, and a typo and its use with the FDK knee (which balances its own ligaments)
    fail when the config is read."""
    from cosim.contact import SoftTissueModel
    from orchestrator.stages import stage_options

    rigid = "load: {source: msk, driver_options: {soft_tissue: %s}}\n"
    options = stage_options(parse_config(rigid % "stanmore")).load
    assert options.soft_tissue is SoftTissueModel.STANMORE
    with pytest.raises(InputError, match="soft_tissue"):
        parse_config(rigid % "stanmor")
    with pytest.raises(InputError, match="FDK knee balances its own ligaments"):
        parse_config("load: {source: msk, knee: fdk, driver_options: {soft_tissue: seed003}}\n")


def test_static_trial_moves_the_knee_by_the_subjects_frontal_offset(shared_file, tmp_path):
    """``subject.static_trial_path``: the msk settings get the knee's frontal offset of the
    trial's leg (PS's static trial, the instrumented left leg: about 1 cm medial of its
    hip-ankle line); a value
    in ``load.driver_options`` wins; a missing trial is named."""
    from cosim.msk.subject.alignment import static_alignment
    from cosim.msk.trials.readers.trc import read_trc
    from orchestrator.stages import _load_source, stage_options

    trc = shared_file("kneeloads/PS/model/Static_for_scaling.trc")
    expected = static_alignment(read_trc(trc), Side.LEFT).knee_offset_m
    assert 1e-3 < abs(expected) < 2e-2
    text = f"subject: {{static_trial_path: {trc}}}\nload: {{source: msk, n_frames: 21%s}}\n"
    config = parse_config(text % "")
    loads = _load_source(config, stage_options(config), Side.LEFT)
    assert loads.options.msk.knee_frontal_offset_m == expected
    given = parse_config(text % ", driver_options: {knee_frontal_offset_m: 0.004}")
    assert _load_source(given, stage_options(given),
                        Side.LEFT).options.msk.knee_frontal_offset_m == 0.004
    missing = parse_config(f"subject: {{static_trial_path: {tmp_path / 'no.trc'}}}\n"
                           "load: {source: msk}\n")
    with pytest.raises(InputError, match="subject.static_trial_path"):
        _load_source(missing, stage_options(missing), Side.LEFT)
