"""`make soak`: the long versions of tests/test_long_runs.py and of the batch test, with their figures.

    python -m tests.soak [--cycles 10000] [--valgrind-cycles 1000] [--runs 5000]

1. instantiate -> simulate -> reset -> simulate -> free cycles in the C master (every result bitwise the
   first), resident memory every 1,000 cycles: flat within 1 MiB after the warm-up;
2. valgrind memcheck over fewer cycles: no error, no definite or indirect leak;
3. a batch of many runs on two Dask workers: no run lost, each worker's resident memory flat over
   the second half of its runs (the first half warms it up: caches, the allocator's arenas).
Prints one line per check; exit status 1 if one fails.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness.batch import run_batch
from harness.fmu.build import build_fmu
from harness.robots.presets import preset
from tests.test_locale import unpack
from tests.test_long_runs import rss_series

RSS_SLACK_KIB = 1024


def master_cmd(fmu: Path, tmp: Path, version: int, *extra: str) -> list[str]:
    from harness.core import library_path

    lib, vrs, token = unpack(fmu, tmp)
    n = sum(1 for k in vrs if k.startswith("tau["))
    sets = [a for i in range(n) for a in ("--set", f"{vrs[f'tau[{i + 1}]']}={0.3 * (-1) ** i * (i + 1)}")]
    outs = [vrs[f"{b}[{i + 1}]"] for b in ("q", "qd") for i in range(n)]
    return [str(library_path().parent / "fmu_master"), "--fmi", str(version), "--binary", str(lib), "--resources",
            str(tmp / "resources"), "--token", token, "--step", "0.001", "--tolerance", "1e-8", *sets, "--get",
            ",".join(map(str, outs)), *extra]  # fmt: skip


def cycles(cycles: int, tmp: Path) -> bool:
    ok = True
    for version in (2, 3):
        fmu = build_fmu(preset("rp"), tmp / f"rp{version}.fmu", version, platforms=("x86_64-linux",))
        t0 = time.perf_counter()
        cmd = master_cmd(fmu, tmp / f"x{version}", version, "--stop", "0.05", "--cycles", str(cycles),
                         "--rss-every", str(max(cycles // 10, 1)))  # fmt: skip
        p = subprocess.run(cmd, capture_output=True, text=True)
        rss = rss_series(p.stdout)
        marks = sorted(rss)
        warm = marks[min(1, len(marks) - 1)]
        growth = rss[marks[-1]] - rss[warm] if marks else None
        good = p.returncode == 0 and growth is not None and growth <= RSS_SLACK_KIB
        ok &= good
        print(f"cycles FMI {version}: {cycles} cycles (2 simulations each, bitwise equal: {p.returncode == 0}), "
              f"RSS {rss.get(warm)} -> {rss.get(marks[-1])} KiB from cycle {warm} to {marks[-1]} "
              f"(+{growth} KiB), {time.perf_counter() - t0:.0f} s: {'ok' if good else 'FAILED'}")  # fmt: skip
        if p.returncode:
            print(p.stderr[-2000:])
    return ok


def valgrind(cycles: int, tmp: Path) -> bool:
    if shutil.which("valgrind") is None:
        print("valgrind: not installed (apt-get install valgrind): FAILED")
        return False
    ok = True
    for version in (2, 3):
        fmu = tmp / f"rp{version}.fmu"
        cmd = master_cmd(fmu, tmp / f"v{version}", version, "--stop", "0.02", "--cycles", str(cycles))
        t0 = time.perf_counter()
        memcheck = ["valgrind", "--error-exitcode=9", "--leak-check=full", "--errors-for-leak-kinds=definite,indirect",
                    "--show-leak-kinds=definite,indirect"]  # fmt: skip
        v = subprocess.run([*memcheck, *cmd], capture_output=True, text=True)
        summary = [ln for ln in v.stderr.splitlines() if "ERROR SUMMARY" in ln or "definitely lost" in ln]
        good = v.returncode == 0
        ok &= good
        print(
            f"valgrind FMI {version}: {cycles} cycles, {'; '.join(s.split('== ')[-1] for s in summary)}, "
            f"{time.perf_counter() - t0:.0f} s: {'ok' if good else 'FAILED'}"
        )
    return ok


def batch(runs: int, tmp: Path) -> bool:
    spec = tmp / "soak.toml"
    spec.write_text(
        f'robot = "rr"\nstop_time = 0.05\nlog = false\ninputs = ["sine:2:1"]\n[monte_carlo]\nruns = {runs}\nseed = 3\n'
        '[monte_carlo.params]\n"link[2].mass" = { dist = "uniform", low = 0.5, high = 2.0 }\n'
    )
    t0 = time.perf_counter()
    df = run_batch(spec, tmp / "batch", workers=2, quiet=True)
    lost = runs - int((df["status"] == "ok").sum())
    good = lost == 0 and len(df) == runs
    parts = []
    for pid, w in df.sort_values("index").groupby("worker_pid"):
        # a worker's first thousand runs warm it up (Python's caches, the allocator's arenas): then flat
        r = w["worker_rss_mb"].to_numpy()
        warm = len(r) // 2
        growth = (r[-1] - r[warm]) * 1024
        good &= growth <= RSS_SLACK_KIB
        parts.append(f"worker {pid}: {len(r)} runs, RSS {r[0]:.1f} / {r[warm]:.1f} / {r[-1]:.1f} MiB at runs 1 / "
                     f"{warm + 1} / {len(r)} (+{growth:.0f} KiB over the second half)")  # fmt: skip
    print(
        f"batch: {runs} runs on 2 workers, {lost} lost, {'; '.join(parts)}, {time.perf_counter() - t0:.0f} s: "
        f"{'ok' if good else 'FAILED'}"
    )
    return good


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cycles", type=int, default=10_000)
    ap.add_argument("--valgrind-cycles", type=int, default=1_000)
    ap.add_argument("--runs", type=int, default=5_000)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        ok = cycles(a.cycles, tmp)
        ok &= valgrind(a.valgrind_cycles, tmp)
        ok &= batch(a.runs, tmp)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
