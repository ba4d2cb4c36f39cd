"""Building FMUs for the tests (once per session) and running them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from harness.fmu.build import build_fmu
from harness.fmu.runner import Runner
from harness.robots.robot import Robot


class FMUCache:
    def __init__(self, root: Path) -> None:
        self.root = root
        self.built: dict[tuple[str, int], Path] = {}

    def get(self, robot: Robot, version: int = 2, key: str | None = None) -> Path:
        k = (key or robot.name, version)
        if k not in self.built:
            self.built[k] = build_fmu(robot, self.root / f"{k[0]}-fmi{version}.fmu", version)
        return self.built[k]


@pytest.fixture(scope="session")
def fmus(tmp_path_factory: pytest.TempPathFactory) -> FMUCache:
    return FMUCache(tmp_path_factory.mktemp("fmus"))


def simulate(
    path: Path,
    stop: float,
    h: float,
    tau=None,
    tolerance: float | None = None,
    outputs: tuple[str, ...] = ("q",),
    **params,
) -> tuple[np.ndarray, dict[str, np.ndarray], Runner]:
    """Co-simulate: tau(t, runner) -> torques held over each step. Returns t, {output: (steps+1, n)}, runner."""
    r = Runner(path)
    r.initialize(tolerance=tolerance, **params)
    steps = round(stop / h)
    t = np.arange(steps + 1) * h
    rec = {o: [r.vector(o)] for o in outputs}
    for k in range(steps):
        if tau is not None:
            r.set_tau(tau(t[k], r))
        r.step(h)
        for o in outputs:
            rec[o].append(r.vector(o))
    return t, {o: np.array(v) for o, v in rec.items()}, r
