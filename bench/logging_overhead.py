"""MCAP logging overhead: Panda for 10 s at 1 ms through `harness.simulate`, with and without
the log, in the same command (REPEATS = 25 of each, alternating; best, median, and the median of the
ratios of back-to-back pairs, which cancels the machine's slow drifts). The time is the whole
`simulate` call: for the logged run it includes opening the log and waiting for the writer
process to finish the file. Prints wall times, the overhead, the CPU time of the writer process
and the log size per simulated second. Target: overhead <= 15 %.
    python bench/logging_overhead.py"""

from __future__ import annotations

import multiprocessing
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from harness.simulate import simulate  # noqa: E402

STOP, H, INPUT, REPEATS = 10.0, 1e-3, "sine:2:0.5", 25


def children_cpu() -> float:
    for p in multiprocessing.active_children():  # the writer is reaped lazily (simulate returns once the
        p.join()  # file is complete): wait for it here, outside the timing, so that its CPU time counts
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main() -> int:
    out = Path(tempfile.mkdtemp()) / "bench.mcap"
    simulate("panda", 0.1, H, INPUT, out, quiet=True)  # build and cache the FMU, warm up
    walls: dict[bool, list[float]] = {False: [], True: []}
    writer_cpu = []
    for _ in range(REPEATS):
        for log in (False, True):
            c0, t0 = children_cpu(), time.perf_counter()
            simulate("panda", STOP, H, INPUT, out, quiet=True, log=log)
            walls[log].append(time.perf_counter() - t0)
            if log:
                writer_cpu.append(children_cpu() - c0)
    size = out.stat().st_size
    steps = round(STOP / H)
    print(f"Panda-7, {STOP:g} s at h = {H * 1e3:g} ms, input {INPUT}, FMU through FMPy, {REPEATS} runs each")
    for log, label in ((False, "without logging"), (True, "with MCAP log")):
        best, med = min(walls[log]), statistics.median(walls[log])
        print(f"  {label:16s} best {best:6.3f} s ({STOP / best:5.1f}x real time), median {med:6.3f} s")
    over_best = 100 * (min(walls[True]) / min(walls[False]) - 1)
    over_med = 100 * (statistics.median(walls[True]) / statistics.median(walls[False]) - 1)
    pairs = statistics.median(b / a for a, b in zip(walls[False], walls[True], strict=True))
    print(
        f"  logging overhead: {over_best:.1f} % (best against best), {over_med:.1f} % (medians), "
        f"{100 * (pairs - 1):.1f} % (median of pairs)  (target <= 15 %)"
    )
    print(f"  writer process: {min(writer_cpu) / steps * 1e6:.1f} us CPU per communication step (best run)")
    print(f"  log size: {size / 1e6:.2f} MB, {size / STOP / 1e6:.3f} MB per simulated second")
    return 0


if __name__ == "__main__":
    sys.exit(main())
