"""Epoch boundaries of a study, in gait cycles: a fixed schedule, or one whose epoch lengths are
chosen from the change of the contact state between epochs (``AdaptiveEpochs``)."""

import math
from collections.abc import Iterator
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from cosim.core.arrays import readonly

__all__ = ["MAX_EPOCHS", "AdaptiveEpochs", "ChangeMeasure", "Epoch", "compartment_volume_change",
           "contact_state_change", "epoch_boundaries", "epochs", "n_epochs", "substep_boundaries"]

#: most epochs a schedule may have (the reference study has 17; each epoch runs every stage once)
MAX_EPOCHS = 1000


@dataclass(frozen=True)
class Epoch:
    """One epoch: the per-cycle damage of its first cycle is applied ``cycles_end - cycles_start``
    times.

    Attributes
    ----------
    index : 0-based position in the schedule.
    cycles_start, cycles_end : boundaries [cycles].
    """

    index: int
    cycles_start: float
    cycles_end: float

    @property
    def n_cycles(self) -> float:
        return self.cycles_end - self.cycles_start

    @property
    def label(self) -> str:
        """Group name in results.h5 (``000``, ``001``, ...)."""
        return f"{self.index:03d}"


def n_epochs(initial_epochs_cycles=(0.5e6, 0.5e6), step_cycles: float = 2e6,
             end_cycles: float = 30e6, boundaries_cycles=None) -> int:
    """Number of epochs of :func:`epoch_boundaries` with the same arguments, counted without
    building them (so that a schedule of 3e7 one-cycle epochs is refused, not allocated)."""
    if boundaries_cycles is not None:
        return len(boundaries_cycles) - 1
    reached, n = 0.0, 0
    for length in initial_epochs_cycles:
        if reached >= end_cycles:
            break
        reached, n = min(reached + float(length), end_cycles), n + 1
    if reached < end_cycles:
        more = (end_cycles - reached) / step_cycles
        n += math.ceil(more - 1e-9) if more < 1e15 else 10**15  # (inf when step underflows)
    return n


def epoch_boundaries(initial_epochs_cycles=(0.5e6, 0.5e6), step_cycles: float = 2e6,
                     end_cycles: float = 30e6,
                     boundaries_cycles=None) -> NDArray[np.float64]:
    """Epoch boundaries [cycles], from 0 to the end.

    With ``boundaries_cycles`` given, that list (validated: starts at 0, strictly increasing).
    Otherwise the initial epochs from 0, then epochs of ``step_cycles``, the last one clipped at
    ``end_cycles``; initial epochs past the end are clipped too. The default is the schedule of the
    reference study (Zhang et al., seed 000): 0, 0.5, 1, 3, 5, ..., 29, 30 Mc (17 epochs).
    """
    if boundaries_cycles is not None:
        b = np.asarray(boundaries_cycles, dtype=float)
        if b.ndim != 1 or len(b) < 2 or b[0] != 0 or np.any(np.diff(b) <= 0):
            raise ValueError("boundaries must start at 0 and increase strictly")
        return readonly(b)
    if step_cycles <= 0 or end_cycles <= 0:
        raise ValueError("step_cycles and end_cycles must be positive")
    n = n_epochs(initial_epochs_cycles, step_cycles, end_cycles)
    if n > MAX_EPOCHS:
        raise ValueError(f"{n} epochs: more than the {MAX_EPOCHS} allowed")
    b = [0.0]
    for length in initial_epochs_cycles:
        if b[-1] >= end_cycles:
            break
        b.append(min(b[-1] + float(length), end_cycles))
    n_more = int(np.ceil((end_cycles - b[-1]) / step_cycles - 1e-9)) if b[-1] < end_cycles else 0
    b.extend(np.minimum(b[-1] + step_cycles * np.arange(1, n_more + 1), end_cycles).tolist())
    return readonly(np.asarray(b))


def epochs(boundaries) -> list[Epoch]:
    """The epochs between consecutive boundaries."""
    b = np.asarray(boundaries, dtype=float)
    return [Epoch(i, float(b[i]), float(b[i + 1])) for i in range(len(b) - 1)]


def substep_boundaries(cycles_start: float, cycles_end: float, substep_cycles: float | None,
                       per_decade: float | None = None, onset_cycles: float = 0.0
                       ) -> NDArray[np.float64]:
    """Boundaries [cycles] of the sub-steps of one epoch (each a contact cycle and a surface
    update under the epoch's loads).

    ``substep_cycles``: equal sub-steps of at most this length (None: the whole epoch).
    ``per_decade``: also a boundary at ``onset_cycles · 10^(k / per_decade)``, k = 1, 2, …,
    inside the epoch: log-spaced sub-steps for the creep law, whose depth grows with the
    logarithm of time, so that each sub-step adds about the same creep (None: none). Returns the
    sorted union, from ``cycles_start`` to ``cycles_end``.
    """
    n = 1 if substep_cycles is None else max(1, math.ceil((cycles_end - cycles_start)
                                                          / substep_cycles - 1e-9))
    bounds = np.linspace(cycles_start, cycles_end, n + 1)
    if per_decade is not None and onset_cycles > 0 and cycles_end > cycles_start:
        lo = max(cycles_start, onset_cycles)
        k = np.arange(math.floor(per_decade * math.log10(lo / onset_cycles)) + 1,
                      math.ceil(per_decade * math.log10(cycles_end / onset_cycles)))
        logs = onset_cycles * 10.0 ** (k / per_decade)
        inside = logs[(logs > cycles_start * (1 + 1e-9)) & (logs < cycles_end * (1 - 1e-9))]
        bounds = np.union1d(bounds, inside)
    return bounds


def contact_state_change(rate_before: NDArray, rate_now: NDArray, areas_m2: NDArray) -> float:
    """Relative change of the contact state between two epoch starts [-].

    The state is the per-node wear depth per cycle ``r`` [m/cycle] the contact produces (it
    combines where the contact is, its sliding and its cross-shear);
    ``η = Σ A |r_now - r_before| / Σ A |r_now|`` with the node areas ``A`` [m^2]; 0 when neither
    wears.
    """
    a = np.asarray(areas_m2, dtype=float)
    now = np.asarray(rate_now, dtype=float)
    scale = float(a @ np.abs(now))
    change = float(a @ np.abs(now - np.asarray(rate_before, dtype=float)))
    if scale == 0.0:
        return 0.0 if change == 0.0 else math.inf
    return change / scale


def compartment_volume_change(rate_before: NDArray, rate_now: NDArray, areas_m2: NDArray,
                              compartments: NDArray) -> float:
    """Relative change of the compartments' wear volume per cycle between two states [-].

    ``V_c = Σ_{j∈c} A_j r_j`` is compartment ``c``'s wear volume per cycle [m^3/cycle] (``r``
    the per-node wear depth per cycle [m/cycle], ``A`` the node areas [m^2]);

        η_V = Σ_c |V_c,now − V_c,before| / Σ_j A_j |r_j,now|.

    Error estimate: an epoch of ``L`` cycles that holds the state of its start while the true
    state moves on linearly to the next epoch's gets each compartment's volume wrong by
    ``½ L |ΔV_c|``, a relative wear error of ``η_V / 2`` — the same first-order bound as
    :func:`contact_state_change`, for the quantities a study reports (medial and lateral wear
    volume) instead of node by node. Nodes at the contact's edge that enter contact under one
    state while their neighbours leave it cancel in ``V_c``; in the node-wise L1 change they add,
    which under the area law (a node's slip counts fully or not at all) gives that measure a
    floor that shorter epochs barely lower (docs/wear.md). A redistribution of the wear inside a
    compartment at equal volume is not seen, nor an error that grows faster than the epoch
    (under FDK loads the hold's error does, docs/wear.md). 0 when neither state wears.
    """
    a = np.asarray(areas_m2, dtype=float)
    now = np.asarray(rate_now, dtype=float)
    diff = a * (now - np.asarray(rate_before, dtype=float))
    comp = np.asarray(compartments)
    scale = float(a @ np.abs(now))
    change = sum(abs(float(diff[comp == c].sum())) for c in np.unique(comp))
    if scale == 0.0:
        return 0.0 if change == 0.0 else math.inf
    return change / scale


class ChangeMeasure(StrEnum):
    """What ``AdaptiveEpochs`` measures the change of the contact state with."""

    NODE_WEAR = "node_wear"                    # contact_state_change: node-wise L1
    COMPARTMENT_VOLUME = "compartment_volume"  # compartment_volume_change


class AdaptiveEpochs:
    """Epochs whose lengths follow the change of the contact state (error control).

    An epoch applies the per-cycle damage of its first cycle to all its cycles (forward Euler in
    the cycle count), so its relative wear error is about half the relative change ``η`` of the
    per-cycle wear field across it. After each epoch the controller knows the field at the start
    of the last two epochs, ``r_{i-1}`` and ``r_i``, and their change ``η_i``
    (:func:`contact_state_change`) over ``L_{i-1}`` cycles; assuming the change goes on at that
    pace, the next epoch gets

        L_{i+1} = L_{i-1} · tol / η_i,  clipped to [L_i / 4, 2 L_i] and [min, max] epoch lengths,

    so that its state changes by about ``tol`` (relative). With several arms the largest ``η``
    counts: the arms keep common boundaries and stay comparable epoch by epoch.

    With ``held_loads`` (a study with wear sub-steps, whose surface is integrated by the sub-steps
    and whose epochs only hold the loads), ``η_i`` is the change of the field at the start of
    epoch ``i`` due to the loads alone: the epoch-start surface under epoch ``i``'s loads
    (:meth:`observe`) against the same surface under epoch ``i-1``'s (:meth:`observe_held`); an
    arm without a held observation (one whose loads are not recomputed, the fixed arm) has no
    load change. ``measure`` picks the change: node by node (:func:`contact_state_change`) or
    by compartment volume (:func:`compartment_volume_change`, without the node-wise change's
    edge-flicker floor under FDK loads). The first epochs
    are the given ``initial_epochs_cycles`` (at least two are needed before the first estimate;
    with one, the second epoch repeats its length). A remainder shorter than the minimum is
    joined to the last epoch. Iterate it lazily and call :meth:`observe` with every arm's damage
    before asking for the next epoch.

    Parameters
    ----------
    areas_m2 : (k,) node areas of the initial insert (weights of η) [m^2].
    tolerance : target relative change of the contact state per epoch [-].
    initial_epochs_cycles : lengths of the first epochs [cycles].
    end_cycles : end of the study [cycles].
    min_epoch_cycles, max_epoch_cycles : bounds of the chosen lengths [cycles].
    held_loads : measure the change due to the loads alone (above).
    measure : the change measure (above).
    compartments : (k,) compartment label per node (``measure`` COMPARTMENT_VOLUME only).
    """

    def __init__(self, areas_m2, tolerance: float, initial_epochs_cycles, end_cycles: float,
                 min_epoch_cycles: float, max_epoch_cycles: float, held_loads: bool = False,
                 measure: ChangeMeasure = ChangeMeasure.NODE_WEAR, compartments=None):
        if not (tolerance > 0 and math.isfinite(tolerance)):
            raise ValueError("tolerance must be a positive number")
        if not (0 < min_epoch_cycles <= max_epoch_cycles and end_cycles > 0):
            raise ValueError("need 0 < min_epoch_cycles <= max_epoch_cycles and end_cycles > 0")
        if not initial_epochs_cycles or any(x <= 0 for x in initial_epochs_cycles):
            raise ValueError("give at least one positive initial epoch length")
        measure = ChangeMeasure(measure)
        if measure is ChangeMeasure.COMPARTMENT_VOLUME and (
                compartments is None or np.shape(compartments) != np.shape(areas_m2)):
            raise ValueError("the compartment_volume measure needs one compartment label per node")
        self.measure = measure
        self.compartments = None if compartments is None else np.asarray(compartments)
        self.areas_m2 = np.asarray(areas_m2, dtype=float)
        self.tolerance = float(tolerance)
        self.initial = [float(x) for x in initial_epochs_cycles]
        self.end_cycles = float(end_cycles)
        self.min_epoch_cycles = float(min_epoch_cycles)
        self.max_epoch_cycles = float(max_epoch_cycles)
        self.held_loads = bool(held_loads)
        self.rates: list[dict[str, NDArray]] = []  # per epoch: arm -> per-cycle wear field
        self.held: dict[int, dict[str, NDArray]] = {}  # the same under the previous loads
        self.changes: list[float] = []  # η_i for epochs 1, 2, ... (after they are observed)
        self.boundaries: list[float] = [0.0]

    def observe(self, index: int, arm: str, wear_depth_m, cycles: float) -> None:
        """Record an arm's damage of epoch ``index``: wear depth (k,) [m] over ``cycles``
        (with ``held_loads``: of the epoch's first contact cycle, on its start surface)."""
        while len(self.rates) <= index:
            self.rates.append({})
        self.rates[index][arm] = np.asarray(wear_depth_m, dtype=float) / max(cycles, 1e-300)

    def observe_held(self, index: int, arm: str, wear_depth_m, cycles: float) -> None:
        """Record an arm's wear depth (k,) [m] over ``cycles`` on the surface at the start of
        epoch ``index`` under the loads of epoch ``index - 1`` (``held_loads`` only)."""
        if not self.held_loads:
            raise ValueError("observe_held needs held_loads=True")
        self.held.setdefault(index, {})[arm] = (np.asarray(wear_depth_m, dtype=float)
                                                / max(cycles, 1e-300))

    def _measure(self, rate_before: NDArray, rate_now: NDArray) -> float:
        if self.measure is ChangeMeasure.COMPARTMENT_VOLUME:
            return compartment_volume_change(rate_before, rate_now, self.areas_m2,
                                             self.compartments)
        return contact_state_change(rate_before, rate_now, self.areas_m2)

    def _change(self, i: int) -> float:
        if self.held_loads:
            held, now = self.held.get(i, {}), self.rates[i]
            return max((self._measure(held[a], now[a]) for a in sorted(set(held) & set(now))),
                       default=0.0)
        before, now = self.rates[i - 1], self.rates[i]
        arms = sorted(set(before) & set(now))
        if not arms:
            raise ValueError(f"no arm observed in both epochs {i - 1} and {i}")
        return max(self._measure(before[a], now[a]) for a in arms)

    def next_length(self, i: int) -> float:
        """Length of epoch ``i`` [cycles] from the observations of epochs ``< i``."""
        if i < len(self.initial):
            return self.initial[i]
        lengths = np.diff(self.boundaries)
        if i < 2:
            return float(lengths[-1])
        if len(self.rates) < i or not self.rates[i - 1]:
            raise ValueError(f"epoch {i - 1} was not observed before asking for epoch {i}")
        eta = self._change(i - 1)
        self.changes.append(eta)
        previous, last = float(lengths[i - 2]), float(lengths[i - 1])
        length = previous * self.tolerance / eta if eta > 0 else math.inf
        length = min(max(length, last / 4.0), 2.0 * last)
        return min(max(length, self.min_epoch_cycles), self.max_epoch_cycles)

    def __iter__(self) -> Iterator[Epoch]:
        i = 0
        while self.boundaries[i] < self.end_cycles:
            start = self.boundaries[i]
            if i == len(self.boundaries) - 1:
                end = min(start + self.next_length(i), self.end_cycles)
                if self.end_cycles - end < self.min_epoch_cycles:
                    end = self.end_cycles
                self.boundaries.append(end)
            yield Epoch(i, start, self.boundaries[i + 1])
            i += 1
