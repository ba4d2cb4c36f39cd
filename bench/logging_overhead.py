"""MCAP logging overhead: Panda for 10 s at 1 ms through `harness.simulate`, with and without
the log, in the same command (best of 3 each). Prints wall times, the overhead and the log
size per simulated second. Target: overhead <= 15 %.   python bench/logging_overhead.py"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from harness.simulate import simulate  # noqa: E402

STOP, H, INPUT = 10.0, 1e-3, "sine:2:0.5"


def main() -> int:
    out = Path(tempfile.mkdtemp()) / "bench.mcap"
    simulate("panda", 0.1, H, INPUT, out, quiet=True)  # build and cache the FMU, warm up
    bare = min(simulate("panda", STOP, H, INPUT, out, quiet=True, log=False).wall for _ in range(3))
    logged = min(simulate("panda", STOP, H, INPUT, out, quiet=True, log=True).wall for _ in range(3))
    size = out.stat().st_size
    print(f"Panda-7, {STOP:g} s at h = {H * 1e3:g} ms, input {INPUT}, FMU through FMPy")
    print(f"  without logging: {bare:7.3f} s wall ({STOP / bare:5.1f}x real time)")
    print(f"  with MCAP log:   {logged:7.3f} s wall ({STOP / logged:5.1f}x real time)")
    print(f"  logging overhead: {100 * (logged / bare - 1):.1f} %  (target <= 15 %)")
    print(f"  log size: {size / 1e6:.2f} MB, {size / STOP / 1e6:.3f} MB per simulated second")
    return 0


if __name__ == "__main__":
    sys.exit(main())
