"""Batch benchmark: 200 short Panda runs (0.2 s at 1 ms, smooth friction, no logs) on a Dask
LocalCluster with 1 and with 2 workers, in the same command. Prints runs per minute, the
scaling (target >= 1.8x) and the per-run overhead over the bare FMU time (target < 5 %).
    python bench/batch.py [--runs 200]"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from harness.batch import run_batch  # noqa: E402

SPEC = """
robot = "panda"
stop_time = 0.2
step = 0.001
log = false
input = "sine:1.5:1"
[set]
friction_model = "smooth"
[monte_carlo]
runs = {runs}
seed = 1
[monte_carlo.params]
"link[7].mass" = {{ dist = "uniform", low = 1.0, high = 2.0 }}
"""


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=200)
    args = ap.parse_args()
    d = Path(tempfile.mkdtemp(prefix="manip-batch-bench-"))
    spec = d / "spec.toml"
    spec.write_text(SPEC.format(runs=args.runs))
    rows = []
    for workers in (1, 2):
        t0 = time.perf_counter()
        df = run_batch(spec, d / f"out{workers}", workers=workers, quiet=True)
        wall = time.perf_counter() - t0
        assert (df["status"] == "ok").all(), df["error"].unique()
        fmu, run, steady = df["fmu_wall_s"].sum(), df["wall_s"].sum(), df.attrs["run_wall_s"]
        rows.append(
            (workers, wall, steady, 60 * len(df) / steady, 100 * (run / fmu - 1), 100 * (steady * workers / fmu - 1))
        )
    print(f"{args.runs} Panda runs of 0.2 s at 1 ms (Dask LocalCluster, one thread per worker process)")
    print(
        f"{'workers':>7s} {'total s':>8s} {'runs s':>7s} {'runs/min':>9s} {'per-run overhead':>17s} "
        f"{'batch overhead':>15s}"
    )
    for w, wall, steady, rpm, per_run, total in rows:
        print(f"{w:7d} {wall:8.2f} {steady:7.2f} {rpm:9.0f} {per_run:16.1f}% {total:14.1f}%")
    print(f"scaling 2 vs 1 workers: {rows[1][3] / rows[0][3]:.2f}x (target >= 1.8x)")
    print(
        "total: with cluster start-up; runs: first submission to last result. per-run overhead: the worker's time "
        "around the FMU run over the FMU time, without its one-time setup on its first run (target < 5 %); "
        "batch overhead: workers x runs time over the FMU time"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
