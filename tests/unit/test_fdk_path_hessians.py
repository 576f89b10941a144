"""The quadriceps' part of the free patella's dr/dz (cosim.msk.fdk.path_hessians): analytic second
derivatives against central differences."""

from types import SimpleNamespace

import numpy as np
import pinocchio as pin

from cosim.msk.fdk import FdkSettings, build_knee, quadriceps_preload
from cosim.msk.fdk.path_hessians import (
    euler_zxy_derivatives,
    patella_point_hessian,
    segment_length_hessian,
)
from cosim.msk.knee_cycle import MskSettings
from cosim.msk.model import build_model, tendon_patella_q, tibiofemoral_q, with_patellar_tendon
from cosim.msk.verification import CondyleContact

NEUTRAL = (0.0, 0.0, 0.0, 0.0, 0.05, 0.0)
JOINT_LINE = -0.042
H = 1e-6  # central-difference step [rad, m]: truncation ~1e-12, round-off ~1e-10 relative


def _state(lm, rng):
    """A knee state z = (pose, xi) (11,) off the held track at 40 deg flexion."""
    from cosim.msk.model import tendon_coordinates

    pose = np.array(NEUTRAL) + np.r_[np.radians(40.0), rng.normal(scale=[0.03, 0.05]),
                                      rng.normal(scale=1e-3, size=3)]
    xi = tendon_coordinates(lm, pose, lm.held_patella([pose[0]]))[0]
    return np.r_[pose, xi + rng.normal(scale=0.05, size=5)]


def _central(fn, z):
    """(out..., n) central differences of fn at z (n,) (also test_fdk_stiffness's)."""
    cols = []
    for j in range(len(z)):
        e = np.zeros(len(z))
        e[j] = H
        cols.append((fn(z + e) - fn(z - e)) / (2 * H))
    return np.stack(cols, axis=-1)


def test_euler_derivatives_are_the_differences():
    """dM/da and d2M/da2 of M = Rz Rx Ry equal central differences of M and dM (1e-8)."""
    a = np.array([0.4, -0.3, 0.7])
    m, dm, d2m = euler_zxy_derivatives(a)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-15)
    fd = _central(lambda x: euler_zxy_derivatives(x)[0], a)
    np.testing.assert_allclose(np.moveaxis(dm, 0, -1), fd, atol=1e-8)
    fd2 = _central(lambda x: euler_zxy_derivatives(x)[1], a)
    np.testing.assert_allclose(np.moveaxis(d2m, 1, -1), fd2, atol=1e-8)


def test_patellar_point_and_segment_hessians():
    """A quadriceps insertion on the patella: its position equals Pinocchio's (femoral knee
    frame, 1e-14 m) through the tendon model; dp/dz, d2p/dz2 (symmetric), dl/dz and d2l/dz2 of
    the segment from a femoral point equal central differences (errors <= 1.3e-10 of entries
    up to ~3: tolerance 1e-8, >75x clear)."""
    lm = with_patellar_tendon(build_model(neutral_pose=NEUTRAL))
    t, ratio = lm.patellar_tendon, lm.description.patella_flexion_ratio
    z = _state(lm, np.random.default_rng(3))
    points = np.array([[-0.0055, 0.049, 0.0044], [-0.0055, 0.049, -0.0044]])
    pat, hip = lm.joint_ids["patellofemoral"], lm.joint_ids["hip"]
    data = lm.model.createData()

    def pinocchio_points(zz):
        q = lm.neutral_q()
        q[lm.tibiofemoral] = tibiofemoral_q(zz[:6])
        q[lm.patellofemoral] = tendon_patella_q(lm, zz[:6], zz[6:])[0]
        pin.forwardKinematics(lm.model, data, q)
        o_m_k = data.oMi[hip] * lm.model.jointPlacements[pat]
        return np.array([o_m_k.actInv(data.oMi[pat].act(c)) for c in points])

    def hessian(zz):
        return patella_point_hessian(zz[:6], zz[6:], points, t.knee_M_insert0, t.tuberosity_m,
                                     t.length_m, ratio)

    p, dp, d2p = hessian(z)
    np.testing.assert_allclose(p, pinocchio_points(z), atol=1e-14)
    np.testing.assert_allclose(dp, _central(pinocchio_points, z), atol=1e-8)
    np.testing.assert_allclose(d2p, _central(lambda zz: hessian(zz)[1], z), atol=1e-8)
    np.testing.assert_array_equal(d2p, np.swapaxes(d2p, 2, 3))
    o = np.array([0.03, -0.28, 0.04])

    def length(zz):
        return np.linalg.norm(pinocchio_points(zz)[0] - o)

    def gradient(zz):
        a, b, c = hessian(zz)
        return segment_length_hessian(a[0] - o, b[0], c[0])[1]

    ell, dl, d2l = segment_length_hessian(p[0] - o, dp[0], d2p[0])
    assert ell == length(z)
    np.testing.assert_allclose(dl, _central(length, z), atol=1e-8)
    np.testing.assert_allclose(d2l, _central(gradient, z), atol=1e-8)


class _NoContact:
    """A patellofemoral 'contact' that carries no load."""

    def __call__(self, m):
        return SimpleNamespace(force_N=np.zeros(3), moment_Nm=np.zeros(3), force_total_N=0.0)


def test_tension_part_is_the_jacobian_of_the_tension_change():
    """FdkKnee.tension_part(dF) equals the central-difference Jacobian of r(z, F + dF) -
    r(z, F) (the same states, so ligaments, contacts and gravity cancel; pelvis and hip flexed
    so that rectus femoris' origin is off the femur's axes): the residual's muscle part is
    F dL/dz and its Jacobian F d2L/dz2. dF 100-400 N on the quadriceps: all ten rows and
    columns agree; with 300 N more on the hamstrings and gastrocnemii (paths not on the
    patella) the patellar rows and columns still do. Entries up to ~7e3 (N/m on the
    translations), differences within ~1e-6: tolerance 1e-4 (>100x)."""
    lm = build_model(neutral_pose=NEUTRAL)
    knee = build_knee(lm, JOINT_LINE, CondyleContact(), FdkSettings(quadriceps_tone_N=0.0),
                      MskSettings(), muscles=False, patellofemoral=_NoContact())
    lm = knee.lm
    z = _state(lm, np.random.default_rng(7))
    q_frame = lm.neutral_q()
    q_frame[lm.indices(("pelvis_tilt", "hip_flexion"))] = (0.2, 0.4)
    zero = np.zeros(lm.nq)
    quads = quadriceps_preload(lm, 1.0) > 0
    base = quadriceps_preload(lm, 200.0)

    def no_load(data):
        return np.zeros((lm.model.njoints, 6))

    def jacobian_of_change(change):
        def gap(zz):
            return (knee.evaluate(q_frame, zero, zero, no_load, zz, base + change).residual
                    - knee.evaluate(q_frame, zero, zero, no_load, zz, base).residual)
        return _central(gap, z)[:, knee.free]

    change = np.where(quads, np.linspace(100.0, 400.0, lm.n_muscles), 0.0)
    part = knee.tension_part(z, q_frame, change)[np.ix_(knee.free, knee.free)]
    assert np.abs(part).max() > 10.0
    np.testing.assert_allclose(part, jacobian_of_change(change), atol=1e-4)
    others = np.isin(lm.muscle_names, ("semimem", "semiten", "bifem_lh", "gas_med", "gas_lat"))
    fd = jacobian_of_change(np.where(others, 300.0, change))
    pat = np.arange(5, 10)
    np.testing.assert_allclose(part[:, pat], fd[:, pat], atol=1e-4)
    np.testing.assert_allclose(part[pat], fd[pat], atol=1e-4)
    assert np.abs(part[:5, :5] - fd[:5, :5]).max() > 1.0  # their tibiofemoral part: secant's
