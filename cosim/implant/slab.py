"""Synthetic inserts: a flat rectangular slab (the elastic layer of the analytic contact and wear
cases, and the flat tibial surface of seed 001's flat-on-flat design), a slab with two spherical
cups (the analytic hand-off cases) and a bar with sliver-faced rounded rims (the surface-update
cases)."""

import numpy as np

from cosim.implant.heightfield import heightfield_insert
from cosim.implant.insert import Insert

__all__ = ["flat_slab", "rounded_rim_bar", "spherical_cups"]


def flat_slab(length_x: float, width_z: float, thickness: float, element_size: float,
              name: str = "slab") -> Insert:
    """Closed box insert, backside at y = 0, articular top face at y = ``thickness``.

    The top is a regular grid of right triangles (``element_size`` or finer), centred on x = z = 0;
    nodes with z < 0 are medial. Side walls join the top and bottom rims, so the mesh is
    watertight and its enclosed volume is ``length_x * width_z * thickness``. The bottom face is
    the backside that local thickness is measured to.

    Parameters
    ----------
    length_x, width_z, thickness, element_size : [m].
    """
    nx = max(int(np.ceil(length_x / element_size)), 1) + 1
    nz = max(int(np.ceil(width_z / element_size)), 1) + 1
    x = np.linspace(-length_x / 2, length_x / 2, nx)
    z = np.linspace(-width_z / 2, width_z / 2, nz)
    gx, gz = np.meshgrid(x, z, indexing="ij")
    grid = np.c_[gx.ravel(), np.zeros(gx.size), gz.ravel()]
    top = grid + [0.0, thickness, 0.0]
    idx = np.arange(nx * nz).reshape(nx, nz)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    # outward (+y) for the top: (a, d, c) and (a, c, b) are counter-clockwise seen from above
    top_faces = np.r_[np.c_[a, d, c], np.c_[a, c, b]]
    n = nx * nz
    bottom_faces = top_faces[:, ::-1] + n
    ring = np.r_[idx[:, 0], idx[-1, 1:], idx[-2::-1, -1], idx[0, -2:0:-1]]  # rim, one loop
    r0, r1 = ring, np.roll(ring, -1)
    side_faces = np.r_[np.c_[r0, r1, r1 + n], np.c_[r0, r1 + n, r0 + n]]
    faces = np.r_[top_faces, bottom_faces, side_faces]
    articular = np.r_[np.ones(len(top_faces), bool), np.zeros(len(faces) - len(top_faces), bool)]
    backside = np.zeros(len(faces), bool)
    backside[len(top_faces):len(top_faces) + len(bottom_faces)] = True  # the y = 0 face
    insert = Insert.from_arrays(np.r_[top, grid], faces, articular, name=name,
                                backside_faces=backside)
    if insert.enclosed_volume < 0:  # rim ran the other way round: flip the side walls
        faces[len(top_faces) + len(bottom_faces):] = side_faces[:, ::-1]
        insert = Insert.from_arrays(np.r_[top, grid], faces, articular, name=name,
                                    backside_faces=backside)
    return insert


def spherical_cups(radius: float, half_spacing: float, offset_ap: float, thickness: float,
                   element_size: float, name: str = "two_cups") -> Insert:
    """Closed insert whose two compartments are spherical cups of ``radius``, lowest at
    ``(offset_ap, thickness, ±half_spacing)`` (z < 0 medial): on a 40 × 70 mm grid,
    ``y = t + R − √(R² − (x − x₀)² − (z ∓ d)²)``, backside at y = 0.

    Parameters
    ----------
    radius, half_spacing, offset_ap, thickness, element_size : [m].
    """
    x = np.arange(-0.02, 0.02 + element_size / 2, element_size)
    z = np.arange(-0.035, 0.035 + element_size / 2, element_size)
    gx, gz = np.meshgrid(x, z, indexing="ij")
    zc = np.where(gz < 0, -half_spacing, half_spacing)
    y = thickness + radius - np.sqrt(radius ** 2 - (gx - offset_ap) ** 2 - (gz - zc) ** 2)
    return heightfield_insert(x, z, y, name)


def rounded_rim_bar(half_top: float = 5e-3, height: float = 8e-3, length: float = 20e-3,
                    n_arc: int = 4, step: float = 1e-3, first_wall_row: float = 1e-4,
                    radius: float = 4e-4) -> Insert:
    """Closed bar extruded along z with sliver-faced rounded rims, the decimated DM insert's rim in
    miniature (what stopped ``configs/zhang2018_dm.yaml`` at its first surface update).

    Cross-section: a flat articular top (y = ``height``, |x| <= ``half_top``) ending on each side
    in a rounded rim, an arc of ``radius`` from 90° down to 45° (articular; ``n_arc`` faces
    across: sliver faces ``step`` x 0.08 mm by default), then a crease onto a vertical side wall
    whose first vertex row lies ``first_wall_row`` below the rim; flat backside at y = 0
    (the backside faces); fanned end caps at z = ±length/2. Watertight, outward winding.

    Parameters
    ----------
    half_top, height, length, step, first_wall_row, radius : [m]; n_arc : faces across each rim.
    """
    c = np.cos(np.pi / 4) * radius
    wall_x, rim_y = half_top + c, height - radius + c
    arc = np.linspace(np.pi / 4, np.pi / 2, n_arc + 1)[:-1]
    top = np.linspace(half_top, -half_top, int(np.ceil(2 * half_top / step)) + 1)[:-1]
    wall = np.linspace(0.0, rim_y - first_wall_row, int(np.ceil(rim_y / step)) + 1)
    bottom = np.linspace(-wall_x, wall_x, int(np.ceil(2 * wall_x / step)) + 1)[:-1]
    centre_y = height - radius
    pts = ([(x, 0.0, 0) for x in bottom] + [(wall_x, y, 1) for y in wall]
           + [(half_top + radius * np.cos(t), centre_y + radius * np.sin(t), 2) for t in arc]
           + [(x, height, 2) for x in top]
           + [(-half_top - radius * np.cos(t), centre_y + radius * np.sin(t), 2)
              for t in arc[::-1]]
           + [(-wall_x, y, 1) for y in wall[:0:-1]])
    prof = np.array([p[:2] for p in pts])
    kind = np.array([p[2] for p in pts])  # 0 backside, 1 side wall, 2 articular
    m = len(prof)
    zs = np.linspace(-length / 2, length / 2, int(np.ceil(length / step)) + 1)
    v = np.c_[np.tile(prof, (len(zs), 1)), np.repeat(zs, m)]
    idx = np.arange(len(v)).reshape(len(zs), m)
    i = np.arange(m)
    j = (i + 1) % m
    a, b, cc, d = (k.ravel() for k in (idx[:-1, i], idx[:-1, j], idx[1:, j], idx[1:, i]))
    seg_art = np.tile((kind[i] == 2) & (kind[j] == 2), len(zs) - 1)
    seg_back = np.tile((kind[i] == 0) & (kind[j] == 0), len(zs) - 1)
    ends = len(v) + np.arange(2)
    v = np.r_[v, [[*prof.mean(axis=0), zs[0]], [*prof.mean(axis=0), zs[-1]]]]
    # the profile runs counter-clockwise seen from +z: these windings face outward
    faces = np.r_[np.c_[a, b, cc], np.c_[a, cc, d],
                  np.c_[np.full(m, ends[0]), idx[0, j], idx[0, i]],
                  np.c_[np.full(m, ends[1]), idx[-1, i], idx[-1, j]]]
    art = np.r_[seg_art, seg_art, np.zeros(2 * m, bool)]
    back = np.r_[seg_back, seg_back, np.zeros(2 * m, bool)]
    return Insert.from_arrays(v, faces, art, backside_faces=back, name="rounded-rim bar")
