"""The condyles' contact centres on the insert's compartments: where each compartment's resultant
acts under a light, evenly shared contact (geometry only; no contact law, no load).

The one probe both stages use: the rigid knee splits its joint reaction about these centres
(``cosim.msk.knee_cycle``) and the contact stage puts its axial load lines on them
(``cosim.contact.drivers``), so the two agree on the lever arms of the frontal moment.
"""

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cosim.core.errors import InputError
from cosim.core.frames import inverse_transform, pose_matrix, transform_points
from cosim.implant.insert import LATERAL, MEDIAL

__all__ = ["CONTACT_DEPTH_M", "compartment_contact_centres"]

#: [m] penetration of each condyle of :func:`compartment_contact_centres`: a gait-level contact
#: (a linear foundation of UHMWPE 8 mm thick reaches ~13 MPa there)
CONTACT_DEPTH_M = 5e-5


def compartment_contact_centres(implant, pose: ArrayLike | None = None,
                                depth_m: float = CONTACT_DEPTH_M) -> NDArray[np.float64]:
    """(2, 3) contact centres of the femoral condyles on the MEDIAL (row 0) and LATERAL (row 1)
    compartments at ``pose`` (``POSE_DOFS``, default ``implant.neutral_pose``) [m], insert frame.

    With the femur at ``pose``, ``g_i`` the signed distance of articular node ``i`` to the
    femoral surface, each compartment is pressed ``depth_m`` into its closest node: the centre
    is the mean node position weighted as a linear foundation's pressure,

        c = sum_i w_i x_i / sum_i w_i,     w_i = A_i max(0, depth_m - (g_i - min_c g)),

    (``A_i`` node area [m²]): the centre of pressure of a light, evenly shared contact, the
    dwell point of a conforming design, the floor's centre of a flat one. Each compartment is
    pressed on its own, so both have a centre whatever the pose's adduction. On a worn insert
    at the neutral pose the femur is nearest the scars' rims: a split that must not move with
    wear takes the centres of the intact insert.
    """
    ins = implant.insert
    x, area, comp = ins.node_positions, ins.node_areas, ins.compartment
    q = np.asarray(implant.neutral_pose if pose is None else pose, dtype=float)
    gap, _ = implant.femoral.signed_distance(transform_points(inverse_transform(pose_matrix(q)),
                                                              x))
    out = np.zeros((2, 3))
    for row, label in ((0, MEDIAL), (1, LATERAL)):
        sel = comp == label
        if not sel.any():
            raise InputError(f"the insert has no {'medial' if row == 0 else 'lateral'} nodes",
                             ins.name)
        w = area[sel] * np.maximum(depth_m - (gap[sel] - gap[sel].min()), 0.0)
        out[row] = w @ x[sel] / w.sum()
    return out
