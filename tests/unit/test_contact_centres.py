"""The condyles' contact centres (cosim.implant.contact_centres) at a pose, and the contact stage's
z of them (cosim.contact.contact_centres_z)."""

import numpy as np

from cosim.contact import contact_centres_z
from cosim.contact.verification import TwoSpheres
from cosim.core.frames import pose_matrix, transform_points
from cosim.implant import Implant, flat_slab
from cosim.implant.contact_centres import compartment_contact_centres

R, D, H = 0.04, 0.02, 0.008


def test_centres_lie_under_the_spheres_at_any_pose():
    """Two spheres (R = 40 mm, z = ±20 mm) over a flat slab (1 mm grid), the femur flexed 0.3
    rad, adducted 0.05 rad (enough to lift the lateral sphere 2 mm off: a joint probe would not
    touch it), rotated and moved 1-2 mm: each compartment pressed 50 µm on its own has its
    pressure patch (radius 2 mm) centred under its sphere's centre, so the centre's x and z are
    the sphere centre's in the insert frame (to the grid's resolution: measured 0.016 mm;
    checked 0.15 mm); its height is the slab top's. contact_centres_z is its z."""
    slab = flat_slab(0.05, 0.09, H, 1e-3)
    implant = Implant(TwoSpheres(R, D), slab, neutral_pose=(0, 0, 0, 0, H, 0))
    pose = np.array([0.3, 0.05, 0.1, 1e-3, H + 1e-3, 2e-3])
    centres = compartment_contact_centres(implant, pose)
    spheres = transform_points(pose_matrix(pose), [[0.0, R, -D], [0.0, R, D]])
    assert spheres[1, 1] - spheres[0, 1] > 1.5e-3  # the lateral sphere is lifted
    np.testing.assert_allclose(centres[:, [0, 2]], spheres[:, [0, 2]], atol=0.15e-3)
    np.testing.assert_allclose(centres[:, 1], H, atol=1e-9)
    np.testing.assert_array_equal(contact_centres_z(implant, pose), centres[:, 2])
