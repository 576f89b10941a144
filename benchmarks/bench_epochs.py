"""Error-controlled epochs against fixed schedules: 30 Mc wear, load-source evaluations, contact
cycles and wall / CPU time per schedule.

    python benchmarks/bench_epochs.py                                  # demo at 2 mm, coupled arm
    python benchmarks/bench_epochs.py --schedules reference uniform:5e5 tol:0.05 \\
        --record out/epochs.jsonl                          # one schedule per call, table of all

Runs the config (default ``configs/demo_rigid.yaml`` with ``--element-size-mm``, default 2: the size
the mesh study of docs/wear.md shows converged to 0.3 % in 30 Mc wear volume), one arm (default
coupled: the arm whose loads are recomputed, so the one a load schedule can be wrong for), with
each of ``--schedules``:

* ``reference``: the config's schedule (0, 0.5, 1, 3, ..., 29, 30 Mc; with the config's wear and
  creep sub-steps, which ``configs/demo_rigid.yaml`` has: add
  ``--set schedule.wear_substep_cycles=null --set schedule.creep_substeps_per_decade=null``
  for the bare epochs),
* ``uniform:STEP``: uniform load epochs of STEP cycles (with the sub-steps: the loads renewed every
  STEP; the finest is the schedule-converged answer the others are compared with),
* ``tol:TOL``: the error-controlled schedule (``schedule.change_tolerance``; with wear sub-steps
  the controller measures the change the new loads make on the epoch-start surface),
* ``voltol:TOL``: the same measured by the compartments' wear volume
  (``schedule.change_measure: compartment_volume``).

Prints, per run, the load-source evaluations, the contact cycles (sub-steps and the controller's
extra cycles included), the 30 Mc wear and creep volume, worn area, the wear volume's difference
from the reference and from the finest uniform schedule, wall and process CPU time, and the
chosen boundaries. ``--record FILE`` appends each run's numbers to FILE (JSON lines) and prints the
table of every run recorded there, so that the schedules can be run one call at a time.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np
from bench_wear_convergence import run_size as run

from orchestrator.config import Arm

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("n_load_evaluations", "n_contact_cycles", "n_epochs", "wear_volume_mm3",
        "creep_volume_mm3", "worn_area_mm2", "wall_s", "cpu_s")


def schedule_settings(name: str) -> list[str]:
    """The ``--set`` overrides of a schedule named ``reference``, ``uniform:STEP``,
    ``tol:TOL`` or ``voltol:TOL``."""
    kind, _, value = name.partition(":")
    if kind == "reference" and not value:
        return []
    if kind == "uniform" and value:
        step = float(value)
        return [f"schedule.step_cycles={step}", f"schedule.initial_epochs_cycles=[{step}]"]
    if kind == "tol" and value:
        return [f"schedule.change_tolerance={float(value)}"]
    if kind == "voltol" and value:
        return [f"schedule.change_tolerance={float(value)}",
                "schedule.change_measure=compartment_volume"]
    raise SystemExit(f"unknown schedule {name!r}: reference, uniform:STEP, tol:TOL or voltol:TOL")


def report(runs: dict[str, dict], title: str) -> None:
    ref = runs["reference"]["wear_volume_mm3"] if "reference" in runs else np.nan
    uniform = [n for n in runs if n.startswith("uniform:")]
    finest = min(uniform, key=lambda n: float(n.partition(":")[2])) if uniform else None
    fine = runs[finest]["wear_volume_mm3"] if finest else np.nan
    print(f"\n{title}; finest uniform: {finest}")
    print(f"{'schedule':<16} {'loads':>5} {'contact':>7} {'V mm3':>9} {'vs ref':>8} "
          f"{'vs finest':>9} {'creep mm3':>9} {'worn mm2':>9} {'wall s':>7} {'CPU s':>7}")
    for name, r in runs.items():
        v = r["wear_volume_mm3"]
        print(f"{name:<16} {r['n_load_evaluations']:5d} {r['n_contact_cycles']:7d} {v:9.2f} "
              f"{100 * (v - ref) / ref:+7.2f}% {100 * (v - fine) / fine:+8.2f}% "
              f"{r['creep_volume_mm3']:9.2f} {r['worn_area_mm2']:9.1f} {r['wall_s']:7.1f} "
              f"{r['cpu_s']:7.1f}")
    for name, r in runs.items():
        if name.startswith(("tol", "voltol")) or name == "reference":
            print(f"  {name} boundaries (Mc): " + " ".join(f"{c / 1e6:.3g}" for c in r["cycles"]))
            if finest:
                f = runs[finest]
                at = np.interp(r["cycles"], f["cycles"], f["wear_history_mm3"])
                with np.errstate(invalid="ignore", divide="ignore"):
                    err = np.where(at > 0, 100 * (np.asarray(r["wear_history_mm3"]) - at) / at,
                                   0.0)
                print("    wear vs the finest uniform schedule at those boundaries (%): "
                      + " ".join(f"{e:+.2f}" for e in err[1:]))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("config", nargs="?", default=str(ROOT / "configs" / "demo_rigid.yaml"))
    p.add_argument("--element-size-mm", type=float, default=2.0)
    p.add_argument("--arm", choices=[a.value for a in Arm], default=Arm.COUPLED.value)
    p.add_argument("--schedules", nargs="+", default=["reference", "uniform:5e5", "tol:0.05"])
    p.add_argument("--set", dest="settings", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--record", type=Path, default=None, metavar="FILE",
                   help="append each run to FILE (JSON lines) and report all runs in it")
    args = p.parse_args(argv)
    path, h = Path(args.config), args.element_size_mm * 1e-3
    title = (f"{path.name}, {args.element_size_mm:g} mm, arm {args.arm}"
             + (f", {' '.join(args.settings)}" if args.settings else ""))
    runs = {}
    for name in args.schedules:
        r = run(path, h, args.arm, [*args.settings, *schedule_settings(name)])
        runs[name] = {k: r[k] for k in KEYS} | {
            "cycles": np.asarray(r["cycles"]).tolist(),
            "wear_history_mm3": np.asarray(r["wear_history_mm3"]).tolist()}
        print(f"{name}: {r['n_load_evaluations']} load evaluations, {r['n_contact_cycles']} "
              f"contact cycles, V {r['wear_volume_mm3']:.2f} mm3, wall {r['wall_s']:.1f} s, "
              f"CPU {r['cpu_s']:.1f} s", flush=True)
        if args.record:
            with args.record.open("a", encoding="utf-8") as f:
                f.write(json.dumps({"title": title, "schedule": name, **runs[name]}) + "\n")
    if args.record:
        runs = {}
        for line in args.record.read_text(encoding="utf-8").splitlines():
            row = json.loads(line)
            if row.pop("title") == title:
                runs[row.pop("schedule")] = row
    report(runs, title)
    return 0


if __name__ == "__main__":
    sys.exit(main())
