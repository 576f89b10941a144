"""cosim.wear.metrics: the summary formulae against hand-computed answers."""

import numpy as np
import pytest

from cosim.core.tolerances import tol
from cosim.wear.metrics import (
    epoch_summary,
    gait_percent,
    max_depth_mm,
    mean_cross_shear,
    value_at_gait_percent,
    volume_mm3,
    wear_rate_mm3_per_Mc,
    window_max,
    worn_area_mm2,
)
from orchestrator.store import SUMMARY_COLUMNS


def test_cross_shear_is_weighted_by_frictional_work():
    """Nodes with CS 0.1 and 0.4 doing work 3 J and 1 J: (0.3 + 0.4) / 4 = 0.175; a node
    without work does not count; no work at all gives 0."""
    assert mean_cross_shear(np.array([0.1, 0.4, 0.5]), np.array([3.0, 1.0, 0.0])) == \
        pytest.approx(0.175, rel=1e-15)
    assert mean_cross_shear(np.array([0.3, 0.2]), np.zeros(2)) == 0.0


def test_worn_area_volume_and_depth_in_report_units():
    """Areas 1, 2, 3 mm² with depths 0, 2 tol.worn_depth, 1 µm: worn area 5 mm², volume
    Σ δ A, largest depth 1 µm = 1e-3 mm."""
    areas = np.array([1e-6, 2e-6, 3e-6])
    depth = np.array([0.0, 2 * tol.worn_depth, 1e-6])
    assert worn_area_mm2(depth, areas) == pytest.approx(5.0, rel=1e-12)
    assert volume_mm3(depth, areas) == pytest.approx(
        (2e-6 * 2 * tol.worn_depth + 3e-6 * 1e-6) * 1e9, rel=1e-12)
    assert max_depth_mm(depth) == pytest.approx(1e-3, rel=1e-12)
    assert max_depth_mm(np.zeros(0)) == 0.0
    assert wear_rate_mm3_per_Mc(12.0, 2e6) == pytest.approx(6.0, rel=1e-15)


def test_cycle_descriptors_on_a_linear_and_a_peaked_waveform():
    """y = 10 t on t in [1, 2] s: 20 % of the cycle is t = 1.2 s, y = 12 (linear interpolation is
    exact); the maximum of a triangle peaking at 50 % inside 35-65 % is its peak, and NaN for a
    window between frames."""
    t = np.linspace(1.0, 2.0, 11)
    np.testing.assert_allclose(gait_percent(t), np.linspace(0, 100, 11), rtol=1e-12)
    assert value_at_gait_percent(t, 10 * t, 20.0) == pytest.approx(12.0, rel=1e-12)
    tri = 1.0 - np.abs(np.linspace(-1, 1, 11))
    assert window_max(t, tri, (35.0, 65.0)) == 1.0
    assert window_max(t, tri - 5.0, (0.0, 20.0)) == pytest.approx(tri[2] - 5.0)
    assert np.isnan(window_max(t, tri, (41.0, 49.0)))


def test_epoch_summary_gives_the_store_columns():
    areas = np.full(4, 1e-6)
    row = epoch_summary(1e6, 2e-9, 1e-9, np.array([0, 1e-6, 1e-6, 0]), areas,
                        np.array([1e-4, 3e-4]), np.array([5e6, 9e6]), np.full(4, 0.2),
                        np.ones(4))
    assert tuple(row) == SUMMARY_COLUMNS
    assert row == pytest.approx({"cycles": 1e6, "wear_volume_mm3": 2.0, "creep_volume_mm3": 1.0,
                                 "worn_area_mm2": 2.0, "mean_contact_area_mm2": 200.0,
                                 "mean_cross_shear": 0.2, "peak_pressure_MPa": 9.0}, rel=1e-12)
    assert epoch_summary(0.0, 0.0, 0.0, None, areas, np.array([1e-4]), np.array([1e6]),
                         np.zeros(4), np.zeros(4))["worn_area_mm2"] == 0.0
