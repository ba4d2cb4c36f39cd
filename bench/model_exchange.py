"""Model Exchange against Co-Simulation on the same motion, through FMPy, in one run: the Panda (stops off)
falling from its start pose with smooth friction, 2 s, outputs every 1 ms, tolerance 1e-6 and 1e-10.

  ME, FMPy CVode     simulate_fmu(fmi_type="ModelExchange", solver="CVode"): FMPy's CVODE (BDF) integrates
                     the FMU's derivatives, with its own difference-quotient Jacobian
  CS, FMPy           simulate_fmu(fmi_type="CoSimulation"): the FMU's CVODE, analytic Jacobian, inside doStep

Both best of REPEATS; the difference in q at the end is printed beside the times.

    python bench/model_exchange.py
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from fmpy import simulate_fmu  # noqa: E402

from harness.fmu.build import build_fmu  # noqa: E402
from harness.robots.presets import panda  # noqa: E402

REPEATS, STOP, H = 3, 2.0, 1e-3


def best(fn):  # type: ignore[no-untyped-def]
    times, out = [], None
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> int:
    robot = panda().without_limits()
    outs = [f"q[{i + 1}]" for i in range(robot.n)]
    print(f"Panda-7 falling, smooth friction, {STOP:g} s, outputs every {H * 1e3:g} ms (best of {REPEATS})")
    print(f"{'run':34s} {'tolerance':>9s} {'wall s':>8s} {'x real time':>12s} {'|q_ME - q_CS|':>14s}")
    with tempfile.TemporaryDirectory() as tmp:
        fmu = str(build_fmu(robot, Path(tmp) / "panda.fmu", 2, platforms=("x86_64-linux",)))
        for tol in (1e-6, 1e-10):
            kw = dict(stop_time=STOP, relative_tolerance=tol, output_interval=H, start_values={"friction_model": 1},
                      output=outs)  # fmt: skip
            me_s, me = best(lambda kw=kw: simulate_fmu(fmu, fmi_type="ModelExchange", solver="CVode", **kw))
            cs_s, cs = best(lambda kw=kw: simulate_fmu(fmu, fmi_type="CoSimulation", **kw))
            dq = max(abs(me[o][-1] - cs[o][-1]) for o in outs)
            print(f"{'ME, FMPy CVode':34s} {tol:9.0e} {me_s:8.3f} {STOP / me_s:12.1f} {dq:14.2e}")
            print(f"{'CS, FMPy (the FMU integrates)':34s} {tol:9.0e} {cs_s:8.3f} {STOP / cs_s:12.1f}")
            print(f"    ME over CS: {me_s / cs_s:.2f}x the wall time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
