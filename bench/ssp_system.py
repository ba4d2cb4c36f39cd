"""The two-FMU system (an arm and its ct controller, `manip ssp`) under libcosim and under our harness, in
one run: 10 s of the RR arm and of the Panda at 1 ms, best of REPEATS, real-time factors.

  libcosim          CosimExecution.from_ssp_file + simulate_until (libcosimpy: C++ master, FMI 2)
  harness, 2 FMUs   the same two FMUs through harness.fmu.runner (FMPy), libcosim's order (tests/test_ssp.py)
  manip simulate SYSTEM.ssp   the same, through the harness's session, logged to MCAP (with /controller)
  harness, --input ct   `manip simulate ROBOT --input ct` without a log: the controller in Python (numpy)

    python bench/ssp_system.py [--stop 10]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402

from harness.robots.presets import panda, rr  # noqa: E402
from harness.ssp import System, write_ssp  # noqa: E402
from harness.ssp_simulate import simulate_system  # noqa: E402
from tests.test_ssp import libcosim_order  # noqa: E402

REPEATS, STEP_NS = 3, 1_000_000
log_output_level(CosimLogLevel.ERROR)


def best(fn) -> float:  # type: ignore[no-untyped-def]
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--stop", type=float, default=10.0)
    args = ap.parse_args()
    steps = round(args.stop / (STEP_NS / 1e9))
    import tests.test_ssp as order

    order.STEP_NS, order.STEPS = STEP_NS, steps
    print(f"arm + ct controller, {args.stop:g} s at 1 ms, tolerance 1e-6 (best of {REPEATS})")
    print(f"{'system / engine':40s} {'wall s':>9s} {'x real time':>12s}")
    from harness.simulate import simulate

    for name, robot in (("rr", rr()), ("panda", panda())):
        with tempfile.TemporaryDirectory() as tmp:
            ssp = write_ssp(System(robot, stop_time=args.stop), Path(tmp) / f"{name}.ssp")

            def cosim(ssp: Path = ssp) -> None:
                ex = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=STEP_NS)
                assert ex.simulate_until((steps + 1) * STEP_NS)

            def ours(ssp: Path = ssp) -> None:
                libcosim_order(ssp, Path(tempfile.mkdtemp()))

            def logged(ssp: Path = ssp, tmp: str = tmp) -> None:
                simulate_system(ssp, Path(tmp) / "system.mcap", 1e-3, args.stop)

            def ct(name: str = name, tmp: str = tmp) -> None:
                simulate(name, args.stop, 1e-3, "ct", Path(tmp) / "ct.mcap", quiet=True, log=False)

            lc, ours_s, log_s, ct_s = best(cosim), best(ours), best(logged), best(ct)
        rows = (("libcosim (SSP)", lc), ("harness, 2 FMUs (FMPy)", ours_s), ("manip simulate SYSTEM.ssp", log_s),
                ("harness, --input ct", ct_s))  # fmt: skip
        for label, wall in rows:
            print(f"{name + ': ' + label:40s} {wall:9.3f} {args.stop / wall:12.0f}")
        print(f"    wall time over libcosim's: harness 2 FMUs {ours_s / lc:.2f}x, manip simulate SYSTEM.ssp "
              f"{log_s / lc:.2f}x, --input ct {ct_s / lc:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
