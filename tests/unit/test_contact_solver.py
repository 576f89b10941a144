"""Pose solver: equilibrium, separation, slack springs, warm start."""

import numpy as np
import pytest

from cosim.contact import ContactSettings, FrameStatus, Springs, solve_pose
from cosim.contact.evaluate import contact_state
from cosim.contact.solver import spring_force
from cosim.contact.verification import TwoSpheres, sphere_force_linear
from cosim.core.frames import pose_matrix
from cosim.implant import Implant, Sphere, flat_slab

H = 0.008
PRESCRIBED = np.array([True, True, True, True, False, True])


@pytest.fixture(scope="module")
def sphere():
    return Implant(Sphere((0, 0.04, 0), 0.04), flat_slab(0.03, 0.03, H, 5e-4))


def test_sphere_settles_at_the_analytic_depth(sphere):
    """F = π K R δ²/h  ->  δ = √(F h / (π K R))."""
    s = ContactSettings()
    force = 500.0
    sol = solve_pose(sphere, [0, 0, 0, 0, H + 1e-3, 0], PRESCRIBED, [0, 0, 0, 0, -force, 0], s)
    assert sol.status is FrameStatus.CONVERGED
    assert abs(sol.residual[4]) <= s.force_tolerance_N
    depth = H - sol.pose[4]
    expected = np.sqrt(force * H / (np.pi * s.aggregate_modulus_Pa * 0.04))
    assert depth == pytest.approx(expected, rel=0.01)
    assert sphere_force_linear(0.04, depth, H, s.aggregate_modulus_Pa) == pytest.approx(force,
                                                                                       rel=0.02)


def test_a_cold_start_far_above_the_insert_is_lowered_onto_it(sphere):
    """Started 20 mm above the slab, beyond the solver's near-node margin, the femur is seated
    and reaches the same analytic depth as from 1 mm above."""
    s = ContactSettings()
    load = [0, 0, 0, 0, -500.0, 0]
    near = solve_pose(sphere, [0, 0, 0, 0, H + 1e-3, 0], PRESCRIBED, load, s)
    far = solve_pose(sphere, [0, 0, 0, 0, H + 20e-3, 0], PRESCRIBED, load, s)
    assert far.status is FrameStatus.CONVERGED
    assert far.pose[4] == pytest.approx(near.pose[4], abs=1e-7)


@pytest.mark.parametrize(("start_m", "max_evaluations"), [(1e-3, 6), (-0.5e-3, 3)])
def test_the_seat_reaches_the_analytic_depth_in_a_few_evaluations(sphere, monkeypatch, start_m,
                                                                   max_evaluations):
    """The superior seat alone (``_seat``), from 1 mm above the slab and from 0.5 mm inside
    it: the axial balance within the force tolerance at the analytic depth
    δ = √(F h / (π K R)) (1 %), in at most 6 and 3 contact evaluations. F grows as δ², so
    Newton on √F is exact up to the node discretisation (Newton on F, and the bracket search
    before it, took more: docs/contact.md)."""
    from cosim.contact import solver

    s = ContactSettings()
    q = np.array([0, 0, 0, 0, H + start_m, 0.0])
    free, applied = ~PRESCRIBED, np.array([0, 0, 0, 0, -500.0, 0])
    near = solver._NearSet(sphere, solver.node_clusters(sphere.insert.node_positions, 2e-3))
    start = solver._residual(sphere, q, free, applied, Springs.none(), s, None, near)
    calls = []

    def counted(*args, **kwargs):
        calls.append(1)
        return contact_state(*args, **kwargs)

    monkeypatch.setattr(solver, "contact_state", counted)
    y, (_, r, _) = solver._seat(sphere, q, free, applied, Springs.none(), s, None, start, near)
    assert abs(r[0]) <= s.force_tolerance_N
    expected = np.sqrt(500.0 * H / (np.pi * s.aggregate_modulus_Pa * 0.04))
    assert H - y == pytest.approx(expected, rel=0.01)
    assert len(calls) <= max_evaluations


def test_no_load_separates_without_nan(sphere):
    sol = solve_pose(sphere, [0, 0, 0, 0, H + 1e-3, 0], PRESCRIBED, np.zeros(6))
    assert sol.status is FrameStatus.SEPARATED and sol.converged
    assert np.all(np.isfinite(sol.pose)) and sol.contact.force_total_N == 0


def test_pulling_off_is_reported_not_converged(sphere):
    sol = solve_pose(sphere, [0, 0, 0, 0, H - 1e-4, 0], PRESCRIBED, [0, 0, 0, 0, 50.0, 0])
    assert sol.status is FrameStatus.SEPARATED and not sol.converged
    assert np.all(np.isfinite(sol.pose)) and sol.iterations <= ContactSettings().max_iterations


def test_unrestrained_sliding_force_does_not_hang(sphere):
    """An AP force on a sphere on a flat layer with slack springs has no equilibrium."""
    prescribed = np.array([True, True, True, False, False, True])
    springs = Springs(np.r_[0, 0, 0, 9300.0, 0, 0], np.r_[0, 0, 0, 1.0, 0, 0], np.zeros(6))
    s = ContactSettings(max_iterations=20)
    sol = solve_pose(sphere, [0, 0, 0, 0, H, 0], prescribed, [0, 0, 0, 30.0, -500, 0], s,
                     springs)
    assert not sol.converged and sol.status is FrameStatus.NOT_CONVERGED
    assert np.all(np.isfinite(sol.pose)) and sol.iterations <= 20


def test_spring_takes_the_load_outside_its_dead_zone(sphere):
    """With a frictionless flat contact only the AP spring resists: x = w + F / k."""
    prescribed = np.array([True, True, True, False, False, True])
    springs = Springs(np.r_[0, 0, 0, 9300.0, 0, 0], np.r_[0, 0, 0, 2.5e-3, 0, 0], np.zeros(6))
    sol = solve_pose(sphere, [0, 0, 0, 0, H, 0], prescribed, [0, 0, 0, 30.0, -500, 0],
                     ContactSettings(max_step_m=5e-3), springs)
    assert sol.converged
    # within the force tolerance over the spring stiffness
    assert abs(sol.pose[3] - (2.5e-3 + 30.0 / 9300.0)) <= ContactSettings().force_tolerance_N / 9300


def test_spring_force_dead_zone():
    springs = Springs(np.full(6, 10.0), np.full(6, 1.0), np.zeros(6))
    q, k = spring_force([0.5, 1.5, -3.0, 0, 0, 0], springs)
    np.testing.assert_allclose(q, [0, -5.0, 20.0, 0, 0, 0])
    np.testing.assert_allclose(k, [0, -10, -10, 0, 0, 0])


def test_mirror_symmetric_offsets_mirror_the_split():
    implant = Implant(TwoSpheres(0.04, 0.02), flat_slab(0.03, 0.07, H, 1e-3))
    prescribed = np.array([True, False, True, True, False, True])
    shares = []
    for e in (0.004, -0.004):
        sol = solve_pose(implant, [0, 0, 0, 0, H, 0], prescribed, [0, e * 2000, 0, 0, -2000, 0])
        assert sol.converged
        shares.append(sol.contact.force_medial_N / sol.contact.force_total_N)
        assert sol.pose[1] * e > 0  # the femur tilts toward the loaded side
    assert shares[0] == pytest.approx(1 - shares[1], abs=2e-3)
    assert shares[0] > 0.55


def test_friction_pass_keeps_the_normal_balance():
    """Friction in the equilibrium (second pass along the first pass's slip): on a flat layer it
    is tangential, so the solved axial force is unchanged and the frames still converge."""
    from cosim.contact import solve_cycle
    from cosim.core.stage_data import KneeLoading

    implant = Implant(TwoSpheres(0.04, 0.02), flat_slab(0.03, 0.07, H, 1e-3))
    n = 5
    pose = np.tile([0.0, 0.0, 0.0, 0.0, H, 0.0], (n, 1))
    pose[:, 3] = np.linspace(0, 2e-3, n)  # prescribed AP sliding
    gen = np.zeros((n, 6))
    gen[:, 4] = -1500.0
    load = KneeLoading(np.linspace(0, 1, n), pose, [True, False, True, True, False, True], gen)
    plain, _ = solve_cycle(implant, load)
    rough, history = solve_cycle(implant, load, ContactSettings(friction_in_equilibrium=True))
    assert rough.converged.all() and history.friction_coefficient == 0.04
    np.testing.assert_allclose(rough.force_total_N, 1500.0, atol=0.5)
    np.testing.assert_allclose(rough.pose[:, 4], plain.pose[:, 4], atol=1e-7)


def test_insert_contact_is_evaluate_contact_with_its_jacobian():
    """The culled InsertContact gives evaluate_contact's result exactly along a path that
    leaves its near set, and contact_state's analytic Jacobian."""
    from cosim.contact import InsertContact, evaluate_contact
    from cosim.contact.evaluate import contact_state

    h = 0.008
    implant = Implant(Sphere((0.003, 0.04, -0.002), 0.04), flat_slab(0.03, 0.03, h, 1e-3))
    contact = InsertContact(implant, ContactSettings())
    for k in range(6):  # 1 mm steps: beyond the 1.5 mm margin after two
        pose = np.array([0.1, 0.02 * k, -0.05, 1e-3 * k, h - 2e-4, 5e-4])
        ref = evaluate_contact(implant, pose, ContactSettings())
        got, jac = contact.with_jacobian(pose)
        assert ref.n_active > 0
        np.testing.assert_array_equal(got.generalised_force, ref.generalised_force)
        np.testing.assert_array_equal(contact(pose).pressure_Pa, ref.pressure_Pa)
        np.testing.assert_allclose(jac, contact_state(implant, pose, ContactSettings(),
                                                      jacobian=True)[1], rtol=1e-12,
                                   atol=1e-12 * np.abs(jac).max())


def test_light_load_swing_frame_balances_every_free_dof():
    """A swing frame (168 N axial, 20 N AP, 16 deg flexion; AP, IE, VV, IS and ML free) on the
    conforming parametric pair: superior and adduction are eliminated by their Newton balance,
    the others by the LM; the returned pose is an equilibrium of the independently recomputed
    generalised forces (contact + springs + loads) within the tolerances, in few iterations."""
    from cosim.contact import Iso14243_1Options, evaluate_contact, iso14243_1_loading
    from cosim.implant import DESIGNS, build_implant

    implant = build_implant(DESIGNS["cr_conforming"], element_size=1e-3)
    loading = iso14243_1_loading(implant, Iso14243_1Options(n_frames=101))
    springs = Springs.of(loading)
    s = ContactSettings()
    applied = np.array([0.0, 0.9, 0.0, -20.0, -168.0, 0.0])
    q0 = np.array(implant.neutral_pose)
    q0[0] = 0.29
    q0[4] += 1e-3  # start above the insert: seated first
    sol = solve_pose(implant, q0, loading.prescribed, applied, s, springs)
    assert sol.status is FrameStatus.CONVERGED and sol.iterations <= 20
    res = evaluate_contact(implant, sol.pose, s)
    total = res.generalised_force + spring_force(sol.pose, springs)[0] + applied
    free = ~loading.prescribed
    tol = np.where([True, True, True, False, False, False], s.moment_tolerance_Nm,
                   s.force_tolerance_N)
    assert np.all(np.abs(total[free]) <= tol[free])
    assert total[free] == pytest.approx(sol.residual[free], abs=1e-9)


def _grooved(implant, sweep_m=3e-3, depth_m=(2e-5, 1.2e-4), n_steps=41):
    """The insert with a wear groove: the femur at its neutral pose swept along AP over
    ±``sweep_m`` while sinking from ``depth_m[0]`` to ``depth_m[1]``; every articular node
    inside it moves straight down onto its surface (bisection), so the groove floor ramps."""
    import dataclasses

    from cosim.core.frames import pose_matrix

    y = implant.insert.node_positions.copy()
    for s in np.linspace(-sweep_m, sweep_m, n_steps):
        q = np.array(implant.neutral_pose, dtype=float)
        q[3] += s
        q[4] -= depth_m[0] + (depth_m[1] - depth_m[0]) * (s + sweep_m) / (2 * sweep_m)
        m = pose_matrix(q)
        d, _ = implant.femoral.signed_distance((y - m[:3, 3]) @ m[:3, :3])
        inside = np.flatnonzero((d < 0) & (d > -5e-4))
        top, bottom = y[inside].copy(), y[inside].copy()
        bottom[:, 1] -= 3e-3
        for _ in range(30):  # 3 mm / 2^30: 3 nm
            mid = 0.5 * (top + bottom)
            dm, _ = implant.femoral.signed_distance((mid - m[:3, 3]) @ m[:3, :3])
            top = np.where((dm < 0)[:, None], mid, top)
            bottom = np.where((dm < 0)[:, None], bottom, mid)
        y[inside] = bottom
    return dataclasses.replace(implant, insert=implant.insert.with_node_positions(y))


@pytest.mark.parametrize("frame", [0, 99])
def test_light_load_frame_in_a_ramped_wear_groove_converges(frame):
    """The worn-JW failure in miniature: on a curved-on-curved insert with a wear groove whose
    floor ramps 100 µm over 6 mm of AP, the light-load ISO frames (168 N, AP in the spring's
    dead zone) have a near-constant AP force along the ramp, so ``|r|²`` has a false minimum
    there (the eliminated LM alone stopped at 2-3 N AP). The returned pose is an equilibrium
    of the independently recomputed generalised forces within the tolerances."""
    from cosim.contact import Iso14243_1Options, evaluate_contact, iso14243_1_loading
    from cosim.implant import DESIGNS, build_implant

    new = build_implant(DESIGNS["curved_on_curved"], element_size=1e-3)
    worn = _grooved(new)
    wear = new.insert.node_positions[:, 1] - worn.insert.node_positions[:, 1]
    loading = iso14243_1_loading(worn, Iso14243_1Options(n_frames=101))
    springs = Springs.of(loading)
    s = ContactSettings()
    applied = loading.generalised_force[frame]
    assert applied[4] == pytest.approx(-168.0) and abs(applied[3]) < 1.0
    sol = solve_pose(worn, loading.pose[frame], loading.prescribed, applied, s, springs)
    assert sol.status is FrameStatus.CONVERGED
    res = evaluate_contact(worn, sol.pose, s)
    load = res.pressure_Pa * worn.insert.node_areas
    assert load[wear > 1e-6].sum() > 0.9 * load.sum()  # it rests in the groove
    total = res.generalised_force + spring_force(sol.pose, springs)[0] + applied
    free = ~loading.prescribed
    tol = np.where([True, True, True, False, False, False], s.moment_tolerance_Nm,
                   s.force_tolerance_N)
    assert np.all(np.abs(total[free]) <= tol[free])


@pytest.mark.parametrize("law", ["linear", "log"])
def test_potential_energy_is_minus_the_work_of_the_superior_force(sphere, law):
    """Sphere on a flat slab moved vertically: every node's penetration changes by -dy
    (δ = -d / c, n_f · e_y = -c), so dE/dy = -Σ p A = -Q_superior for both laws (Simpson's rule
    is exact for the linear law, within 1e-6 for the log law at δ/h ~ 2 %); the springs and the
    load enter as ``k dz²/2`` and ``-Q·q``."""
    from cosim.contact import ContactLaw, evaluate_contact
    from cosim.contact.solver import _potential

    s = ContactSettings(law=ContactLaw(law))
    springs = Springs(np.zeros(6), np.zeros(6), np.zeros(6))
    applied = np.zeros(6)
    q = np.array([0, 0, 0, 0, H - 1.5e-4, 0])
    step = 1e-8

    def energy(y):
        p = q.copy()
        p[4] = y
        return _potential(sphere, p, evaluate_contact(sphere, p, s), applied, springs, s)

    slope = (energy(q[4] + step) - energy(q[4] - step)) / (2 * step)
    force = evaluate_contact(sphere, q, s).generalised_force[4]
    assert force > 50.0
    assert slope == pytest.approx(-force, rel=1e-5)
    k = Springs(np.array([0, 0, 0, 1e4, 0, 0]), np.full(6, 1e-3), np.zeros(6))
    far = np.array([0, 0, 0, 3e-3, 0.1, 0])  # out of contact, 2 mm past the AP dead zone
    gap = _potential(sphere, far, evaluate_contact(sphere, far, s), np.ones(6), k, s)
    assert gap == pytest.approx(0.5 * 1e4 * 2e-3 ** 2 - 0.103, rel=1e-12)


def _distances(implant, q):
    """Every insert node's signed distance to the femur at pose q [m] (brute force)."""
    m = pose_matrix(q)
    p = implant.insert.node_positions - m[:3, 3]
    return np.asarray(implant.femoral.signed_distance(p @ m[:3, :3])[0], dtype=float)


def test_a_renewed_near_set_bounds_the_culled_nodes_tightly(sphere):
    """``_NearSet.renew(q)``: the bound of the nodes it culls at q is a true lower bound of their
    distances (brute force over every node): with no motion bound left, the distance of the
    nearest culled node; the bound the reference 0.22 mm and 0.01 rad away gave at the same
    pose (less the motion bound ``b`` of at least 0.22 mm) is under half of it."""
    from cosim.contact import solver

    near = solver._NearSet(sphere, solver.node_clusters(sphere.insert.node_positions, 2e-3))
    q_ref = np.array([0, 0, 0, 0, H + 2e-4, 0.0])
    q = np.array([0.01, 0, 0, 2e-4, H + 1e-4, 0.0])
    near(q_ref)
    kept = near(q)
    assert np.array_equal(near.ref, q_ref)  # the same reference: the loose bound
    loose = near.gap_bound
    d = _distances(sphere, q)
    culled = np.ones(sphere.insert.n_nodes, dtype=bool)
    culled[kept] = False
    assert loose <= d[culled].min()
    bound = near.renew(q)
    assert bound == near.gap_bound and np.array_equal(near.ref, q)
    culled = np.ones(sphere.insert.n_nodes, dtype=bool)
    culled[near(q)] = False
    assert bound == pytest.approx(d[culled].min(), abs=1e-12)
    assert loose < 0.5 * bound


def test_a_deep_seat_on_a_linear_foundation_lifts_off_and_converges(monkeypatch):
    """A 100 m sphere on a 30 mm slab (2.8 µm sag: nearly flat, so the contact force grows
    linearly with depth, P ≈ K A δ / h) started 0.6 mm deep under 20 kN (83 µm at rest): the
    seat's Newton step on √P overshoots past the surface (``2 √(δ0 δ*) - δ0 < 0`` for
    ``δ0 > 4 δ*``), the femur lifts off and, lowered by the smallest gap, touches at the next
    evaluation (a false position between the deep and the lifted pose lifts off again), and
    the balance is met at the linear foundation's depth (5 %) within 12 evaluations."""
    from cosim.contact import solver

    radius = 100.0
    flat = Implant(Sphere((0, radius, 0), radius), flat_slab(0.03, 0.03, H, 5e-4))
    s = ContactSettings()
    q = np.array([0, 0, 0, 0, H - 6e-4, 0.0])
    free, applied = ~PRESCRIBED, np.array([0, 0, 0, 0, -2e4, 0])
    near = solver._NearSet(flat, solver.node_clusters(flat.insert.node_positions, 2e-3))
    start = solver._residual(flat, q, free, applied, Springs.none(), s, None, near)
    touching = []

    def counted(*args, **kwargs):
        res = contact_state(*args, **kwargs)
        touching.append(res[0].in_contact)
        return res

    monkeypatch.setattr(solver, "contact_state", counted)
    y, (_, r, _) = solver._seat(flat, q, free, applied, Springs.none(), s, None, start, near)
    assert touching[:2] == [False, True]  # lifted off, then lowered by the gap: touching
    assert abs(r[0]) <= s.force_tolerance_N
    area = float(flat.insert.node_areas[flat.insert.node_positions[:, 1] > H - 1e-9].sum())
    assert H - y == pytest.approx(2e4 * H / (s.aggregate_modulus_Pa * area), rel=0.05)
    assert len(touching) <= 12
