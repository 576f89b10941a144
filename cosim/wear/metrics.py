"""Summary metrics of a study, in report units (mm^3, mm^2, mm, MPa, N, degrees): every formula
the results store, the report, the comparison with the reference study and the sweeps use.

Pure functions on the arrays of the stage records (SI): wear (node depths and areas, cross-shear
and frictional work), contact (per-frame area and peak pressure) and the descriptors of a cycle
(value at a percentage of the gait cycle, maximum over a window). ``wear_metrics`` summarises one
``Damage`` on its insert.
"""

import numpy as np
from numpy.typing import NDArray

from cosim.core.stage_data import Damage
from cosim.core.tolerances import tol
from cosim.implant.insert import LATERAL, MEDIAL, Insert
from cosim.wear.surface import worn as worn_insert

__all__ = ["epoch_summary", "gait_percent", "max_depth_mm", "mean_cross_shear",
           "value_at_gait_percent", "volume_mm3", "wear_metrics", "wear_rate_mm3_per_Mc",
           "window_max", "worn_area_m2", "worn_area_mm2"]

Array = NDArray[np.float64]


def mean_cross_shear(cross_shear: Array, frictional_work_J: Array) -> float:
    """Frictional-work-weighted mean cross-shear ratio Σ CS_i W_i / Σ W_i [-] over the nodes
    (0 when no node does work). ``cross_shear``, ``frictional_work_J``: (k,)."""
    work = np.asarray(frictional_work_J)
    return float(np.sum(work * cross_shear) / np.sum(work)) if work.sum() > 0 else 0.0


def worn_area_m2(wear_depth_m: Array, node_areas_m2: Array) -> float:
    """Σ A_i over the nodes whose wear depth exceeds ``tol.worn_depth`` [m^2]; (k,) each."""
    areas = np.asarray(node_areas_m2)
    return float(np.sum(areas[np.asarray(wear_depth_m) > tol.worn_depth]))


def worn_area_mm2(wear_depth_m: Array, node_areas_m2: Array) -> float:
    """:func:`worn_area_m2` in mm^2."""
    return worn_area_m2(wear_depth_m, node_areas_m2) * 1e6


def volume_mm3(depth_m: Array, node_areas_m2: Array) -> float:
    """Σ δ_i A_i [mm^3] of a per-node depth (k,) [m] on node areas (k,) [m^2]."""
    return float(np.asarray(depth_m) @ np.asarray(node_areas_m2)) * 1e9


def max_depth_mm(depth_m: Array) -> float:
    """The largest node depth [mm] (0 for no nodes)."""
    return float(np.max(depth_m, initial=0.0)) * 1e3


def wear_rate_mm3_per_Mc(volume_mm3, cycles):
    """Wear rate V / n × 10⁶ [mm^3/Mc] of a volume [mm^3] worn over ``cycles`` (scalars or
    arrays of epoch increments)."""
    return volume_mm3 / cycles * 1e6


def epoch_summary(cycles: float, wear_volume_m3: float, creep_volume_m3: float,
                  wear_depth_m: Array | None, node_areas_m2: Array, contact_area_m2: Array,
                  peak_pressure_Pa: Array, cross_shear: Array,
                  frictional_work_J: Array) -> dict[str, float]:
    """One row of the results summary (``orchestrator.store.SUMMARY_COLUMNS``).

    Parameters
    ----------
    cycles : the cycle count of the row [cycles].
    wear_volume_m3, creep_volume_m3 : cumulative volumes at ``cycles`` [m^3].
    wear_depth_m : (k,) cumulative wear depth at ``cycles`` [m]; None: no wear yet (0 worn area).
    node_areas_m2 : (k,) [m^2].
    contact_area_m2, peak_pressure_Pa : (n,) per frame of the contact cycle [m^2, Pa].
    cross_shear, frictional_work_J : (k,) of the epoch's damage.

    Returns
    -------
    ``cycles``, ``wear_volume_mm3``, ``creep_volume_mm3``, ``worn_area_mm2`` (nodes deeper than
    ``tol.worn_depth``), ``mean_contact_area_mm2`` (mean over frames), ``mean_cross_shear``
    (frictional-work-weighted), ``peak_pressure_MPa`` (max over frames).
    """
    return {"cycles": float(cycles),
            "wear_volume_mm3": float(wear_volume_m3) * 1e9,
            "creep_volume_mm3": float(creep_volume_m3) * 1e9,
            "worn_area_mm2": 0.0 if wear_depth_m is None
            else worn_area_mm2(wear_depth_m, node_areas_m2),
            "mean_contact_area_mm2": float(np.mean(contact_area_m2)) * 1e6,
            "mean_cross_shear": mean_cross_shear(cross_shear, frictional_work_J),
            "peak_pressure_MPa": float(np.max(peak_pressure_Pa)) * 1e-6}


def gait_percent(time_s: Array) -> Array:
    """(n,) position of each frame in the cycle, 0 at the first and 100 at the last [%]."""
    t = np.asarray(time_s, dtype=float)
    span = t[-1] - t[0]
    return 100.0 * (t - t[0]) / span if span > 0 else np.zeros_like(t)


def value_at_gait_percent(time_s: Array, values: Array, percent: float) -> float:
    """``values`` (n,) linearly interpolated at ``percent`` of the cycle."""
    return float(np.interp(percent, gait_percent(time_s), values))


def window_max(time_s: Array, values: Array, window_pct: tuple[float, float]) -> float:
    """Largest of ``values`` (n,) over the frames inside ``window_pct`` (inclusive) [% of the
    cycle]; NaN when no frame is inside."""
    pct = gait_percent(time_s)
    inside = (pct >= window_pct[0]) & (pct <= window_pct[1])
    return float(np.max(np.asarray(values)[inside])) if inside.any() else float("nan")


def wear_metrics(insert: Insert, damage: Damage, worn: Insert | None = None) -> dict[str, float]:
    """Summary of a damage field on the insert it was computed on.

    Parameters
    ----------
    insert : the insert before the damage.
    damage : the epoch's damage.
    worn : the insert after the damage (``cosim.wear.worn(insert, damage)`` when not given);
        used only for the enclosed-volume change.

    Returns
    -------
    dict with ``wear_volume_mm3`` (Σ δ_wear A), ``creep_volume_mm3``, ``total_volume_mm3``,
    ``worn_area_mm2`` (A of nodes with δ_wear > ``tol.worn_depth``), ``max_linear_wear_mm``,
    ``max_creep_mm``, ``max_total_depth_mm``, ``mean_cross_shear`` (weighted by frictional
    work), ``mean_sliding_distance_mm`` (area-weighted over worn nodes), the same volumes, area
    and maximum per compartment prefixed ``medial_`` / ``lateral_``, and
    ``enclosed_volume_change_mm3`` (V before - V after, wear + creep) when the insert mesh is
    closed, NaN otherwise.
    """
    a = insert.node_areas
    wear, creep = damage.wear_depth_m, damage.creep_depth_m
    worn_mask = wear > tol.worn_depth
    out: dict[str, float] = {
        "cycles": float(damage.cycles),
        "wear_volume_mm3": volume_mm3(wear, a),
        "creep_volume_mm3": volume_mm3(creep, a),
        "total_volume_mm3": volume_mm3(wear + creep, a),
        "worn_area_mm2": worn_area_mm2(wear, a),
        "max_linear_wear_mm": max_depth_mm(wear),
        "max_creep_mm": max_depth_mm(creep),
        "max_total_depth_mm": max_depth_mm(wear + creep),
        "mean_cross_shear": mean_cross_shear(damage.cross_shear, damage.frictional_work_J),
        "mean_sliding_distance_mm": float(damage.sliding_distance_m[worn_mask]
                                          @ a[worn_mask] / a[worn_mask].sum()) * 1e3
        if worn_mask.any() else 0.0,
    }
    for label, code in (("medial", MEDIAL), ("lateral", LATERAL)):
        m = insert.compartment == code
        out[f"{label}_wear_volume_mm3"] = volume_mm3(wear[m], a[m])
        out[f"{label}_creep_volume_mm3"] = volume_mm3(creep[m], a[m])
        out[f"{label}_worn_area_mm2"] = worn_area_mm2(wear[m], a[m])
        out[f"{label}_max_linear_wear_mm"] = max_depth_mm(wear[m])
    if insert.mesh.is_watertight:
        after = worn if worn is not None else worn_insert(insert, damage)
        out["enclosed_volume_change_mm3"] = (insert.enclosed_volume - after.enclosed_volume) * 1e9
    else:
        out["enclosed_volume_change_mm3"] = float("nan")
    return out
