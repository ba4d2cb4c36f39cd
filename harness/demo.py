"""`make demo`: the kernel demo (M, V, G of the lecture's RR arm), then the default robot's
FMU (build/fmus/rr-fmi2.fmu, built by `make fmus`) simulated through FMPy for 2 s as the arm
falls under gravity with stick-slip friction. MCAP logging arrives with the harness issue."""

from __future__ import annotations

import sys
from pathlib import Path

from .cli import main
from .fmu_runner import Runner


def simulate_default(fmu: Path, stop: float = 2.0, h: float = 1e-3) -> None:
    with Runner(fmu) as r:
        params = {
            "q0[1]": 0.3,
            "joint[1].coulomb": 2.0,
            "joint[1].static": 3.0,
            "joint[2].coulomb": 2.0,
            "joint[2].static": 8.0,
        }
        r.initialize(**params)
        for _ in range(round(stop / h)):
            r.step(h)
        print(
            f"\n{fmu.name}: t = {r.time:.3f} s, q = {r.vector('q').round(6)}, qd = {r.vector('qd').round(6)}, "
            f"stuck = {r.stuck()}, friction events = {r.get('friction_events')}"
        )
        for rec in r.log:
            if rec.category == "logEvents":
                print(f"  {rec.message}")


if __name__ == "__main__":
    rc = main(["dynamics", "rr", "--q", "0.3 0.8", "--qd", "0.5 -0.2"])
    fmu = Path("build/fmus/rr-fmi2.fmu")
    if rc == 0 and fmu.exists():
        simulate_default(fmu)
    sys.exit(rc)
