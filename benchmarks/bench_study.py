"""Wall time of whole studies and the share of each stage.

    python benchmarks/bench_study.py                       # configs/demo.yaml
    python benchmarks/bench_study.py configs/zhang2018_ps.yaml --data-dir ../shared/data
    python benchmarks/bench_study.py configs/demo.yaml configs/iso14243_1.yaml

Each study runs into a temporary directory (removed afterwards, unless ``--keep DIR``). Printed
per study: total wall time, the time spent in the load source (msk or simulator driver), contact,
wear + surface update, and the rest (store, VTU, setup), each with its share of the total; then
per-epoch means. Stage times come from the ``@stage_wall_s`` attribute of every stored epoch.
"""

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import h5py

from cosim.core.data_dir import DATA_DIR_ENV
from orchestrator.config import load_config
from orchestrator.layout import ARMS, epochs_path
from orchestrator.study import run_study

ROOT = Path(__file__).resolve().parents[1]


def stage_times(results: Path) -> tuple[dict[str, float], int]:
    """Sum of each stage's wall time over all stored epochs of all arms, and the epoch count.
    Epoch 0 is stored in both arms but computed once: it is counted once."""
    totals: dict[str, float] = {}
    n = 0
    seen_zero = False
    with h5py.File(results, "r") as f:
        for arm in f[ARMS]:
            for label, e in f[epochs_path(arm)].items():
                if label == "000":
                    if seen_zero:
                        continue
                    seen_zero = True
                n += 1
                for k, v in json.loads(e.attrs["stage_wall_s"]).items():
                    totals[k] = totals.get(k, 0.0) + v
    return totals, n


def bench(config_path: Path, keep: Path | None) -> None:
    config, text = load_config(config_path)
    out = keep / config.name if keep else Path(tempfile.mkdtemp(prefix="cosim_bench_"))
    try:
        t0 = time.perf_counter()
        results = run_study(config, text, out, progress=False)
        wall = time.perf_counter() - t0
        totals, n = stage_times(results)
        rest = wall - sum(totals.values())
        print(f"\n{config_path} ({config.name}): {wall:.1f} s wall, {n} epochs computed, "
              f"arms {', '.join(a.value for a in config.arms)}, "
              f"element {config.implant.element_size_m * 1e3:g} mm, "
              f"load {config.load.source.value}")
        for k, v in [*totals.items(), ("other_s", rest)]:
            print(f"  {k[:-2]:<10} {v:8.2f} s  {100 * v / wall:5.1f} %   "
                  f"{v / max(n, 1):7.3f} s/epoch")
    finally:
        if keep is None:
            shutil.rmtree(out, ignore_errors=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("configs", nargs="*", default=[str(ROOT / "configs" / "demo.yaml")])
    p.add_argument("--data-dir", help="reference data directory")
    p.add_argument("--keep", type=Path, help="keep the results under this directory")
    args = p.parse_args(argv)
    if args.data_dir:
        os.environ[DATA_DIR_ENV] = str(Path(args.data_dir).resolve())
    for c in args.configs:
        bench(Path(c), args.keep)
    return 0


if __name__ == "__main__":
    sys.exit(main())
