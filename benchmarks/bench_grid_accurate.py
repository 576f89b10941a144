"""Cost of the distance grid's accurate setting on a CAD femur: one force-controlled ISO
14243-1 gait cycle (101 frames) with the femur's grid at ``--tolerance`` (default 2.5 µm),
first cycle (which fills the grid's blocks and kink cells' sub-grids) and a later one.

    python benchmarks/bench_grid_accurate.py [--implant dm|jw] [--tolerance T] [--baseline REV]

Prints the CPU time of both cycles, the process's peak resident memory, the grid's array
storage (bytes of its numpy arrays: allocated, not necessarily touched) and the exact
evaluations of both cycles (the loading's fitted frames query the grid before: their part of
the fill, a quarter of the DM sub-nodes, is in neither the times nor the counts). Each
implant runs in a fresh subprocess so that the peak memory is its own. ``--baseline REV``
first runs the same with the library of git revision ``REV`` (exported to a temporary
folder) and prints the largest frame-by-frame difference of the
solved poses and total contact forces, new against old (the grid's values do not change, so
neither should the cycle). A script, not a timed test.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
_FEMURS = {"dm": ("DM/Geometry", "Femoral Component contact.stl", "Tibial Insert decimated.stl",
                  ["Tibial Insert contact.stl"]),
           "jw": ("JW/implant", "Femoral Component.stl", "Tibial Insert.stl",
                  [f"Tibial Insert_{s}_Cut_Ver2_Meshmixer.stl" for s in ("Medial", "Lateral")])}


def run_one(name: str, tolerance: float) -> dict:
    """Both cycles of one implant in this process: times, memory, counts, poses, forces."""
    from cosim.contact import ContactSettings, Iso14243_1Options, iso14243_1_loading, solve_cycle
    from cosim.core.data_dir import find_data_dir
    from cosim.implant import load_implant

    folder, femur, insert, cuts = _FEMURS[name]
    root = find_data_dir() / "kneeloads" / folder
    implant = load_implant(root / femur, root / insert, articular_paths=[root / c for c in cuts],
                           side=None, frames="fitted", grid_tolerance=tolerance)
    grid = implant.femoral.grid
    exact = grid.exact
    calls = [0]
    tree_query = exact.closest_faces

    def counted(points):
        calls[0] += len(np.asarray(points).reshape(-1, 3))
        return tree_query(points)

    object.__setattr__(exact, "closest_faces", counted)  # every exact evaluation asks the tree
    load = iso14243_1_loading(implant, Iso14243_1Options(n_frames=101))
    t = time.process_time()
    solve_cycle(implant, load, ContactSettings())
    first = time.process_time() - t
    n_first = calls[0]
    t = time.process_time()
    cycle, _ = solve_cycle(implant, load, ContactSettings())
    later = time.process_time() - t
    arrays = {k: v.nbytes / 2**20 for k, v in vars(grid).items() if isinstance(v, np.ndarray)}
    return dict(first_s=first, later_s=later, exact_first=n_first,
                exact_later=calls[0] - n_first,
                peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                grid_arrays_mb=sum(arrays.values()),
                largest=sorted(arrays.items(), key=lambda kv: -kv[1])[:5],
                rows={k: v for k, v in vars(grid).items() if k.startswith("_n_")},
                converged=int(cycle.converged.sum()),
                pose=cycle.pose.tolist(), force=cycle.force_total_N.tolist())


def in_subprocess(name: str, tolerance: float, library: Path) -> dict:
    """:func:`run_one` in a fresh interpreter importing the library at ``library``."""
    env = dict(os.environ, PYTHONPATH=str(library))
    out = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--one", name,
                          "--tolerance", repr(tolerance)], env=env, check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def report(label: str, r: dict) -> None:
    print(f"  {label:9s} first {r['first_s']:7.2f} s  later {r['later_s']:6.2f} s  peak RSS "
          f"{r['peak_rss_mb']:7.0f} MB  grid arrays {r['grid_arrays_mb']:7.0f} MB  exact "
          f"evaluations {r['exact_first']:>10d} + {r['exact_later']:d}  converged "
          f"{r['converged']}")
    print("            largest arrays [MB]: "
          + ", ".join(f"{k} {v:.0f}" for k, v in r["largest"]) + "; rows in use: "
          + ", ".join(f"{k[3:]} {v}" for k, v in r["rows"].items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--implant", default="dm,jw", help="comma-separated: dm, jw")
    parser.add_argument("--tolerance", type=float, default=2.5e-6)
    parser.add_argument("--baseline", default=None, help="git revision to compare against")
    parser.add_argument("--one", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        print(json.dumps(run_one(args.one, args.tolerance)))
        return
    with tempfile.TemporaryDirectory() as tmp:
        if args.baseline:
            archive = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline],
                                     check=True, capture_output=True).stdout
            subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        for name in args.implant.split(","):
            print(f"{name.upper()} tolerance {args.tolerance:g} m")
            old = in_subprocess(name, args.tolerance, Path(tmp)) if args.baseline else None
            new = in_subprocess(name, args.tolerance, ROOT)
            if old:
                report(args.baseline[:9], old)
            report("this", new)
            if old:
                pose = np.abs(np.subtract(new["pose"], old["pose"])).max()
                force = np.abs(np.subtract(new["force"], old["force"])).max()
                print(f"  first cycle {old['first_s'] / new['first_s']:.2f}x faster, peak RSS "
                      f"{old['peak_rss_mb'] / new['peak_rss_mb']:.2f}x smaller; max |pose "
                      f"difference| {pose:.3g}, max |force difference| {force:.3g} N")


if __name__ == "__main__":
    main()
