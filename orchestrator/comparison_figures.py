"""Figures of a study in the layout of seed 000's figs. 3–6 (Zhang et al. 2018), with the paper's
stated changes and ours written beside each panel (numbers from
:func:`orchestrator.comparison.comparison_rows`).

* ``seed000_fig3.png``: tibiofemoral lateral, medial and total contact force and flexion, AP
  translation and femoral external rotation over the gait cycle, coupled arm at the epochs that
  start nearest 0, 20 and 30 Mc (the paper's stages), fixed arm's last epoch dashed;
* ``seed000_fig4.png``: MCL (bundles summed), LCL and PCL (bundles summed) forces, same epochs
  (a note instead where the load source has no ligaments, e.g. the rigid knee);
* ``seed000_fig5.png``: contact pressure at the frame of peak load on the insert (top view),
  rows = arms, columns = the epochs nearest 0, 5, 10, 20, 30 Mc, one colour scale;
* ``seed000_fig6.png``: maximum contact pressure, mean contact area and mean cross-shear
  against cycles, both arms.
"""

from pathlib import Path

import h5py
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from cosim.core.frames import POSE_DOFS  # noqa: E402
from cosim.wear.metrics import gait_percent  # noqa: E402
from orchestrator.comparison import UNITS, comparison_rows, epoch_quantities  # noqa: E402
from orchestrator.insert_maps import articular_surface, draw_insert_map  # noqa: E402
from orchestrator.layout import CONTACT, MSK, epoch_path, results_file  # noqa: E402
from orchestrator.store import completed_epochs, read_arms  # noqa: E402

__all__ = ["FIG3_STAGES_CYCLES", "FIG5_STAGES_CYCLES", "write_seed000_figures"]

#: the stages the paper draws its gait curves at [cycles]
FIG3_STAGES_CYCLES = (0.0, 20e6, 30e6)
#: the stages of its pressure maps [cycles]
FIG5_STAGES_CYCLES = (0.0, 5e6, 10e6, 20e6, 30e6)
_DEG = 180.0 / np.pi


def _nearest_epochs(path: Path, arm: str, stages) -> list[int]:
    """Stored epochs of ``arm`` whose start is nearest each stage, without repeats."""
    with h5py.File(path, "r") as f:
        done = completed_epochs(path, arm)
        starts = [float(f[epoch_path(arm, i)].attrs["cycles_start"]) for i in done]
    picked = [done[int(np.argmin([abs(s - c) for s in starts]))] for c in stages]
    return list(dict.fromkeys(picked))


def _notes(rows: list[dict], quantity: str) -> str:
    """The paper's stated change of ``quantity`` and ours, one line per paper entry."""
    out = []
    for r in rows:
        if r["quantity"] != quantity or r["measure"] == "value":
            continue
        paper = "sign only" if not np.isfinite(r["paper"]) else f"{r['paper']:+.1f} %"
        unit = UNITS.get(quantity.rsplit("_", 1)[-1], "")
        delta = r["ours_to"] - r["ours_from"]
        ours = ("–" if not np.isfinite(delta) else
                f"{delta:+.3g}{' ' + unit if unit else ''} at {r['ours_cycles'] / 1e6:g} Mc")
        what = "vs fixed" if r["measure"] == "coupled_vs_fixed_pct" else "change"
        out.append(f"{what} {r['paper_cycles'] / 1e6:g} Mc: paper {paper}; ours {ours}")
    return "\n".join(out)


def _gait_figure(path: Path, arms: list[str], series, rows, out: Path, title: str) -> Path:
    """Panels of ``series`` (label, getter(msk group) -> values or None, unit, quantity key)."""
    n = len(series)
    cols = 3
    fig, axes = plt.subplots((n + cols - 1) // cols, cols, figsize=(15, 3.6 * ((n + 2) // 3)),
                             squeeze=False)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    coupled = _nearest_epochs(path, "coupled", FIG3_STAGES_CYCLES) if "coupled" in arms else []
    fixed = _nearest_epochs(path, "fixed", FIG3_STAGES_CYCLES[-1:]) if "fixed" in arms else []
    colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, max(len(coupled), 1)))
    with h5py.File(path, "r") as f:
        for ax, (label, get, unit, quantity) in zip(axes.ravel(), series, strict=False):
            drawn = False
            for arm, epochs, style in (("coupled", coupled, "-"), ("fixed", fixed, "--")):
                for k, i in enumerate(epochs):
                    e = f[epoch_path(arm, i)]
                    y = get(e[MSK])
                    if y is None:
                        continue
                    colour = colours[k] if arm == "coupled" else "0.4"
                    ax.plot(gait_percent(e[MSK]["time_s"][...]), y, style, color=colour, lw=1.2,
                            label=f"{arm} {e.attrs['cycles_start'] / 1e6:g} Mc")
                    drawn = True
            ax.set_title(f"{label} [{unit}]", fontsize=9)
            ax.set_xlabel("gait cycle [%]", fontsize=8)
            ax.grid(alpha=0.3)
            if not drawn:
                ax.text(0.5, 0.5, "not in this load source", ha="center", va="center",
                        transform=ax.transAxes, color="0.4")
                continue
            note = _notes(rows, quantity) if quantity else ""
            if note:
                ax.text(0.02, 0.98, note, ha="left", va="top", fontsize=6.5,
                        transform=ax.transAxes,
                        bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
            ax.legend(fontsize=6, loc="lower right")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _column(name: str, scale: float = 1.0):
    return lambda g: g[name][...] * scale if name in g else None


def _pose(dof: str, scale: float):
    col = POSE_DOFS.index(dof)
    return lambda g: g["pose"][:, col] * scale


def _ligament_sum(prefix: str):
    def get(g):
        if "ligament_forces_N" not in g:
            return None
        lig = g["ligament_forces_N"]
        names = [n for n in lig if n.startswith(prefix)]
        return np.sum([lig[n][...] for n in names], axis=0) if names else None
    return get


def _fig5(path: Path, arms: list[str], out: Path) -> Path:
    picked = {arm: _nearest_epochs(path, arm, FIG5_STAGES_CYCLES) for arm in arms}
    n_cols = max(len(v) for v in picked.values())
    fig, axes = plt.subplots(len(arms), n_cols, figsize=(3.3 * n_cols, 3.6 * len(arms)),
                             squeeze=False)
    with h5py.File(path, "r") as f:
        surface = articular_surface(f)
        maps = {(arm, i): f[epoch_path(arm, i)][CONTACT]["pressure_at_peak_load_Pa"][...] * 1e-6
                for arm in arms for i in picked[arm]}
        starts = {(arm, i): float(f[epoch_path(arm, i)].attrs["cycles_start"])
                  for arm, i in maps}
    vmax = max(float(m.max()) for m in maps.values()) or 1.0
    shade = None
    for r, arm in enumerate(arms):
        for c in range(n_cols):
            ax = axes[r, c]
            if c >= len(picked[arm]):
                ax.set_visible(False)
                continue
            key = (arm, picked[arm][c])
            shade = draw_insert_map(ax, surface.nodes_m, surface.triangles, maps[key], "jet",
                                    0.0, vmax, surface.compartment)
            ax.set_title(f"{arm}, {starts[key] / 1e6:g} Mc: max {maps[key].max():.1f} MPa",
                         fontsize=8)
    fig.colorbar(shade, ax=axes.ravel().tolist(), label="contact pressure at peak load [MPa]",
                 shrink=0.8)
    fig.suptitle("Contact pressure at the frame of peak load (seed 000 fig. 5: falls as "
                 "conformity grows; coupled slightly larger after 5 Mc)", fontsize=10)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _fig6(results: Path, arms: list[str], rows, out: Path) -> Path:
    per_arm = {arm: epoch_quantities(results, arm) for arm in arms}
    panels = (("max_contact_pressure_MPa", "maximum contact pressure at peak load [MPa] (fig. 5)"),
              ("mean_contact_area_mm2", "mean contact area [mm²] (fig. 6a)"),
              ("mean_cross_shear", "mean cross-shear ratio [-] (fig. 6b)"))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for ax, (q, label) in zip(axes, panels, strict=True):
        for arm, style in (("coupled", "-o"), ("fixed", "--s")):
            if per_arm.get(arm):
                ax.plot([r["cycles_start"] / 1e6 for r in per_arm[arm]],
                        [r[q] for r in per_arm[arm]], style, ms=3, label=f"cosim {arm}")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("cycles at the epoch start [Mc]", fontsize=8)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
        ax.text(0.02, 0.98, _notes(rows, q), ha="left", va="top", fontsize=6.5,
                transform=ax.transAxes, bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
    fig.suptitle("Contact state against cycles (seed 000 figs. 5–6)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def write_seed000_figures(results, report_dir) -> list[Path]:
    """Write ``seed000_fig3.png`` … ``seed000_fig6.png`` (module docstring) into ``report_dir``
    for the results file (or the folder holding it) ``results``; returns the paths."""
    path, report_dir = results_file(results), Path(report_dir)
    arms = read_arms(path)
    rows = comparison_rows(path)
    fig3 = [("lateral contact force", _column("force_lateral_N"), "N", "lateral_force_20pct_N"),
            ("medial contact force", _column("force_medial_N"), "N", "medial_second_crest_N"),
            ("total contact force", _column("force_total_N"), "N", "total_second_peak_N"),
            ("flexion", _pose("flexion", _DEG), "deg", None),
            ("AP translation (femur anterior +)", _pose("anterior", 1e3), "mm", "ap_range_mm"),
            ("femoral external rotation", _pose("internal", _DEG), "deg",
             "external_rotation_peak_deg")]
    fig4 = [("MCL (bundles summed)", _ligament_sum("MCL"), "N", "mcl_stance_peak_N"),
            ("LCL", _ligament_sum("LCL"), "N", None),
            ("PCL (bundles summed)", _ligament_sum("PCL"), "N", None)]
    return [
        _gait_figure(path, arms, fig3, rows, report_dir / "seed000_fig3.png",
                     "Contact forces and kinematics over the gait cycle (seed 000 fig. 3)"),
        _gait_figure(path, arms, fig4, rows, report_dir / "seed000_fig4.png",
                     "Ligament forces over the gait cycle (seed 000 fig. 4)"),
        _fig5(path, arms, report_dir / "seed000_fig5.png"),
        _fig6(path, arms, rows, report_dir / "seed000_fig6.png"),
    ]
