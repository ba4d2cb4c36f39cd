"""Robot description: the parameters the C core and the FMU take.

A robot is a serial chain of joints. Joint i carries the frame convention that
places link frame i relative to link frame i-1 (classic DH, Craig's modified DH
or a URDF origin + axis), its rotor inertia and its friction; link i carries
mass, centre of mass and the inertia tensor about the centre of mass, both in
link frame i.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Literal

JointType = Literal["revolute", "prismatic"]
FrameKind = Literal["dh", "mdh", "urdf"]

Vec3 = tuple[float, float, float]


MAX_JOINTS = 256  # the core's MANIP_MAX_DOF
TEXT_FIELDS = ("name", "type", "frame", "source", "urdf")


@dataclass(frozen=True)
class Friction:
    """tau_f = viscous*qd + sgn(qd)*(coulomb + (static - coulomb)*exp(-(qd/vs)^2))."""

    viscous: float = 0.0
    coulomb: float = 0.0
    static: float = 0.0
    stribeck_velocity: float = 0.0
    smooth_velocity: float = 1e-3


@dataclass(frozen=True)
class Joint:
    type: JointType = "revolute"
    frame: FrameKind = "mdh"
    # DH / MDH constants (for MDH, a and alpha are Craig's a_{i-1}, alpha_{i-1})
    a: float = 0.0
    alpha: float = 0.0
    d: float = 0.0
    theta: float = 0.0
    # URDF joint origin and axis
    xyz: Vec3 = (0.0, 0.0, 0.0)
    rpy: Vec3 = (0.0, 0.0, 0.0)
    axis: Vec3 = (0.0, 0.0, 1.0)
    armature: float = 0.0
    friction: Friction = field(default_factory=Friction)
    name: str = ""
    # hard stops (-inf / +inf: none), restitution e in [0, 1] at them, and the actuator's effort limit
    # (|tau| is clipped to it; 0 or +inf: none)
    lower: float = -math.inf
    upper: float = math.inf
    restitution: float = 0.0
    effort_limit: float = math.inf


@dataclass(frozen=True)
class Link:
    mass: float = 1.0
    com: Vec3 = (0.0, 0.0, 0.0)
    # Ixx Iyy Izz Ixy Ixz Iyz about the COM, link axes (URDF sign convention)
    inertia: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    name: str = ""


@dataclass(frozen=True)
class Robot:
    name: str
    joints: tuple[Joint, ...]
    links: tuple[Link, ...]
    gravity: Vec3 = (0.0, 0.0, -9.81)
    tool_xyz: Vec3 = (0.0, 0.0, 0.0)
    tool_rpy: Vec3 = (0.0, 0.0, 0.0)
    payload_mass: float = 0.0
    payload_com: Vec3 = (0.0, 0.0, 0.0)
    q0: tuple[float, ...] = ()
    source: str = ""  # where the parameters come from (citation or file)
    urdf: str = ""  # URDF text, when the robot came from one

    def __post_init__(self) -> None:
        if len(self.joints) != len(self.links):
            raise ValueError(f"{self.name}: {len(self.joints)} joints but {len(self.links)} links")
        if not 1 <= len(self.joints) <= MAX_JOINTS:
            raise ValueError(f"{self.name}: {len(self.joints)} joints: the model takes 1 to {MAX_JOINTS}")
        if self.q0 and len(self.q0) != len(self.joints):
            raise ValueError(f"{self.name}: q0 has {len(self.q0)} entries for {len(self.joints)} joints")
        bad = next(_not_finite(self), None)
        if bad:
            raise ValueError(f"{self.name}: {bad[0]} = {bad[1]!r}: must be a finite number")
        q0 = self.start_q
        for i, j in enumerate(self.joints, start=1):
            if not j.lower <= j.upper or j.lower == math.inf or j.upper == -math.inf:  # NaN fails too
                raise ValueError(f"{self.name}: joint[{i}].lower = {j.lower} > joint[{i}].upper = {j.upper}")
            if not 0.0 <= j.restitution <= 1.0:
                raise ValueError(f"{self.name}: joint[{i}].restitution = {j.restitution}: must be in [0, 1]")
            if not j.effort_limit >= 0.0:
                raise ValueError(f"{self.name}: joint[{i}].effort_limit = {j.effort_limit}: must be >= 0")
            if not j.lower <= q0[i - 1] <= j.upper:
                raise ValueError(
                    f"{self.name}: q0[{i}] = {q0[i - 1]} is outside [joint[{i}].lower, joint[{i}].upper]"
                    f" = [{j.lower}, {j.upper}]"
                )

    @property
    def n(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name or f"joint{i + 1}" for i, j in enumerate(self.joints)]

    @property
    def start_q(self) -> tuple[float, ...]:
        """q0, or where none is given 0 moved into each joint's range (the nearer stop)."""
        return self.q0 or tuple(min(max(0.0, j.lower), j.upper) for j in self.joints)

    @property
    def has_stops(self) -> bool:
        return any(math.isfinite(j.lower) or math.isfinite(j.upper) for j in self.joints)

    @property
    def has_limits(self) -> bool:
        return any(math.isfinite(j.lower) or math.isfinite(j.upper) or 0.0 < j.effort_limit < math.inf
                   for j in self.joints)  # fmt: skip

    def without_limits(self) -> Robot:
        """The same arm with no stops and no effort limit (as Pinocchio's and the Robotics Toolbox's dynamics)."""
        free = {"lower": -math.inf, "upper": math.inf, "effort_limit": math.inf}
        return replace(self, joints=tuple(replace(j, **free) for j in self.joints))  # type: ignore[arg-type]

    def with_friction(self, friction: Friction | list[Friction]) -> Robot:
        fr = friction if isinstance(friction, list) else [friction] * self.n
        return replace(self, joints=tuple(replace(j, friction=f) for j, f in zip(self.joints, fr, strict=True)))


def _not_finite(robot: Robot):  # type: ignore[no-untyped-def]
    """(what, value) of every parameter that is not a finite number (joint limits may be infinite)."""
    def scalars(prefix: str, obj: object, skip: tuple[str, ...] = ()):  # type: ignore[no-untyped-def]
        for f in fields(obj):  # type: ignore[arg-type]
            v = getattr(obj, f.name)
            if f.name in skip or f.name in TEXT_FIELDS:
                continue
            if isinstance(v, Friction):  # named as the FMU's variables: joint[2].viscous
                yield from scalars(prefix, v)
            elif isinstance(v, tuple):
                yield from ((f"{prefix}{f.name}[{k + 1}]", x) for k, x in enumerate(v))
            else:
                yield f"{prefix}{f.name}", v

    items = [*scalars("", robot, ("joints", "links"))]
    for i, (j, ln) in enumerate(zip(robot.joints, robot.links, strict=True), start=1):
        items += scalars(f"joint[{i}].", j, ("lower", "upper", "effort_limit"))
        items += scalars(f"link[{i}].", ln)
    for what, v in items:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            yield what, v

