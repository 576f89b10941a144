"""Grand Challenge DM and JW through marker IK, PS markers with their ExternalLoads, the JW
measured contact loads, PS scaling from its static trial, and the bad-input errors (skipped
without the reference data)."""

import numpy as np
import pytest

from cosim.core.errors import InputError
from cosim.core.frames import Side
from cosim.msk.osim.reader import read_osim
from cosim.msk.subject.scaling import scale_factors
from cosim.msk.trials.grand_challenge import HeelStrikeSource, load_grand_challenge_trial
from cosim.msk.trials.marker_trial import MarkerTrialFiles, load_marker_trial
from cosim.msk.trials.readers import read_mot, read_trc
from cosim.msk.trials.readers.contact_loads import read_contact_loads
from cosim.msk.trials.readers.scale_setup import read_scale_setup
from cosim.msk.trials.readers.storage import write_storage

PS = "kneeloads/PS/"


@pytest.fixture(scope="module")
def dm(data_dir):
    return load_grand_challenge_trial(data_dir, "DM", "og1")


@pytest.fixture(scope="module")
def jw(data_dir):
    return load_grand_challenge_trial(data_dir, "JW", "og3")


def test_dm_right_cycle_from_markers(dm):
    """One right cycle: plate FP1 strike to the next (kinematic) strike, stance ~60 %, the
    double-hump vertical force (DM walks slowly: 1.1 and 0.88 BW), knee flexion peaking at
    50-70 deg in swing."""
    assert dm.side is Side.RIGHT and dm.body_mass_kg == pytest.approx(69.98)
    p, fy = dm.gait_percent, dm.grf_force_N[:, 1] / dm.body_weight_N
    assert 1.0 < fy[p < 35].max() < 1.3 and 0.8 < fy[(p > 35) & (p < 60)].max() < 1.0
    assert np.all(fy[p > 66] == 0)
    knee = np.degrees(dm.coordinates["knee_angle_r"])
    assert 50 < knee[p > 62].max() < 70 and knee[p < 60].min() < 15
    assert "IK on DM.osim" in dm.notes and "381/381 frames converged" in dm.notes


def test_jw_right_cycle_from_c3d(jw):
    """C3D plates 2 and 3 under the right foot give the cycle; the body mass from one step of
    plate data (~66 kg); JW's markers placed on GC5.osim fit to ~1-2 cm."""
    assert jw.side is Side.RIGHT and 60 < jw.body_mass_kg < 72
    assert "plates ['plate2', 'plate3'] on the right foot" in jw.notes
    assert "(force_plate), toe-off" in jw.notes
    p, fy = jw.gait_percent, jw.grf_force_N[:, 1] / jw.body_weight_N
    assert 0.9 < fy[p < 35].max() < 1.3 and np.all(fy[(p > 68) & (p < 99)] == 0)
    knee = np.degrees(jw.coordinates["knee_angle_r"])
    assert 55 < knee[p > 62].max() < 80
    rms = float(jw.notes.split("RMS mean ")[1].split(" mm")[0])
    assert rms < 20.0


def test_other_foot_check_of_the_marker_trials(dm, jw):
    """JW's plates come from its C3D file (corners known): plates 2 and 3, the right foot's,
    are checked against the left foot's model markers and no frame is flagged. DM's plates
    come from an .sto table without plate geometry: not checked (None)."""
    assert jw.foreign_contact is not None and not jw.foreign_contact.any()
    assert "other foot on the plates: never" in jw.notes
    assert dm.foreign_contact is None and dm.own_grf.all()


def test_jw_measured_contact_loads(shared_file):
    """101 rows, compressive, total = medial + lateral, peak total ~ 2.4 BW of a 66 kg subject."""
    m, t = read_contact_loads(shared_file("kneeloads/JW/contact_loads/"
                                          "Contact Loads for JW ngait og3.xlsx"))
    assert len(t) == 101 and np.all(np.diff(t) > 0)
    assert m.total_N == pytest.approx(m.medial_N + m.lateral_N, abs=1e-6)
    assert 1400 < m.total_N.max() < 1700 and m.total_N.min() > 0


def test_ps_markers_with_external_loads_match_the_ik_loader(shared_file):
    """PS ss1 from its TRC through marker IK (plates checked under the left foot) gives the
    same events and ground reaction as the IK-table loader, and knee flexion within 2 deg."""
    files = MarkerTrialFiles(shared_file(PS + "model/GC5.osim"),
                             shared_file(PS + "trc/PS_ngait_og_ss1.trc"),
                             shared_file(PS + "grf/PS_ngait_og_ss1_kinetics.mot"),
                             shared_file(PS + "grf/PS_ngait_og_ss1_External_Forces.xml"))
    ours = load_marker_trial(files, Side.LEFT, 75.0, name="PS_ngait_og_ss1")
    ref = load_grand_challenge_trial(shared_file(PS).parents[1], "PS", "ss1")
    assert ours.time_s[0] == pytest.approx(ref.time_s[0], abs=1e-9)
    assert np.abs(ours.time_s[-1] - ref.time_s[-1]) < 0.02
    d = np.degrees(ours.coordinates["knee_angle_l"] - ref.coordinates["knee_angle_l"])
    assert np.sqrt(np.mean(d ** 2)) < 2.0


def test_ps_scaling_from_its_static_trial(shared_file):
    """GC5.osim was scaled to PS by OpenSim with SetupScaling.xml: the same measurements on
    the static trial give factors within 1 % of 1 for pelvis, legs and feet."""
    setup = read_scale_setup(shared_file(PS + "model/SetupScaling.xml"))
    assert setup.mass_kg == 75.0
    osim = read_osim(shared_file(PS + "model/GC5.osim"))
    static = read_trc(shared_file(PS + "model/Static_for_scaling.trc"))
    f = scale_factors(osim, static, setup.measurements, setup.time_range_s)
    for body in ("pelvis", "femur_l", "tibia_r", "calcn_l"):
        assert abs(f[body] - 1.0) < 0.01, body
    # the JW gait trial has no knee or ankle landmarks: the femur pair cannot be measured
    jw = read_trc(shared_file(PS + "trc/PS_ngait_og_ss1.trc"))
    with pytest.raises(InputError, match=r"PS_ngait_og_ss1\.trc.*'LKneeMedial'.*'femur'"):
        scale_factors(osim, jw, setup.measurements)


def test_bad_inputs_name_file_and_marker_or_plate(shared_file, tmp_path):
    gc5 = shared_file(PS + "model/GC5.osim")
    trc = shared_file(PS + "trc/PS_ngait_og_ss1.trc")
    mot = shared_file(PS + "grf/PS_ngait_og_ss1_kinetics.mot")
    xml = shared_file(PS + "grf/PS_ngait_og_ss1_External_Forces.xml")
    # a marker the marker map asks for is not in the trial
    mm = tmp_path / "map.yaml"
    mm.write_text("markers:\n  LHeel: {}\n  LToe: {}\n  LKneeMedial: {}\n")
    with pytest.raises(InputError, match=r"PS_ngait_og_ss1\.trc.*LKneeMedial"):
        load_marker_trial(MarkerTrialFiles(gc5, trc, mot, xml, marker_map=mm), Side.LEFT, 75.0)
    # the left foot's plate given to the right foot (PS's other plates load 'ground')
    text = xml.read_text()
    bad = tmp_path / "swapped.xml"
    bad.write_text(text.replace("calcn_l", "XX").replace("calcn_r", "calcn_l")
                   .replace("XX", "calcn_r"))
    with pytest.raises(InputError,
                       match=r"swapped\.xml \(plate 'GRF1' on calcn_r\).*not under the right"):
        load_marker_trial(MarkerTrialFiles(gc5, trc, mot, bad), Side.LEFT, 75.0)
    # the ground reaction ends before the left toe-off: no full gait cycle
    table = read_mot(mot)
    keep = table.time_s < 0.5
    short = write_storage(tmp_path / "short.mot", table.time_s[keep],
                          {k: v[keep] for k, v in table.columns.items()})
    with pytest.raises(InputError, match=r"short\.mot.*no toe-off"):
        load_marker_trial(MarkerTrialFiles(gc5, trc, short, xml), Side.LEFT, 75.0)


def test_jw_events_come_from_the_plates(jw):
    assert HeelStrikeSource.FORCE_PLATE.value in jw.notes
    assert jw.time_s[0] == pytest.approx(0.2573, abs=2e-3)
    assert jw.time_s[-1] == pytest.approx(1.3883, abs=2e-3)


def test_opensim_trial_source_and_side_check(data_dir):
    """configs/opensim_gait2392.yaml's files give the right cycle through the stage builder;
    a Grand Challenge subject with the implant on the wrong side is refused."""
    from pathlib import Path

    from orchestrator.config import TrialSource, load_config
    from orchestrator.stages import _trial

    config, _ = load_config(Path(__file__).parents[2] / "configs" / "opensim_gait2392.yaml")
    d = data_dir / "gait2392_subject01"
    subject = config.subject.model_copy(update={
        "ik_path": d / "subject01_walk1_ik.mot", "grf_path": d / "subject01_walk1_grf.mot",
        "external_loads_path": d / "subject01_walk1_grf.xml"})
    trial = _trial(config.model_copy(update={"subject": subject}), Side.RIGHT)
    assert trial.side is Side.RIGHT and trial.n_frames == 101 and trial.body_mass_kg == 72.6
    assert np.degrees(trial.coordinates["knee_angle_r"]).max() > 50   # flexion positive
    gc = config.model_copy(update={"subject": config.subject.model_copy(update={
        "trial_source": TrialSource.GRAND_CHALLENGE, "subject": "PS", "trial": "ss1",
        "data_dir": data_dir})})
    with pytest.raises(InputError, match="instrumented knee is left, the implant's is right"):
        _trial(gc, Side.RIGHT)


@pytest.mark.slow
def test_dm_study_runs_with_opensim_outputs(data_dir, tmp_path):
    """configs/dm_og1.yaml's subject (DM og1 through marker IK) drives a coupled + fixed study
    of two epochs; the OpenSim files of every epoch hold the stored knee forces. (The parametric
    implant stands in for DM's to keep it short; the full study on DM's meshes is in
    docs/msk-data.md.)"""
    from pathlib import Path

    from orchestrator.config import ImplantSource, load_config
    from orchestrator.store import read_epoch_group, read_knee_cycle
    from orchestrator.study import run_study

    config, text = load_config(Path(__file__).parents[2] / "configs" / "dm_og1.yaml")
    short = config.model_copy(update={
        "implant": config.implant.model_copy(update={"source": ImplantSource.PARAMETRIC,
                                                     "element_size_m": 0.003}),
        "subject": config.subject.model_copy(update={"data_dir": data_dir, "n_frames": 51}),
        "schedule": config.schedule.model_copy(update={"end_cycles": 1.0e6}),
        "output": config.output.model_copy(update={"opensim": True, "vtu": False})})
    results = run_study(short, text, tmp_path, progress=False)
    for arm in ("coupled", "fixed"):
        for epoch in (0, 1):
            stored = read_knee_cycle(read_epoch_group(results, arm, epoch)["msk"])
            sto = read_mot(tmp_path / "opensim" / f"{arm}_{epoch:03d}_knee_forces.sto")
            assert sto.columns["knee_force_total"] == pytest.approx(stored.force_total_N,
                                                                    rel=1e-8, abs=1e-6)
            assert stored.force_total_N.max() > 1.5 * 69.98 * 9.81



def test_c3d_plate_outlines_hold_their_centres_of_pressure(shared_file):
    """The plate outlines ``plates_from_c3d`` returns are the file's FORCE_PLATFORM:CORNERS (as
    ``read_c3d`` reads them) turned to the ground frame, and each loaded plate's centre of
    pressure (ezc3d's, from the analog channels) lies inside its own outline in that frame (JW
    og3, z-up lab turned to the walking direction)."""
    pytest.importorskip("ezc3d", reason="needs the c3d extra: pip install -e '.[c3d]'")
    from cosim.msk.trials.foot_contact import plate_of_points
    from cosim.msk.trials.plates import FootTracks, plates_from_c3d
    from cosim.msk.trials.readers.c3d import read_c3d
    from cosim.msk.trials.readers.markers import LAB_FRAMES, heading_rotation, read_markers

    path = shared_file("kneeloads/JW/gait/jw_ngait_og3.c3d")
    ground_r_lab = heading_rotation(read_markers(path, "z_up")) @ LAB_FRAMES["z_up"]
    feet = FootTracks("none", np.array([0.0, 10.0]), {s: np.zeros((2, 1, 3)) for s in "rl"})
    table, _, corners = plates_from_c3d(path, ground_r_lab, feet)
    np.testing.assert_allclose(corners, read_c3d(path).plate_corners_m @ ground_r_lab.T,
                               rtol=0, atol=1e-12)
    assert corners.shape == (3, 4, 3)
    for k in range(3):
        fy = table.columns[f"plate{k + 1}_vy"]
        loaded = fy >= 0.2 * fy.max()
        cop = np.stack([table.columns[f"plate{k + 1}_p{a}"][loaded] for a in "xyz"], axis=1)
        assert plate_of_points(corners, cop) == k
