"""Grand Challenge PS trials through the loader, and the raw readers on the real files
(skipped without the reference data)."""

import logging
import sys

import numpy as np
import pytest

from cosim.core.errors import InputError
from cosim.core.frames import Side
from cosim.msk.trials.grand_challenge import (
    GrfFilter,
    HeelStrikeSource,
    grand_challenge_events,
    load_grand_challenge_trial,
    load_opensim_trial,
)
from cosim.msk.trials.readers import (
    applied_wrench,
    coordinates_in_si,
    read_c3d,
    read_etibia,
    read_external_loads,
    read_mot,
    read_trc,
)

TRIALS = ("ss1", "ss3", "ss8", "ss9", "ss11")


@pytest.fixture(scope="module")
def trials(data_dir):
    return {t: load_grand_challenge_trial(data_dir, "PS", t) for t in TRIALS}


def test_one_left_cycle_per_trial(trials, shared_file):
    for name, g in trials.items():
        assert g.side is Side.LEFT and g.body_mass_kg == 75.0 and g.n_frames == 101
        p, fy = g.gait_percent, g.grf_force_N[:, 1] / g.body_weight_N
        # double-hump stance with peaks near body weight, unloaded after toe-off (63-67 %)
        assert 1.0 < fy[p < 35].max() < 1.25 and 1.0 < fy[(p > 35) & (p < 62)].max() < 1.25
        assert np.all(g.grf_force_N[p >= 68] == 0) and np.all(fy[(p > 2) & (p < 60)] > 0.2)
        # centre of pressure travels forward (heel to toe) on the plate surface
        cop = g.grf_point_m
        assert cop[55, 0] - cop[3, 0] > 0.15 and np.ptp(cop[:62, 1]) < 1e-9
        assert np.all(g.grf_torque_Nm[:, [0, 2]] == pytest.approx(0, abs=1e-6))
        # first frame = first IK row (heel strike at the first sample), degrees -> rad
        ik = read_mot(shared_file(f"kneeloads/PS/ik/PS_ngait_og_{name}_kinematics.mot"))
        q = coordinates_in_si(ik, ["knee_angle_l", "pelvis_tx"])
        assert g.coordinates["knee_angle_l"][0] == pytest.approx(q["knee_angle_l"][0], abs=1e-12)
        assert g.coordinates["pelvis_tx"][0] == pytest.approx(q["pelvis_tx"][0], abs=1e-12)


def test_events_of_the_ps_trials(data_dir):
    """PS files start with the left foot loading plate 1 and end just before the next left
    strike: the first strike is the first sample, the second comes from the kinematics and
    lies at most ~5 % of a cycle after the data; toe-off at 63-67 % of the cycle."""
    for name in TRIALS:
        ev = grand_challenge_events(data_dir, "PS", name)
        cycle = ev.estimated_heel_strike_2_s - ev.heel_strike_1_s
        assert ev.source_1 is HeelStrikeSource.FIRST_SAMPLE and ev.heel_strike_1_s == 0.0
        assert ev.source_2 in (HeelStrikeSource.KINEMATIC, HeelStrikeSource.STEP_SYMMETRY)
        assert 1.0 < cycle < 1.2 and 0 <= ev.truncated_s < 0.055 * cycle
        assert 63.0 < ev.stance_percent < 67.0
        assert 0.02 < ev.contralateral_lag_s < 0.07


def test_filter_keeps_the_stance_impulse(data_dir, trials):
    """A zero-lag low-pass filter passes the low-frequency content: the vertical impulse of the
    stance changes by well under 1 %; switching the filter off changes the peak a little."""
    raw = load_grand_challenge_trial(data_dir, "PS", "ss1", n_frames=1001,
                                     grf_filter=GrfFilter(cutoff_Hz=None))
    filt = load_grand_challenge_trial(data_dir, "PS", "ss1", n_frames=1001)
    i_raw = np.trapezoid(raw.grf_force_N[:, 1], raw.time_s)
    i_f = np.trapezoid(filt.grf_force_N[:, 1], filt.time_s)
    assert abs(i_f - i_raw) / i_raw < 5e-3
    assert np.abs(filt.grf_force_N - raw.grf_force_N).max() < 0.1 * raw.body_weight_N
    assert 0.45 < i_raw / (raw.body_weight_N * (raw.time_s[-1] - raw.time_s[0])) < 0.6


def test_plate_assignment_comes_from_the_xml(shared_file):
    x = read_external_loads(shared_file("kneeloads/PS/grf/PS_ngait_og_ss3_External_Forces.xml"))
    assert [f.name for f in x.on_body("calcn_l")] == ["GRF1"] and not x.on_body("calcn_r")
    t = read_mot(shared_file("kneeloads/PS/grf/PS_ngait_og_ss3_kinetics.mot"))
    f, p, tq = applied_wrench(t, x.forces[0])
    assert f.shape == (t.n_rows, 3) and 800 < f[:, 1].max() < 900


def test_etibia_on_the_trial_gait_percent(data_dir, trials):
    e = read_etibia(data_dir, gait_percent=trials["ss1"].gait_percent)
    assert sorted(e) == ["PS_ngait_og_ss1", "PS_ngait_og_ss3", "PS_ngait_og_ss8"]
    for rec in e.values():
        bw = 75.0 * 9.80665
        assert rec.total_N.shape == (101,) and 1.8 < rec.total_N.max() / bw < 3.0
        # swing (75-90 %) carries far less than stance
        g = rec.gait_percent
        assert rec.total_N[(g > 75) & (g < 90)].max() < 0.5 * rec.total_N.max()


def test_loader_errors(data_dir):
    with pytest.raises(InputError, match=r"file not found.*|.*ss99_kinematics\.mot"):
        load_grand_challenge_trial(data_dir, "PS", "ss99")
    with pytest.raises(InputError, match="no heel strike"):
        load_grand_challenge_trial(data_dir, "PS", "ss1", threshold_N=5000.0)
    with pytest.raises(InputError, match="unknown subject"):
        load_grand_challenge_trial(data_dir, "XX", "ss1")


def test_c3d_markers_match_the_trc(shared_file):
    """The TRC is the C3D cut at OrigDataStartFrame (another lab frame): marker distances per
    frame agree to the TRC's printed precision."""
    pytest.importorskip("ezc3d", reason="needs the c3d extra: pip install -e '.[c3d]'")
    trc = read_trc(shared_file("kneeloads/PS/trc/PS_ngait_og_ss1.trc"))
    c3d = read_c3d(shared_file("kneeloads/PS/c3d/PS_ngait_og_ss1.c3d"))
    assert c3d.n_force_plates == 3 and c3d.analog_rate_Hz == 1200.0
    offset = 618 - c3d.first_frame   # OrigDataStartFrame of the TRC header
    d_trc = np.linalg.norm(trc.marker("LHeel") - trc.marker("LToe"), axis=1)
    cm = c3d.markers
    d_c3d = np.linalg.norm(cm.marker("LHeel") - cm.marker("LToe"), axis=1)
    np.testing.assert_allclose(d_trc, d_c3d[offset: offset + trc.n_frames], atol=1e-6)


def test_right_forefoot_on_plate_1_in_ss3_only(trials, shared_file):
    """On ss3 the right toe markers stand inside plate 1, the left foot's plate, from the left
    heel strike to the right toe-off (0-14 % of the cycle); the other PS trials are clean.
    Cross-check from the forces, which the flag does not use: on ss3 plate 1's centre of
    pressure lies 6-7 cm further back from the left heel marker at 4-12 % than on the clean
    trials (the right forefoot's load, 28 cm behind it), and plate 2, the right foot's own,
    unloads 36 ms before the right toe marker lifts off (2-9 ms on the others)."""
    pytest.importorskip("ezc3d", reason="needs the c3d extra: pip install -e '.[c3d]'")
    offsets, gaps = {}, {}
    for name, g in trials.items():
        assert g.foreign_contact is not None
        trc = read_trc(shared_file(f"kneeloads/PS/trc/PS_ngait_og_{name}.trc"))
        heel = np.interp(g.time_s, trc.time_s, trc.marker("LHeel")[:, 0])
        offsets[name] = float(np.mean(g.grf_point_m[4:13, 0] - heel[4:13]))
        kin = read_mot(shared_file(f"kneeloads/PS/grf/PS_ngait_og_{name}_kinetics.mot"))
        plate2 = kin.time_s[np.flatnonzero(kin.columns["2_ground_force_vy"] >= 20.0)[-1]]
        toe = trc.marker("RToe")[:, [0, 2]]
        speed = np.linalg.norm(np.gradient(toe, trc.time_s, axis=0), axis=1)
        lift = trc.time_s[np.flatnonzero((speed > 0.5) & (trc.time_s > 0.05))[0]]
        gaps[name] = float(lift - plate2)
        if name != "ss3":
            assert not g.foreign_contact.any() and g.foreign_contacts == ()
    g = trials["ss3"]
    np.testing.assert_array_equal(np.flatnonzero(g.foreign_contact), np.arange(15))
    (c,) = g.foreign_contacts
    assert c.plate == "GRF1" and c.foot is Side.RIGHT and "RToe" in c.markers
    assert c.start_s == 0.0 and 0.14 < c.end_s < 0.17
    assert np.all(g.own_grf[15:]) and "other foot on the plates: GRF1" in g.notes
    clean = [v for k, v in offsets.items() if k != "ss3"]
    assert min(clean) - offsets["ss3"] > 0.05
    assert gaps["ss3"] > 0.025 and max(v for k, v in gaps.items() if k != "ss3") < 0.015


def test_without_ezc3d_the_other_foot_is_not_checked(data_dir, monkeypatch, caplog):
    """Without the c3d extra the plates' outlines cannot be read: the trial loads, its
    ``foreign_contact`` is None (not checked, every frame counts as its own) and a warning
    says so."""
    monkeypatch.setitem(sys.modules, "ezc3d", None)
    with caplog.at_level(logging.WARNING):
        g = load_grand_challenge_trial(data_dir, "PS", "ss3")
    assert g.foreign_contact is None and g.own_grf.all()
    assert "needs the optional package ezc3d" in caplog.text


@pytest.mark.parametrize("side", [Side.RIGHT, Side.LEFT])
def test_opensim_trial_with_two_stances_on_the_plates(shared_file, side):
    """gait2392 subject01 (OpenSim example): each foot strikes a plate twice, so both heel
    strikes come from the force; the gait2392 knee angle (negative in flexion) is negated."""
    d = "gait2392_subject01/subject01_walk1"
    g = load_opensim_trial(shared_file(f"{d}_ik.mot"), shared_file(f"{d}_grf.mot"),
                           shared_file(f"{d}_grf.xml"), side, 72.6,
                           knee_flexion_negative=True)
    assert g.side is side and "(force_plate)" in g.notes and "truncated" not in g.notes
    knee = np.rad2deg(g.coordinates[f"knee_angle_{g.suffix}"])
    assert 60 < knee.max() < 80 and 60 < g.gait_percent[knee.argmax()] < 85
    fy = g.grf_force_N[:, 1] / g.body_weight_N
    p = g.gait_percent
    assert 1.0 < fy.max() < 1.3 and np.all(fy[(p > 66) & (p < 99)] == 0)
    assert fy[-1] * g.body_weight_N < 25.0   # the next strike: force at the threshold
    assert 1.1 < g.time_s[-1] - g.time_s[0] < 1.4
