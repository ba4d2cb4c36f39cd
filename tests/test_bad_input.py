"""Bad input gets a clear error naming the problem, never a crash or a NaN."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from harness import CoreError, Dynamics, Friction
from harness.robots.presets import rr
from harness.robots.robot import Joint, Link, Robot
from harness.robots.urdf import URDFError, load_urdf


def with_link(robot: Robot, i: int, **kw: object) -> Robot:
    links = list(robot.links)
    links[i] = replace(links[i], **kw)  # type: ignore[arg-type]
    return replace(robot, links=tuple(links))


def with_joint(robot: Robot, i: int, **kw: object) -> Robot:
    joints = list(robot.joints)
    joints[i] = replace(joints[i], **kw)  # type: ignore[arg-type]
    return replace(robot, joints=tuple(joints))


@pytest.mark.parametrize("mass", [0.0, -1.0])
def test_non_positive_mass(mass):
    with pytest.raises(CoreError, match=r"link\[2\]\.mass = .*must be > 0"):
        Dynamics(with_link(rr(), 1, mass=mass))


def test_inertia_not_positive_semidefinite():
    with pytest.raises(CoreError, match=r"link\[1\]\.inertia is not positive semi-definite"):
        Dynamics(with_link(rr(), 0, inertia=(1.0, 1.0, -0.5, 0.0, 0.0, 0.0)))
    with pytest.raises(CoreError, match="not positive semi-definite"):
        Dynamics(with_link(rr(), 0, inertia=(1.0, 1.0, 1.0, 2.0, 0.0, 0.0)))


def test_inertia_breaks_triangle_inequality():
    with pytest.raises(CoreError, match=r"link\[2\]\.inertia breaks the triangle inequality"):
        Dynamics(with_link(rr(), 1, inertia=(0.1, 0.1, 0.5, 0.0, 0.0, 0.0)))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_nan_or_inf_in_any_field(bad):
    base = rr()
    cases = {
        r"link\[1\]\.mass": lambda: with_link(base, 0, mass=bad),
        r"link\[2\]\.com\[3\]": lambda: with_link(base, 1, com=(0.0, 0.0, bad)),
        r"link\[1\]\.inertia\[4\]": lambda: with_link(base, 0, inertia=(0.0, 0.0, 0.0, bad, 0.0, 0.0)),
        r"joint\[2\]\.a": lambda: with_joint(base, 1, a=bad),
        r"joint\[1\]\.theta": lambda: with_joint(base, 0, theta=bad),
        r"joint\[1\]\.armature": lambda: with_joint(base, 0, armature=bad),
        r"joint\[2\]\.viscous": lambda: with_joint(base, 1, friction=Friction(viscous=bad)),
        r"joint\[2\]\.xyz": lambda: with_joint(base, 1, xyz=(bad, 0.0, 0.0)),
        "gravity": lambda: replace(base, gravity=(0.0, bad, 0.0)),
        "tool": lambda: replace(base, tool_xyz=(bad, 0.0, 0.0)),
        "payload_mass": lambda: replace(base, payload_mass=bad),
    }
    for pattern, make in cases.items():
        # the Robot refuses it (naming it as the FMU's variable), and the core would too
        with pytest.raises((ValueError, CoreError), match=pattern):
            Dynamics(make())


@pytest.mark.parametrize("name", ["q", "qd", "tau"])
def test_nan_state_is_refused(name):
    dyn = Dynamics(rr())
    args = {"q": np.zeros(2), "qd": np.zeros(2), "tau": np.zeros(2)}
    args[name] = np.array([0.0, np.nan])
    with pytest.raises(CoreError, match=rf"{name}\[2\] is not finite"):
        dyn.aba(args["q"], args["qd"], args["tau"])
    with pytest.raises(CoreError, match=rf"{name}\[2\] is not finite"):
        dyn.fd_cholesky(args["q"], args["qd"], args["tau"])


def test_zero_axis():
    robot = Robot(name="z", joints=(Joint(frame="urdf", axis=(0.0, 0.0, 0.0)),), links=(Link(),))
    with pytest.raises(CoreError, match=r"joint\[1\]\.axis is the zero vector"):
        Dynamics(robot)
    urdf = """<robot name="z"><link name="a"/><link name="b"><inertial><mass value="1"/>
      <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/></joint></robot>"""
    with pytest.raises(URDFError, match="zero axis"):
        load_urdf(urdf)


@pytest.mark.parametrize("n", [0, 257])
def test_n_out_of_range(n):
    robot = Robot.__new__(Robot)
    object.__setattr__(robot, "joints", tuple(Joint() for _ in range(n)))
    object.__setattr__(robot, "links", tuple(Link() for _ in range(n)))
    with pytest.raises(CoreError, match=rf"n = {n} is out of range 1\.\.256"):
        Dynamics(robot)


def test_friction_parameters():
    with pytest.raises(CoreError, match=r"joint\[1\]\.static = 0\.5 is below joint\[1\]\.coulomb = 1"):
        Dynamics(with_joint(rr(), 0, friction=Friction(coulomb=1.0, static=0.5)))
    with pytest.raises(CoreError, match=r"joint\[2\]\.viscous = -1: must be >= 0"):
        Dynamics(with_joint(rr(), 1, friction=Friction(viscous=-1.0)))
    with pytest.raises(CoreError, match=r"smooth_velocity = 0: must be > 0"):
        Dynamics(with_joint(rr(), 1, friction=Friction(smooth_velocity=0.0)))


def test_singular_jacobian_for_Mx():
    dyn = Dynamics(rr())
    with pytest.raises(CoreError, match="Jacobian is singular"):
        dyn.cartesian([0.0, 0.0], [0.0, 0.0], ("vx", "vy"), local=True)
    # near-singular: the condition number is reported rather than garbage returned
    with pytest.raises(CoreError, match="condition number"):
        dyn.cartesian([0.0, 1e-14], [0.0, 0.0], ("vx", "vy"), local=True)


def test_urdf_refusals():
    floating = """<robot name="f"><link name="w"/><link name="b"/>
      <joint name="fj" type="floating"><parent link="w"/><child link="b"/></joint></robot>"""
    with pytest.raises(URDFError, match="floating"):
        load_urdf(floating)
    mimic = """<robot name="m"><link name="a"/><link name="b"><inertial><mass value="1"/>
      <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <link name="c"><inertial><mass value="1"/>
      <inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
      <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
      <joint name="j2" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
        <mimic joint="j1"/></joint></robot>"""
    with pytest.raises(URDFError, match="mimic"):
        load_urdf(mimic)
    with pytest.raises(URDFError, match="not valid XML"):
        load_urdf("<robot><link></robot>")
