"""Config fields of the seed-004 rig: implant.femoral_alignment / insert_alignment (both load
paths) and load.driver_options.rig / soft_tissue; validation, round trip, store round trip."""

import numpy as np
import pytest

from cosim.core.errors import InputError
from orchestrator.config import describe_schema, parse_config
from orchestrator.stages import build_stages

BASE = "implant: {element_size_m: 0.005%s}\nload: {n_frames: 11%s}\n"


def _config(implant: str = "", load: str = ""):
    return parse_config(BASE % (implant, load), "s.yaml")


def test_alignment_fields_round_trip_in_pose_dof_order():
    c = _config(", femoral_alignment: {internal: 0.01, anterior: 0.0005}, "
                "insert_alignment: {flexion: -0.02, lateral: 0.001}")
    fa, ia = c.implant.alignment_vectors()
    assert fa == (0.0, 0.0, 0.01, 0.0005, 0.0, 0.0)
    assert ia == (-0.02, 0.0, 0.0, 0.0, 0.0, 0.001)
    again = parse_config(__import__("yaml").safe_dump(c.normalised()))
    assert again.implant.alignment_vectors() == (fa, ia)
    assert _config().implant.alignment_vectors() == ((0.0,) * 6, (0.0,) * 6)
    keys = {row[0] for row in describe_schema()}
    assert {"implant.femoral_alignment", "implant.insert_alignment"} <= keys


@pytest.mark.parametrize("text, message", [
    (", femoral_alignment: {tilt: 0.01}", "unknown DOF name.*tilt"),
    (", insert_alignment: {flexion: .inf}", "must be finite: flexion"),
    (", insert_alignment: {adduction: .nan}", "must be finite: adduction"),
    (", insert_alignment: {adduction: one}", "insert_alignment.adduction"),
])
def test_bad_alignment_is_rejected_naming_the_field(text, message):
    with pytest.raises(InputError, match=message) as err:
        _config(text)
    assert "s.yaml:1" in str(err.value)


def test_simulator_path_gets_the_alignment_and_the_rig():
    s = build_stages(_config(", insert_alignment: {flexion: 0.0174533}",
                             ", driver_options: {soft_tissue: stanmore, "
                             "rig: {ie_axis_anterior_m: 0.005, spring_stiffness_N_per_m: 5000.0}}"))
    loading, cycle = s.loads(s.implant)
    assert cycle is None and loading.placed
    assert loading.spring_stiffness[3] == pytest.approx(4 * 5000.0)
    tilt = np.degrees(np.arctan2(loading.tray_M_insert[1, 0], loading.tray_M_insert[0, 0]))
    assert tilt == pytest.approx(1.0, rel=1e-5)
    assert loading.tray_M_insert[0, 3] == pytest.approx(-0.005)
    plain, _ = build_stages(_config()).loads(s.implant)
    assert not plain.placed


def test_alignment_is_refused_where_the_load_source_cannot_take_it():
    with pytest.raises(InputError, match="does not take a component alignment"):
        build_stages(parse_config("implant: {femoral_alignment: {flexion: 0.01}}\n"
                                  "load: {source: iso14243_3, n_frames: 11}\n"))
    with pytest.raises(InputError, match="implant.femoral_alignment"):
        build_stages(_config(load=", driver_options: {femoral_alignment: {flexion: 0.01}}"))
    with pytest.raises(InputError, match="unknown setting.*ie_axis"):
        s = build_stages(_config(load=", driver_options: {rig: {ie_axis: 0.01}}"))
        s.loads(s.implant)


def test_msk_path_gets_the_same_alignment(monkeypatch):
    """load.source msk: MskSettings.femoral_alignment / insert_alignment are the config's."""
    import orchestrator.load_sources as stages_module

    seen = []

    def fake_knee_cycle(trial, implant, settings):
        seen.append(settings)
        raise RuntimeError("stop after the call")

    monkeypatch.setattr(stages_module, "knee_cycle", fake_knee_cycle)
    s = build_stages(parse_config(
        "implant: {element_size_m: 0.005, femoral_alignment: {internal: 0.02},"
        " insert_alignment: {anterior: -0.001}}\nsubject: {n_frames: 11}\nload: {source: msk}\n"))
    with pytest.raises(RuntimeError, match="stop after the call"):
        s.loads(s.implant)
    assert seen[0].femoral_alignment == (0.0, 0.0, 0.02, 0.0, 0.0, 0.0)
    assert seen[0].insert_alignment == (0.0, 0.0, 0.0, -0.001, 0.0, 0.0)


def test_placed_loading_survives_the_store(tmp_path):
    """The fixed arm re-reads epoch 0's loading: its placements must come back."""
    import h5py

    from orchestrator.layout import write_record
    from orchestrator.store import read_knee_loading

    s = build_stages(_config(", femoral_alignment: {flexion: 0.01}",
                             ", driver_options: {rig: {}}"))
    loading, _ = s.loads(s.implant)
    with h5py.File(tmp_path / "x.h5", "w") as f:
        write_record(f.create_group("loading"), loading)
    with h5py.File(tmp_path / "x.h5", "r") as f:
        g = {k: v[...] for k, v in f["loading"].items()}
        g["@source"] = f["loading"].attrs["source"]
    back = read_knee_loading(g)
    assert np.array_equal(back.tray_M_insert, loading.tray_M_insert)
    assert np.array_equal(back.carriage_M_femoral, loading.carriage_M_femoral)
    assert back.source == loading.source
