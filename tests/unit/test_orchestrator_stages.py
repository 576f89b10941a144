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
    with pytest.raises(InputError, match="unknown parameter"):
        build_stages(parse_config("implant: {design_overrides: {thickness: 1.0}}\n"))
    with pytest.raises(InputError, match="unknown design"):
        build_stages(parse_config("implant: {design: nope}\n"))


def test_driver_options_are_checked_against_the_driver_signature():
    implant = "implant: {element_size_m: 0.005}\n"
    s = build_stages(parse_config(implant + "load: {n_frames: 21, driver_options: "
                                            "{peak_axial_N: 1000.0}}\n"))
    loading, cycle = s.loads(s.implant)
    assert cycle is None and loading.n_frames == 21
    assert -loading.generalised_force[:, 4].min() == pytest.approx(1000.0, rel=0.05)
    bad = build_stages(parse_config(implant + "load: {driver_options: {peak_axial: 1.0}}\n"))
    with pytest.raises(InputError, match="peak_axial_N"):
        bad.loads(bad.implant)


def test_fdk_knee_gets_the_contact_of_the_current_insert(monkeypatch):
    """knee 'fdk': the msk stage receives the contact (``InsertContact``) of the implant it is given
    (the worn one in later epochs), and the rigid knee receives no contact at all."""
    import orchestrator.stages as stages_module
    from cosim.contact import InsertContact

    seen = []

    def fake_fdk(trial, implant, contact, fdk_settings, settings, frames=None,
                 joint_line_y_m=None, patellofemoral=None):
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
    import orchestrator.stages as stages_module
    from cosim.contact import evaluate_patellofemoral

    seen = []

    def fake_fdk(trial, implant, contact, fdk_settings, settings, frames=None,
                 joint_line_y_m=None, patellofemoral=None):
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
    from orchestrator.stages import _load_source  # the load source alone: no STL is read

    with pytest.raises(InputError, match="free patella needs a parametric implant"):
        _load_source(parse_config(text), None, Side.RIGHT)


def test_msk_soft_tissue_restraint_is_checked_when_the_stages_are_built():
    """``load.driver_options.soft_tissue`` belongs to the rigid knee's contact hand-off: a typo
    and its use with the FDK knee (which balances its own ligaments) fail before any epoch."""
    from orchestrator.stages import _load_source

    rigid = "load: {source: msk, driver_options: {soft_tissue: %s}}\n"
    assert callable(_load_source(parse_config(rigid % "stanmore"), None, Side.RIGHT))
    with pytest.raises(InputError, match="soft_tissue"):
        _load_source(parse_config(rigid % "stanmor"), None, Side.RIGHT)
    with pytest.raises(InputError, match="FDK knee balances its own ligaments"):
        _load_source(parse_config("load: {source: msk, knee: fdk, "
                                  "driver_options: {soft_tissue: seed003}}\n"), None, Side.RIGHT)
