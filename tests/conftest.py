"""Shared fixtures: random robots and states, and the robots that example-robot-data ships."""

from __future__ import annotations

import math
import site
from pathlib import Path

import numpy as np
import pytest

from harness.robots.robot import Friction, Joint, Link, Robot


def example_robot_data_dir() -> Path:
    """The robots/ folder that the example-robot-data wheel installs under cmeel.prefix."""
    for sp in [*site.getsitepackages(), site.getusersitepackages()]:
        cand = Path(sp) / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if cand.is_dir():
            return cand
    pytest.skip("example-robot-data is not installed")
    raise AssertionError  # unreachable


def panda_urdf() -> Path:
    return example_robot_data_dir() / "panda_description" / "urdf" / "panda.urdf"


def ur5_urdf() -> Path:
    return example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"


PANDA_LOCK = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}


def random_inertia(rng: np.random.Generator, mass: float) -> tuple[float, ...]:
    """Inertia of a random box (so physical: PSD, triangle inequality), randomly rotated."""
    a, b, c = rng.uniform(0.05, 0.5, 3)
    D = np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * mass / 12.0
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    I = Q @ D @ Q.T
    return (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])


def random_chain(rng: np.random.Generator, n: int, frame: str = "mixed", armature: bool = True) -> Robot:
    """A random serial chain of mixed revolute and prismatic joints in DH and/or MDH form."""
    joints, links = [], []
    for i in range(n):
        kind = frame if frame != "mixed" else ("dh" if rng.random() < 0.5 else "mdh")
        joints.append(
            Joint(
                type="prismatic" if rng.random() < 0.3 else "revolute",
                frame=kind,  # type: ignore[arg-type]
                a=float(rng.uniform(-0.5, 0.5)),
                alpha=float(rng.uniform(-math.pi, math.pi)),
                d=float(rng.uniform(-0.3, 0.3)),
                theta=float(rng.uniform(-math.pi, math.pi)),
                armature=float(rng.uniform(0, 0.1)) if armature else 0.0,
                name=f"j{i + 1}",
            )
        )
        m = float(rng.uniform(0.2, 3.0))
        links.append(Link(mass=m, com=tuple(rng.uniform(-0.2, 0.2, 3)), inertia=random_inertia(rng, m)))
    g = rng.normal(size=3)
    return Robot(
        name=f"random{n}",
        joints=tuple(joints),
        links=tuple(links),
        gravity=tuple(9.81 * g / np.linalg.norm(g)),
        tool_xyz=tuple(rng.uniform(-0.2, 0.2, 3)),
        tool_rpy=tuple(rng.uniform(-1, 1, 3)),
    )


def with_random_friction(rng: np.random.Generator, robot: Robot) -> Robot:
    fr = []
    for _ in range(robot.n):
        c = float(rng.uniform(0.1, 2.0))
        fr.append(
            Friction(
                viscous=float(rng.uniform(0, 1)),
                coulomb=c,
                static=c * float(rng.uniform(1.0, 2.0)),
                stribeck_velocity=float(rng.uniform(0.01, 0.2)),
                smooth_velocity=float(rng.uniform(1e-3, 1e-2)),
            )
        )
    return robot.with_friction(fr)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


from tests.fmu_fixtures import fmus  # noqa: E402, F401  (the session's FMU builds, a fixture)
