"""Error-controlled epochs (orchestrator.schedule.AdaptiveEpochs) on analytic wear-rate fields."""

import math

import numpy as np
import pytest

from orchestrator.schedule import (
    AdaptiveEpochs,
    ChangeMeasure,
    compartment_volume_change,
    contact_state_change,
)

AREAS = np.full(4, 1e-6)


def drive(controller: AdaptiveEpochs, rate, arms=("coupled",)):
    """Run the controller on a wear-rate field ``rate(N) -> (k,)`` [m/cycle] as the study loop
    does (observe each epoch before asking for the next); returns the epochs and the forward-
    Euler wear volume Σ r(N_i) ΔN_i A."""
    out, volume = [], 0.0
    for epoch in controller:
        r = rate(epoch.cycles_start)
        for arm in arms:
            controller.observe(epoch.index, arm, r * epoch.n_cycles, epoch.n_cycles)
        volume += float(AREAS @ r) * epoch.n_cycles
        out.append(epoch)
    return out, volume


def test_state_change_is_the_area_weighted_relative_l1_change():
    a = np.array([1.0, 3.0])
    assert contact_state_change([1.0, 1.0], [2.0, 1.0], a) == pytest.approx(1.0 / 5.0)
    assert contact_state_change([0.0, 0.0], [0.0, 0.0], a) == 0.0
    assert contact_state_change([1.0, 0.0], [0.0, 0.0], a) == math.inf


def test_constant_state_doubles_the_epochs_up_to_the_maximum_and_ends_exactly():
    c = AdaptiveEpochs(AREAS, 0.05, [5e5, 5e5], 30e6, 1e5, 4e6)
    epochs, _ = drive(c, lambda n: np.full(4, 1e-15))
    lengths = [e.n_cycles for e in epochs]
    assert lengths[:5] == [5e5, 5e5, 1e6, 2e6, 4e6]
    assert max(lengths) == 4e6
    assert epochs[-1].cycles_end == 30e6
    assert all(a.cycles_end == b.cycles_start for a, b in zip(epochs, epochs[1:], strict=False))
    assert min(lengths) >= 1e5


def test_exponential_growth_settles_on_the_length_of_the_target_change():
    """r(N) = r0 exp(N / tau): the change over L cycles relative to the newer state is
    1 - exp(-L / tau), so the fixed point of L' = L tol / eta is L* = -tau ln(1 - tol)."""
    tau, tol = 3e6, 0.1
    c = AdaptiveEpochs(AREAS, tol, [2e5, 2e5], 40e6, 1e4, 1e8)
    epochs, _ = drive(c, lambda n: np.full(4, 1e-15) * np.exp(n / tau))
    lengths = np.array([e.n_cycles for e in epochs[:-2]])
    assert lengths[-1] == pytest.approx(-tau * math.log1p(-tol), rel=1e-6)
    assert c.changes[-1] == pytest.approx(tol, rel=1e-6)


@pytest.mark.parametrize("tol", [0.02, 0.05, 0.1])
def test_wear_error_is_about_half_the_tolerance(tol):
    """Forward Euler on a rate that grows linearly: the relative error of the 30 Mc volume stays
    below tol / 2 and falls with the tolerance (first order: the epochs scale with tol)."""
    slope = 1.0 / 10e6
    c = AdaptiveEpochs(AREAS, tol, [5e5, 5e5], 30e6, 1e3, 1e8)
    _, volume = drive(c, lambda n: np.full(4, 1e-15) * (1.0 + slope * n))
    exact = float(AREAS.sum()) * 1e-15 * (30e6 + 0.5 * slope * 30e6 ** 2)
    error = (exact - volume) / exact
    assert 0 < error < tol / 2


def test_the_arm_that_changes_most_sets_the_length():
    c = AdaptiveEpochs(AREAS, 0.1, [1e6, 1e6], 10e6, 1e4, 1e8)
    it = iter(c)
    for i in range(2):
        e = next(it)
        c.observe(i, "fixed", np.full(4, 1e-9), e.n_cycles)
        c.observe(i, "coupled", np.full(4, 1e-9) * (1 + 0.2 * i), e.n_cycles)
    e = next(it)
    assert e.n_cycles == pytest.approx(1e6 * 0.1 / (0.2 / 1.2))


def test_asking_ahead_of_the_observations_is_refused():
    c = AdaptiveEpochs(AREAS, 0.1, [1e6, 1e6], 10e6, 1e4, 1e8)
    it = iter(c)
    next(it), next(it)
    with pytest.raises(ValueError, match="not observed"):
        next(it)


@pytest.mark.parametrize("kwargs", [dict(tolerance=0.0), dict(min_epoch_cycles=2e6),
                                    dict(initial_epochs_cycles=[])])
def test_bad_settings_are_refused(kwargs):
    base = dict(areas_m2=AREAS, tolerance=0.1, initial_epochs_cycles=[1e6], end_cycles=1e7,
                min_epoch_cycles=1e5, max_epoch_cycles=1e6)
    with pytest.raises(ValueError):
        AdaptiveEpochs(**{**base, **kwargs})


def test_held_loads_measure_only_the_change_the_loads_make():
    """With held loads the field may change freely with the surface (here it doubles every
    epoch): only the difference the new loads make on the same surface counts. A 1 % load
    effect at the start of every epoch gives η = 0.01/1.01 and, at tolerance 0.05, epochs that
    grow 2x per epoch; a 20 % effect, η = 0.2/1.2, the fixed point L = L · 0.05/η → L/4 clip."""
    for effect, grows in ((0.01, True), (0.2, False)):
        c = AdaptiveEpochs(AREAS, 0.05, [5e5, 5e5], 8e6, 1e4, 4e6, held_loads=True)
        lengths = []
        for epoch in c:
            r = np.full(4, 1e-15) * 2.0 ** epoch.index
            c.observe(epoch.index, "coupled", r, 1.0)
            c.observe_held(epoch.index, "coupled", r / (1 + effect), 1.0)
            lengths.append(epoch.n_cycles)
            if len(lengths) == 5:
                break
        assert c.changes[0] == pytest.approx(effect / (1 + effect), rel=1e-12)
        expected = [1e6, 2e6, 4e6] if grows else [1.5e5, 1.5e5, 4.5e4]
        np.testing.assert_allclose(lengths[2:], expected, rtol=1e-12)


def test_held_observation_needs_the_held_loads_measure():
    with pytest.raises(ValueError, match="held_loads"):
        AdaptiveEpochs(AREAS, 0.05, [5e5], 1e6, 1e5, 4e6).observe_held(1, "coupled", AREAS, 1.0)


# --- the compartment-volume measure on a synthetic area-law contact ---------------------------

H = 2e-4  # node spacing [m]
_g = np.arange(-40, 41) * H
GRID_X, GRID_Z = (a.ravel() for a in np.meshgrid(_g, _g))
GRID_A = np.full(GRID_X.size, H * H)
GRID_C = np.where(GRID_Z < 0, 0, 1)  # medial z < 0, lateral z > 0
#: the patch's centre over the cycle [m]: it slides 3 mm in x and 0.9 mm in z, off the grid
CENTRES = np.stack([np.linspace(-1.5e-3, 1.5e-3, 41) + 0.37 * H,
                    np.linspace(-0.45e-3, 0.45e-3, 41) + 0.21 * H], axis=1)


def area_law_rate(radius_m, shift_m=0.0, z0_m=4e-3, slip_m=1e-4, c=1e-9):
    """Per-node wear per cycle [m/cycle] of a circular patch of ``radius_m`` in each compartment
    (centres at z = ±z0, moving by ``CENTRES``, shifted in x by ``shift_m``): area law, a node
    wears ``c · slip`` in every frame it is in contact, whatever its pressure; ``radius_m`` may
    be (medial, lateral)."""
    radii = np.broadcast_to(np.asarray(radius_m, dtype=float), (2,))
    r = np.zeros(GRID_X.size)
    for radius, z0 in zip(radii, (-z0_m, z0_m), strict=True):
        for dx, dz in CENTRES:
            inside = (GRID_X - dx - shift_m) ** 2 + (GRID_Z - z0 - dz) ** 2 < radius ** 2
            r += c * slip_m * inside
    return r


def test_compartment_volume_change_is_the_relative_change_of_each_compartments_volume():
    a, comp = np.array([1.0, 1.0, 2.0]), np.array([0, 0, 1])
    before, now = np.array([1.0, 2.0, 1.0]), np.array([2.0, 1.0, 2.0])
    # medial: 3 -> 3 (the two nodes swap), lateral: 2 -> 4; scale Σ A|r| = 7
    assert compartment_volume_change(before, now, a, comp) == pytest.approx(2.0 / 7.0)
    assert compartment_volume_change(now, now, a, comp) == 0.0
    assert compartment_volume_change(np.zeros(3), np.zeros(3), a, comp) == 0.0
    assert compartment_volume_change(now, np.zeros(3), a, comp) == math.inf


def test_compartment_volume_change_is_linear_in_a_small_load_change():
    """The patch radius grows with the load, R ∝ (1 + ε): each compartment's worn area, hence
    its volume under the area law, grows as (1 + ε)^2, so η_V = 1 − (1 + ε)^-2 ≈ 2ε."""
    base = area_law_rate(2e-3)
    for eps in (0.01, 0.02, 0.04):
        eta = compartment_volume_change(base, area_law_rate(2e-3 * (1 + eps)), GRID_A, GRID_C)
        assert eta == pytest.approx(1 - (1 + eps) ** -2, rel=0.1)


def test_compartment_volume_change_ignores_edge_nodes_that_trade_places():
    """The patch moved by a third of a node spacing at equal size: nodes enter contact at its
    front edge and leave it at its back in single frames (the FDK demo's edge flicker). The
    node-wise change counts every one of them; the compartment volumes barely move."""
    base, moved = area_law_rate(2e-3), area_law_rate(2e-3, shift_m=H / 3)
    node, volume = (contact_state_change(base, moved, GRID_A),
                    compartment_volume_change(base, moved, GRID_A, GRID_C))
    assert node > 0.01
    assert volume < node / 10


def test_compartment_volume_change_sees_load_moving_between_compartments():
    """Medial worn area +5 %, lateral −5 %: the total volume is unchanged, each compartment's
    moves by 5 % of its half, η_V = (0.05 · V/2 + 0.05 · V/2) / V = 0.05."""
    base = area_law_rate(2e-3)
    shifted = area_law_rate((2e-3 * math.sqrt(1.05), 2e-3 * math.sqrt(0.95)))
    total = abs(float(GRID_A @ (shifted - base))) / float(GRID_A @ shifted)
    assert total < 0.01
    assert compartment_volume_change(base, shifted, GRID_A, GRID_C) == pytest.approx(0.05, rel=0.1)


def test_controller_on_compartment_volume_grows_epochs_through_edge_flicker():
    """Held loads whose only effect is edge flicker (the patch moved by a fraction of a node
    spacing): the node-wise measure pins the epochs at the minimum at tolerance 0.02, the
    compartment-volume measure lets them double to the maximum."""
    base, moved = area_law_rate(2e-3), area_law_rate(2e-3, shift_m=H / 3)
    lengths = {}
    for measure in ChangeMeasure:
        c = AdaptiveEpochs(GRID_A, 0.02, [5e5, 5e5], 8e6, 1e5, 4e6, held_loads=True,
                           measure=measure, compartments=GRID_C)
        for epoch in c:
            c.observe(epoch.index, "coupled", moved, 1.0)
            c.observe_held(epoch.index, "coupled", base, 1.0)
        lengths[measure] = [e - s for s, e in zip(c.boundaries, c.boundaries[1:], strict=False)]
    assert lengths[ChangeMeasure.NODE_WEAR][-3:-1] == [1e5, 1e5]
    assert lengths[ChangeMeasure.COMPARTMENT_VOLUME][2:5] == [1e6, 2e6, 4e6]


def test_compartment_volume_measure_needs_the_labels():
    with pytest.raises(ValueError, match="compartment label"):
        AdaptiveEpochs(AREAS, 0.05, [5e5], 1e6, 1e5, 4e6,
                       measure=ChangeMeasure.COMPARTMENT_VOLUME)
