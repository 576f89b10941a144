"""FE (CalculiX) contact benchmark: time per frame against the elastic foundation, mesh
convergence of the Hertz peak pressure, and the EF vs FE comparison at five gait poses.

    /tmp/venv/bin/python benchmarks/bench_fe.py [--element-size 2e-3] [--design cr_conforming]
        [--skip-hertz] [--skip-compare] [--figure docs/figures/fe_vs_ef.png]

The comparison drives both backends with the same boundary conditions: the elastic-foundation
solve of the approximate ISO 14243-1 cycle gives, per frame, the pose and the medial / lateral
forces; the FE model holds that frame's flexion, internal rotation, AP and ML translation and
solves superior translation and adduction under the same forces (docs/fe-contact.md).
"""

import argparse
import json
import time

import numpy as np


def hertz_convergence(rows):
    from cosim.contact.fe.hertz import sphere_on_layer
    from cosim.contact.fe.settings import ElementType, FeSettings

    print("\nHertz: rigid sphere R = 20 mm, F = 100 N on a layer 8a thick (quarter model)")
    print(f"{'element':>8} {'type':>6} {'nodes':>6} {'time s':>7} {'peak err':>9} "
          f"{'CPRESS err':>10} {'radius err':>10}")
    for element_type in (ElementType.C3D8I, ElementType.C3D8):
        for div, layers in ((4, 8), (6, 10), (8, 12)):
            res = sphere_on_layer(100.0, 0.02, div, 8.0, layers,
                                  FeSettings(element_type=element_type, top_bias=30.0))
            e = res.exact
            row = dict(case="hertz", element=f"a/{div}", type=element_type.value,
                       nodes=res.n_nodes, time_s=res.wall_time_s,
                       peak_err=res.peak_pressure_Pa / e.peak_pressure_Pa - 1,
                       cpress_err=res.cpress_peak_pressure_Pa / e.peak_pressure_Pa - 1,
                       radius_err=res.contact_radius_m / e.contact_radius_m - 1)
            rows.append(row)
            print(f"{row['element']:>8} {row['type']:>6} {row['nodes']:>6} {row['time_s']:7.1f} "
                  f"{row['peak_err']:+9.2%} {row['cpress_err']:+10.2%} {row['radius_err']:+10.2%}")


def _implant(design_name):
    """A parametric design by name, or "jw": the Grand Challenge JW implant from COSIM_DATA_DIR
    (default ../shared/data)."""
    import os
    from pathlib import Path

    from cosim.implant import DESIGNS, build_implant

    if design_name != "jw":
        return build_implant(DESIGNS[design_name], element_size=1e-3)
    from cosim.implant import load_implant

    data = Path(os.environ.get("COSIM_DATA_DIR", Path(__file__).resolve().parents[2] /
                               "shared" / "data"))
    root = data / "kneeloads" / "JW" / "implant"
    return load_implant(root / "Femoral Component.stl", root / "Tibial Insert.stl",
                        articular_paths=[root / "Tibial Insert_Medial_Cut_Ver2_Meshmixer.stl",
                                         root / "Tibial Insert_Lateral_Cut_Ver2_Meshmixer.stl"],
                        name="JW")


def compare(design_name, element_size, percents, rows, figure):
    from cosim.contact import (
        ContactSettings,
        contact_centres_z,
        evaluate_contact,
        iso14243_1_loading,
        solve_cycle,
    )
    from cosim.contact.fe.insert_model import insert_grid, solve_fe_frame
    from cosim.contact.fe.settings import FeSettings

    implant = _implant(design_name)
    ef_settings = ContactSettings()
    t0 = time.perf_counter()
    cycle, history = solve_cycle(implant, iso14243_1_loading(implant), ef_settings)
    t_cycle = time.perf_counter() - t0
    fe_settings = FeSettings(element_size_m=element_size)
    grid = insert_grid(implant, fe_settings)
    centres = contact_centres_z(implant)
    print(f"\n{design_name}: EF ISO 14243-1 cycle of {cycle.n_frames} frames in {t_cycle:.1f} s; "
          f"FE grid {grid.layer.n_nodes} nodes, {element_size * 1e3:g} mm hexahedra")
    head = (f"{'gait %':>6} {'backend':>7} {'force N':>8} {'med N':>7} {'lat N':>7} "
            f"{'area mm2':>8} {'peak MPa':>8} {'mean MPa':>8} {'CoP med x,z mm':>15} "
            f"{'CoP lat x,z mm':>15} {'time s':>7}")
    print(head)
    maps = []
    for pct in percents:
        i = int(round(pct / 100 * (cycle.n_frames - 1)))
        t1 = time.perf_counter()
        ef = evaluate_contact(implant, cycle.pose[i], ef_settings)
        t_ef = time.perf_counter() - t1
        fe = solve_fe_frame(implant, cycle.pose[i], cycle.force_medial_N[i],
                            cycle.force_lateral_N[i], fe_settings, f"gait_{pct:03d}", grid,
                            centres)
        for name, force, med, lat, area, peak, mean, cop, t in (
                ("EF", ef.force_total_N, ef.force_medial_N, ef.force_lateral_N,
                 ef.contact_area_m2, ef.peak_pressure_Pa, ef.mean_pressure_Pa,
                 ef.centre_of_pressure_m, t_ef),
                ("FE", fe.force_medial_N + fe.force_lateral_N, fe.force_medial_N,
                 fe.force_lateral_N, fe.contact_area_m2, fe.peak_pressure_Pa,
                 fe.mean_pressure_Pa, fe.centre_of_pressure_m, fe.wall_time_s)):
            row = dict(case="compare", design=design_name, gait_percent=pct, backend=name,
                       force_N=force, medial_N=med, lateral_N=lat, area_mm2=area * 1e6,
                       peak_MPa=peak / 1e6, mean_MPa=mean / 1e6,
                       cop_medial_mm=(cop[0, [0, 2]] * 1e3).tolist(),
                       cop_lateral_mm=(cop[1, [0, 2]] * 1e3).tolist(), time_s=t)
            rows.append(row)
            cm, cl = row["cop_medial_mm"], row["cop_lateral_mm"]
            print(f"{pct:6d} {name:>7} {force:8.0f} {med:7.0f} {lat:7.0f} {area * 1e6:8.0f} "
                  f"{peak / 1e6:8.2f} {mean / 1e6:8.2f} {cm[0]:7.1f},{cm[1]:6.1f} "
                  f"{cl[0]:7.1f},{cl[1]:6.1f} {t:7.2f}")
        maps.append((pct, ef.pressure_Pa, fe.pressure_Pa))
        fe_time = [r["time_s"] for r in rows if r.get("backend") == "FE"]
        ef_time = [r["time_s"] for r in rows if r.get("backend") == "EF"]
    print(f"time per frame: FE {np.mean(fe_time):.1f} s, EF evaluation {np.mean(ef_time) * 1e3:.2f}"
          f" ms, EF pose solve {t_cycle / cycle.n_frames * 1e3:.1f} ms; FE / EF solve = "
          f"{np.mean(fe_time) / (t_cycle / cycle.n_frames):.0f}x")
    if figure:
        _figure(implant, maps, figure)


def wear_epoch(design_name, element_size, n_frames, rows):
    """Wear of one 1 Mc epoch from an EF and an FE ContactHistory over the same frames."""
    from dataclasses import replace

    from cosim.contact import ContactSettings, iso14243_1_loading, solve_cycle
    from cosim.contact.fe.insert_model import fe_contact_history
    from cosim.contact.fe.settings import FeSettings
    from cosim.core.kinematics import slip_vectors
    from cosim.implant import DESIGNS, build_implant
    from cosim.wear import WearLaw, WearSettings, compute_damage

    implant = build_implant(DESIGNS[design_name], element_size=1e-3)
    cycle, ef_full = solve_cycle(implant, iso14243_1_loading(implant), ContactSettings())
    idx = np.linspace(0, cycle.n_frames - 1, n_frames).round().astype(int)
    ins = implant.insert
    ef = replace(ef_full, time_s=ef_full.time_s[idx], femur_pose=ef_full.femur_pose[idx],
                 pressure_Pa=ef_full.pressure_Pa[idx],
                 slip_m=slip_vectors(ef_full.femur_pose[idx], ins.node_positions,
                                     ins.node_normals),
                 contact_area_m2=ef_full.contact_area_m2[idx],
                 peak_pressure_Pa=ef_full.peak_pressure_Pa[idx],
                 mean_pressure_Pa=ef_full.mean_pressure_Pa[idx],
                 force_medial_N=ef_full.force_medial_N[idx],
                 force_lateral_N=ef_full.force_lateral_N[idx],
                 centre_of_pressure_m=ef_full.centre_of_pressure_m[idx])
    t0 = time.perf_counter()
    fe, _ = fe_contact_history(implant, cycle, FeSettings(element_size_m=element_size), idx)
    t_fe = time.perf_counter() - t0
    print(f"\nwear of one 1 Mc epoch, {design_name}, {n_frames} frames of the ISO cycle "
          f"(FE {element_size * 1e3:g} mm, {t_fe:.0f} s)")
    print(f"{'law':>16} {'backend':>7} {'wear mm3':>9} {'worn area mm2':>13} "
          f"{'max depth um':>12} {'mean CS':>8}")
    for law in (WearLaw.ARCHARD, WearLaw.CROSS_SHEAR_AREA):
        settings = WearSettings(law=law, creep=False)
        for name, hist in (("EF", ef), ("FE", fe)):
            d = compute_damage(ins, hist, 0.0, 1e6, settings)
            loaded = d.sliding_distance_m > 0
            row = dict(case="wear", law=law.name, backend=name,
                       wear_mm3=d.wear_volume_m3 * 1e9, worn_area_mm2=d.worn_area_m2 * 1e6,
                       max_depth_um=float(d.wear_depth_m.max() * 1e6),
                       mean_cross_shear=float(d.cross_shear[loaded].mean()) if loaded.any()
                       else 0.0)
            rows.append(row)
            print(f"{law.name:>16} {name:>7} {row['wear_mm3']:9.2f} {row['worn_area_mm2']:13.0f} "
                  f"{row['max_depth_um']:12.2f} {row['mean_cross_shear']:8.3f}")


def _figure(implant, maps, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pos = implant.insert.node_positions * 1e3
    tri = implant.insert.topology.articular_triangles
    vmax = max(max(m[1].max(), m[2].max()) for m in maps) / 1e6
    fig, axes = plt.subplots(2, len(maps), figsize=(3.2 * len(maps), 5.6), squeeze=False)
    for j, (pct, p_ef, p_fe) in enumerate(maps):
        for i, (name, p) in enumerate((("EF", p_ef), ("FE", p_fe))):
            ax = axes[i, j]
            art = ax.tripcolor(pos[:, 2], pos[:, 0], tri, p / 1e6, vmin=0, vmax=vmax,
                               shading="gouraud", cmap="viridis")
            ax.set_aspect("equal")
            ax.set_title(f"{name} {pct} % gait", fontsize=9)
            ax.set_xlabel("z (lateral) mm", fontsize=8)
            ax.set_ylabel("x (anterior) mm", fontsize=8)
            ax.tick_params(labelsize=7)
    fig.colorbar(art, ax=axes, shrink=0.7, label="contact pressure MPa")
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--element-size", type=float, default=2e-3, help="FE element size [m]")
    parser.add_argument("--design", default="cr_conforming")
    parser.add_argument("--percents", type=int, nargs="+", default=[0, 15, 45, 60, 85])
    parser.add_argument("--skip-hertz", action="store_true")
    parser.add_argument("--skip-compare", action="store_true")
    parser.add_argument("--wear-frames", type=int, default=0,
                        help="also compare the wear of one 1 Mc epoch over this many frames")
    parser.add_argument("--figure", default=None, help="pressure map figure (PNG)")
    parser.add_argument("--json", default=None, help="write the rows as JSON")
    args = parser.parse_args()
    from cosim.contact.fe.calculix import find_ccx

    print(f"CalculiX: {find_ccx()}")
    rows: list[dict] = []
    if not args.skip_hertz:
        hertz_convergence(rows)
    if not args.skip_compare:
        compare(args.design, args.element_size, args.percents, rows, args.figure)
    if args.wear_frames:
        wear_epoch(args.design, args.element_size, args.wear_frames, rows)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
