"""The coupled / fixed comparison of the reference study (Zhang et al. 2018, seed 000), quantity
by quantity, per epoch and arm, with the paper's numbers beside ours.

Quantities of each epoch (the musculoskeletal ones from the load source's cycle of the epoch,
``msk`` in results.h5: the loads computed on the insert at the epoch's start, as seed 000 fig. 3;
the contact ones from the epoch's contact cycle; the wear ones cumulative at the epoch's end):

=========================== ========================================================== =====
key                         definition                                                  unit
=========================== ========================================================== =====
lateral_force_20pct_N       lateral tibiofemoral force at 20 % of the gait cycle          N
                            (linear interpolation; seed 000 fig. 3a)
medial_second_crest_N       max medial force over 35-65 % of the cycle (fig. 3b)          N
total_second_peak_N         max total force over 35-65 % of the cycle (fig. 3c)           N
ap_range_mm                 max - min of the anterior DOF over the cycle (fig. 3e)        mm
external_rotation_peak_deg  max over stance (0-60 %) of the femoral external rotation     deg
                            relative to the tibia, i.e. the ``internal`` DOF (tibial
                            internal rotation, cosim.core.frames) (fig. 3f)
mcl_stance_peak_N           max over stance of the summed MCL bundle forces (``MCL*``;     N
                            NaN without ligaments, e.g. the rigid knee) (fig. 4)
max_contact_pressure_MPa    max nodal pressure at the cycle's frame of peak load, where   MPa
                            seed 000 fig. 5 shows it (the cycle's max over all frames is
                            the summary's ``peak_pressure_MPa``)
mean_contact_area_mm2       contact area averaged over the cycle's frames (fig. 6a)       mm²
mean_cross_shear            frictional-work-weighted mean cross-shear ratio (fig. 6b)     -
wear_volume_mm3             cumulative wear volume at the epoch's end (fig. 8a)           mm³
worn_area_mm2               area of nodes with cumulative wear > tol.worn_depth (fig. 8b) mm²
medial_share_shift_pct      the contact cycle's medial share of the force over the cycle  %
                            minus the load source's (``medial_share``; percentage
                            points): 0 when the hand-off reproduces the msk's split
=========================== ========================================================== =====

The paper states the musculoskeletal changes of the coupled arm relative to its initial cycle
at 20 and 30 Mc, the 30 Mc wear volumes and worn areas of both arms, and the signs of the
contact differences (``PAPER``). Ours are taken at the epoch start nearest to the paper's cycle
count (the last epoch starts before the end: with the reference schedule the "30 Mc" loads are
those on the 29 Mc insert).

A change of a tibiofemoral contact force (``CONTACT_FORCES``) is signed against the scale of the
cycle's load, not of the force itself: it counts as none when ``|Δ|`` is below ``LEVEL_PCT`` of
the larger of the first value and the first epoch's peak total force. Where a compartment is
nearly unloaded (the lateral force at 20 % gait of the PS subject is a few newtons), its
percentage change is ill-conditioned: the table gives every change in the quantity's unit too
(``ours from → to``); the paper's +33 % is of a force of hundreds of newtons.
"""

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from cosim.core.frames import POSE_DOFS
from cosim.wear.metrics import epoch_summary, value_at_gait_percent, window_max
from orchestrator.layout import CONTACT, MSK, WEAR, epoch_path, insert_path, results_file
from orchestrator.store import completed_epochs, read_arms

__all__ = ["CONTACT_FORCES", "PAPER", "QUANTITIES", "UNITS", "PaperValue", "comparison_markdown",
           "comparison_rows", "epoch_quantities", "medial_share", "write_comparison"]

QUANTITIES = ("lateral_force_20pct_N", "medial_second_crest_N", "total_second_peak_N",
              "ap_range_mm", "external_rotation_peak_deg", "mcl_stance_peak_N",
              "max_contact_pressure_MPa", "mean_contact_area_mm2", "mean_cross_shear",
              "wear_volume_mm3", "worn_area_mm2", "medial_share_shift_pct")
#: tibiofemoral contact forces: their changes are signed against the cycle's peak total force
CONTACT_FORCES = ("lateral_force_20pct_N", "medial_second_crest_N", "total_second_peak_N")
#: unit of a quantity, from the suffix of its key ("" for a ratio)
UNITS = {"N": "N", "mm": "mm", "deg": "deg", "MPa": "MPa", "mm2": "mm²", "mm3": "mm³"}

ANTERIOR, INTERNAL = POSE_DOFS.index("anterior"), POSE_DOFS.index("internal")
SECOND_PEAK_WINDOW_PCT = (35.0, 65.0)
STANCE_PCT = (0.0, 60.0)
#: |relative change| below which a change counts as none (sign 0) [%]: the paper's smallest
#: stated difference is 1.17 % (worn area)
LEVEL_PCT = 0.5


@dataclass(frozen=True)
class PaperValue:
    """One number (or sign) of seed 000.

    Attributes
    ----------
    quantity : a key of ``QUANTITIES``.
    measure : ``change_pct`` (coupled arm, relative to its first epoch, at ``cycles``),
        ``coupled_vs_fixed_pct`` ((coupled - fixed) / fixed at ``cycles``) or ``value`` (both
        arms' values at ``cycles``).
    cycles : the cycle count the paper gives it at [cycles].
    value : the paper's number (percent for the relative measures; NaN where only a sign is
        stated).
    sign : +1 / -1, the direction the paper reports.
    fixed_value : the fixed arm's number for ``measure == "value"``.
    where : the sentence or figure of the paper.
    """

    quantity: str
    measure: str
    cycles: float
    value: float
    sign: int
    where: str
    fixed_value: float = math.nan


PAPER = (
    PaperValue("lateral_force_20pct_N", "change_pct", 20e6, 17.76, +1, "§3.1, fig. 3a"),
    PaperValue("lateral_force_20pct_N", "change_pct", 30e6, 33.22, +1, "§3.1, fig. 3a"),
    PaperValue("medial_second_crest_N", "change_pct", 20e6, -2.99, -1, "§3.1, fig. 3b"),
    PaperValue("medial_second_crest_N", "change_pct", 30e6, -7.50, -1, "§3.1, fig. 3b"),
    PaperValue("total_second_peak_N", "change_pct", 20e6, -3.08, -1, "§3.1, fig. 3c"),
    PaperValue("total_second_peak_N", "change_pct", 30e6, -5.88, -1, "§3.1, fig. 3c"),
    PaperValue("ap_range_mm", "change_pct", 30e6, -14.43, -1, "§3.1, fig. 3e"),
    PaperValue("external_rotation_peak_deg", "change_pct", 30e6, 7.52, +1, "§3.1, fig. 3f"),
    PaperValue("mcl_stance_peak_N", "change_pct", 30e6, -18.84, -1, "§3.1, fig. 4"),
    PaperValue("max_contact_pressure_MPa", "change_pct", 30e6, math.nan, -1,
               "§3.2, fig. 5: falls as conformity grows"),
    PaperValue("max_contact_pressure_MPa", "coupled_vs_fixed_pct", 30e6, math.nan, +1,
               "§3.2: coupled slightly larger after 5 Mc"),
    PaperValue("mean_contact_area_mm2", "change_pct", 30e6, math.nan, +1, "§3.2, fig. 6a"),
    PaperValue("mean_contact_area_mm2", "coupled_vs_fixed_pct", 30e6, math.nan, +1,
               "§3.2, fig. 6a"),
    PaperValue("mean_cross_shear", "coupled_vs_fixed_pct", 30e6, math.nan, +1, "§3.2, fig. 6b"),
    PaperValue("wear_volume_mm3", "value", 30e6, 404.41, +1, "§3.3, fig. 8a",
               fixed_value=380.86),
    PaperValue("worn_area_mm2", "value", 30e6, 1178.80, +1, "§3.3, fig. 8b",
               fixed_value=1165.18),
)


def medial_share(force_medial_N, force_lateral_N) -> float:
    """Medial share of the tibiofemoral force over a cycle of equally spaced frames,
    ``Σ F_m / Σ (F_m + F_l)`` [-] (NaN when neither compartment is loaded)."""
    fm, fl = np.asarray(force_medial_N, dtype=float), np.asarray(force_lateral_N, dtype=float)
    total = float(np.sum(fm + fl))
    return float(np.sum(fm)) / total if total > 0 else math.nan


def _epoch(e: h5py.Group, areas: np.ndarray) -> dict[str, float]:
    m, c, w = e[MSK], e[CONTACT], e[WEAR]
    t = m["time_s"][...]
    pose = m["pose"][...]
    ligaments = m["ligament_forces_N"] if "ligament_forces_N" in m else {}
    mcl = [ligaments[name][...] for name in ligaments if name.startswith("MCL")]
    summary = epoch_summary(float(e.attrs["cycles_end"]), w.attrs["cumulative_wear_volume_m3"],
                            w.attrs["cumulative_creep_volume_m3"],
                            w["cumulative_wear_depth_m"][...], areas, c["contact_area_m2"][...],
                            c["peak_pressure_Pa"][...], w["cross_shear"][...],
                            w["frictional_work_J"][...])
    return {
        "cycles_start": float(e.attrs["cycles_start"]),
        "cycles_end": float(e.attrs["cycles_end"]),
        "lateral_force_20pct_N": value_at_gait_percent(t, m["force_lateral_N"][...], 20.0),
        "medial_second_crest_N": window_max(t, m["force_medial_N"][...], SECOND_PEAK_WINDOW_PCT),
        "total_second_peak_N": window_max(t, m["force_total_N"][...], SECOND_PEAK_WINDOW_PCT),
        "ap_range_mm": float(np.ptp(pose[:, ANTERIOR])) * 1e3,
        "external_rotation_peak_deg": math.degrees(window_max(t, pose[:, INTERNAL], STANCE_PCT)),
        "mcl_stance_peak_N": window_max(t, np.sum(mcl, axis=0), STANCE_PCT) if mcl else math.nan,
        "peak_total_force_N": float(np.max(m["force_total_N"][...])),
        "max_contact_pressure_MPa": float(np.max(c["pressure_at_peak_load_Pa"][...])) * 1e-6,
        **{key: summary[key] for key in ("mean_contact_area_mm2", "mean_cross_shear",
                                         "wear_volume_mm3", "worn_area_mm2")},
        "medial_share_shift_pct": 100.0 * (
            medial_share(c["force_medial_N"][...], c["force_lateral_N"][...])
            - medial_share(m["force_medial_N"][...], m["force_lateral_N"][...])),
    }


def epoch_quantities(results, arm: str) -> list[dict[str, float]]:
    """Per stored epoch of ``arm``: ``cycles_start``, ``cycles_end`` and every ``QUANTITIES``
    key (definitions in the module docstring)."""
    path = results_file(results)
    with h5py.File(path, "r") as f:
        areas = f[insert_path("node_areas_m2")][...]
        return [_epoch(f[epoch_path(arm, i)], areas)
                for i in completed_epochs(path, arm)]


def _at(rows: list[dict], cycles: float, key: str) -> tuple[float, float]:
    """(value, cycle count) of the row whose reference cycle is nearest to ``cycles``: the epoch
    start for loads and contact, the epoch end for the cumulative wear quantities."""
    ref = "cycles_end" if key in ("wear_volume_mm3", "worn_area_mm2") else "cycles_start"
    row = min(rows, key=lambda r: abs(r[ref] - cycles))
    return row[key], row[ref]


def comparison_rows(results) -> list[dict]:
    """One row per ``PAPER`` entry: the paper's number and sign beside ours.

    Returns
    -------
    dicts with ``quantity``, ``measure``, ``paper_cycles``, ``paper``, ``paper_sign``,
    ``paper_fixed``, ``ours``, ``ours_fixed`` (``value`` measures), ``ours_from`` and
    ``ours_to`` (the two values compared, in the quantity's unit: first and current coupled
    epoch, or fixed and coupled), ``ours_cycles`` (the epoch used), ``ours_sign`` (0 where the
    change is below ``LEVEL_PCT`` of its scale, or NaN) and ``sign_agrees`` (None where
    ``ours_sign`` is 0), ``where``.
    """
    arms = read_arms(results_file(results))
    rows = {arm: epoch_quantities(results, arm) for arm in arms}
    out = []
    for pv in PAPER:
        ours = ours_fixed = ours_cycles = before = after = math.nan
        c, f = rows.get("coupled"), rows.get("fixed")
        if pv.measure == "change_pct" and c and len(c) > 1:
            after, ours_cycles = _at(c, pv.cycles, pv.quantity)
            before = c[0][pv.quantity]
        elif pv.measure == "coupled_vs_fixed_pct" and c and f:
            after, ours_cycles = _at(c, pv.cycles, pv.quantity)
            before, _ = _at(f, pv.cycles, pv.quantity)
        elif pv.measure == "value" and c:
            ours, ours_cycles = _at(c, pv.cycles, pv.quantity)
            if f:
                ours_fixed, _ = _at(f, pv.cycles, pv.quantity)
            before, after = ours_fixed, ours
        if pv.measure != "value":
            ours = 100.0 * (after - before) / abs(before) if before else math.nan
        scale = abs(before)
        if pv.quantity in CONTACT_FORCES and c:
            scale = max(scale, c[0]["peak_total_force_N"])
        change = 100.0 * (after - before) / scale if scale else math.nan
        sign = int(np.sign(change)) if np.isfinite(change) and abs(change) >= LEVEL_PCT else 0
        out.append({"quantity": pv.quantity, "measure": pv.measure, "paper_cycles": pv.cycles,
                    "paper": pv.value, "paper_sign": pv.sign, "paper_fixed": pv.fixed_value,
                    "ours": ours, "ours_fixed": ours_fixed, "ours_from": before,
                    "ours_to": after, "ours_cycles": ours_cycles, "ours_sign": sign,
                    "sign_agrees": None if sign == 0 else sign == pv.sign, "where": pv.where})
    return out


def _fmt(x: float, unit: str = "") -> str:
    return "–" if not np.isfinite(x) else f"{x:+.2f}{unit}" if unit == " %" else f"{x:.4g}"


def comparison_markdown(results) -> str:
    """The comparison with seed 000 (``comparison_rows``) and every arm's per-epoch quantities,
    as Markdown tables."""
    out = ["## Coupled vs fixed, quantity by quantity, beside seed 000 (Zhang et al. 2018)\n",
           "Relative measures: `change_pct` = coupled arm, change from its first epoch; "
           "`coupled_vs_fixed_pct` = (coupled − fixed) / fixed; `value` = coupled / fixed. "
           f"Sign: + / − of the change or of coupled − fixed, 0 below {LEVEL_PCT:g} %.\n",
           "Contact forces are signed against the cycle's peak total force (a change below "
           f"{LEVEL_PCT:g} % of it is none): the lateral force at 20 % gait is a few newtons "
           "here, so read its change in N (`ours from → to`).\n",
           "| quantity | measure | paper (Mc) | paper | ours (Mc) | ours | ours from → to | "
           "sign paper / ours | agrees | source |",
           "|---|---|---:|---:|---:|---:|---:|:---:|:---:|---|"]
    for r in comparison_rows(results):
        if r["measure"] == "value":
            paper = f"{r['paper']:.4g} / {r['paper_fixed']:.4g}"
            ours = f"{_fmt(r['ours'])} / {_fmt(r['ours_fixed'])}"
        else:
            paper, ours = _fmt(r["paper"], " %"), _fmt(r["ours"], " %")
        unit = UNITS.get(r["quantity"].rsplit("_", 1)[-1], "")
        delta = r["ours_to"] - r["ours_from"]
        step = " ".join(filter(None, (f"{delta:+.3g}", unit)))
        moved = f"{_fmt(r['ours_from'])} → {_fmt(r['ours_to'])} ({step})" \
            if np.isfinite(delta) else "–"
        sign = {1: "+", -1: "−", 0: "0"}
        agrees = {True: "yes", False: "**no**", None: "–"}[r["sign_agrees"]]
        out.append(f"| {r['quantity']} | {r['measure']} | {r['paper_cycles'] / 1e6:g} | {paper} "
                   f"| {_fmt(r['ours_cycles'] / 1e6)} | {ours} | {moved} | "
                   f"{sign[r['paper_sign']]} / {sign[r['ours_sign']]} | {agrees} | "
                   f"{r['where']} |")
    out.append("")
    for arm in read_arms(results_file(results)):
        out.append(f"### {arm}: per epoch (loads and contact at the epoch start, wear at its "
                   "end)\n")
        out.append("| start Mc | end Mc | " + " | ".join(QUANTITIES) + " |")
        out.append("|" + "---:|" * (len(QUANTITIES) + 2))
        for row in epoch_quantities(results, arm):
            out.append(f"| {row['cycles_start'] / 1e6:g} | {row['cycles_end'] / 1e6:g} | "
                       + " | ".join(f"{row[q]:.4g}" for q in QUANTITIES) + " |")
        out.append("")
    return "\n".join(out)


def _figure(results, path: Path) -> Path:
    """Each quantity against cycles, both arms; the paper's stated points as markers (the
    relative ones scaled onto our first coupled epoch)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    arms = read_arms(results_file(results))
    rows = {arm: epoch_quantities(results, arm) for arm in arms}
    fig, axes = plt.subplots(3, 4, figsize=(17, 10), squeeze=False)
    for ax in axes.ravel()[len(QUANTITIES):]:
        ax.set_visible(False)
    for ax, q in zip(axes.ravel(), QUANTITIES, strict=False):
        ref = "cycles_end" if q in ("wear_volume_mm3", "worn_area_mm2") else "cycles_start"
        for arm, style in (("coupled", "-o"), ("fixed", "--s")):
            if rows.get(arm):
                ax.plot([r[ref] / 1e6 for r in rows[arm]], [r[q] for r in rows[arm]], style,
                        ms=3, label=f"cosim {arm}")
        for pv in PAPER:
            if pv.quantity != q or not np.isfinite(pv.value):
                continue
            if pv.measure == "value":
                ax.plot([pv.cycles / 1e6] * 2, [pv.value, pv.fixed_value], "k*", ms=9,
                        label="seed 000 (coupled, fixed)")
            elif pv.measure == "change_pct" and rows.get("coupled"):
                first = rows["coupled"][0][q]
                ax.plot(pv.cycles / 1e6, first * (1 + pv.value / 100.0), "r*", ms=9,
                        label="seed 000 change on our first epoch")
        ax.set_title(q, fontsize=9)
        ax.set_xlabel("cycles [Mc]")
        handles, labels = ax.get_legend_handles_labels()
        unique = dict(zip(labels, handles, strict=True))
        ax.legend(unique.values(), unique.keys(), fontsize=6)
    fig.suptitle("Coupled vs fixed per epoch, with seed 000's numbers")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_comparison(results, report_dir) -> list[Path]:
    """Write ``comparison.md``, ``comparison_epochs.csv`` and ``comparison.png`` into
    ``report_dir`` (the hook of ``cosim report``); returns the paths."""
    report_dir = Path(report_dir)
    md = report_dir / "comparison.md"
    md.write_text("# Comparison with seed 000\n\n" + comparison_markdown(results) + "\n",
                  encoding="utf-8")
    csv_path = report_dir / "comparison_epochs.csv"
    with open(csv_path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(("arm", "cycles_start", "cycles_end", *QUANTITIES))
        for arm in read_arms(results_file(results)):
            for row in epoch_quantities(results, arm):
                w.writerow((arm, *(repr(row[k]) for k in ("cycles_start", "cycles_end",
                                                          *QUANTITIES))))
    return [md, csv_path, _figure(results, report_dir / "comparison.png")]
