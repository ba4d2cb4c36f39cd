"""Reading long logs: `manip info`, a full load, one channel and a one-second window, on Panda logs
of 10 s, 120 s and 600 s (sine torques, stick-slip friction; 1 kHz state channels, 100 Hz poses),
beside the summary read of the mcap library itself (``get_summary``, what the mcap CLI's info does).

Each measurement runs in a fresh process: wall time and the process's peak RSS (ru_maxrss), and
the peak over that process's baseline after its imports; "manip info (process)" times the
whole command from the interpreter's start (its imports included) and reports its peak RSS.

Run: python bench/log_read.py [SECONDS ...]
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from harness.simulate import simulate

JOB = r"""
import json, resource, sys, time
t_process = time.perf_counter()
if sys.argv[2] == "manip info (process)":  # the whole command: its imports and the summary read
    import io, contextlib
    from harness.cli import main
    with contextlib.redirect_stdout(io.StringIO()):
        main(["info", sys.argv[1]])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"wall": time.perf_counter() - t_process, "peak_mb": peak / 1024, "grow_mb": 0, "rows": 1}))
    sys.exit(0)
import pandas  # noqa: F401
import harness.log.load as ml
from mcap.reader import make_reader
path, what = sys.argv[1], sys.argv[2]
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
rows = 0
if what == "mcap get_summary":
    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
        rows = sum(s.statistics.channel_message_counts.values())
elif what == "info":
    rows = len(ml.info(path).splitlines())
elif what == "load all":
    run = ml.load(path)
    rows = sum(len(df) for df in run.frames.values())
elif what == "/joint_states":
    rows = len(ml.load(path, channels=["/joint_states"]).frames["/joint_states"])
elif what == "1 s window":
    mid = float(sys.argv[3])
    rows = len(ml.load(path, channels=["/joint_states"], start=mid, end=mid + 1.0).frames["/joint_states"])
wall = time.perf_counter() - t
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"wall": wall, "peak_mb": peak / 1024, "grow_mb": (peak - base) / 1024, "rows": rows}))
"""

WHAT = ("mcap get_summary", "manip info (process)", "info", "load all", "/joint_states", "1 s window")


def measure(path: Path, what: str, seconds: float) -> dict[str, float]:
    p = subprocess.run(
        [sys.executable, "-c", JOB, str(path), what, str(seconds / 2)], capture_output=True, text=True, check=False
    )
    if p.returncode != 0:
        return {"error": p.stderr.strip().splitlines()[-1]}  # type: ignore[dict-item]
    return json.loads(p.stdout)


def main(argv: list[str]) -> None:
    lengths = [float(a) for a in argv] or [10.0, 120.0, 600.0]
    head = ("log", "file MB", "read", "wall s", "peak RSS MB", "growth MB", "rows")
    print("{:>6s} {:>8s} {:>17s} {:>8s} {:>12s} {:>10s} {:>9s}".format(*head))
    with tempfile.TemporaryDirectory() as tmp:
        for seconds in lengths:
            path = Path(tmp) / f"panda{seconds:g}.mcap"
            t = time.perf_counter()
            simulate("panda", seconds, 1e-3, "sine:3:0.5", path, quiet=True)
            sim = time.perf_counter() - t
            size = path.stat().st_size / 1e6
            print(f"{seconds:5g}s {size:8.1f} {'(simulate)':>17s} {sim:8.2f}")
            for what in WHAT:
                r = measure(path, what, seconds)
                if "error" in r:
                    print(f"{seconds:5g}s {size:8.1f} {what:>17s} error: {r['error']}")
                    continue
                print(
                    f"{seconds:5g}s {size:8.1f} {what:>17s} {r['wall']:8.3f} {r['peak_mb']:12.0f} "
                    f"{r['grow_mb']:10.0f} {int(r['rows']):9d}"
                )
            path.unlink()


if __name__ == "__main__":
    main(sys.argv[1:])
