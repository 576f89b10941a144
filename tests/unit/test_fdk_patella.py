"""The free patella of the FDK knee: the patellar-tendon model and the reduced residual."""

import functools

import numpy as np
import pinocchio as pin
import pytest

from cosim.core.errors import InputError
from cosim.msk.fdk import (
    FdkSettings,
    build_knee,
    patellar_geometry,
    quadriceps_preload,
)
from cosim.msk.knee_cycle import MskSettings
from cosim.msk.ligaments import blankevoort_energy, ligament_state
from cosim.msk.model import (
    build_model,
    tendon_coordinates,
    tendon_patella_q,
    with_patellar_tendon,
)
from cosim.msk.muscles.geometry import muscle_lengths
from cosim.msk.verification import CondyleContact, GrooveContact

NEUTRAL = (0.0, 0.0, 0.0, 0.0, 0.05, 0.0)
JOINT_LINE = -0.042


def test_tendon_model():
    """The quadriceps lose their patella -> tuberosity segment; the held track lies on the
    tendon sphere; xi <-> q_pf round trip; analytic dq/dxi and dq/dpose = differences."""
    lm = build_model(neutral_pose=NEUTRAL)
    free = with_patellar_tendon(lm)
    assert with_patellar_tendon(free) is free
    quads = quadriceps_preload(lm, 1.0) > 0
    assert quads.sum() == 4
    n_removed = len(lm.segment_from) - len(free.segment_from)
    assert n_removed == 4
    # inferior pole at extension -> tuberosity (10 mm lateral), generic model [m, reference]
    assert free.patellar_tendon.length_m == pytest.approx(
        np.linalg.norm([0.040 - 0.035, 0.050, 0.010]), abs=3e-3)
    flex = np.radians([0.0, 20.0, 45.0, 90.0])
    poses = np.tile(NEUTRAL, (4, 1))
    poses[:, 0] = flex
    held = lm.held_patella(flex)
    xi = tendon_coordinates(free, poses, held)
    np.testing.assert_allclose(xi[:, 2:], 0.0, atol=1e-12)  # flexion counted from the track
    np.testing.assert_allclose(tendon_patella_q(free, poses, xi), held, atol=1e-12)
    rng = np.random.default_rng(5)
    p = poses + rng.normal(scale=[0, 0.03, 0.05, 2e-3, 1e-3, 1e-3], size=(4, 6))
    x = xi + rng.normal(scale=0.05, size=(4, 5))
    q, dxi, dpose = tendon_patella_q(free, p, x, derivatives=True)
    # the tendon keeps its length
    data = free.model.createData()
    for i in range(4):
        qq = free.neutral_q()
        qq[free.tibiofemoral] = p[i] * np.array([-1, 1, 1, -1, -1, -1])
        qq[free.patellofemoral] = q[i]
        pin.forwardKinematics(free.model, data, qq)
        tub = data.oMi[free.joint_ids["tibiofemoral"]].act(free.patellar_tendon.tuberosity_m)
        length = np.linalg.norm(tub - data.oMi[free.joint_ids["patellofemoral"]].translation)
        assert length == pytest.approx(free.patellar_tendon.length_m, abs=1e-12)
    np.testing.assert_allclose(tendon_coordinates(free, p, q), x, atol=1e-12)
    h = 1e-6
    for j in range(5):
        e = np.zeros(5)
        e[j] = h
        fd = (tendon_patella_q(free, p, x + e) - tendon_patella_q(free, p, x - e)) / (2 * h)
        np.testing.assert_allclose(dxi[:, :, j], fd, atol=1e-8)
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        fd = (tendon_patella_q(free, p + e, x) - tendon_patella_q(free, p - e, x)) / (2 * h)
        # analytic dq/dpose: central differences agree to ~4e-11 (round-off of h = 1e-6)
        np.testing.assert_allclose(dpose[:, :, j], fd, atol=1e-9)


def test_tendon_model_needs_the_quadriceps_tendon():
    lm = build_model(neutral_pose=NEUTRAL)
    from dataclasses import replace

    pat, tib = lm.joint_ids["patellofemoral"], lm.joint_ids["tibiofemoral"]
    keep = ~((lm.point_joint[lm.segment_from] == pat) & (lm.point_joint[lm.segment_to] == tib))
    cut = replace(lm, segment_from=lm.segment_from[keep], segment_to=lm.segment_to[keep],
                  segment_muscle=lm.segment_muscle[keep])
    with pytest.raises(InputError, match="patella to the tibia"):
        with_patellar_tendon(cut)
    with pytest.raises(InputError, match="block_sweeps"):
        FdkSettings(block_sweeps=-1)
    with pytest.raises(InputError, match="quadriceps_tone_N"):
        FdkSettings(quadriceps_tone_N=-1.0)


class _Spring:
    """A patellofemoral 'contact' with a potential: a patella point pulled to a femoral point,
    f = -k (y - y0) at y = M x_b; moment about the patella origin."""

    def __init__(self, x_b, y0, k=2e4):
        self.x_b, self.y0, self.k = np.asarray(x_b), np.asarray(y0), k

    def _y(self, m):
        return m[:3, :3] @ self.x_b + m[:3, 3]

    def energy(self, m):
        return 0.5 * self.k * np.sum((self._y(m) - self.y0) ** 2)

    def __call__(self, m):
        from types import SimpleNamespace

        y = self._y(m)
        f = -self.k * (y - self.y0)
        return SimpleNamespace(force_N=f, moment_Nm=np.cross(y - m[:3, 3], f),
                               force_total_N=float(np.linalg.norm(f)))


def _component_M_patella(knee):
    data, lm = knee.data, knee.lm
    o_m_c = data.oMi[lm.joint_ids["hip"]] * lm.model.jointPlacements[lm.joint_ids["tibiofemoral"]]
    return (o_m_c.inverse() * data.oMi[lm.joint_ids["patellofemoral"]]).homogeneous


@pytest.mark.parametrize("pf_kind", ["spring", "groove"])
def test_free_patella_residual_is_the_energy_gradient(pf_kind):
    """No gravity or motion: ligaments, a constant quadriceps tension F (potential F . L),
    the analytic condyles, a patellofemoral contact with a potential and the regularising
    springs are conservative, so the ten residuals are the gradient of the total energy over
    the solved unknowns z (central differences): this checks the reduced generalised forces
    (dq/dz)^T tau, the tendon constraint, the quadriceps path and the wrench transforms."""
    lm = build_model(neutral_pose=NEUTRAL)
    lm.model.gravity.linear[:] = 0.0
    button, groove = patellar_geometry()
    if pf_kind == "spring":
        pf = _Spring(button.sphere_centre_m, [0.035, 0.015, 0.004])
    else:
        pf = GrooveContact(button, fit_trochlea_interference(button))
    settings = FdkSettings(quadriceps_tone_N=0.0)
    force = quadriceps_preload(lm, 300.0)
    knee = build_knee(lm, JOINT_LINE, CondyleContact(), settings, MskSettings(), muscles=False,
                 patellofemoral=pf, fixed_muscle_force=force)
    zero = np.zeros(lm.nq)

    def no_load(data):
        return np.zeros((lm.model.njoints, 6))

    z = np.r_[NEUTRAL, knee.held_xi(0.0)]
    z[0] = 0.5
    z[6:] = knee.held_xi(0.5)
    z += np.r_[0, 0.02, 0.04, 1e-3, -1.5e-3, 5e-4, 0.01, -0.02, 0.03, 0.02, -0.04]

    def energy(zz):
        q, _ = knee.configuration(lm.neutral_q(), zz)
        pin.forwardKinematics(lm.model, knee.data, q)
        st = ligament_state(knee.lm, knee.data, knee.ligaments)
        u_lig = (blankevoort_energy(st.strain, knee.ligaments.ligaments.stiffness_N,
                                    knee.ligaments.ligaments.transition_strain)
                 * knee.ligaments.slack_length_m).sum()
        u_pf = pf.energy(_component_M_patella(knee))
        u_mus = force @ muscle_lengths(knee.lm, q)
        reg = np.r_[settings.regularisation * (zz[1:6] - np.asarray(NEUTRAL)[1:]) ** 2,
                    settings.regularisation_Nm_per_rad * (zz[6:] - knee.held_xi(zz[0])) ** 2]
        return u_lig + u_pf + u_mus + CondyleContact().energy(zz[:6]) + 0.5 * reg.sum()

    r = knee.evaluate(lm.neutral_q(), zero, zero, no_load, z, None).residual
    grad = np.zeros(10)
    h = 1e-7
    for j, k in enumerate(knee.free):
        e = np.zeros(11)
        e[k] = h
        grad[j] = (energy(z + e) - energy(z - e)) / (2 * h)
    np.testing.assert_allclose(r, grad, rtol=1e-5, atol=1e-5 * np.abs(grad).max())


def fit_trochlea_interference(button):
    from cosim.implant import fit_trochlea

    return fit_trochlea(button, [0.04, 0.0, 0.0], 0.7, interference_m=5e-4)


def test_linearised_patella_gives_the_differenced_jacobian():
    """The differenced Jacobian with the button contact replaced by its first-order expansion
    (its analytic stiffness, :meth:`FdkKnee.linearised_patella`) equals the one that evaluates
    the contact in every column, to forward-difference accuracy, and the expansion is exact
    at the base state."""
    from cosim.contact import ContactSettings, evaluate_patellofemoral
    from cosim.implant import fit_trochlea

    lm = build_model(neutral_pose=NEUTRAL)
    button, _ = patellar_geometry()
    groove = fit_trochlea(button, lm.description.patella_inferior_pole_m,
                          lm.description.patella_flexion_ratio, interference_m=3e-4)
    pf = functools.partial(evaluate_patellofemoral, button, groove, settings=ContactSettings())
    knee = build_knee(lm, JOINT_LINE, CondyleContact(), FdkSettings(), MskSettings(),
                      muscles=False, patellofemoral=pf,
                      fixed_muscle_force=quadriceps_preload(lm, 300.0))
    zero = np.zeros(lm.nq)

    def no_load(data):
        return np.zeros((lm.model.njoints, 6))

    z = np.r_[NEUTRAL, knee.held_xi(0.7)]
    z[0] = 0.7
    z += np.r_[0, 0.01, 0.02, 2e-4, -1e-3, 3e-4, 0.005, -0.01, 0.01, 0.01, -0.02]

    def fn(p):
        return knee.evaluate(lm.neutral_q(), zero, zero, no_load, p, None)

    ev = fn(z)
    assert ev.pf_contact.n_active > 5
    with knee.linearised_patella(ev.pf_contact):
        np.testing.assert_array_equal(fn(z).residual, ev.residual)
    exact = knee.differenced_jacobian(fn, z, ev.residual)
    linear = knee.differenced_jacobian(fn, z, ev.residual, pf_base=ev.pf_contact)
    assert np.max(np.abs(linear - exact)) < 1e-3 * np.max(np.abs(exact))
    assert not knee.secant  # the analytic condyles give no stiffness: differenced Jacobians


def test_free_patella_early_swing_frames_converge():
    """Generic gait frames 68-69 (early swing, 58-60 deg flexion, about 130 N of button
    force on 7-9 nodes) with the free patella, from a cold start at 68: both converge to the
    tolerance. With a secant (Broyden) Jacobian of everything but the tibiofemoral contact the
    held-tension solve of these frames did not converge in its 100 iterations (the button's
    stiffness jumps as its few contact nodes change), and frame 68 ended unconverged (8.7 N AP)
    after the re-approach and the coupled fallback; the secant Jacobian now holds the button's
    part exactly (``FdkKnee.patella_part``)."""
    from cosim.contact import ContactSettings, InsertContact, evaluate_patellofemoral
    from cosim.implant import DESIGNS
    from cosim.implant.parametric import build_implant
    from cosim.msk.fdk import fdk_trial
    from cosim.msk.trials.generic_gait import generic_gait

    implant = build_implant(DESIGNS["cr_conforming"], element_size=2e-3)
    button, trochlea = patellar_geometry()
    pf = functools.partial(evaluate_patellofemoral, button, trochlea, settings=ContactSettings())
    settings = FdkSettings()
    res = fdk_trial(generic_gait(n_frames=101), implant, InsertContact(implant, ContactSettings()),
                    settings, frames=[68, 69], patellofemoral=pf)
    assert res.converged.all()
    assert np.all(np.abs(res.residual) <= settings.tolerance)
    assert np.all(np.abs(res.patella_residual) <= settings.moment_tolerance_Nm)
    assert np.all(res.patellofemoral_force_N > 50.0)


class _StiffSpring(_Spring):
    """:class:`_Spring` that also gives its exact stiffness ``d(M, F)/d(theta, u)`` (the
    convention of ``cosim.contact.patella_stiffness``): with ``r = y - t``, ``dy = theta x r +
    u``: ``dF/dtheta = k [r]x``, ``dF/du = -k I``, ``dM/dtheta = [F]x [r]x + k [r]x [r]x``,
    ``dM/du = -k [r]x``."""

    def __call__(self, m):
        from types import SimpleNamespace

        out = super().__call__(m)
        r = self._y(m) - m[:3, 3]
        rx, fx = _skew(r), _skew(out.force_N)
        k = np.block([[fx @ rx + self.k * rx @ rx, -self.k * rx],
                      [self.k * rx, -self.k * np.eye(3)]])
        return SimpleNamespace(**vars(out), stiffness=k, femur_M_patella=np.array(m))


def _skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _free_knee(pf):
    lm = build_model(neutral_pose=NEUTRAL)
    knee = build_knee(lm, JOINT_LINE, CondyleContact(), FdkSettings(), MskSettings(),
                      muscles=False, patellofemoral=pf,
                      fixed_muscle_force=quadriceps_preload(lm, 300.0))
    z = np.r_[NEUTRAL, knee.held_xi(0.7)]
    z[0] = 0.7
    z += np.r_[0, 0.01, 0.02, 2e-4, -1e-3, 3e-4, 0.005, -0.01, 0.01, 0.01, -0.02]
    zero = np.zeros(lm.nq)

    def fn(p):
        return knee.evaluate(lm.neutral_q(), zero, zero,
                             lambda data: np.zeros((lm.model.njoints, 6)), p, None)

    return knee, z, fn


def test_patella_part_is_the_button_share_of_the_residual():
    """``FdkKnee.patella_part``'s ``r_pf = -A^T w`` is what the button contributes to the
    residual through the RNEA: the residual less the one with a contact of zero wrench (the
    RNEA is linear in the external wrenches), to rounding."""
    from types import SimpleNamespace

    from cosim.contact import ContactSettings, evaluate_patellofemoral
    from cosim.implant import fit_trochlea

    button, _ = patellar_geometry()
    lm = build_model(neutral_pose=NEUTRAL)
    groove = fit_trochlea(button, lm.description.patella_inferior_pole_m,
                          lm.description.patella_flexion_ratio, interference_m=3e-4)
    pf = functools.partial(evaluate_patellofemoral, button, groove, settings=ContactSettings())
    knee, z, fn = _free_knee(pf)
    ev = fn(z)
    assert ev.pf_contact.n_active > 5
    share = knee.patella_part(z)[0][knee.free]
    knee.patellofemoral = lambda m: SimpleNamespace(
        force_N=np.zeros(3), moment_Nm=np.zeros(3), force_total_N=0.0)
    without = fn(z).residual
    assert np.max(np.abs(share)) > 1.0
    np.testing.assert_allclose(ev.residual - without, share, rtol=0,
                               atol=1e-9 * np.max(np.abs(share)))


def test_patella_part_stiffness_is_the_derivative_at_rest():
    """At a state where the (stiff-spring) patellofemoral double is at rest, ``w = 0``, the
    button's ``dr_pf/dz`` is ``-A^T K A`` alone (the ``(dA/dz)^T w`` term vanishes): it equals
    central differences of ``r_pf`` over the ten unknowns to 1e-6 of its largest entry
    (differencing error ~1e-10)."""
    lm = build_model(neutral_pose=NEUTRAL)
    probe, z, fn = _free_knee(_Spring([0.01, 0.02, 0.005], [0.0, 0.0, 0.0]))
    fn(z)
    m = _component_M_patella(probe)
    x_b = np.array([0.01, 0.02, 0.005])
    spring = _StiffSpring(x_b, m[:3, :3] @ x_b + m[:3, 3], k=2e4)
    knee, z, fn = _free_knee(spring)
    assert np.abs(fn(z).pf_contact.force_N).max() < 1e-9
    share, stiff = knee.patella_part(z)
    h = 1e-6
    fd = np.zeros((11, 11))
    for k in knee.free:
        e = np.zeros(11)
        e[k] = h
        fd[:, k] = (knee.patella_part(z + e)[0] - knee.patella_part(z - e)[0]) / (2 * h)
    sub = np.ix_(knee.free, knee.free)
    assert np.abs(stiff[sub]).max() > 10.0
    np.testing.assert_allclose(stiff[sub], fd[sub], rtol=0, atol=1e-6 * np.abs(fd[sub]).max())
    assert lm.nq == knee.lm.nq


def test_patellar_bands_fail_a_medial_tuberosity():
    """The verification case's patellar tracking bands (cosim.msk.verification) on the passive
    sweep (300 N axial, 200 N quadriceps pre-load, 30-90 deg): the generic model, tibial
    tuberosity 10 mm lateral, passes both; with the tuberosity mirrored to the medial side
    (tendon length kept) the patella shifts medially and the shift band fails, which the
    magnitude-only band it replaced (|shift| <= 5 mm) did not notice."""
    from dataclasses import replace

    from cosim.msk.fdk import passive_flexion
    from cosim.msk.verification import patellar_tracking_bands

    lm = with_patellar_tendon(build_model(neutral_pose=NEUTRAL))
    t = lm.patellar_tendon
    assert t.tuberosity_m[2] > 0.005  # lateral (+z, right knee)
    medial = replace(lm, patellar_tendon=replace(t, tuberosity_m=t.tuberosity_m * [1, 1, -1]))
    button, groove = patellar_geometry(interference_m=1e-3)
    flexion = np.radians([30.0, 50.0, 70.0, 90.0])
    rows = {}
    for name, model in (("lateral", lm), ("medial", medial)):
        sweep = passive_flexion(model, CondyleContact(), flexion, JOINT_LINE,
                                FdkSettings(quadriceps_tone_N=0.0), 300.0,
                                patellofemoral=GrooveContact(button, groove),
                                quadriceps_preload_N=200.0)
        assert sweep.converged.all()
        rows[name] = {r.name: r for r in patellar_tracking_bands(sweep)}
    shift, tilt = "fdk patellar shift lateral, 30-90 deg", "fdk patellar tilt, rotation, 30-90 deg"
    assert rows["lateral"][shift].passed and rows["lateral"][tilt].passed
    assert not rows["medial"][shift].passed
    assert rows["medial"][shift].obtained < -1.0  # [mm]: medial
    assert abs(rows["medial"][shift].obtained) <= 5.0  # inside the old |shift| band
