"""Ground-reaction quality: is a plate applied to one foot also touched by the other foot?

A force plate measures everything standing on it. When the plate applied to the instrumented
foot is also touched by the other foot (in double support, the trailing foot's forefoot over
the edge of the leading foot's plate), the "ground reaction of the foot" holds both feet's
loads and inverse dynamics sees a wrong force and centre of pressure. Gait labs exclude such
frames; this module finds them from markers and plate geometry only (never from a force).

Rule (:class:`ForeignContactRule`): at a marker frame, a marker of the other foot stands on the
plate when

* its horizontal position lies inside the plate's outline grown by ``margin_m`` (each edge moved
  outwards; the sole reaches past the markers on the shoe's upper),
* its height above the plate surface is at most ``max_height_m``,
* its horizontal speed is at most ``max_speed_mps`` (a foot on the ground is at rest or rolls
  over its toes; a swinging foot crossing the plate moves at 2-4 m/s),

and the plate carries at least ``threshold_N`` vertically. Defaults, measured on the five PS
trials (docs/msk-data.md "The other foot on plate 1"): the right toe markers stay below
0.5 m/s while the right foot loads plate 2, up to its last loaded frame; on ss1 the right toe
marker ends its stance 37 mm short of plate 1 and plate 1's centre of pressure shows no load
there, so the 20 mm margin does not reach it.

Plate outlines come from the C3D file of the trial (``FORCE_PLATFORM:CORNERS``, lab frame); the
lab frame is mapped to the ground frame of the trial's marker table by the rigid motion and
frame offset that best superpose the C3D markers on the table's (:func:`lab_to_ground`, Kabsch
fit, refused above 1 mm RMS).
"""

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from cosim.core.errors import InputError
from cosim.core.frames import Side
from cosim.msk.trials.readers.trc import MarkerData
from cosim.msk.trials.trial import ForeignContact

__all__ = ["DEFAULT_RULE", "ForeignContactRule", "contact_spans", "lab_to_ground",
           "other_foot_on_plate", "outline_contains", "plate_of_points"]


@dataclass(frozen=True)
class ForeignContactRule:
    """When a marker of the other foot stands on a plate (module docstring).

    margin_m : outline grown by this [m] (default 0.02). max_height_m : marker height above the
    plate surface [m] (default 0.10). max_speed_mps : horizontal marker speed [m/s] (default 0.5).
    """

    margin_m: float = 0.02
    max_height_m: float = 0.10
    max_speed_mps: float = 0.5

    def __post_init__(self):
        for name in ("margin_m", "max_height_m", "max_speed_mps"):
            v = getattr(self, name)
            if not (np.isfinite(v) and (v >= 0 if name == "margin_m" else v > 0)):
                raise InputError(f"{name} must be {'>= 0' if name == 'margin_m' else '> 0'}, "
                                 f"got {v}", "ForeignContactRule")


#: the rule the trial loaders use unless told otherwise
DEFAULT_RULE = ForeignContactRule()


def outline_contains(corners_xz: NDArray[np.float64], points_xz: NDArray[np.float64],
                     margin_m: float = 0.0) -> NDArray[np.bool_]:
    """Whether points lie inside a convex plate outline grown by ``margin_m``.

    corners_xz : (c, 2) corners in order around the outline (either sense), horizontal
    coordinates (x, z) [m]; points_xz : (..., 2) [m]. A point is inside when its signed distance
    to every edge line, positive outwards, is at most ``margin_m``. NaN points are outside.
    """
    c = np.asarray(corners_xz, float)
    p = np.asarray(points_xz, float)
    edge = np.roll(c, -1, axis=0) - c
    area2 = np.sum(c[:, 0] * np.roll(c[:, 1], -1) - np.roll(c[:, 0], -1) * c[:, 1])
    if c.shape[0] < 3 or abs(area2) < 1e-12:
        raise InputError(f"a plate outline needs 3 or more corners enclosing an area, got "
                         f"{c.tolist()}", "outline_contains")
    # outward normal of each edge: the edge turned away from the interior
    normal = np.stack([edge[:, 1], -edge[:, 0]], axis=1) * np.sign(area2)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    dist = np.einsum("...ck,ck->...c", p[..., None, :] - c, normal)
    with np.errstate(invalid="ignore"):
        return np.all(dist <= margin_m, axis=-1)


def plate_of_points(corners_m: NDArray[np.float64], points_m: NDArray[np.float64],
                    tolerance_m: float = 0.005) -> int | None:
    """Index of the one plate whose outline holds every point (within ``tolerance_m``), or None.

    corners_m : (plates, 4, 3) ground frame [m]; points_m : (m, 3) centres of pressure [m].
    """
    hits = [k for k, c in enumerate(corners_m)
            if np.all(outline_contains(c[:, [0, 2]], points_m[:, [0, 2]], tolerance_m))]
    return hits[0] if len(hits) == 1 else None


def lab_to_ground(lab: MarkerData, ground: MarkerData, max_rms_m: float = 1e-3
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
    """Rigid map ``p_ground = R p_lab + t`` and frame offset between two recordings of the
    same markers: ground frame ``i`` is lab frame ``i + offset``.

    Over every offset that overlaps at least half of ``ground``'s frames, the markers both
    files name (finite in both) are superposed by the least-squares rotation (Kabsch: SVD of
    the cross-covariance, reflection excluded); the offset of the smallest RMS residual wins.
    Raises :class:`InputError` when the rates differ or the best residual exceeds ``max_rms_m``.
    """
    if abs(lab.rate_Hz - ground.rate_Hz) > 1e-6 * ground.rate_Hz:
        raise InputError(f"marker rates differ: {lab.rate_Hz:g} Hz here, {ground.rate_Hz:g} Hz "
                         f"in {ground.source}", lab.source)
    names = sorted(set(lab.markers) & set(ground.markers))
    if len(names) < 3:
        raise InputError(f"fewer than 3 markers in common with {ground.source}", lab.source)
    a = np.stack([lab.markers[n] for n in names], axis=1)     # (n_lab, k, 3)
    b = np.stack([ground.markers[n] for n in names], axis=1)  # (n_ground, k, 3)
    n_lab, n_gr = len(a), len(b)
    best = (np.inf, None, None, 0)
    for off in range(-(n_gr // 2), n_lab - (n_gr + 1) // 2 + 1):
        i0, i1 = max(0, -off), min(n_gr, n_lab - off)
        pa, pb = a[i0 + off:i1 + off].reshape(-1, 3), b[i0:i1].reshape(-1, 3)
        ok = np.all(np.isfinite(pa), axis=1) & np.all(np.isfinite(pb), axis=1)
        if ok.sum() < 3:
            continue
        pa, pb = pa[ok], pb[ok]
        ca, cb = pa.mean(axis=0), pb.mean(axis=0)
        u, _, vt = np.linalg.svd((pa - ca).T @ (pb - cb))
        d = np.sign(np.linalg.det(vt.T @ u.T))
        r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
        rms = float(np.sqrt(np.mean(np.sum((pa @ r.T + (cb - ca @ r.T) - pb) ** 2, axis=1))))
        if rms < best[0]:
            best = (rms, r, cb - ca @ r.T, off)
    rms, r, t, off = best
    if r is None or rms > max_rms_m:
        raise InputError(f"the markers do not superpose on those of {ground.source}: best RMS "
                         f"residual {1e3 * rms:.2f} mm (limit {1e3 * max_rms_m:g} mm)", lab.source)
    return r, t, off


def other_foot_on_plate(time_s: NDArray[np.float64], markers_m: NDArray[np.float64],
                        plate_fy_N: NDArray[np.float64], corners_m: NDArray[np.float64],
                        floor_y_m: float, rule: ForeignContactRule = DEFAULT_RULE,
                        threshold_N: float = 20.0) -> NDArray[np.bool_]:
    """(n, k) whether marker ``j`` of the other foot stands on a loaded plate at frame ``i``.

    time_s (n,) [s]; markers_m (n, k, 3) the other foot's markers, ground frame (y up) [m],
    NaN where unseen; plate_fy_N (n,) the plate's vertical force at those instants [N];
    corners_m (4, 3) the plate's outline, ground frame [m]; floor_y_m the plate surface's
    height [m]. The rule is in the module docstring; speed by central differences
    (``numpy.gradient``) of the horizontal position.
    """
    p = np.asarray(markers_m, float)
    if p.ndim != 3 or p.shape[0] != len(time_s) or p.shape[2] != 3:
        raise InputError(f"markers_m must be (n, k, 3) with n = {len(time_s)}, got {p.shape}",
                         "other_foot_on_plate")
    inside = outline_contains(np.asarray(corners_m)[:, [0, 2]], p[:, :, [0, 2]], rule.margin_m)
    speed = np.linalg.norm(np.gradient(p[:, :, [0, 2]], time_s, axis=0), axis=2)
    with np.errstate(invalid="ignore"):
        low = (p[:, :, 1] - floor_y_m) <= rule.max_height_m
        slow = speed <= rule.max_speed_mps
    loaded = np.asarray(plate_fy_N, float) >= threshold_N
    return inside & low & slow & loaded[:, None]


def contact_spans(time_s: NDArray[np.float64], hits: NDArray[np.bool_], names, plate: str,
                  foot: Side) -> tuple[ForeignContact, ...]:
    """The contiguous runs of frames with any hit, one :class:`ForeignContact` each (first and
    last flagged frame times [s], the markers that stood on the plate in the run)."""
    flag = np.asarray(hits).any(axis=1)
    on = np.diff(np.concatenate([[0], flag.astype(int), [0]]))
    starts, ends = np.flatnonzero(on == 1), np.flatnonzero(on == -1) - 1
    return tuple(ForeignContact(plate, foot, float(time_s[a]), float(time_s[b]),
                                tuple(n for j, n in enumerate(names) if hits[a:b + 1, j].any()))
                 for a, b in zip(starts, ends, strict=True))
