"""Build a parametric implant: the analytic femoral component and a closed, dished insert.

Insert articular surface
------------------------
Each compartment j (medial at z_j = -s/2, lateral at z_j = +s/2 for a right knee, s the condylar
spacing) is a dish whose sagittal and coronal sections through its dwell point are circles of
radius R_ts = R_d / c_sag and R_tc = R_c / c_cor (conformity = femoral / tibial radius, seed 002).
In a frame tilted by the posterior slope beta about z (tangent ``e_s = (cos b, sin b)``, normal
``e_n = (-sin b, cos b)`` in the x-y plane) the dish is the separable height

    H(s, z) = f(s - s_c; 1/R_ts) + f(z - z_j; 1/R_tc) - f(-s_c; 1/R_ts),
    f(u; k) = k u^2 / (1 + sqrt(1 - k^2 u^2))          (a circle of curvature k, f(0) = 0)

and the surface point is ``D + s e_s + H e_n`` with D = (dwell_ap, min_thickness). The offset
``s_c = R_ts sin(beta)`` puts the point with a horizontal tangent — the dwell point, the lowest
point of the compartment — exactly at D. Past the slope ``max_wall_angle`` the circles continue
as straight lines. The articular surface is the lower of the two dishes (their intersection is
the intercondylar ridge), capped at ``min_thickness + max_rise``. For a given (x, z) the local
s is found by Newton iterations on ``x = D_x + s cos(beta) - H sin(beta)`` (monotone for slopes
below 15 deg).

Neutral pose
------------
The femoral distal points are (0, -R_d, +-s/2) with outward normal -y; the dwell points are
(dwell_ap, t_min, +-s/2) with normal +y. The translation (dwell_ap, t_min + R_d, 0) with no
rotation makes them coincide, and since every femoral radius is smaller than the tibial one
there (conformity < 1) the femur touches the insert only there.
"""

import logging

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cosim.core.frames import Side
from cosim.implant.condyles import CondylarFemur
from cosim.implant.design import DEFAULT_DESIGN, CompartmentDesign, ImplantDesign
from cosim.implant.heightfield import graded_axis, heightfield_insert
from cosim.implant.implant import Implant
from cosim.implant.insert import Insert

__all__ = ["articular_height", "build_implant", "build_insert", "circle_rise", "compartment_height",
           "dwell_points",
           "neutral_pose"]

logger = logging.getLogger(__name__)


def circle_rise(u: ArrayLike, curvature: float, max_angle: float
                ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Rise of a circular profile above its lowest point and its slope.

    ``f(u) = k u^2 / (1 + sqrt(1 - k^2 u^2))`` for ``|k u| <= sin(max_angle)``, continued along
    its tangent beyond; ``k = 0`` gives a flat profile.

    Parameters
    ----------
    u : offset from the lowest point [m].
    curvature : k = 1 / radius [1/m], >= 0.
    max_angle : profile slope where the circle is continued by a straight line [rad].

    Returns
    -------
    f : rise [m]; df : slope df/du [-].
    """
    u = np.asarray(u, dtype=float)
    if curvature == 0:
        return np.zeros_like(u), np.zeros_like(u)
    k = curvature
    u_lim = np.sin(max_angle) / k
    uc = np.clip(u, -u_lim, u_lim)
    root = np.sqrt(1.0 - (k * uc) ** 2)
    f = k * uc ** 2 / (1.0 + root)
    df = k * uc / root
    beyond = u - uc
    return f + np.tan(max_angle) * np.abs(beyond), np.where(beyond != 0, np.sign(u) *
                                                             np.tan(max_angle), df)


def compartment_height(design: ImplantDesign, comp: CompartmentDesign, z_c: float,
                        x: NDArray, z: NDArray) -> NDArray[np.float64]:
    """y of one compartment's dish at (x, z) [m] (module docstring)."""
    beta = design.posterior_slope
    ks = 1.0 / design.tibial_sagittal_radius(comp)
    kc = 1.0 / design.tibial_coronal_radius(comp)
    alpha = design.max_wall_angle
    s_c = np.sin(beta) / ks if ks > 0 else 0.0
    h0, _ = circle_rise(-s_c, ks, alpha)
    fc, _ = circle_rise(z - z_c, kc, alpha)
    cb, sb = np.cos(beta), np.sin(beta)
    dx = x - design.dwell_ap
    s = dx / cb
    for _ in range(30):
        fs, dfs = circle_rise(s - s_c, ks, alpha)
        g = s * cb - (fs + fc - h0) * sb - dx
        step = g / (cb - dfs * sb)
        s = s - step
        if np.max(np.abs(step)) < 1e-15:
            break
    fs, _ = circle_rise(s - s_c, ks, alpha)
    return design.min_thickness + s * sb + (fs + fc - h0) * cb


def articular_height(design: ImplantDesign, x: ArrayLike, z: ArrayLike) -> NDArray[np.float64]:
    """Height y of the insert's articular surface above the backside at (x, z) [m].

    Parameters
    ----------
    design : the implant parameters.
    x, z : insert-frame coordinates (broadcast) [m].
    """
    x, z = np.broadcast_arrays(np.asarray(x, float), np.asarray(z, float))
    half = design.condylar_spacing / 2
    medial = compartment_height(design, design.medial, -half, x, z)
    lateral = compartment_height(design, design.lateral, half, x, z)
    return np.minimum(np.minimum(medial, lateral), design.min_thickness + design.max_rise)


def dwell_points(design: ImplantDesign) -> NDArray[np.float64]:
    """(2, 3) medial and lateral dwell points (lowest articular points) in the insert frame [m]."""
    half = design.condylar_spacing / 2
    return np.array([[design.dwell_ap, design.min_thickness, -half],
                     [design.dwell_ap, design.min_thickness, half]])


def neutral_pose(design: ImplantDesign) -> tuple[float, ...]:
    """(6,) pose (``POSE_DOFS``) at full extension with the femur touching both dwell points."""
    return (0.0, 0.0, 0.0, design.dwell_ap, design.min_thickness + design.distal_radius, 0.0)


def build_insert(design: ImplantDesign = DEFAULT_DESIGN, element_size: float = 1e-3) -> Insert:
    """Closed insert mesh of ``design`` (right knee), target element size ``element_size`` [m].

    The articular surface is sampled on a structured grid whose lines pass through the dwell
    points, the compartment centres and the midline z = 0; the backside is the plane y = 0.
    Articular nodes with z < 0 are MEDIAL.
    """
    if not 0 < element_size <= 0.01:
        raise ValueError(f"element_size must be in (0, 10 mm], got {element_size} m")
    half = design.condylar_spacing / 2
    ap, ml = design.insert_ap / 2, design.insert_ml / 2
    x = graded_axis([-ap, design.dwell_ap, ap], element_size)
    z = graded_axis([-ml, -half, 0.0, half, ml], element_size)
    gx, gz = np.meshgrid(x, z, indexing="ij")
    return heightfield_insert(x, z, articular_height(design, gx, gz), f"{design.name}_insert")


def build_implant(design: ImplantDesign = DEFAULT_DESIGN, element_size: float = 1e-3,
                  side: Side = Side.RIGHT) -> Implant:
    """The parametric implant of ``design``: analytic femur, meshed insert, neutral pose.

    Parameters
    ----------
    design : parameters (see :class:`ImplantDesign` and ``DESIGNS``).
    element_size : target edge length of the insert mesh [m] (1 mm as in the reference study).
    side : the patient's side. The geometry is always the right-knee form (cosim solves every
        knee as a right knee); ``side`` is recorded for reports and for mirroring results back.
    """
    if not isinstance(side, Side):
        raise TypeError(f"side must be a cosim.core.frames.Side, got {side!r}")
    insert = build_insert(design, element_size)
    femoral = CondylarFemur.from_design(design)
    logger.debug("built %s: %d articular nodes", design.name, insert.n_nodes)
    return Implant(femoral=femoral, insert=insert, side=side, name=design.name, design=design,
                   neutral_pose=neutral_pose(design))
