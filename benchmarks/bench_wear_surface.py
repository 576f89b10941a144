"""Where the peak contact pressure of a worn insert sits, and what holds the femur there.

    python benchmarks/bench_wear_surface.py OUT/results.h5 [--arm fixed]

Reads a stored study (no solve) and prints, per epoch of one arm, for the contact cycle of the
epoch (solved on the surface at the epoch's start):

* the peak nodal pressure of the cycle, its frame, the node's position (x anterior, z lateral,
  mm), its cumulative wear depth at the epoch start and the tilt of its normal from superior;
* at the frame of peak load (seed 000 fig. 5): the normal-pressure resultant on the femur,
  ``F = Σ_j p_j A_j n_j`` (insert frame, N; friction, μ = 0.04, left out), its anterior and
  lateral shear relative to the axial part, its moment about the insert's superior axis
  through the insert origin ``M_y`` (N m), and the wear depth at the deepest node for scale.

With AP and IE prescribed (the rigid knee's hand-off) the shear ``F_x`` is carried by the
prescribed DOF, i.e. by the kinematic constraint, not by any tissue: a femur whose load sits on
the flank of a groove is pushed towards the groove floor by ``F_x``, and the ratio
``|F_x| / F_y`` measures how far the held pose is from where the worn surface alone would put
it (0 for a femur centred in its groove).

    python benchmarks/bench_wear_surface.py OUT/results.h5 --arm coupled --resolve 8 16

``--resolve`` re-solves the contact cycle of the named epochs (0-based) on their stored
epoch-start surface under their stored loading (the study's own stages, built from the config
stored in the file; the data directory from ``COSIM_DATA_DIR`` where the config needs it) and
prints, at the cycle's frame of peak nodal pressure: the pose and compartment forces, the
loaded nodes (x, z, pressure, depth, tilt), the frames in which the peak node carries load, and
its sliding in contact per cycle against the deepest node's: whether the peak sits on a rim or
wall that few frames touch (a bridged groove) or on the groove's floor.
"""

import argparse
import math
import sys
from pathlib import Path

import h5py
import numpy as np

from cosim.implant.insert import Insert
from orchestrator.layout import CONTACT, SURFACE, WEAR, epoch_path, insert_path
from orchestrator.store import completed_epochs


def stored_insert(f: h5py.File) -> Insert:
    """The initial insert of a results file (vertices, faces, articular faces, labels)."""
    return Insert.from_arrays(f[insert_path("vertices")][...], f[insert_path("faces")][...],
                              f[insert_path("articular_faces")][...].astype(bool),
                              f[insert_path("vertex_compartment")][...])


def epoch_rows(path: Path, arm: str) -> list[dict]:
    """One dict per stored epoch of ``arm`` (keys printed by ``main``)."""
    rows = []
    with h5py.File(path, "r") as f:
        insert = stored_insert(f)
        surface = insert
        for i in completed_epochs(path, arm):
            e = f[epoch_path(arm, i)]
            c, w = e[CONTACT], e[WEAR]
            peak_frames = c["peak_pressure_Pa"][...]
            frame = int(np.argmax(peak_frames))
            node = int(np.argmax(c["max_pressure_Pa"][...]))
            depth_before = (np.zeros(insert.n_nodes) if i == 0 else
                            f[epoch_path(arm, i - 1)][WEAR]["cumulative_wear_depth_m"][...])
            x = surface.node_positions[node]
            n = surface.node_normals
            tilt = math.degrees(math.acos(float(np.clip(n[node, 1], -1.0, 1.0))))
            p_load = c["pressure_at_peak_load_Pa"][...]
            f_nodes = (p_load * surface.node_areas)[:, None] * n
            force = f_nodes.sum(axis=0)
            pos = surface.node_positions
            # moment about the insert's superior axis through its origin: M_y = z F_x - x F_z
            torque = float(pos[:, 2] @ f_nodes[:, 0] - pos[:, 0] @ f_nodes[:, 2])
            rows.append({
                "start_Mc": float(e.attrs["cycles_start"]) / 1e6,
                "peak_MPa": float(peak_frames[frame]) * 1e-6, "frame": frame,
                "x_mm": x[0] * 1e3, "z_mm": x[2] * 1e3,
                "depth_mm": depth_before[node] * 1e3, "max_depth_mm": depth_before.max() * 1e3,
                "tilt_deg": tilt, "load_frame": int(c.attrs["peak_load_frame"]),
                "peak_at_load_MPa": float(p_load.max()) * 1e-6,
                "Fy_N": force[1], "Fx_N": force[0], "Fz_N": force[2],
                "ap_shear": abs(force[0]) / force[1] if force[1] > 0 else math.nan,
                "ml_shear": abs(force[2]) / force[1] if force[1] > 0 else math.nan,
                "My_Nm": torque,
                "wear_mm3": float(w.attrs["cumulative_wear_volume_m3"]) * 1e9,
            })
            surface = insert.with_vertices(e[SURFACE]["vertices"][...])
    return rows


def resolved_peak(path: Path, arm: str, index: int, n_nodes: int = 12) -> list[str]:
    """Lines describing the peak of epoch ``index``'s contact cycle, re-solved (``--resolve``)."""
    from orchestrator.config import parse_config
    from orchestrator.layout import LOADING
    from orchestrator.stages import build_stages
    from orchestrator.store import read_epoch_group, read_knee_loading, read_meta, read_state

    stages = build_stages(parse_config(read_meta(path)["config_yaml"], str(path), path.parent))
    insert = stages.implant.insert
    depth = np.zeros(insert.n_nodes)
    if index > 0:
        state = read_state(path, arm, index - 1)
        insert = insert.with_vertices(state["vertices"])
        depth = state["cumulative_wear_depth_m"] + state["cumulative_creep_depth_m"]
    loading = read_knee_loading(read_epoch_group(path, arm, index)[LOADING])
    cycle, history = stages.solve_cycle(stages.implant.with_insert(insert), loading,
                                        stages.contact_settings)
    p = np.asarray(history.pressure_Pa)
    frame, node = np.unravel_index(int(np.argmax(p)), p.shape)
    pos, normals = insert.node_positions * 1e3, insert.node_normals
    tilt = np.degrees(np.arccos(np.clip(normals[:, 1], -1.0, 1.0)))
    q = cycle.pose[frame]
    slip = np.linalg.norm(np.asarray(history.slip_m), axis=2) * (p > 0)
    sliding_mm = slip.sum(axis=0) * 1e3
    same = insert.compartment == insert.compartment[node]
    deepest = int(np.argmax(np.where(same, depth, -np.inf)))
    lines = [f"epoch {index} re-solved: peak {p.max() * 1e-6:.2f} MPa at frame {frame}, node "
             f"x {pos[node, 0]:.1f} z {pos[node, 2]:.1f} mm; pose: flexion "
             f"{math.degrees(q[0]):.1f} adduction {math.degrees(q[1]):.2f} internal "
             f"{math.degrees(q[2]):.2f} deg, AP {q[3] * 1e3:.2f} ML {q[5] * 1e3:.2f} mm; "
             f"medial {history.force_medial_N[frame]:.0f} N, "
             f"lateral {history.force_lateral_N[frame]:.0f} N",
             "  loaded nodes at that frame:  x mm    z mm   p MPa  depth mm  tilt deg"]
    for j in np.argsort(-p[frame])[:n_nodes]:
        if p[frame, j] <= 0:
            break
        lines.append(f"  {'':27}{pos[j, 0]:6.1f}  {pos[j, 2]:6.1f}  {p[frame, j] * 1e-6:6.2f}"
                     f"  {depth[j] * 1e3:8.3f}  {tilt[j]:8.1f}")
    loaded = np.flatnonzero(p[:, node] > 0)
    lines.append(f"  peak node loaded in frames {loaded.tolist()} at "
                 f"{[round(float(v), 1) for v in p[loaded, node] * 1e-6]} MPa; sliding in contact "
                 f"{sliding_mm[node]:.1f} mm per cycle against {sliding_mm[deepest]:.1f} mm at the "
                 f"deepest node of its compartment ({depth[deepest] * 1e3:.3f} mm deep, peak node "
                 f"{depth[node] * 1e3:.3f} mm)")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--arm", default="fixed")
    ap.add_argument("--resolve", type=int, nargs="+", default=[], metavar="EPOCH",
                    help="re-solve these epochs' contact cycles and describe their peak")
    args = ap.parse_args(argv)
    rows = epoch_rows(args.results, args.arm)
    print(f"{args.results} arm {args.arm}")
    print(" start | peak  frame  x      z      depth  tilt | load frame: peak  F_y     F_x"
          "     F_z    |Fx|/Fy |Fz|/Fy M_y   | max depth  wear")
    print("  Mc   | MPa          mm     mm     mm     deg  |             MPa   N       N"
          "       N                      N m   | mm         mm³")
    prev = None
    for r in rows:
        print(f"{r['start_Mc']:6.1f} | {r['peak_MPa']:5.1f} {r['frame']:4d} {r['x_mm']:6.1f} "
              f"{r['z_mm']:6.1f} {r['depth_mm']:6.3f} {r['tilt_deg']:5.1f} | {r['load_frame']:4d}"
              f"      {r['peak_at_load_MPa']:5.1f} {r['Fy_N']:7.1f} {r['Fx_N']:7.1f} "
              f"{r['Fz_N']:7.1f} {r['ap_shear']:6.3f}  {r['ml_shear']:6.3f} {r['My_Nm']:6.2f} | "
              f"{r['max_depth_mm']:6.3f}   {r['wear_mm3']:7.1f}")
        prev = r
    if prev is not None and len(rows) > 1:
        first = rows[0]
        print(f"AP shear of the contact resultant at peak load (carried by the pose constraint "
              f"where AP is prescribed, by the springs where it is restrained): "
              f"{first['ap_shear']:.3f} of the axial force at {first['start_Mc']:g} Mc, "
              f"{prev['ap_shear']:.3f} at {prev['start_Mc']:g} Mc")
    for index in args.resolve:
        print("\n".join(resolved_peak(args.results, args.arm, index)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
