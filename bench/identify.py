"""Identification against log length: Panda logs of 1 s, 10 s and 100 s at 1 kHz (chirp torques
from 0.2 to 2 Hz on every joint, smooth friction: viscous and Coulomb), identified as `manip identify`
does it, friction alone (``--params friction``) and with the 43 base inertial parameters (``all``).
Printed: the time of each beside the time of a full `harness.load` of the same log (the reference, in
the same process), and the largest error of the estimates: relative for the friction coefficients,
relative to the largest base parameter for those.

Run: python bench/identify.py [SECONDS ...]
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from harness.identify import identify_friction, identify_inertia
from harness.log.load import load
from harness.regressor import link_pi
from harness.robots.presets import panda
from harness.simulate import simulate

FRICTION = {"friction_model": "smooth"}
for i in range(1, 8):
    FRICTION.update({f"joint[{i}].viscous": 0.1 * i, f"joint[{i}].coulomb": 0.2 + 0.05 * i,
                     f"joint[{i}].static": 0.2 + 0.05 * i})  # fmt: skip
# no stops: a joint resting on one carries its reaction, which identification does not model
FRICTION.update({f"joint[{i}].{b}": s * float("inf") for i in range(1, 8) for b, s in (("lower", -1), ("upper", 1))})
INPUT = "chirp:20,20,15,15,3,3,2:0.2:2"


def main(lengths: list[float]) -> None:
    print(f"{'log':>6s} {'samples':>8s} {'load [s]':>9s} {'friction [s]':>13s} {'ratio':>6s} {'error':>9s} "
          f"{'all [s]':>8s} {'ratio':>6s} {'friction err':>12s} {'base err':>9s}")  # fmt: skip
    robot = panda()
    with tempfile.TemporaryDirectory() as d:
        for seconds in lengths:
            log = simulate("panda", seconds, 1e-3, INPUT, Path(d) / f"p{seconds:g}.mcap", sets=FRICTION,
                           quiet=True).out  # fmt: skip
            t0 = time.perf_counter()
            load(log)
            t_load = time.perf_counter() - t0
            t0 = time.perf_counter()
            fr = identify_friction(log, robot, min_speed=0.2)
            t_fr = time.perf_counter() - t0
            e_fr = max(abs(e.value - FRICTION[e.name]) / FRICTION[e.name] for e in fr.estimates)
            t0 = time.perf_counter()
            try:
                al = identify_inertia(log, robot, with_friction=True, min_speed=0.2)
                t_all = time.perf_counter() - t0
                e_all = max(abs(e.value - FRICTION[e.name]) / FRICTION[e.name] for e in al.friction)
                truth = np.concatenate([link_pi(ln) for ln in robot.links])
                bt = al.beta_of.of(truth)  # type: ignore[attr-defined]
                e_base = float(np.abs(al.beta - bt).max() / np.abs(bt).max())
                tail = f"{t_all:8.2f} {t_all / t_load:6.1f} {e_all:12.2e} {e_base:9.2e}"
            except ValueError as e:
                tail = f"refused: {e}"
            print(f"{seconds:5g}s {round(seconds * 1000) + 1:8d} {t_load:9.3f} {t_fr:13.3f} {t_fr / t_load:6.1f} "
                  f"{e_fr:9.2e} {tail}")  # fmt: skip


if __name__ == "__main__":
    main([float(a) for a in sys.argv[1:]] or [1.0, 10.0, 100.0])
