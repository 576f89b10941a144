"""The elastic-foundation kernel (cosim.contact.kernel) against a per-node loop of its equations,
its analytic Jacobian against central differences, frame invariance and exact culling."""

import numpy as np
import pytest

from cosim.contact import ContactLaw, ContactSettings
from cosim.contact.kernel import ElasticLayer, layer_contact, node_clusters, nodes_within
from cosim.implant import Sphere

RNG_SEED = 20


def _rotation(axis, angle) -> np.ndarray:
    """Rodrigues' rotation matrix about a unit axis."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def _transform(rng, scale=0.02) -> np.ndarray:
    axis = rng.normal(size=3)
    m = np.eye(4)
    m[:3, :3] = _rotation(axis / np.linalg.norm(axis), rng.uniform(0.2, 2.5))
    m[:3, 3] = rng.normal(size=3) * scale
    return m


def _layer(rng, n=23, half=0.012) -> ElasticLayer:
    """A curved patch y = a (x² + z²) in its own frame: jittered nodes, gradient normals,
    uneven areas and thickness."""
    g = np.linspace(-half, half, n)
    x, z = (a.ravel() for a in np.meshgrid(g, g))
    x = x + rng.uniform(-1e-4, 1e-4, x.size)
    a = 4.0
    p = np.stack([x, a * (x * x + z * z), z], axis=1)
    nrm = np.stack([-2 * a * x, np.ones_like(x), -2 * a * z], axis=1)
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    area = (2 * half / (n - 1)) ** 2 * rng.uniform(0.8, 1.2, x.size)
    return ElasticLayer(p, nrm, area, rng.uniform(0.006, 0.01, x.size))


def _case(rng):
    """Layer at w_M_l, a sphere pressed 0.3 mm into its centre at w_M_s (both random)."""
    layer = _layer(rng)
    w_m_l, w_m_s = _transform(rng), np.eye(4)
    radius = 0.03
    centre_l = np.array([0.001, radius - 3e-4, -0.002])  # layer frame, above the apex
    w_m_s[:3, :3] = _transform(rng)[:3, :3]
    w_m_s[:3, 3] = w_m_l[:3, :3] @ centre_l + w_m_l[:3, 3]
    return layer, Sphere((0.0, 0.0, 0.0), radius), w_m_l, w_m_s


def _naive(surface, layer, s, origin, w_m_s, w_m_l, slip=None, groups=None, n_groups=1):
    """The kernel's equations node by node (no candidate search: every node is tested)."""
    mu = s.friction_coefficient
    force, moment = np.zeros(3), np.zeros(3)
    group_force = np.zeros((n_groups, 3))
    pressure = np.zeros(len(layer.positions))
    for i in range(len(layer.positions)):
        x = w_m_l[:3, :3] @ layer.positions[i] + w_m_l[:3, 3]
        n = w_m_l[:3, :3] @ layer.normals[i]
        d, nf = surface.signed_distance((w_m_s[:3, :3].T @ (x - w_m_s[:3, 3]))[None])
        nf = w_m_s[:3, :3] @ nf[0]
        c = -nf @ n
        if c <= 0 or -d[0] <= 0:
            continue
        delta = -d[0] / max(c, s.min_normal_cosine)
        strain = delta / layer.thickness[i]
        if s.law is ContactLaw.LINEAR:
            p = s.aggregate_modulus_Pa * strain
        else:
            p = -s.aggregate_modulus_Pa * np.log(1 - strain)
        direction = n.copy()
        if slip is not None and mu > 0:
            direction -= mu * slip[i] / np.linalg.norm(slip[i])
        f = p * layer.areas[i] * direction
        pressure[i] = p
        force += f
        moment += np.cross(x - origin, f)
        group_force[0 if groups is None else groups[i]] += f
    return pressure, force, moment, group_force


@pytest.mark.parametrize("law", [ContactLaw.LINEAR, ContactLaw.LOG])
def test_kernel_matches_the_node_loop(law):
    """Pressure, force, moment and group forces equal the per-node loop to 1e-12 with both
    frames placed, friction along a random slip and two node groups."""
    rng = np.random.default_rng(RNG_SEED)
    layer, sphere, w_m_l, w_m_s = _case(rng)
    s = ContactSettings(law=law, friction_coefficient=0.04)
    slip = rng.normal(size=(len(layer.positions), 3))
    groups = (layer.positions[:, 0] > 0).astype(np.int8)
    origin = rng.normal(size=3) * 0.01
    res = layer_contact(sphere, layer, s, origin, w_M_s=w_m_s, w_M_l=w_m_l, slip=slip,
                        groups=groups, n_groups=2)
    p, f, m, g = _naive(sphere, layer, s, origin, w_m_s, w_m_l, slip, groups, 2)
    assert res.active.size > 20  # a real contact patch, not a few nodes
    np.testing.assert_allclose(res.pressure_Pa, p, rtol=1e-12, atol=1e-12 * p.max())
    np.testing.assert_allclose(res.force_N, f, rtol=1e-12, atol=1e-12 * np.abs(f).max())
    np.testing.assert_allclose(res.moment_Nm, m, rtol=1e-12, atol=1e-12 * np.abs(m).max())
    np.testing.assert_allclose(res.group_force_N, g, rtol=1e-12, atol=1e-12 * np.abs(g).max())
    np.testing.assert_allclose(res.group_force_N.sum(axis=0), res.force_N, rtol=1e-12)
    frictionless = layer_contact(sphere, layer, s, origin, w_M_s=w_m_s, w_M_l=w_m_l)
    np.testing.assert_allclose(res.force_N - frictionless.force_N, res.friction_force_N,
                               rtol=1e-9, atol=1e-12 * np.abs(f).max())
    assert np.linalg.norm(res.friction_force_N) > 1e-3 * np.linalg.norm(res.force_N)
    assert res.contact_area_m2 == pytest.approx(layer.areas[res.active].sum(), rel=1e-14)


def test_jacobian_matches_central_differences():
    """∂(M, F)/∂q for rotations about the moment origin around three skew axes and the three
    translations (origin moving with the surface), against central differences of the kernel:
    agreement to 1e-4 of the largest entry (the normal held fixed is a second-order effect)."""
    rng = np.random.default_rng(RNG_SEED + 1)
    layer, sphere, w_m_l, w_m_s = _case(rng)
    s = ContactSettings(friction_coefficient=0.04)
    slip = rng.normal(size=(len(layer.positions), 3))
    axes = rng.normal(size=(3, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    origin = w_m_s[:3, 3] + rng.normal(size=3) * 0.005  # a point of the moving surface

    def wrench(j, h):
        g, o = np.eye(4), origin.copy()
        if j < 3:  # rotate the surface about the origin
            g[:3, :3] = _rotation(axes[j], h)
            g[:3, 3] = origin - g[:3, :3] @ origin
        else:
            g[j - 3, 3] = h
            o[j - 3] += h
        r = layer_contact(sphere, layer, s, o, w_M_s=g @ w_m_s, w_M_l=w_m_l, slip=slip)
        return np.concatenate([r.moment_Nm, r.force_N])

    res = layer_contact(sphere, layer, s, origin, w_M_s=w_m_s, w_M_l=w_m_l, slip=slip,
                        rotation_axes=axes, jacobian=True)
    steps = [1e-7] * 3 + [1e-9] * 3
    fd = np.stack([(wrench(j, h) - wrench(j, -h)) / (2 * h) for j, h in enumerate(steps)], 1)
    assert np.max(np.abs(res.jacobian - fd)) < 1e-4 * np.max(np.abs(fd))
    assert layer_contact(sphere, layer, s, origin, w_M_s=w_m_s, w_M_l=w_m_l).jacobian is None


def test_frames_are_interchangeable():
    """Placing the layer with w_M_l, placing it by hand, or working in the layer frame (surface
    at l_M_s = w_M_l⁻¹ w_M_s) gives the same pressures and the wrench rotated: the kernel is
    invariant under a rigid motion of both bodies."""
    rng = np.random.default_rng(RNG_SEED + 2)
    layer, sphere, w_m_l, w_m_s = _case(rng)
    s = ContactSettings()
    rot, t = w_m_l[:3, :3], w_m_l[:3, 3]
    origin = rng.normal(size=3) * 0.01
    ref = layer_contact(sphere, layer, s, origin, w_M_s=w_m_s, w_M_l=w_m_l)
    by_hand = ElasticLayer(layer.positions @ rot.T + t, layer.normals @ rot.T, layer.areas,
                           layer.thickness)
    placed = layer_contact(sphere, by_hand, s, origin, w_M_s=w_m_s)
    local = layer_contact(sphere, layer, s, rot.T @ (origin - t),
                          w_M_s=np.linalg.inv(w_m_l) @ w_m_s)
    for other in (placed, local):
        np.testing.assert_allclose(other.pressure_Pa, ref.pressure_Pa, rtol=1e-9,
                                   atol=1e-9 * ref.peak_pressure_Pa)
    np.testing.assert_allclose(placed.force_N, ref.force_N, rtol=1e-12)
    np.testing.assert_allclose(rot @ local.force_N, ref.force_N, rtol=1e-9,
                               atol=1e-9 * np.linalg.norm(ref.force_N))
    np.testing.assert_allclose(rot @ local.moment_Nm, ref.moment_Nm, rtol=1e-9,
                               atol=1e-9 * np.linalg.norm(ref.moment_Nm))
    np.testing.assert_allclose(local.centre_of_pressure_m[0] @ rot.T + t,
                               ref.centre_of_pressure_m[0], atol=1e-12)


def test_culling_is_exact():
    """Cluster culling (clusters built in the layer frame, layer placed by w_M_l) and the
    caller's near set give the same contact as testing every bounding-box candidate, with
    fewer nodes tested; out of contact the cluster bound is a valid (lower) gap."""
    rng = np.random.default_rng(RNG_SEED + 3)
    layer, sphere, w_m_l, w_m_s = _case(rng)
    s = ContactSettings()
    origin = w_m_s[:3, 3]
    clusters = node_clusters(layer.positions, cell_size=3e-3)
    full = layer_contact(sphere, layer, s, origin, w_M_s=w_m_s, w_M_l=w_m_l)
    culled = layer_contact(sphere, layer, s, origin, w_M_s=w_m_s, w_M_l=w_m_l,
                           clusters=clusters)
    w_positions = layer.positions @ w_m_l[:3, :3].T + w_m_l[:3, 3]
    near = nodes_within(sphere, w_positions, 1e-3, w_m_s)
    by_set = layer_contact(sphere, layer, s, origin, w_M_s=w_m_s, w_M_l=w_m_l, nodes=near)
    assert culled.n_candidates < full.n_candidates and by_set.n_candidates < full.n_candidates
    for other in (culled, by_set):
        np.testing.assert_array_equal(other.pressure_Pa, full.pressure_Pa)
        np.testing.assert_allclose(other.force_N, full.force_N, rtol=1e-14)
    lifted = w_m_s.copy()
    lifted[:3, 3] += w_m_l[:3, :3] @ np.array([0.0, 2e-3, 0.0])  # 1.7 mm clear of the apex
    apart = layer_contact(sphere, layer, s, origin, w_M_s=lifted, w_M_l=w_m_l,
                          clusters=clusters)
    exact = layer_contact(sphere, layer, s, origin, w_M_s=lifted, w_M_l=w_m_l)
    assert apart.active.size == 0 and exact.active.size == 0
    assert 0 < apart.min_gap_m <= exact.min_gap_m == pytest.approx(1.7e-3, rel=0.02)
