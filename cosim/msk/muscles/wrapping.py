"""Muscle paths over wrapping surfaces: the shortest path from ``p`` to ``q`` around a cylinder,
a sphere or an ellipsoid (world frame, metres).

Circle (the planar problem both reduce to; circle at the origin, radius ``R``, ``|p|, |q| > R``):
the path is the tangent from ``p``, an arc and the tangent to ``q``. With ``alpha`` the polar
angle of a point and ``beta = acos(R / |x|)``, a counter-clockwise wrap leaves the tangent from
``p`` at ``phi_1 = alpha_p + beta_p`` and joins the tangent to ``q`` at ``phi_2 = alpha_q -
beta_q`` (clockwise: the signs of ``beta`` swap); its length is

    S = sqrt(|p|^2 - R^2) + R ((phi_2 - phi_1) mod 2 pi) + sqrt(|q|^2 - R^2).

The wrap is active when the straight segment ``p q`` enters the disc; it goes around the side
given (the arc's mid-point on the side of the unit vector ``side``), else the shorter way.

Cylinder (axis ``a`` through ``c``, infinite): the planar problem of the projections on the
plane normal to ``a``; unrolled, the geodesic is a straight line, so the axial coordinate grows
linearly with the projected length ``s`` and the length is ``L = sqrt(S^2 + dz^2)``
(``dz`` the axial distance from ``p`` to ``q``): a helix on the surface.

Sphere (centre ``c``): the great circle in the plane through ``c``, ``p`` and ``q``.

Torus (OpenSim's WrapTorus: centre ``c``, symmetry axis ``a``, ring radius ``R`` (OpenSim's
``outer_radius``, the circle of tube centres in the plane normal to ``a``) and tube radius ``r``
(``inner_radius``)): a path through the hole. The ring point ``c_R`` closest to the segment
``p q`` (a 1-D minimisation of the squared distance ``|x|^2 + R^2 - 2 R |x_perp|`` over the
segment) carries a cylinder of radius ``r`` whose axis is the ring's tangent there; the path is
that cylinder's wrap, passing on the side facing the symmetry axis. A path in a meridian plane
(one containing ``a``) is then exactly the tube circle's planar wrap, the meridian being a
geodesic of the torus. Out of that plane OpenSim's cylinder at the closest ring point is not
stationary in the ends (its length's gradient is not the straight pieces' unit vectors, 5e-6
at 0.3 rad off-plane), so cosim takes the tube section that binds: the ring azimuth, near the
closest one, whose cylinder wrap is longest (a 1-D maximisation). The length is then stationary
in that azimuth and the moment arms below hold exactly; in a meridian plane it is OpenSim's.

Ellipsoid (centre ``c``, semi-axis vectors the columns of ``A``; surface ``x = c + A n``,
``|n| = 1``): no closed form. In the scaled coordinates ``x' = A^-1 (x - c)`` the ellipsoid is
the unit sphere and straight lines stay straight, so the wrap is active exactly when the scaled
segment enters the unit ball; the sphere's great-circle wrap there is the starting path.
Tangency is affine-invariant, so the tangent point from ``p`` lies on its scaled horizon, the
circle ``n . p' = 1``: one angle per tangent point, and the straight pieces touch the surface
without crossing it. Between the tangent points the path is the surface curve ``x(s) = c + A
P(s) / |P(s)|``, ``P`` a Bernstein polynomial (degree 5) whose end control points are the
tangent points; the total length (two tangents and the curve's length by Gauss-Legendre
quadrature of its speed ``|A (I - n n^T) P' / |P||``) is minimised over the two angles and the
inner control points (BFGS, analytic gradient). The family holds the great circle exactly, so
equal radii give the sphere's path; a path in a plane of symmetry gives the ellipse's.

Moment arms: the path length is a minimum over the tangent points ``t_1``, ``t_2`` on the
surface, so to first order it changes as if they were fixed on the wrapping body (envelope
theorem): ``dL = u_1 . (dt_1 - dp) + u_2 . (dq - dt_2)`` with ``u_1 = (t_1 - p) / |t_1 - p|``,
``u_2 = (q - t_2) / |q - t_2|`` and the tangent points moving with the body
(:func:`cosim.msk.muscles.geometry.muscle_geometry`).

Potential pitfalls: a point inside the surface, or a straight line that misses it, gives no
wrap (the path is then straight even on the ``side`` it should not cross); a cylinder is
infinite (OpenSim's cylinder length is not applied). An ellipsoid path is the local minimum
reached from the scaled sphere's path (the side rule applies there), or from a previous solve
(``warm``: a trial's frames start from the last frame's path), a small optimisation per call;
OpenSim's own ellipsoid paths are not always the shortest (docs/msk.md).
"""

import math
from dataclasses import dataclass
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize

from cosim.core.vectors import cross3

__all__ = ["Wrap", "circle_wrap", "cylinder_basis", "cylinder_wrap", "cylinder_wrap_hessian",
           "ellipsoid_wrap", "sphere_wrap", "torus_wrap"]


@dataclass(frozen=True)
class Wrap:
    """One wrapped segment: ``active``; tangent points ``t1``, ``t2`` (3,) [m]; ``length_m``
    of the whole path from ``p`` to ``q`` (straight when inactive); ``state``: an ellipsoid
    path's control points in the scaled (body-fixed) frame, (degree + 1, 3), and the solver's
    inverse Hessian, to start the next solve from (None for the other surfaces)."""

    active: bool
    t1: NDArray[np.float64]
    t2: NDArray[np.float64]
    length_m: float
    state: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None


def _segment_enters_disc(px: float, py: float, qx: float, qy: float, radius: float) -> bool:
    dx, dy = qx - px, qy - py
    t = min(max(-(px * dx + py * dy) / max(dx * dx + dy * dy, 1e-300), 0.0), 1.0)
    cx, cy = px + t * dx, py + t * dy
    return cx * cx + cy * cy < radius * radius


def circle_wrap(p: ArrayLike, q: ArrayLike, radius: float, side: ArrayLike | None = None):
    """Planar wrap of the segment ``p -> q`` (2,) around the circle of ``radius`` at the origin.

    Returns
    -------
    (active, phi_1, phi_2, d_1, arc, d_2) : angles of the tangent points [rad], tangent lengths
    and arc length [m] (zeros when inactive).

    Scalar arithmetic (``math``): it runs once per wrap candidate and frame.
    """
    px, py, qx, qy = float(p[0]), float(p[1]), float(q[0]), float(q[1])
    rp, rq = math.hypot(px, py), math.hypot(qx, qy)
    if rp <= radius or rq <= radius or not _segment_enters_disc(px, py, qx, qy, radius):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    ap, aq = math.atan2(py, px), math.atan2(qy, qx)
    bp, bq = math.acos(radius / rp), math.acos(radius / rq)
    two_pi = 2.0 * math.pi
    ccw = (ap + bp, aq - bq, (aq - bq - ap - bp) % two_pi)
    cw = (ap - bp, aq + bq, (ap - bp - aq - bq) % two_pi)
    if side is None:
        phi1, phi2, delta = ccw if ccw[2] <= cw[2] else cw
    else:
        s0, s1 = float(side[0]), float(side[1])
        mid_ccw, mid_cw = ccw[0] + ccw[2] / 2.0, cw[0] - cw[2] / 2.0
        dot_ccw = math.cos(mid_ccw) * s0 + math.sin(mid_ccw) * s1
        dot_cw = math.cos(mid_cw) * s0 + math.sin(mid_cw) * s1
        phi1, phi2, delta = ccw if dot_ccw >= dot_cw else cw
    d1, d2 = math.sqrt(rp * rp - radius * radius), math.sqrt(rq * rq - radius * radius)
    return True, phi1, phi2, d1, radius * delta, d2


def cylinder_basis(axis: ArrayLike) -> tuple[NDArray, NDArray]:
    """Two unit vectors completing ``axis`` to a right-handed frame."""
    helper = np.zeros(3)
    helper[int(np.argmin(np.abs(axis)))] = 1.0
    e1 = cross3(axis, helper)
    e1 /= np.sqrt(e1 @ e1)
    return e1, cross3(axis, e1)


def _straight(p, q) -> Wrap:
    return Wrap(False, q.copy(), q.copy(), float(np.linalg.norm(q - p)))


def cylinder_wrap(p: ArrayLike, q: ArrayLike, centre: ArrayLike, axis: ArrayLike,
                  radius: float, side: ArrayLike | None = None,
                  basis: tuple[NDArray, NDArray] | None = None) -> Wrap:
    """Shortest path from ``p`` to ``q`` (3,) [m] over an infinite cylinder (module docstring).

    Parameters
    ----------
    centre : (3,) a point of the axis [m]; axis : (3,) its direction (unit).
    radius : [m]; side : (3,) direction (world) towards which the path passes, or None.
    basis : two unit vectors completing ``axis`` to a right-handed frame (default: derived).
    """
    p, q, c, a = (np.asarray(x, dtype=float) for x in (p, q, centre, axis))
    e1, e2 = cylinder_basis(a) if basis is None else basis
    rel_p, rel_q = p - c, q - c
    p2, q2 = (float(rel_p @ e1), float(rel_p @ e2)), (float(rel_q @ e1), float(rel_q @ e2))
    if side is None:
        s2 = None
    else:
        side = np.asarray(side, dtype=float)
        s2 = (float(side @ e1), float(side @ e2))
    active, phi1, phi2, d1, arc, d2 = circle_wrap(p2, q2, radius, s2)
    if not active:
        return _straight(p, q)
    zp, zq = float(rel_p @ a), float(rel_q @ a)
    total = d1 + arc + d2
    z1 = zp + (zq - zp) * d1 / total
    z2 = zp + (zq - zp) * (d1 + arc) / total
    t1 = c + (radius * math.cos(phi1)) * e1 + (radius * math.sin(phi1)) * e2 + z1 * a
    t2 = c + (radius * math.cos(phi2)) * e1 + (radius * math.sin(phi2)) * e2 + z2 * a
    return Wrap(True, t1, t2, math.hypot(total, zq - zp))


def cylinder_wrap_hessian(p: ArrayLike, q: ArrayLike, centre: ArrayLike, axis: ArrayLike,
                          radius: float, side: ArrayLike | None = None,
                          basis: tuple[NDArray, NDArray] | None = None
                          ) -> tuple[Wrap, NDArray[np.float64], NDArray[np.float64]]:
    """:func:`cylinder_wrap` and the gradient (6,) and Hessian (6, 6) of its length in the end
    points ``x = (p, q)`` [m] (-, 1/m), the cylinder fixed; a straight segment's when inactive.

    In the plane normal to the axis (lift ``E = [e1 e2]``, projections ``p', q'``) the wrapped
    length ``S = d_1 + arc + d_2`` has ``dS/dp' = -u_1' = (p' - t_1') / d_1`` (``u_1'`` the
    in-plane unit vector from ``p'`` towards the tangent point; the module docstring's ``u_1``
    is the 3-D one): moving ``p'`` along the tangent lengthens ``d_1``, across it turns the
    tangent point by ``dphi_1 = n_1 . dp' / d_1`` and the arc loses what ``d_1`` gains, so
    ``d2S/dp'2 = (I - u_1' u_1'^T) / d_1`` (the tangent line pivots about ``t_1`` like a
    straight segment of length ``d_1``), likewise at ``q'``, and no cross term. With the axial
    run ``h = (q - p) . a`` and ``L = sqrt(S^2 + h^2)``: ``dL = (S dS + h dh) / L`` and
    ``d2L = (dS dS^T + S d2S + dh dh^T - dL dL^T) / L``."""
    w = cylinder_wrap(p, q, centre, axis, radius, side, basis)
    p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
    if not w.active:
        v = q - p
        u = v / w.length_m
        g = np.r_[-u, u]
        block = (np.eye(3) - np.outer(u, u)) / w.length_m
        return w, g, np.block([[block, -block], [-block, block]])
    a = np.asarray(axis, dtype=float)
    e1, e2 = cylinder_basis(a) if basis is None else basis
    lift = np.array([e1, e2]).T  # (3, 2)
    g_s, h_s = np.zeros(6), np.zeros((6, 6))
    for k, (end, tangent) in enumerate(((p, w.t1), (q, w.t2))):
        d = lift.T @ (end - tangent)  # in the plane, from the tangent point to the end
        d_len = float(np.sqrt(d @ d))
        u = d / d_len
        g_s[3 * k:3 * k + 3] = lift @ u
        h_s[3 * k:3 * k + 3, 3 * k:3 * k + 3] = lift @ (np.eye(2) - np.outer(u, u)) @ lift.T \
            / d_len
    h = float((q - p) @ a)
    s = float(np.sqrt(max(w.length_m ** 2 - h * h, 0.0)))  # d_1 + arc + d_2
    g_h = np.r_[-a, a]
    g = (s * g_s + h * g_h) / w.length_m
    hess = (np.outer(g_s, g_s) + s * h_s + np.outer(g_h, g_h) - np.outer(g, g)) / w.length_m
    return w, g, hess


def sphere_wrap(p: ArrayLike, q: ArrayLike, centre: ArrayLike, radius: float,
                side: ArrayLike | None = None) -> Wrap:
    """Shortest path from ``p`` to ``q`` (3,) [m] over a sphere: the great-circle wrap in the
    plane of ``centre``, ``p`` and ``q`` (module docstring); ``side`` as for the cylinder."""
    p, q, c = (np.asarray(x, dtype=float) for x in (p, q, centre))
    rel_p, rel_q = p - c, q - c
    e1 = rel_p / np.linalg.norm(rel_p)
    normal = cross3(rel_p, rel_q)
    if np.linalg.norm(normal) < 1e-12 * np.linalg.norm(rel_p) * np.linalg.norm(rel_q):
        if side is None:  # p, centre and q in line: any plane through them; take a fixed one
            normal = cylinder_basis(e1)[0]
        else:
            normal = cross3(e1, np.asarray(side, dtype=float))
    normal /= np.linalg.norm(normal)
    e2 = cross3(normal, e1)
    p2, q2 = np.array([rel_p @ e1, 0.0]), np.array([rel_q @ e1, rel_q @ e2])
    s2 = None if side is None else np.array([np.asarray(side) @ e1, np.asarray(side) @ e2])
    active, phi1, phi2, d1, arc, d2 = circle_wrap(p2, q2, radius, s2)
    if not active:
        return _straight(p, q)
    t1 = c + radius * (np.cos(phi1) * e1 + np.sin(phi1) * e2)
    t2 = c + radius * (np.cos(phi2) * e1 + np.sin(phi2) * e2)
    return Wrap(True, t1, t2, d1 + arc + d2)


def _closest_ring_point(p: NDArray, q: NDArray, ring_radius: float, n_samples: int = 33):
    """Parameter ``u`` in [0, 1] of the point of ``p + u (q - p)`` closest to the circle of
    ``ring_radius`` about the z axis in the plane z = 0 (torus frame), and that circle point."""
    from scipy.optimize import minimize_scalar

    d = q - p

    def dist2(u):
        x = p + u * d
        return x @ x + ring_radius ** 2 - 2.0 * ring_radius * np.hypot(x[0], x[1])

    grid = np.linspace(0.0, 1.0, n_samples)
    x = p[None, :] + grid[:, None] * d[None, :]
    f = (x * x).sum(1) + ring_radius ** 2 - 2.0 * ring_radius * np.hypot(x[:, 0], x[:, 1])
    k = int(np.argmin(f))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, n_samples - 1)]
    u = float(minimize_scalar(dist2, bounds=(lo, hi), method="bounded",
                              options={"xatol": 1e-12}).x)
    x = p + u * d
    rho = np.hypot(x[0], x[1])
    radial = np.array([x[0] / rho, x[1] / rho, 0.0]) if rho > 0 else np.array([1.0, 0.0, 0.0])
    return u, ring_radius * radial


def torus_wrap(p: ArrayLike, q: ArrayLike, centre: ArrayLike, axis: ArrayLike,
               ring_radius: float, tube_radius: float) -> Wrap:
    """Path from ``p`` to ``q`` (3,) [m] through a torus' hole over its tube (OpenSim's
    WrapTorus, module docstring).

    Parameters
    ----------
    centre : (3,) torus centre [m]; axis : (3,) unit symmetry axis.
    ring_radius : radius of the circle of tube centres [m]; tube_radius : tube radius [m].
    """
    from scipy.optimize import minimize_scalar

    p, q, c, a = (np.asarray(x, dtype=float) for x in (p, q, centre, axis))
    e1, e2 = cylinder_basis(a)
    frame = np.array([e1, e2, a])   # rows: torus axes in world
    _, ring = _closest_ring_point(frame @ (p - c), frame @ (q - c), ring_radius)
    phi0 = float(np.arctan2(ring[1], ring[0]))

    def over(phi: float) -> Wrap:
        radial = np.array([np.cos(phi), np.sin(phi), 0.0])
        tangent = np.array([-radial[1], radial[0], 0.0])
        return cylinder_wrap(p, q, c + ring_radius * (frame.T @ radial), frame.T @ tangent,
                             tube_radius, frame.T @ -radial)

    first = over(phi0)
    if not first.active:
        return first
    # the tube section that binds: the longest of the sections' wraps near the closest one
    best = minimize_scalar(lambda phi: -over(phi).length_m, bounds=(phi0 - 0.5, phi0 + 0.5),
                           method="bounded", options={"xatol": 1e-10})
    return over(float(best.x)) if -best.fun > first.length_m else first


def _bernstein(degree: int, t: NDArray) -> tuple[NDArray, NDArray]:
    """(n, degree + 1) Bernstein basis and its derivative at parameters ``t`` (n,) in [0, 1]."""
    t = np.asarray(t, dtype=float)[:, None]
    k = np.arange(degree + 1)[None, :]
    binom = np.array([comb(degree, i) for i in range(degree + 1)], dtype=float)
    basis = binom * t ** k * (1.0 - t) ** (degree - k)
    lower = np.hstack([np.zeros((len(t), 1)), _bernstein(degree - 1, t[:, 0])[0]]) \
        if degree > 0 else np.zeros_like(basis)
    upper = np.hstack([lower[:, 1:], np.zeros((len(t), 1))])
    return basis, degree * (lower - upper)


def _horizon(x: NDArray) -> tuple[NDArray, float, NDArray, NDArray]:
    """Tangent points on the unit sphere seen from ``x`` (|x| > 1): the circle ``n . x = 1``,
    ``n = o + rho (cos phi e1 + sin phi e2)``; returns ``(o, rho, e1, e2)``."""
    r2 = x @ x
    e1, e2 = cylinder_basis(x / np.sqrt(r2))
    return x / r2, float(np.sqrt(1.0 - 1.0 / r2)), e1, e2


class _EllipsoidPath:
    """Length of ``p -> x(0)``, the surface curve ``x(s) = c + A P(s)/|P(s)|``, ``x(1) -> q``
    and its gradient. Unknowns: the angles of the two tangent points on the scaled horizons of
    ``p`` and ``q`` (so both straight pieces touch the surface, never cross it) and the inner
    Bernstein control points of ``P``; the curve's length by Gauss-Legendre quadrature of its
    speed ``|A (I - n n^T) P' / |P||``."""

    def __init__(self, a_mat, centre, p, q, degree: int, n_nodes: int):
        self.a, self.c, self.p, self.q = a_mat, centre, p, q
        self.ata = a_mat.T @ a_mat
        a_inv = np.linalg.inv(a_mat)
        self.horizons = (_horizon(a_inv @ (p - centre)), _horizon(a_inv @ (q - centre)))
        x, w = np.polynomial.legendre.leggauss(n_nodes)
        self.w = 0.5 * w
        self.b, self.db = _bernstein(degree, 0.5 * (x + 1.0))

    def ends(self, phi):
        """(2, 3) scaled tangent points and (2, 3) their derivatives by the angles."""
        pts, der = np.zeros((2, 3)), np.zeros((2, 3))
        for i, ((o, rho, e1, e2), a) in enumerate(zip(self.horizons, phi, strict=True)):
            pts[i] = o + rho * (np.cos(a) * e1 + np.sin(a) * e2)
            der[i] = rho * (-np.sin(a) * e1 + np.cos(a) * e2)
        return pts, der

    def angles(self, t1, t2) -> NDArray:
        return np.array([np.arctan2((t - o) @ e2, (t - o) @ e1)
                         for t, (o, _, e1, e2) in zip((t1, t2), self.horizons, strict=True)])

    def control(self, x) -> NDArray:
        ends, _ = self.ends(x[:2])
        return np.vstack([ends[0], x[2:].reshape(-1, 3), ends[1]])

    def __call__(self, x):
        ctrl = self.control(x)
        big_p, v = self.b @ ctrl, self.db @ ctrl                  # (n, 3) curve, derivative
        rho = np.sqrt(np.einsum("ij,ij->i", big_p, big_p))[:, None]
        n = big_p / rho
        nv = np.einsum("ij,ij->i", n, v)[:, None]
        y = (v - n * nv) / rho                                    # d(unit P)/ds
        ay = y @ self.a.T
        speed = np.sqrt(np.einsum("ij,ij->i", ay, ay))[:, None]
        g = (y @ self.ata) / speed                                # d speed / d y
        gn = np.einsum("ij,ij->i", g, n)[:, None]
        gy = np.einsum("ij,ij->i", g, y)[:, None]
        grad_v = (g - n * gn) / rho
        grad_p = -nv * (g - n * gn) / rho ** 2 - gn * y / rho - gy * n / rho
        length = float(self.w @ speed[:, 0])
        grad = self.b.T @ (self.w[:, None] * grad_p) + self.db.T @ (self.w[:, None] * grad_v)
        ends, der = self.ends(x[:2])
        g_phi = np.zeros(2)
        for i, (row, outside) in enumerate(((0, self.p), (-1, self.q))):  # straight pieces
            d = self.c + self.a @ ends[i] - outside
            dist = np.sqrt(d @ d)
            length += dist
            g_phi[i] = (grad[row] + self.a.T @ (d / dist)) @ der[i]
        return length, np.r_[g_phi, grad[1:-1].ravel()]

    def tangent_points(self, x) -> tuple[NDArray, NDArray]:
        ends, _ = self.ends(x[:2])
        return self.c + self.a @ ends[0], self.c + self.a @ ends[1]


def ellipsoid_wrap(p: ArrayLike, q: ArrayLike, centre: ArrayLike, semi_axes: ArrayLike,
                   side: ArrayLike | None = None, degree: int = 5, n_nodes: int = 24,
                   warm: tuple | None = None) -> Wrap:
    """Shortest path from ``p`` to ``q`` (3,) [m] over an ellipsoid (module docstring).

    Parameters
    ----------
    centre : (3,) [m]; semi_axes : (3, 3) whose columns are the semi-axis vectors [m].
    side : (3,) direction towards which the path passes, or None (the shorter way).
    degree : of the curve's Bernstein polynomial; n_nodes : Gauss-Legendre nodes of its length.
    warm : the ``state`` of a previous solve (e.g. the last frame's) to start from, its
        tangent points carried onto the new horizons and its inverse Hessian reused; after
        25 iterations without convergence the path is solved from the scaled sphere's path.
    """
    p, q, c = (np.asarray(x, dtype=float) for x in (p, q, centre))
    a_mat = np.asarray(semi_axes, dtype=float)
    a_inv = np.linalg.inv(a_mat)
    ps, qs = a_inv @ (p - c), a_inv @ (q - c)
    s_side = None if side is None else a_inv @ np.asarray(side, dtype=float)
    start = sphere_wrap(ps, qs, np.zeros(3), 1.0, s_side)
    if not start.active:
        return _straight(p, q)
    t1, t2 = start.t1, start.t2
    omega = np.arccos(np.clip(t1 @ t2, -1.0, 1.0))
    k = np.linspace(0.0, 1.0, degree + 1)[1:-1, None]
    if omega < 1e-9:
        inner = np.repeat(t1[None], degree - 1, axis=0)
    else:  # inner control points on the great arc (slerp): start on the sphere's path
        inner = (np.sin((1.0 - k) * omega) * t1 + np.sin(k * omega) * t2) / np.sin(omega)
    path = _EllipsoidPath(a_mat, c, p, q, degree, n_nodes)
    res = None
    if warm is not None and np.shape(warm[0]) == (degree + 1, 3):
        ctrl, hess_inv = warm
        res = minimize(path, np.r_[path.angles(ctrl[0], ctrl[-1]), ctrl[1:-1].ravel()],
                       jac=True, method="BFGS",
                       options={"gtol": 1e-12, "maxiter": _WARM_ITERATIONS,
                                "hess_inv0": hess_inv})
        if res.nit >= _WARM_ITERATIONS:   # moved too far: start afresh from the sphere's path
            res = None
    if res is None:
        res = minimize(path, np.r_[path.angles(t1, t2), inner.ravel()], jac=True,
                       method="BFGS", options={"gtol": 1e-12, "maxiter": 400})
    t_1, t_2 = path.tangent_points(res.x)
    return Wrap(True, t_1, t_2, float(res.fun), (path.control(res.x), _positive(res.hess_inv)))


#: BFGS iterations a warm-started ellipsoid path may take before it is solved from the sphere
_WARM_ITERATIONS = 25


def _positive(h: NDArray) -> NDArray:
    """``h`` symmetrised and lifted to positive definite (a BFGS inverse Hessian to reuse)."""
    h = 0.5 * (h + h.T)
    low = float(np.linalg.eigvalsh(h)[0])
    return h if low > 0 else h + (1e-12 - 2.0 * low) * np.eye(len(h))
