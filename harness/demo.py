"""`make demo`: the main job. Print M, V, G of the lecture's RR arm, then simulate the default
robot's FMU (built and cached) through FMPy and log the run to runs/demo.mcap."""

from __future__ import annotations

import sys

from .cli import main

if __name__ == "__main__":
    rc = main(["dynamics", "rr", "--q", "0.3 0.8", "--qd", "0.5 -0.2"])
    if rc == 0:
        rc = main(
            [
                "simulate",
                "rr",
                "--stop-time",
                "2.5",
                "--set",
                "q0[1]=0.3",
                "--set",
                "joint[1].coulomb=2",
                "--set",
                "joint[1].static=3",
                "--set",
                "joint[2].coulomb=2",
                "--set",
                "joint[2].static=8",
                "--out",
                "runs/demo.mcap",
                "--plot",
                "runs/demo.png",
            ]
        )
    if rc == 0:
        rc = main(["info", "runs/demo.mcap"])
    sys.exit(rc)
