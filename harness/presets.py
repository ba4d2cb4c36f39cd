"""Robot presets: the lecture's worked examples and published arms."""

from __future__ import annotations

import math
from collections.abc import Callable

from .robot import Joint, Link, Robot


def rr(l1: float = 1.0, l2: float = 1.0, m1: float = 1.0, m2: float = 1.0, g: float = 9.81) -> Robot:
    """The lecture's RR arm: point masses at 1P_C1 = l1 X1, 2P_C2 = l2 X2, gravity -g Y0.

    Craig's modified DH: frame 2 sits at a1 = l1 along X1; the tool frame {3} is at l2 along X2.
    """
    return Robot(
        name="rr",
        joints=(Joint(name="theta1"), Joint(name="theta2", a=l1)),
        links=(Link(mass=m1, com=(l1, 0.0, 0.0)), Link(mass=m2, com=(l2, 0.0, 0.0))),
        gravity=(0.0, -g, 0.0),
        tool_xyz=(l2, 0.0, 0.0),
        source="Lecture 'Manipulator Dynamics', Example: a RR manipulator",
    )


def rp(
    l1: float = 0.5,
    m1: float = 1.0,
    m2: float = 1.0,
    izz1: float = 0.1,
    izz2: float = 0.05,
    g: float = 9.81,
    d0: float = 0.5,
) -> Robot:
    """The lecture's RP arm: a revolute joint, then a prismatic joint along the arm.

    Link 1's COM is at l1 along the arm, link 2's at the prismatic joint variable d2.
    MDH: theta1 has offset -pi/2 so that the arm points along (cos q1, sin q1);
    alpha1 = -pi/2 turns z2 along the arm. Gravity is -g Y0, so that
    u = (m1 l1 + m2 d2) g sin(q1) as in the lecture. Izz1, Izz2 are the inertias
    about axes parallel to joint 1 (z1; in frame 2 that is -y2).
    """
    return Robot(
        name="rp",
        joints=(
            Joint(name="theta1", theta=-math.pi / 2),
            Joint(name="d2", type="prismatic", alpha=-math.pi / 2),
        ),
        links=(
            Link(mass=m1, com=(0.0, l1, 0.0), inertia=(izz1, izz1, izz1, 0.0, 0.0, 0.0)),
            Link(mass=m2, com=(0.0, 0.0, 0.0), inertia=(izz2, izz2, izz2, 0.0, 0.0, 0.0)),
        ),
        gravity=(0.0, -g, 0.0),
        q0=(0.0, d0),
        source="Lecture 'Manipulator Dynamics', Example: an RP manipulator",
    )


PRESETS: dict[str, Callable[[], Robot]] = {"rr": rr, "rp": rp}


def preset(name: str) -> Robot:
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(f"unknown robot preset {name!r}; known: {', '.join(sorted(PRESETS))}") from None
