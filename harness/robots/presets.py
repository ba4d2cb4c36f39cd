"""Robot presets: the lecture's worked examples and published arms."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from .robot import Friction, Joint, Link, Robot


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


def puma560() -> Robot:
    """PUMA 560, classic DH, with the dynamic and friction parameters of Armstrong, Khatib and Burdick (1986)
    as collected in P. Corke's Robotics Toolbox (mdl_puma560): link masses, COMs and inertias about the COM;
    motor inertia Jm, gear ratio G, motor viscous friction B and Coulomb friction Tc (+, -).

    Joint-side values: armature = Jm G^2, viscous = B G^2, Coulomb = |G| (|Tc+| + |Tc-|)/2 while sliding and
    static (break-away) = |G| max(|Tc+|, |Tc-|).

    Two adjustments make the published set physically consistent (the core refuses inertias that break the
    triangle inequality): link 1 has only Iyy = 0.35 (about its joint axis) and no mass; we give it
    Ixx = Izz = 0.175 and 1 kg at the origin, on the joint-1 axis, which changes no joint torque. Link 3's
    (Ixx, Iyy, Izz) = (0.066, 0.086, 0.0125) violates Ixx + Izz >= Iyy; we raise Izz to 0.020.
    """
    pi = math.pi
    #         d        a       alpha  mass   com                         I (Ixx Iyy Izz)             Jm      G         B        Tc+       Tc-
    table = [
        (0.0,     0.0,    pi / 2,  1.0,  (0.0, 0.0, 0.0),          (0.175, 0.35, 0.175),        200e-6, -62.6111, 1.48e-3, 0.395,   -0.435),
        (0.0,     0.4318, 0.0,     17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539),        200e-6, 107.815,  0.817e-3, 0.126,  -0.071),
        (0.15005, 0.0203, -pi / 2, 4.8,  (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.020),      200e-6, -53.7063, 1.38e-3, 0.132,   -0.105),
        (0.4318,  0.0,    pi / 2,  0.82, (0.0, 0.019, 0.0),        (1.8e-3, 1.3e-3, 1.8e-3),    33e-6,  76.0364,  71.2e-6, 11.2e-3, -16.9e-3),
        (0.0,     0.0,    -pi / 2, 0.34, (0.0, 0.0, 0.0),          (0.3e-3, 0.4e-3, 0.3e-3),    33e-6,  71.923,   82.6e-6, 9.26e-3, -14.5e-3),
        (0.0,     0.0,    0.0,     0.09, (0.0, 0.0, 0.032),        (0.15e-3, 0.15e-3, 0.04e-3), 33e-6,  76.686,   36.7e-6, 3.96e-3, -10.5e-3),
    ]  # fmt: skip
    qlim = [(-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266)]  # degrees, mdl_puma560
    joints, links = [], []
    for k, (d, a, alpha, m, com, I, Jm, G, B, tcp, tcn) in enumerate(table):
        lower, upper = (math.radians(x) for x in qlim[k])
        joints.append(Joint(
            frame="dh", d=d, a=a, alpha=alpha, armature=Jm * G * G, name=f"joint{k + 1}", lower=lower, upper=upper,
            friction=Friction(viscous=B * G * G, coulomb=abs(G) * (abs(tcp) + abs(tcn)) / 2,
                              static=abs(G) * max(abs(tcp), abs(tcn)), smooth_velocity=1e-2),
        ))  # fmt: skip
        links.append(Link(mass=m, com=com, inertia=(*I, 0.0, 0.0, 0.0)))
    return Robot(
        name="puma560",
        joints=tuple(joints),
        links=tuple(links),
        gravity=(0.0, 0.0, -9.81),
        q0=(0.0, pi / 4, -pi, 0.0, pi / 4, 0.0),  # Corke's "qn", a nominal pose
        source="Armstrong, Khatib, Burdick (1986), 'The explicit dynamic model and inertial parameters of the "
        "PUMA 560 arm', ICRA; values as in P. Corke, Robotics Toolbox, mdl_puma560",
    )


def panda() -> Robot:
    """The Franka Emika Panda arm from example-robot-data's URDF, fingers locked at 0."""
    from .urdf import load_urdf

    path = example_robot_data_path("panda_description/urdf/panda.urdf")
    robot = load_urdf(path, lock={"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}, name="panda")
    return replace(
        robot,
        q0=(0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
        source=f"example-robot-data {path.name} (fingers locked)",
    )


def example_robot_data_path(rel: str) -> Path:
    """A file of the example-robot-data wheel (installed under site-packages/cmeel.prefix)."""
    import site

    for sp in [*site.getsitepackages(), site.getusersitepackages()]:
        cand = Path(sp) / "cmeel.prefix" / "share" / "example-robot-data" / "robots" / rel
        if cand.exists():
            return cand
    raise FileNotFoundError(
        f"example-robot-data is not installed (looked for robots/{rel}): pip install example-robot-data"
    )


PRESETS.update({"puma560": puma560, "panda": panda})
