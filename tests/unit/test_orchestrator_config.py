"""Study config schema, safe loading, error messages, schedule and resume differences."""

import numpy as np
import pytest

from cosim.core.errors import InputError
from cosim.wear import WearLaw
from orchestrator.config import (
    Arm,
    LoadSource,
    StudyConfig,
    config_differences,
    describe_schema,
    load_config,
    parse_config,
)
from orchestrator.schedule import epoch_boundaries, epochs


def test_defaults_are_the_reference_study():
    c = parse_config("")
    assert c.arms == [Arm.COUPLED, Arm.FIXED]
    assert c.contact.elastic_modulus_Pa == 463e6 and c.contact.poisson_ratio == 0.46
    assert c.wear.law is WearLaw.CROSS_SHEAR_AREA
    assert c.load.source is LoadSource.ISO14243_1


def test_unknown_key_is_rejected_with_its_path_line_and_allowed_keys():
    text = "name: x\nwear:\n  law: archard\n  craep: true\n"
    with pytest.raises(InputError) as err:
        parse_config(text, "study.yaml")
    msg = str(err.value)
    assert "study.yaml:4: wear.craep: unknown key" in msg
    assert "creep" in msg and "gait_frequency_Hz" in msg


def test_bad_enum_value_lists_the_allowed_values():
    with pytest.raises(InputError) as err:
        parse_config("contact:\n  law: cubic\n", "s.yaml")
    msg = str(err.value)
    assert "s.yaml:2: contact.law" in msg and "'linear'" in msg and "'log'" in msg
    assert "cubic" in msg


def test_out_of_range_value_is_reported():
    with pytest.raises(InputError, match=r"contact.poisson_ratio: .*less than 0.5"):
        parse_config("contact: {poisson_ratio: 0.5}")


def test_safe_loader_refuses_python_objects():
    with pytest.raises(InputError, match="not valid YAML"):
        parse_config("name: !!python/object/apply:os.system ['echo hacked']")


def test_csv_source_needs_a_path_and_paths_resolve_from_the_config_folder(tmp_path):
    with pytest.raises(InputError, match="csv_path"):
        parse_config("load: {source: csv}")
    (tmp_path / "sub").mkdir()
    f = tmp_path / "sub" / "s.yaml"
    f.write_text("load: {source: csv, csv_path: table.csv}\n")
    config, text = load_config(f)
    assert config.load.csv_path == (tmp_path / "sub" / "table.csv").resolve()
    assert "table.csv" in text


def test_missing_config_file_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        load_config(tmp_path / "nope.yaml")


def test_config_differences_name_the_dotted_fields():
    a = parse_config("wear: {law: archard}").normalised()
    b = parse_config("wear: {law: archard_sarkar}\nseed: 3").normalised()
    diff = config_differences(a, b)
    assert diff == ["seed: 0 != 3", "wear.law: 'archard' != 'archard_sarkar'"]
    assert config_differences(a, a) == []


def test_a_key_added_since_the_stored_run_is_no_difference_at_its_default():
    """A results file written before ``implant.neutral_pose`` existed resumes while the key holds
    its default, and is refused once it is given another value."""
    defaults = StudyConfig().normalised()
    stored = parse_config("seed: 1").normalised()
    del stored["implant"]["neutral_pose"]
    now = parse_config("seed: 1").normalised()
    assert config_differences(stored, now, defaults=defaults) == []
    assert config_differences(stored, now) == ["implant.neutral_pose: '<absent>' != {}"]
    moved = parse_config("seed: 1\nimplant: {neutral_pose: {anterior: 0.001}}").normalised()
    assert config_differences(stored, moved, defaults=defaults) == [
        "implant.neutral_pose: '<absent>' != {'anterior': 0.001}"]


def test_every_field_is_described():
    rows = describe_schema()
    assert len(rows) > 30
    assert all(desc for _, _, _, desc in rows)
    keys = [k for k, *_ in rows]
    assert "contact.elastic_modulus_Pa" in keys and "schedule.step_cycles" in keys
    assert {"name", "seed", "implant", "subject", "load", "contact", "wear", "schedule", "arms",
            "output", "convergence"} <= set(StudyConfig.model_fields)


def test_reference_schedule():
    """0, 0.5, 1 Mc, then 2 Mc epochs with the last clipped at 30 Mc: 17 epochs."""
    b = epoch_boundaries()
    expected = np.r_[0, 0.5, 1, np.arange(3, 30, 2), 30] * 1e6
    np.testing.assert_array_equal(b, expected)
    eps = epochs(b)
    assert len(eps) == 17 and eps[-1].n_cycles == 1e6 and eps[3].label == "003"
    assert sum(e.n_cycles for e in eps) == 30e6


def test_schedule_variants():
    np.testing.assert_array_equal(epoch_boundaries((), 1e6, 2.5e6), [0, 1e6, 2e6, 2.5e6])
    np.testing.assert_array_equal(epoch_boundaries((3e6,), 1e6, 2e6), [0, 2e6])
    np.testing.assert_array_equal(epoch_boundaries(boundaries_cycles=[0, 5, 7]), [0, 5, 7])
    with pytest.raises(ValueError):
        epoch_boundaries(boundaries_cycles=[0, 5, 5])
    with pytest.raises(InputError, match="schedule.boundaries_cycles"):
        parse_config("schedule: {boundaries_cycles: [1, 2]}")


@pytest.mark.parametrize("name", ["demo", "demo_rigid", "iso14243_1", "zhang2018_ps"])
def test_shipped_configs_validate(name):
    from pathlib import Path

    config, _ = load_config(Path(__file__).parents[2] / "configs" / f"{name}.yaml")
    assert config.name == name
    if name == "zhang2018_ps":
        assert config.implant.side == "left" and config.implant.element_size_m == 1e-3
        assert config.load.source is LoadSource.MSK and config.schedule.end_cycles == 30e6
    if name.startswith("demo"):  # the shipped demo couples through the FDK knee; its twin is rigid
        assert config.load.knee.value == ("rigid" if name == "demo_rigid" else "fdk")


def test_converged_zhang_config_is_the_reference_study_on_a_finer_load_schedule():
    from pathlib import Path

    configs = Path(__file__).parents[2] / "configs"
    reference, _ = load_config(configs / "zhang2018_ps.yaml")
    converged, _ = load_config(configs / "zhang2018_ps_converged.yaml")
    a, b = reference.normalised(), converged.normalised()
    for key in ("name", "schedule"):
        a.pop(key), b.pop(key)
    assert a == b  # the same study but for its name and schedule
    s = converged.schedule
    bounds = epoch_boundaries(s.initial_epochs_cycles, s.step_cycles, s.end_cycles)
    np.testing.assert_allclose(np.diff(bounds), 2.5e5)  # loads renewed every 0.25 Mc
    assert s.wear_substep_cycles == 2.5e5 and s.creep_substeps_per_decade == 4.0


def test_every_key_is_documented():
    from pathlib import Path

    doc = (Path(__file__).parents[2] / "docs" / "configuration.md").read_text()
    missing = [k for k, *_ in describe_schema() if f"`{k}`" not in doc]
    assert missing == []


def test_a_key_given_twice_is_an_error():
    with pytest.raises(InputError, match=r"key 'law' given twice \(first on line 2\)"):
        parse_config("wear:\n  law: archard\n  law: archard_sarkar\n")


@pytest.mark.parametrize("initial, step, end", [((0.5e6, 0.5e6), 2e6, 30e6), ((), 1e6, 2.5e6),
                                                ((3e6,), 1e6, 2e6), ((0.5e6,) * 3, 2e6, 1e6),
                                                ((), 0.3e6, 3e6)])
def test_epochs_are_counted_without_building_them(initial, step, end):
    from orchestrator.schedule import n_epochs

    assert n_epochs(initial, step, end) == len(epoch_boundaries(initial, step, end)) - 1


def test_input_digest_names_changed_files_and_the_data_directory(tmp_path):
    from orchestrator.inputs import input_differences, input_digest

    (tmp_path / "fem.stl").write_bytes(b"femur")
    (tmp_path / "ins.stl").write_bytes(b"insert")
    files = parse_config("implant: {source: files, femoral_path: fem.stl, insert_path: ins.stl}",
                         base=tmp_path)
    stored = input_digest(files)
    assert sorted(stored["files"]) == ["implant.femoral_path", "implant.insert_path"]
    assert input_differences(stored, input_digest(files)) == []
    (tmp_path / "ins.stl").write_bytes(b"insert, edited")
    diff = input_differences(stored, input_digest(files))
    assert len(diff) == 1 and diff[0].startswith("implant.insert_path: the content of")
    trial = "load: {source: msk}\nsubject: {trial_source: grand_challenge, data_dir: %s}"
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, b = (input_digest(parse_config(trial % d, base=tmp_path)) for d in ("a", "b"))
    assert a["data_dir"] == str(tmp_path / "a") and "subject.trial (ik)" in a["files"]
    diff = input_differences(a, b)
    assert diff[0] == f"data directory: {tmp_path / 'a'} != {tmp_path / 'b'}"
    assert any(d.startswith("subject.trial (ik): ") for d in diff)
