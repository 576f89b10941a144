"""The seed-000 comparison (orchestrator.comparison) on the analytic sphere-on-slab study of
test_orchestrator_loop: the coupled arm keeps its indentation while the fixed arm's fades as the
slab wears, so coupled wears more and carries the higher peak pressure; the per-epoch quantities
agree with the store's summary and the report includes the comparison."""

import math
import shutil

import h5py
import numpy as np
import pytest
from test_orchestrator_loop import CONFIG, analytic_stages

from orchestrator.comparison import (
    CONTACT_FORCES,
    PAPER,
    comparison_rows,
    epoch_quantities,
    medial_share,
    write_comparison,
)
from orchestrator.comparison_figures import write_seed000_figures
from orchestrator.config import parse_config
from orchestrator.layout import epoch_path
from orchestrator.report import make_report
from orchestrator.store import read_summary
from orchestrator.study import run_study


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("comparison")
    return run_study(parse_config(CONFIG), CONFIG, out, progress=False, stages=analytic_stages())


def test_epoch_quantities_agree_with_the_summary(results):
    for arm in ("coupled", "fixed"):
        q, s = epoch_quantities(results, arm), read_summary(results, arm)
        assert [r["cycles_end"] for r in q] == list(s["cycles"][1:])
        np.testing.assert_allclose([r["wear_volume_mm3"] for r in q], s["wear_volume_mm3"][1:],
                                   rtol=1e-12)
        np.testing.assert_allclose([r["worn_area_mm2"] for r in q], s["worn_area_mm2"][1:],
                                   rtol=1e-12)
        with h5py.File(results, "r") as f:
            at_peak_load = [float(np.max(f[f"{epoch_path(arm, i)}/contact/"
                                           "pressure_at_peak_load_Pa"][...])) * 1e-6
                            for i in range(len(q))]
        np.testing.assert_allclose([r["max_contact_pressure_MPa"] for r in q], at_peak_load,
                                   rtol=1e-12)
        # the sphere's indentation is the same in every frame: the cycle's peak is there too
        np.testing.assert_allclose(at_peak_load, s["peak_pressure_MPa"][1:], rtol=1e-12)
        np.testing.assert_allclose([r["mean_cross_shear"] for r in q], s["mean_cross_shear"][1:],
                                   rtol=1e-12, atol=1e-15)
        # the sphere slides along x only, in a prescribed pose: no IE, AP range 6 mm
        assert all(r["ap_range_mm"] == pytest.approx(6.0, rel=1e-3) for r in q)
        assert all(r["external_rotation_peak_deg"] == 0.0 for r in q)


def test_max_contact_pressure_is_seed000s_at_the_frame_of_peak_load(results, tmp_path):
    """Seed 000 (§3.2) reads its maximum contact pressure off fig. 5, the pressure at the
    cycle's maximum load; a higher pressure at a lighter frame (the demo's pre-swing bridge
    of a worn groove) is the summary's cycle peak, not the comparison's quantity."""
    copy = tmp_path / "results.h5"
    shutil.copyfile(results, copy)
    with h5py.File(copy, "r+") as f:
        c = f[f"{epoch_path('coupled', 2)}/contact"]
        light = int(np.argmin(c["force_medial_N"][...] + c["force_lateral_N"][...]))
        assert light != int(c.attrs["peak_load_frame"])
        c["peak_pressure_Pa"][light] = 10.0 * np.max(c["peak_pressure_Pa"][...])
        expected = float(np.max(c["pressure_at_peak_load_Pa"][...])) * 1e-6
    q = epoch_quantities(copy, "coupled")[2]
    assert q["max_contact_pressure_MPa"] == pytest.approx(expected, rel=1e-12)
    assert epoch_quantities(results, "coupled")[2]["max_contact_pressure_MPa"] == q[
        "max_contact_pressure_MPa"]


def test_signs_of_the_analytic_study(results):
    rows = {(r["quantity"], r["measure"], r["paper_cycles"]): r for r in comparison_rows(results)}
    assert len(rows) == len(PAPER)
    wear = rows[("wear_volume_mm3", "value", 30e6)]
    assert wear["ours"] > 1.05 * wear["ours_fixed"] and wear["sign_agrees"] is True
    assert wear["ours_cycles"] == 7e6  # the study's last epoch end is nearest to 30 Mc
    pressure = rows[("max_contact_pressure_MPa", "coupled_vs_fixed_pct", 30e6)]
    assert pressure["ours"] > 0 and pressure["sign_agrees"] is True
    # the fixed arm's loads are those of epoch 0: no change of the musculoskeletal quantities;
    # the coupled arm's normal force is set by the indentation, kept constant: level (sign 0)
    ap = rows[("ap_range_mm", "change_pct", 30e6)]
    assert abs(ap["ours"]) < 0.5 and ap["ours_sign"] == 0 and ap["sign_agrees"] is None
    assert math.isnan(rows[("external_rotation_peak_deg", "change_pct", 30e6)]["ours"])


def test_report_includes_the_comparison(results, tmp_path):
    written = write_comparison(results, tmp_path)
    assert [p.name for p in written] == ["comparison.md", "comparison_epochs.csv",
                                         "comparison.png"]
    text = written[0].read_text()
    assert "404.4 / 380.9" in text and "| lateral_force_20pct_N |" in text
    lines = written[1].read_text().splitlines()
    assert len(lines) == 1 + 2 * 5
    names = [p.name for p in make_report(results.parent)]
    assert "comparison.md" in names and "comparison.png" in names


def test_changes_are_given_in_the_quantity_unit(results):
    """``ours_from`` / ``ours_to`` are the compared values themselves (first and nearest coupled
    epoch), and a contact-force change is signed against the cycle's peak total force."""
    coupled = epoch_quantities(results, "coupled")
    for r in comparison_rows(results):
        if r["measure"] != "change_pct":
            continue
        assert r["ours_from"] == coupled[0][r["quantity"]] or math.isnan(r["ours_from"])
        if r["quantity"] in CONTACT_FORCES and np.isfinite(r["ours_to"]):
            scale = max(abs(r["ours_from"]), coupled[0]["peak_total_force_N"])
            moved = 100 * abs(r["ours_to"] - r["ours_from"]) / scale
            assert (r["ours_sign"] == 0) == (moved < 0.5)
    mcl = [r for r in comparison_rows(results) if r["quantity"] == "mcl_stance_peak_N"]
    assert len(mcl) == 1 and math.isnan(mcl[0]["ours"])  # the analytic source has no ligaments


def test_seed000_figures(results, tmp_path):
    written = write_seed000_figures(results, tmp_path)
    assert [p.name for p in written] == [f"seed000_fig{i}.png" for i in (3, 4, 5, 6)]
    assert all(p.stat().st_size > 10_000 for p in written)


def test_medial_share_shift_is_the_hand_off_of_the_split(results):
    """The analytic load source has no cycle of its own: the stored one is the contact's solve
    of the arm's loads on the insert they were computed for, so the coupled arm reproduces its
    split exactly (shift 0), and so does the fixed arm's epoch 0; the fixed arm's later epochs
    compare the epoch-0 cycle with the contact on the worn slab. The share is the impulse
    ratio."""
    assert medial_share([1.0, 3.0], [1.0, 5.0]) == pytest.approx(0.4, rel=1e-15)
    assert math.isnan(medial_share([0.0], [0.0]))
    coupled = [r["medial_share_shift_pct"] for r in epoch_quantities(results, "coupled")]
    fixed = [r["medial_share_shift_pct"] for r in epoch_quantities(results, "fixed")]
    np.testing.assert_allclose(coupled, 0.0, atol=1e-9)
    assert fixed[0] == pytest.approx(0.0, abs=1e-9)
