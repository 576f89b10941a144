"""Contact-stage timings: one contact evaluation on a 1 mm insert and one full 101-frame
force-controlled gait cycle with pose solve, for a parametric implant and (when the reference
data is present) the Grand Challenge STL implants: JW with the frames fitted to its geometry and
the grid distance (new), JW as loaded before (file frames as a left knee, exact distance: old,
with ``--old``), and DM (fitted frames, grid).

    python benchmarks/bench_contact.py [--frames N] [--skip-cad] [--old] [--repeat N]
        [--baseline REV] [--grid-tolerance T]

Prints times (evaluations: best of ``--repeat`` x 10; cycles: CPU time of the first cycle,
which fills a CAD femur's distance grid, and the best of the later ones, at least one; the
pairs' cycles take turns, so that a shared machine's changing load affects them alike), the
contact evaluations of the later cycle (in all and per phase of the pose solve: first
residual, seat, eliminated LM, energy descent, all-DOF LM, and those of the re-solves: stall
restart and path following) and CPU-time ratios to the parametric pair; it is a
script, not a timed test. ``--baseline REV`` first runs the same cycles with the library of git
revision ``REV`` (exported to a temporary folder, this script run there in a subprocess), then
prints its numbers beside these and, per pair, the largest frame-by-frame difference of the
solved poses and of the total / medial / lateral contact forces, new against old (a change of
the solver's path moves them inside its tolerance, not beyond).
"""

import argparse
import collections
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import cosim.contact.solver as contact_solver
from cosim.contact import (
    ContactSettings,
    Iso14243_1Options,
    evaluate_contact,
    iso14243_1_loading,
    solve_cycle,
)
from cosim.contact.evaluate import contact_state, node_clusters
from cosim.core.data_dir import find_data_dir
from cosim.implant import DESIGNS, build_implant

ROOT = Path(__file__).resolve().parents[1]


def best_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def bench_evaluations(name: str, implant, repeat: int) -> dict:
    """Best-of times of one contact evaluation: all nodes, culled, culled with the Jacobian."""
    settings = ContactSettings()
    pose = np.array(implant.neutral_pose)
    pose[4] -= 1e-4  # 0.1 mm into the insert
    clusters = node_clusters(implant.insert.node_positions)
    evaluate_contact(implant, pose, settings)  # warm the insert's caches (normals, thickness)
    t_eval = best_time(lambda: evaluate_contact(implant, pose, settings), repeat * 10)
    t_cull = best_time(lambda: evaluate_contact(implant, pose, settings, clusters=clusters),
                       repeat * 10)
    t_jac = best_time(lambda: contact_state(implant, pose, settings, jacobian=True,
                                            clusters=clusters), repeat * 10)
    return dict(name=name, nodes=implant.insert.n_nodes, eval_ms=t_eval * 1e3,
                eval_culled_ms=t_cull * 1e3, eval_jacobian_ms=t_jac * 1e3)


#: the pose solver's phases: its functions and their labels (an evaluation counts for the
#: outermost one it is made in; those in none are the first residual of a solve)
_PHASES = (("_seat", "seat"), ("_eliminated_lm", "eliminated LM"),
           ("_energy_descent", "energy descent"), ("levenberg_marquardt", "all-DOF LM"))


def _counting_evaluations() -> tuple[list[int], collections.Counter, list[int]]:
    """Count the pose solver's contact evaluations (a wrapper around the ``contact_state`` it
    calls), in all and per phase (wrappers around its phase functions, :data:`_PHASES`, and
    ``solve_pose``: the evaluations of a frame's second and later solves, the stall restart
    and the path following, count as "re-solves" too); returns the one-element counter, the
    per-phase counter and the one-element count of the current frame's solves (for the
    caller to reset after each frame)."""
    count, phases, stack = [0], collections.Counter(), []
    inner = contact_solver.contact_state

    def counted(*args, **kwargs):
        count[0] += 1
        phases[stack[0] if stack else "first residual"] += 1
        if frame_solves[0] > 1:
            phases["re-solves"] += 1
        return inner(*args, **kwargs)

    def phase(function, label):
        def wrapped(*args, **kwargs):
            stack.append(label)
            try:
                return function(*args, **kwargs)
            finally:
                stack.pop()
        return wrapped

    frame_solves = [0]  # solve_pose calls in the current frame (reset by the cycle's progress)
    solve_pose = contact_solver.solve_pose

    def solve_counted(*args, **kwargs):
        frame_solves[0] += 1
        return solve_pose(*args, **kwargs)

    contact_solver.contact_state = counted
    contact_solver.solve_pose = solve_counted
    for name, label in _PHASES:
        setattr(contact_solver, name, phase(getattr(contact_solver, name), label))
    return count, phases, frame_solves


def bench_cycles(rows: list[dict], implants: list, frames: list[int], repeat: int) -> None:
    """CPU time of full ISO 14243-1 cycles, the pairs taking turns (round robin), so that a
    change of the machine's load between them affects all alike: the first cycle (which fills a
    CAD femur's distance grid) and the best of the later ones, at least one; the contact
    evaluations, poses and forces of the last cycle."""
    settings = ContactSettings()
    count, phases, frame_solves = _counting_evaluations()

    def next_frame(_):
        frame_solves[0] = 0

    loads = [iso14243_1_loading(imp, Iso14243_1Options(n_frames=n))
             for imp, n in zip(implants, frames, strict=True)]
    times: list[list[tuple[float, float]]] = [[] for _ in implants]
    for _ in range(max(repeat, 2)):
        for row, imp, load, out in zip(rows, implants, loads, times, strict=True):
            phases.clear()
            cpu, wall, n0 = time.process_time(), time.perf_counter(), count[0]
            cycle, _ = solve_cycle(imp, load, settings, progress=next_frame)
            out.append((time.process_time() - cpu, time.perf_counter() - wall))
            row.update(converged=int(cycle.converged.sum()), phases=dict(phases),
                       max_residual=float(cycle.residual.max()), evaluations=count[0] - n0,
                       pose=cycle.pose.tolist(), force_N=np.stack(
                           [cycle.force_total_N, cycle.force_medial_N, cycle.force_lateral_N],
                           axis=1).tolist())
    for row, n, out in zip(rows, frames, times, strict=True):
        cold_cpu, (warm_cpu, warm_wall) = out[0][0], min(out[1:])
        row.update(frames=n, cold_cpu_s=cold_cpu, warm_cpu_s=warm_cpu, warm_wall_s=warm_wall)


def report(rows: list[dict], label: str = "") -> None:
    """One line per pair, then the CPU-time ratios to the first (parametric) pair."""
    for row in rows:
        n = row["frames"]
        print(f"{label}{row['name']:<22} nodes {row['nodes']:>6}  eval {row['eval_ms']:7.2f} ms"
              f"  culled {row['eval_culled_ms']:7.2f} ms  +Jacobian "
              f"{row['eval_jacobian_ms']:7.2f} ms  | {n}-frame ISO 14243-1 cycle CPU "
              f"{row['cold_cpu_s']:6.2f} s first, {row['warm_cpu_s']:6.2f} s after (wall "
              f"{row['warm_wall_s']:6.2f} s, {row['warm_cpu_s'] / n * 1e3:6.1f} ms/frame), "
              f"{row['evaluations']} contact evaluations, converged {row['converged']}/{n}")
        print(f"{label}{'':<22} evaluations per phase: " + ", ".join(
            f"{k} {v}" for k, v in row.get("phases", {}).items()))
    a = rows[0]
    for b in rows[1:]:
        per_frame = b["frames"] / a["frames"]
        print(f"{label}ratio {b['name']} / parametric: eval {b['eval_ms'] / a['eval_ms']:.1f}x, "
              f"+Jacobian {b['eval_jacobian_ms'] / a['eval_jacobian_ms']:.1f}x, cycle CPU "
              f"{b['warm_cpu_s'] / a['warm_cpu_s'] / per_frame:.2f}x (first cycle "
              f"{b['cold_cpu_s'] / a['cold_cpu_s'] / per_frame:.2f}x), evaluations "
              f"{b['evaluations'] / a['evaluations'] / per_frame:.2f}x")


def compare(old: list[dict], new: list[dict], revision: str) -> None:
    """New against ``revision``, per pair: CPU and evaluations, and the largest frame-by-frame
    difference of the poses (rotations [deg], translations [um]) and forces [N]."""
    for a, b in zip(old, new, strict=True):
        dq = np.abs(np.array(b["pose"]) - np.array(a["pose"]))
        df = np.abs(np.array(b["force_N"]) - np.array(a["force_N"])).max(axis=0)
        print(f"{b['name']:<22} CPU new / {revision} {b['warm_cpu_s'] / a['warm_cpu_s']:.2f} "
              f"(first cycle {b['cold_cpu_s'] / a['cold_cpu_s']:.2f}), evaluations "
              f"{a['evaluations']} -> {b['evaluations']}, converged {a['converged']} -> "
              f"{b['converged']}; max |new - old| over frames: rotation "
              f"{np.degrees(dq[:, :3].max()):.2e} deg, translation {dq[:, 3:].max() * 1e6:.3f} um"
              f" (frame {int(dq[:, 3:].max(axis=1).argmax())}), force total / medial / lateral "
              f"{df[0]:.3f} / {df[1]:.3f} / {df[2]:.3f} N")


def baseline(argv: list[str], revision: str) -> list[dict]:
    """The same runs with the library of ``revision`` (this script run in a subprocess on the
    exported revision, its rows handed back as JSON)."""
    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory() as folder:
        src = Path(folder) / "src"
        src.mkdir()
        archive = subprocess.run(["git", "-C", str(root), "archive", revision], check=True,
                                 capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", str(src)], input=archive, check=True)
        saved = Path(folder) / "baseline.json"
        subprocess.run([sys.executable, str(Path(__file__).resolve()), *argv, "--save",
                        str(saved)], check=True, cwd=src, env=dict(os.environ,
                                                                   PYTHONPATH=str(src)))
        return json.loads(saved.read_text())


def _cad_implants(root: Path, old: bool, tolerance: float | None) -> list[tuple[str, object]]:
    from cosim.core.frames import Side
    from cosim.implant import load_implant

    out = []
    grid = {} if tolerance is None else {"grid_tolerance": tolerance}  # (a --baseline library
    # may predate the option)
    jw = root / "kneeloads" / "JW" / "implant"
    cuts = [jw / f"Tibial Insert_{side}_Cut_Ver2_Meshmixer.stl" for side in ("Medial", "Lateral")]
    if jw.is_dir():
        if old:
            t = time.perf_counter()
            imp = load_implant(jw / "Femoral Component.stl", jw / "Tibial Insert.stl",
                               articular_paths=cuts, side=Side.LEFT, grid_spacing=None)
            print(f"JW STL implant (old: file frames, left, exact) loaded in "
                  f"{time.perf_counter() - t:.2f} s")
            out.append(("JW old (file, exact)", imp))
        t = time.perf_counter()
        imp = load_implant(jw / "Femoral Component.stl", jw / "Tibial Insert.stl",
                           articular_paths=cuts, side=None, frames="fitted", **grid)
        print(f"JW STL implant (fitted frames, {imp.side.value} knee, grid) loaded in "
              f"{time.perf_counter() - t:.2f} s")
        out.append(("JW new (fitted, grid)", imp))
    dm = root / "kneeloads" / "DM" / "Geometry"
    if dm.is_dir():
        t = time.perf_counter()
        imp = load_implant(dm / "Femoral Component contact.stl", dm / "Tibial Insert decimated.stl",
                           articular_paths=[dm / "Tibial Insert contact.stl"], side=None,
                           frames="fitted", **grid)
        print(f"DM STL implant (fitted frames, {imp.side.value} knee, grid) loaded in "
              f"{time.perf_counter() - t:.2f} s")
        out.append(("DM new (fitted, grid)", imp))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--frames", type=int, default=101, help="frames of the CAD cycles")
    parser.add_argument("--skip-cad", action="store_true")
    parser.add_argument("--old", action="store_true", help="also the JW pair as loaded before")
    parser.add_argument("--grid-tolerance", type=float, default=None,
                        help="the CAD femurs' distance-grid tolerance [m] (default: the "
                             "library's)")
    parser.add_argument("--data-dir", default=None,
                        help="reference data (default: $COSIM_DATA_DIR, else ../shared/data)")
    parser.add_argument("--baseline", metavar="REV",
                        help="first run the same with the library of this git revision")
    parser.add_argument("--save", help=argparse.SUPPRESS)  # a --baseline subprocess's rows
    argv = sys.argv[1:]
    args = parser.parse_args(argv)
    old = None
    if args.baseline:
        i = argv.index("--baseline")
        old = baseline(argv[:i] + argv[i + 2:], args.baseline)
    named = [("parametric cr_conforming",
              build_implant(DESIGNS["cr_conforming"], element_size=1e-3), 101)]
    root = find_data_dir(args.data_dir) or ROOT.parent / "shared" / "data"
    if not args.skip_cad:
        cad = _cad_implants(Path(root), args.old, args.grid_tolerance)
        if not cad:
            print("CAD implants skipped: reference data not found (set COSIM_DATA_DIR)")
        named += [(name, implant, args.frames) for name, implant in cad]
    rows = [bench_evaluations(name, implant, args.repeat) for name, implant, _ in named]
    bench_cycles(rows, [imp for _, imp, _ in named], [n for _, _, n in named], args.repeat)
    if args.save:
        Path(args.save).write_text(json.dumps(rows))
        return
    if old is not None:
        report(old, f"[{args.baseline}] ")
    report(rows, "[this] " if old is not None else "")
    if old is not None:
        compare(old, rows, args.baseline)


if __name__ == "__main__":
    main()
