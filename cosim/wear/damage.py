"""One epoch of surface damage from one representative cycle of contact (the wear stage).

    per cycle:   S = Σ |s_i| [p_i > p_c],  W = μ A Σ p_i |s_i|,  CS from the slip history,
                 δ_wear/cycle by the wear law
    per epoch:   δ_wear = δ_wear/cycle · (N1 - N0)     (linear extrapolation of the cycle)
                 δ_creep = δ_creep(t(N1)) - δ_creep(t(N0))  (seed 000 eq. 4; 0 when creep is off)
                 V = Σ δ A,  worn area = Σ A [δ_wear > tol.worn_depth]
"""

import logging

import numpy as np

from cosim.core.errors import InputError, MeshError
from cosim.core.stage_data import ContactHistory, Damage
from cosim.implant.insert import Insert
from cosim.wear.creep import (
    creep_depth,
    creep_increment,
    creep_increment_strain_hardening,
    loading_time_min,
)
from cosim.wear.cross_shear import cross_shear
from cosim.wear.laws import wear_depth_per_cycle
from cosim.wear.metrics import worn_area_m2
from cosim.wear.settings import CreepHardening, WearSettings
from cosim.wear.sliding import frictional_work, slip_lengths, tangent_components, time_average

__all__ = ["accumulated_damage", "compute_damage"]

logger = logging.getLogger(__name__)


def _check_history(insert: Insert, history: ContactHistory) -> None:
    if history.n_nodes != insert.n_nodes:
        raise InputError(f"has {history.n_nodes} nodes but the insert {insert.name!r} has "
                         f"{insert.n_nodes} articular nodes", "ContactHistory.pressure_Pa")
    if history.n_frames < 1:
        raise InputError("has no frames", "ContactHistory")
    p = history.pressure_Pa
    if not np.isfinite(p).all():
        frame, node = np.argwhere(~np.isfinite(p))[0]
        raise InputError(f"is not finite at frame {frame}, node {node}",
                         "ContactHistory.pressure_Pa")
    if (p < 0).any():
        frame, node = np.argwhere(p < 0)[0]
        raise InputError(f"is negative ({p[frame, node]:.6g} Pa) at frame {frame}, node {node}",
                         "ContactHistory.pressure_Pa")
    if not np.isfinite(history.slip_m).all():
        frame, node = np.argwhere(~np.isfinite(history.slip_m).all(axis=-1))[0]
        raise InputError(f"is not finite at frame {frame}, node {node}", "ContactHistory.slip_m")
    mu = history.friction_coefficient
    if not (np.isfinite(mu) and mu >= 0):
        raise InputError(f"must be finite and >= 0, got {mu}",
                         "ContactHistory.friction_coefficient")


def compute_damage(insert: Insert, history: ContactHistory, cycles_start: float,
                   cycles_end: float, settings: WearSettings | None = None,
                   creep_depth_before_m=None) -> Damage:
    """Wear and creep of the epoch from cycle ``cycles_start`` to ``cycles_end``.

    Parameters
    ----------
    insert : the insert the contact was solved on (its articular nodes, areas, normals and
        thickness are used).
    history : one representative cycle of contact; per-node arrays in ``insert.articular_nodes``
        order.
    cycles_start, cycles_end : cycle counts at the start and end of the epoch (creep time is
        counted from cycle 0) [-].
    settings : wear law, constants, creep switch and gait frequency (default WearSettings()).
    creep_depth_before_m : (k,) creep depth the nodes accumulated before ``cycles_start`` [m],
        the state of the strain-hardening creep rule; None: as if the epoch's stress had acted
        since cycle 0 (then both hardening rules give the same increment).

    Returns
    -------
    Damage with ``cycles = cycles_end - cycles_start``; wear depth = per-cycle depth × cycles;
    creep depth = the creep increment of the epoch; sliding distance, cross-shear and frictional
    work per cycle.

    Raises
    ------
    InputError : history that does not match the insert, negative or non-finite values, or a
        cycle range that runs backwards.
    MeshError : creep on a loaded node whose thickness is not finite.
    """
    settings = WearSettings() if settings is None else settings
    _check_history(insert, history)
    if not (np.isfinite(cycles_start) and np.isfinite(cycles_end)
            and 0 <= cycles_start <= cycles_end):
        raise InputError(f"need 0 <= cycles_start <= cycles_end, got {cycles_start} and "
                         f"{cycles_end}", "compute_damage")
    p = history.pressure_Pa
    slip = history.slip_m
    mu = float(history.friction_coefficient)
    areas = insert.node_areas
    slip_length = slip_lengths(slip)  # (n, k)
    in_contact = p > settings.contact_pressure_Pa
    sliding = np.where(in_contact, slip_length, 0.0).sum(axis=0)
    work = frictional_work(p, slip, areas, mu, slip_length)
    # CS is a ratio of works, homogeneous in the friction force: μ cancels, weight by p A.
    cs, _ = cross_shear(tangent_components(slip, insert.node_normals), p * areas[None, :],
                        settings.cross_shear)
    per_cycle = wear_depth_per_cycle(settings, p, slip_length, sliding, cs, mu)
    n_cycles = float(cycles_end) - float(cycles_start)
    wear = per_cycle * n_cycles
    if settings.creep and cycles_end > cycles_start:
        stress = time_average(p, history.time_s)
        thickness = insert.thickness
        bad = (stress > 0) & ~np.isfinite(thickness)
        if bad.any():
            i = int(np.argmax(bad))
            raise MeshError(f"articular node {i} carries load but has no finite thickness "
                            "(no backside below it): creep cannot be computed", insert.name)
        f, constants = settings.gait_frequency_Hz, settings.creep_constants
        if settings.creep_hardening is CreepHardening.TIME:
            creep = creep_increment(cycles_start, cycles_end, stress, thickness, f, constants)
        else:
            before = (creep_depth(loading_time_min(cycles_start, f), stress, thickness, constants)
                      if creep_depth_before_m is None else np.asarray(creep_depth_before_m))
            if before.shape != stress.shape:
                raise InputError(f"has shape {before.shape}, the insert {stress.shape}",
                                 "compute_damage.creep_depth_before_m")
            creep = creep_increment_strain_hardening(cycles_start, cycles_end, stress,
                                                     thickness, before, f, constants)
    else:
        creep = np.zeros_like(wear)
    worn_area = worn_area_m2(wear, areas)
    logger.debug("damage %s cycles %g-%g: wear %.4g mm^3, creep %.4g mm^3", insert.name,
                 cycles_start, cycles_end, wear @ areas * 1e9, creep @ areas * 1e9)
    return Damage(cycles=n_cycles, wear_depth_m=wear, creep_depth_m=creep,
                  sliding_distance_m=sliding, cross_shear=cs, frictional_work_J=work,
                  wear_volume_m3=float(wear @ areas), creep_volume_m3=float(creep @ areas),
                  worn_area_m2=worn_area)


def accumulated_damage(parts: list[Damage], node_areas_m2) -> Damage:
    """The damage of consecutive sub-steps of one epoch as one ``Damage``.

    Depths and volumes add (each part's volume was taken on the surface it was computed on);
    the per-cycle fields are cycle-weighted means, ``S = Σ n_k S_k / Σ n_k`` and the same for
    the frictional work, and the cross-shear is weighted by cycles × frictional work (0 where
    there is none). The worn area is that of nodes whose summed wear depth exceeds
    ``tol.worn_depth``, with ``node_areas_m2`` (k,) of the epoch's first surface [m^2].
    """
    if not parts:
        raise InputError("needs at least one part", "accumulated_damage")
    n = np.array([p.cycles for p in parts], dtype=float)
    total = float(n.sum())
    weights = n / total if total > 0 else np.full(len(parts), 1.0 / len(parts))
    wear = np.sum([p.wear_depth_m for p in parts], axis=0)
    work = np.einsum("k,kj->j", weights, np.array([p.frictional_work_J for p in parts]))
    cs_work = np.einsum("k,kj->j", weights,
                        np.array([p.cross_shear * p.frictional_work_J for p in parts]))
    cs = np.divide(cs_work, work, out=np.zeros_like(work), where=work > 0)
    areas = np.asarray(node_areas_m2, dtype=float)
    return Damage(cycles=total, wear_depth_m=wear,
                  creep_depth_m=np.sum([p.creep_depth_m for p in parts], axis=0),
                  sliding_distance_m=np.einsum("k,kj->j", weights,
                                               np.array([p.sliding_distance_m for p in parts])),
                  cross_shear=cs, frictional_work_J=work,
                  wear_volume_m3=float(sum(p.wear_volume_m3 for p in parts)),
                  creep_volume_m3=float(sum(p.creep_volume_m3 for p in parts)),
                  worn_area_m2=worn_area_m2(wear, areas))
