"""The other-foot check of the trial loader (cosim.msk.trials.foot_contact) on synthetic trials:
plate outlines, the lab-to-ground fit, and frames flagged where a foreign marker stands on a
loaded plate."""

import numpy as np
import pytest

from cosim.core.errors import InputError
from cosim.core.frames import Side
from cosim.msk.trials.foot_contact import (
    ForeignContactRule,
    contact_spans,
    lab_to_ground,
    other_foot_on_plate,
    outline_contains,
    plate_of_points,
)
from cosim.msk.trials.readers.trc import MarkerData
from cosim.msk.trials.trial import COORDINATE_NAMES, GaitTrial

#: a 0.6 x 0.4 m plate, corners (x, y, z) in the ground frame (y up), surface at y = 0
PLATE = np.array([[0.0, 0.0, 0.0], [0.6, 0.0, 0.0], [0.6, 0.0, 0.4], [0.0, 0.0, 0.4]])
RATE = 120.0


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def test_outline_inside_outside_and_margin():
    """Points inside a rectangle, on either side of an edge, and within the grown margin; the
    corners' sense does not matter; NaN points are outside."""
    xz = PLATE[:, [0, 2]]
    pts = np.array([[0.3, 0.2], [0.61, 0.2], [-0.015, 0.2], [0.3, 0.43], [np.nan, 0.2]])
    np.testing.assert_array_equal(outline_contains(xz, pts), [True, False, False, False, False])
    np.testing.assert_array_equal(outline_contains(xz[::-1], pts), outline_contains(xz, pts))
    np.testing.assert_array_equal(outline_contains(xz, pts, 0.02), [True, True, True, False, False])
    with pytest.raises(InputError, match="enclosing an area"):
        outline_contains(np.zeros((4, 2)), pts)


def test_outline_is_invariant_under_rigid_motion():
    """Turning and shifting the plate and the points together changes no answer."""
    rng = np.random.default_rng(3)
    pts = rng.uniform(-0.2, 0.8, size=(500, 3))
    r, t = _rot_y(0.7), np.array([1.5, 0.0, -2.0])
    before = outline_contains(PLATE[:, [0, 2]], pts[:, [0, 2]], 0.01)
    after = outline_contains((PLATE @ r.T + t)[:, [0, 2]], (pts @ r.T + t)[:, [0, 2]], 0.01)
    np.testing.assert_array_equal(before, after)
    assert 0.2 < before.mean() < 0.5


def test_plate_of_points_picks_the_one_plate():
    plates = np.stack([PLATE, PLATE + [0.6, 0.0, 0.0]])
    assert plate_of_points(plates, np.array([[0.7, 0.0, 0.1], [1.1, 0.0, 0.3]])) == 1
    assert plate_of_points(plates, np.array([[0.3, 0.0, 0.1], [0.9, 0.0, 0.3]])) is None


def _markers(n, seed=0):
    rng = np.random.default_rng(seed)
    base = rng.uniform(-0.5, 0.5, size=(6, 3))
    walk = np.linspace(0.0, 1.2, n)[:, None, None] * [1.0, 0.0, 0.0]
    return {f"m{k}": base[k] + walk[:, 0] + 0.05 * np.sin(np.arange(n) / 7.0 + k)[:, None]
            for k in range(6)}


def test_lab_to_ground_recovers_rotation_translation_and_offset():
    """Ground markers = a known rigid motion of the lab markers, cut 9 frames later: the fit
    returns that motion and offset to round-off."""
    lab = _markers(150)
    r = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])  # z up, walking -x
    t = np.array([0.1, -0.006, 0.3])
    ground = {k: (v @ r.T + t)[9:139] for k, v in lab.items()}
    ground["m0"] = ground["m0"].copy()
    ground["m0"][5] = np.nan   # a gap does not matter
    fit_r, fit_t, off = lab_to_ground(MarkerData("lab", RATE, np.arange(150) / RATE, lab),
                                      MarkerData("g", RATE, np.arange(130) / RATE, ground))
    assert off == 9
    np.testing.assert_allclose(fit_r, r, atol=1e-10)
    np.testing.assert_allclose(fit_t, t, atol=1e-10)


def test_lab_to_ground_refuses_markers_that_do_not_superpose():
    lab = _markers(40)
    ground = _markers(40, seed=1)
    with pytest.raises(InputError, match="do not superpose"):
        lab_to_ground(MarkerData("lab", RATE, np.arange(40) / RATE, lab),
                      MarkerData("g", RATE, np.arange(40) / RATE, ground))


def _synthetic_other_foot(n=60, hi=30, unloaded=5):
    """A toe marker at rest 3 cm above the floor, 5 cm inside the plate, from the first frame
    to frame ``hi``; then it lifts off with 90 m/s^2 and swings on over the plate (up to
    3 m/s). A heel marker stays behind the plate. The plate carries 10 N over the first
    ``unloaded`` frames (below the 20 N threshold), 700 N after."""
    t = np.arange(n) / RATE
    tau = np.clip(t - t[hi], 0.0, None)
    toe = np.empty((n, 3))
    toe[:, 0] = 0.05 + np.where(tau < 3.0 / 90.0, 45.0 * tau ** 2,
                                0.05 + 3.0 * (tau - 3.0 / 90.0))
    toe[:, 1], toe[:, 2] = 0.03, 0.25
    heel = np.column_stack([np.full(n, -0.20), np.full(n, 0.06), np.full(n, 0.25)])
    fy = np.where(np.arange(n) < unloaded, 10.0, 700.0)
    return t, np.stack([toe, heel], axis=1), fy


def test_foreign_marker_over_a_plate_is_flagged_over_exactly_its_frames():
    """Flagged: the frames where the toe rests on the loaded plate, 5..30. At frame 30 the
    central difference sees a/4 dt = 0.19 m/s (still at rest), at 31 a dt = 0.75 m/s (lifting
    off, above the 0.5 m/s limit); the swing over the plate after it is not contact."""
    t, m, fy = _synthetic_other_foot()
    hits = other_foot_on_plate(t, m, fy, PLATE, 0.0)
    np.testing.assert_array_equal(np.flatnonzero(hits.any(axis=1)), np.arange(5, 31))
    assert not hits[:, 1].any()
    assert outline_contains(PLATE[:, [0, 2]], m[31:45, 0, [0, 2]]).all()  # swinging over it
    spans = contact_spans(t, hits, ("RToe", "RHeel"), "plate1", Side.RIGHT)
    assert len(spans) == 1 and spans[0].markers == ("RToe",) and spans[0].foot is Side.RIGHT
    assert spans[0].start_s == pytest.approx(t[5]) and spans[0].end_s == pytest.approx(t[30])


def test_clean_trial_unloaded_plate_and_raised_foot_are_not_flagged():
    t, m, fy = _synthetic_other_foot()
    clean = m.copy()
    clean[:, :, 0] -= 0.2            # the foot stays 15 cm behind the plate's edge
    assert not other_foot_on_plate(t, clean, fy, PLATE, 0.0).any()
    assert not other_foot_on_plate(t, m, np.zeros_like(fy), PLATE, 0.0).any()
    high = m.copy()
    high[:, :, 1] = 0.3              # at rest but 30 cm above the plate: not standing on it
    assert not other_foot_on_plate(t, high, fy, PLATE, 0.0).any()
    # a 4 cm margin reaches a toe 3.5 cm short of the edge, the default 2 cm does not
    near = m.copy()
    near[:, 0, 0] -= 0.085           # the toe 3.5 cm short of the edge
    assert not other_foot_on_plate(t, near, fy, PLATE, 0.0).any()
    assert other_foot_on_plate(t, near, fy, PLATE, 0.0, ForeignContactRule(margin_m=0.04)).any()


def test_rule_and_trial_field_validation():
    with pytest.raises(InputError, match="max_speed_mps"):
        ForeignContactRule(max_speed_mps=0.0)
    n = 5
    kw = dict(name="x", side=Side.LEFT, body_mass_kg=70.0, time_s=np.arange(n) * 0.01,
              coordinates={c: np.zeros(n) for c in COORDINATE_NAMES},
              grf_force_N=np.zeros((n, 3)), grf_point_m=np.zeros((n, 3)),
              grf_torque_Nm=np.zeros((n, 3)), gait_percent=np.linspace(0, 100, n))
    assert GaitTrial(**kw).own_grf.all()
    flag = np.array([True, True, False, False, False])
    g = GaitTrial(**kw, foreign_contact=flag)
    np.testing.assert_array_equal(g.own_grf, ~flag)
    with pytest.raises(InputError, match="foreign_contact"):
        GaitTrial(**kw, foreign_contact=np.zeros(4, dtype=bool))
