"""Compiled loops of :class:`~cosim.implant.distance_grid.DistanceGrid`'s queries (Numba).

Each query of a CAD femur's distance grid evaluates thousands of points, each one a tricubic
polynomial of 64 coefficients gathered from a random row, a Hermite interpolant of 8 corners' data,
or 8 Lipschitz bounds: done in NumPy that is a dozen temporary arrays per step. These loops compute
the same sums per point in one pass. They are compiled on first use (about a second); Numba caches
the machine code beside the module, or in ``NUMBA_CACHE_DIR``, where it may write, and otherwise
compiles once per process.
"""

import numpy as np
from numba import njit

__all__ = ["hermite_corners", "lipschitz_bounds", "tricubic_rows"]


@njit(cache=True, nogil=True, inline="always")
def _store(value, normal, p, v, gx, gy, gz, unit):
    """Point p's value and gradient (normalised with ``unit``; a zero gradient stays zero)."""
    length = max(np.sqrt(gx * gx + gy * gy + gz * gz), 1e-300) if unit else 1.0
    value[p] = v
    normal[p, 0] = gx / length
    normal[p, 1] = gy / length
    normal[p, 2] = gz / length


@njit(cache=True, nogil=True)
def tricubic_rows(coef, rows, t, unit=True):
    """Value (n,) and gradient (n, 3) [per unit of t] of the tricubic polynomials
    ``coef[rows]`` (each row ``Σ a_ijk x^i y^j z^k`` with a_ijk in column ``16 k + 4 j + i``)
    at the (n, 3) offsets t = (x, y, z), by Horner's rule in z, then y, then x; with ``unit``
    the gradient is normalised (a zero gradient stays zero)."""
    n = rows.shape[0]
    value = np.empty(n)
    normal = np.empty((n, 3))
    az = np.empty(16)
    adz = np.empty(16)
    for p in range(n):
        c = coef[rows[p]]
        x, y, z = t[p, 0], t[p, 1], t[p, 2]
        for m in range(16):
            az[m] = c[m] + z * (c[16 + m] + z * (c[32 + m] + z * c[48 + m]))
            adz[m] = c[16 + m] + z * (2.0 * c[32 + m] + 3.0 * z * c[48 + m])
        v = 0.0
        gx = 0.0
        gy = 0.0
        gz = 0.0
        for i in range(3, -1, -1):  # along x, highest power first
            ayz = az[i] + y * (az[4 + i] + y * (az[8 + i] + y * az[12 + i]))
            ady = az[4 + i] + y * (2.0 * az[8 + i] + 3.0 * y * az[12 + i])
            adzy = adz[i] + y * (adz[4 + i] + y * (adz[8 + i] + y * adz[12 + i]))
            if i > 0:
                gx = gx * x + i * ayz
            v = v * x + ayz
            gy = gy * x + ady
            gz = gz * x + adzy
        _store(value, normal, p, v, gx, gy, gz, unit)
    return value, normal


@njit(cache=True, nogil=True)
def lipschitz_bounds(corner_values, offsets, side):
    """Lower and upper bounds ``max_c (d_c - |p - c|)`` and ``min_c (d_c + |p - c|)`` (n,) of a
    1-Lipschitz distance from its (n, 8) values d_c at the corners c of each point's cell
    (corner ``4 a + 2 b + c`` at (a, b, c) x ``side``), the points at (n, 3) offsets [m] from
    their cells' lower corners."""
    n = corner_values.shape[0]
    lower = np.empty(n)
    upper = np.empty(n)
    for p in range(n):
        lo = -np.inf
        hi = np.inf
        for k in range(8):
            r2 = 0.0
            for axis in range(3):
                f = offsets[p, axis]
                if (k >> (2 - axis)) & 1:
                    f = side - f
                r2 += f * f
            r = np.sqrt(r2)
            lo = max(lo, corner_values[p, k] - r)
            hi = min(hi, corner_values[p, k] + r)
        lower[p] = lo
        upper[p] = hi
    return lower, upper


@njit(cache=True, nogil=True, inline="always")
def _hermite_basis(u, value, slope):
    """Cubic Hermite basis on [0, 1] of the data (f(0), f'(0), f(1), f'(1)) at u, and its
    derivative, into ``value`` and ``slope`` (4,)."""
    u2 = u * u
    u3 = u2 * u
    value[0] = 1.0 - 3.0 * u2 + 2.0 * u3
    value[1] = u - 2.0 * u2 + u3
    value[2] = 3.0 * u2 - 2.0 * u3
    value[3] = u3 - u2
    slope[0] = 6.0 * u2 - 6.0 * u
    slope[1] = 1.0 - 4.0 * u + 3.0 * u2
    slope[2] = 6.0 * u - 6.0 * u2
    slope[3] = 3.0 * u2 - 2.0 * u


@njit(cache=True, nogil=True)
def _hermite_point(data, rows, u, basis):
    """Value and gradient [per unit of u] at the offsets u (3,) of the tricubic Hermite
    interpolant of the 8 corners' data ``data[rows[c]]`` (8,) each (corner c = 4 a + 2 b + c'
    at (a, b, c'), jet 4 i + 2 j + k the derivative ∂^(i+j+k) / ∂x^i ∂y^j ∂z^k):
    ``Σ H_x H_y H_z D`` over the (4, 4, 4) data D (index 2 corner + order per axis), summed in
    z, then y, then x; ``basis`` (6, 4) scratch."""
    for axis in range(3):
        _hermite_basis(u[axis], basis[2 * axis], basis[2 * axis + 1])
    v = 0.0
    gx = 0.0
    gy = 0.0
    gz = 0.0
    for ix in range(4):
        a, i = ix >> 1, ix & 1
        b0 = 0.0  # Σ_y H_y Σ_z H_z D
        by = 0.0  # Σ_y H_y' Σ_z H_z D
        bz = 0.0  # Σ_y H_y Σ_z H_z' D
        for iy in range(4):
            b, j = iy >> 1, iy & 1
            z0 = 0.0
            dz = 0.0
            for iz in range(4):
                c, k = iz >> 1, iz & 1
                w = data[rows[4 * a + 2 * b + c], 4 * i + 2 * j + k]
                z0 += basis[4, iz] * w
                dz += basis[5, iz] * w
            b0 += basis[2, iy] * z0
            by += basis[3, iy] * z0
            bz += basis[2, iy] * dz
        v += basis[0, ix] * b0
        gx += basis[1, ix] * b0
        gy += basis[0, ix] * by
        gz += basis[0, ix] * bz
    return v, gx, gy, gz


@njit(cache=True, nogil=True)
def hermite_corners(sub_data, corners, u, unit=True):
    """Value (n,) and gradient (n, 3) [per unit of the sub-cell] at (n, 3) offsets u in their
    sub-cells of the tricubic Hermite interpolants of the sub-cells' 8 corners: ``corners``
    (n, 8) their rows in ``sub_data`` (8 jets each; corner 4 a + 2 b + c at (a, b, c), jet
    4 i + 2 j + k the derivative ∂^(i+j+k) / ∂x^i ∂y^j ∂z^k per unit of the sub-cell); with
    ``unit`` the gradient is normalised."""
    n = u.shape[0]
    value = np.empty(n)
    normal = np.empty((n, 3))
    basis = np.empty((6, 4))
    for p in range(n):
        v, gx, gy, gz = _hermite_point(sub_data, corners[p], u[p], basis)
        _store(value, normal, p, v, gx, gy, gz, unit)
    return value, normal
