"""MCAP logging overhead: Panda for 10 s at 1 ms through `harness.simulate`, with and without
the log, in the same command, REPEATS = 25 times each, interleaved. The logged runs come two ways:
their writer process forked by the process's writer server (harness.log.background: what a process
that simulates again and again gets), and forked from the simulation itself (what `manip
simulate`, one run per process, does). Prints best, median, and the median of the ratios of
back-to-back runs (which cancels the machine's slow drifts). The time is the whole `simulate`
call: for a logged run it includes opening the log and waiting for the writer to finish the
file. Also the writer's CPU time and the log size per simulated second. Target: overhead <= 15 %.
    python bench/logging_overhead.py"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from harness import log_writer  # noqa: E402
from harness.log.rows import BackgroundLog  # noqa: E402
from harness.simulate import simulate  # noqa: E402

STOP, H, INPUT, REPEATS = 10.0, 1e-3, "sine:2:0.5", 25


def main() -> int:
    out = Path(tempfile.mkdtemp()) / "bench.mcap"
    simulate("panda", 0.1, H, INPUT, out, quiet=True)  # build and cache the FMU, warm up
    assert log_writer.server_ready(timeout=30.0)  # the server, up before the first logged run
    cpu: list[float] = []
    close = BackgroundLog.close

    def close_and_count(self: BackgroundLog) -> None:
        close(self)
        cpu.append(self.writer_cpu or 0.0)

    BackgroundLog.close = close_and_count  # type: ignore[method-assign]
    kinds = {"without logging": None, "log, server's writer": True, "log, forked writer": False}
    walls: dict[str, list[float]] = {k: [] for k in kinds}
    for _ in range(REPEATS):
        for kind, server in kinds.items():
            if server is not None:
                log_writer.SERVER = server
            t0 = time.perf_counter()
            simulate("panda", STOP, H, INPUT, out, quiet=True, log=server is not None)
            walls[kind].append(time.perf_counter() - t0)
    size = out.stat().st_size
    steps = round(STOP / H)
    base = walls["without logging"]
    print(f"Panda-7, {STOP:g} s at h = {H * 1e3:g} ms, input {INPUT}, FMU through FMPy, {REPEATS} runs each")
    for kind, w in walls.items():
        best, med = min(w), statistics.median(w)
        line = f"  {kind:22s} best {best:6.3f} s ({STOP / best:5.1f}x real time), median {med:6.3f} s"
        if w is not base:
            pairs = statistics.median(b / a for a, b in zip(base, w, strict=True))
            line += (
                f"; overhead {100 * (best / min(base) - 1):.1f} % best against best, "
                f"{100 * (med / statistics.median(base) - 1):.1f} % medians, {100 * (pairs - 1):.1f} % median of pairs"
            )
        print(line)
    print("  target: overhead <= 15 %")
    print(f"  writer process: {min(cpu) / steps * 1e6:.1f} us CPU per communication step (best run)")
    print(f"  log size: {size / 1e6:.2f} MB, {size / STOP / 1e6:.3f} MB per simulated second")
    return 0


if __name__ == "__main__":
    sys.exit(main())
