"""Edges of the zero-lag kinematics filter (cosim.msk.dynamics.FilterEdges)."""

import numpy as np
import pytest
from scipy.signal import butter

from cosim.core.errors import InputError
from cosim.msk.dynamics import FilterEdges, FilterSettings, low_pass
from cosim.msk.verification import drifting_cycle


def test_periodic_edges_give_the_steady_state_response_at_the_ends():
    """Periodic extension: the filtered cycle equals its exact steady-state response at every
    frame, the first and last included (observed 2e-14 rad); second differences at the end
    frames equal the exact ones (5e-11 rad/s^2 of 48). The reflected (odd) extension errs at
    the ends by orders of magnitude more (2e-2 rad, curvature 23 of 48): its end curvature is
    forced towards zero."""
    t, x, exact = drifting_cycle()
    periodic = low_pass(x, t, FilterSettings(edges=FilterEdges.PERIODIC))
    reflected = low_pass(x, t, FilterSettings())
    assert np.abs(periodic - exact).max() < 1e-9
    dt = t[1] - t[0]

    def curvature(y):
        return (y[2:] - 2.0 * y[1:-1] + y[:-2]) / dt ** 2

    ends = np.r_[0:3, -3:0]
    err_periodic = np.abs(curvature(periodic) - curvature(exact))[ends].max()
    err_reflected = np.abs(curvature(reflected) - curvature(exact))[ends].max()
    scale = np.abs(curvature(exact)).max()
    assert err_periodic < 1e-6 * scale
    assert err_reflected > 0.1 * scale


def test_periodic_edges_filter_each_column_and_keep_shape():
    """Columns are filtered independently: a (n, 2) record equals its columns filtered alone."""
    t, x, _ = drifting_cycle()
    settings = FilterSettings(edges=FilterEdges.PERIODIC)
    both = low_pass(np.column_stack([x, -2.0 * x]), t, settings)
    assert both.shape == (len(t), 2)
    assert np.abs(both[:, 1] + 2.0 * low_pass(x, t, settings)).max() < 1e-12


def test_periodic_edges_need_three_frames():
    from cosim.msk.dynamics import _periodic_low_pass

    b, a = butter(2, 0.2)
    with pytest.raises(InputError, match="at least 3 frames"):
        _periodic_low_pass(b, a, np.zeros(2))
