"""The FMU through FMPy (1 ms steps) against independent integrations: Pinocchio's ABA with
scipy's solve_ivp (rtol 1e-11), and for the lecture's arms their closed-form equations of motion.
q at t = 2 s agrees to 1e-6."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from harness.fmu.runner import Runner
from harness.robots.presets import panda, puma560, rp, rr
from harness.robots.robot import Friction, Robot
from harness.robots.urdf import load_urdf
from tests.conftest import PANDA_LOCK, panda_urdf
from tests.fmu_fixtures import simulate
from tests.lecture import rp_mvg, rr_mvg
from tests.pin_ref import pin_model_from_dh, pin_model_from_urdf

FRICTION = Friction(viscous=0.5, coulomb=0.2, static=0.3, stribeck_velocity=0.05, smooth_velocity=0.01)
STOP, H = 2.0, 1e-3


def smooth_friction(f: Friction, qd: np.ndarray) -> np.ndarray:
    level = f.coulomb + (f.static - f.coulomb) * np.exp(-((qd / f.stribeck_velocity) ** 2))
    return f.viscous * qd + np.tanh(qd / f.smooth_velocity) * level


def pin_reference(model: pin.Model, q0: np.ndarray, tau: np.ndarray, friction: Friction | None) -> np.ndarray:
    data = model.createData()
    n = model.nv

    def f(_t: float, x: np.ndarray) -> np.ndarray:
        q, qd = x[:n], x[n:]
        tf = smooth_friction(friction, qd) if friction else 0.0
        return np.concatenate([qd, pin.aba(model, data, q, qd, tau - tf)])

    sol = solve_ivp(f, (0, STOP), np.concatenate([q0, np.zeros(n)]), method="DOP853", rtol=1e-11, atol=1e-12)
    assert sol.success
    return sol.y[:n, -1]


def fmu_final_q(
    fmus, robot: Robot, tau: np.ndarray, friction: bool, version: int = 2, integrator: str = "bdf"
) -> np.ndarray:
    params = {"friction_model": "smooth" if friction else "none", "integrator": integrator}
    _, out, r = simulate(
        fmus.get(robot, version, key=f"{robot.name}-ref"), STOP, H, tau=lambda t, r: tau, tolerance=1e-10, **params
    )
    r.close()
    return out["q"][-1]


def check(fmus, robot: Robot, model: pin.Model, friction: bool, version: int = 2) -> None:
    q0 = np.array(robot.q0) if robot.q0 else np.zeros(robot.n)
    data = model.createData()
    tau = pin.computeGeneralizedGravity(model, data, q0) + 0.5  # near gravity compensation: a slow, smooth motion
    ref = pin_reference(model, q0, tau, FRICTION if friction else None)
    # Pinocchio's ABA has no stops and no effort limits: the FMU's arm has none either
    got = fmu_final_q(fmus, robot.without_limits().with_friction(FRICTION), tau, friction, version)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-6)
    assert np.abs(got - q0).max() > 1e-2  # it did move


@pytest.mark.parametrize("version", [2, 3])
def test_panda_against_pinocchio(fmus, version):
    check(fmus, panda(), pin_model_from_urdf(str(panda_urdf()), PANDA_LOCK), friction=True, version=version)


@pytest.mark.parametrize("friction", [False, True])
def test_puma560_against_pinocchio(fmus, friction):
    robot = puma560()
    model, _ = pin_model_from_dh(robot)
    check(fmus, robot, model, friction)


TEST_URDF = """<robot name="testarm">
  <link name="world"/>
  <link name="base"><inertial><mass value="2"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="fix" type="fixed"><parent link="world"/><child link="base"/><origin xyz="0 0 0.1"/></joint>
  <link name="l1"><inertial><origin xyz="0.05 0 0.1" rpy="0.1 0.2 0.3"/><mass value="1.5"/>
    <inertia ixx="0.02" iyy="0.03" izz="0.015" ixy="0.001" ixz="0" iyz="0.002"/></inertial></link>
  <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.2" rpy="0 0 0.5"/><axis xyz="0 0 1"/><dynamics damping="0.3" friction="0.1"/></joint>
  <link name="l2"><inertial><origin xyz="0 0.1 0"/><mass value="1.0"/>
    <inertia ixx="0.01" iyy="0.008" izz="0.012" ixy="0" ixz="0.001" iyz="0"/></inertial></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.1 0 0.3" rpy="1.2 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <link name="l3"><inertial><origin xyz="0 0 0.05"/><mass value="0.5"/>
    <inertia ixx="0.002" iyy="0.002" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 0.2 0" rpy="0 0.4 0"/><axis xyz="0.6 0 0.8"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="tool"><inertial><origin xyz="0 0 0.02"/><mass value="0.3"/>
    <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tj" type="fixed"><parent link="l3"/><child link="tool"/><origin xyz="0 0 0.1" rpy="0 0 1"/></joint>
</robot>"""


def test_urdf_made_in_the_test_against_pinocchio(fmus, tmp_path):
    robot = load_urdf(TEST_URDF)
    # <dynamics damping friction> map to viscous and Coulomb
    assert robot.joints[0].friction.viscous == 0.3 and robot.joints[0].friction.coulomb == 0.1
    robot = replace(robot, q0=(0.3, -0.4, 0.1))
    # Pinocchio parametrizes a continuous joint by (cos, sin): its reference uses a revolute joint instead
    pin_urdf = TEST_URDF.replace('type="continuous"', 'type="revolute"').replace(
        '<axis xyz="0 0 1"/><dynamics',
        '<axis xyz="0 0 1"/><limit lower="-10" upper="10" effort="1" velocity="1"/><dynamics',
    )
    check(fmus, robot, pin.buildModelFromXML(pin_urdf), friction=True)


def lecture_reference(robot: Robot, tau: np.ndarray, eom) -> np.ndarray:
    q0 = np.array(robot.q0) if robot.q0 else np.zeros(2)

    def f(_t: float, x: np.ndarray) -> np.ndarray:
        M, V, G = eom(x[:2], x[2:])
        return np.concatenate([x[2:], np.linalg.solve(M, tau - V - G)])

    sol = solve_ivp(f, (0, STOP), np.concatenate([q0, np.zeros(2)]), method="DOP853", rtol=1e-11, atol=1e-12)
    return sol.y[:2, -1]


@pytest.mark.parametrize(("version", "integrator"), [(2, "bdf"), (3, "bdf"), (2, "adams")])
def test_rr_against_the_lecture_equations(fmus, version, integrator):
    l1, l2, m1, m2, g = 1.0, 1.0, 1.0, 1.0, 9.81
    tau = np.array([3.0, -1.0])

    def eom(q, qd):
        return rr_mvg(q, qd, l1, l2, m1, m2, g)

    robot = rr(l1, l2, m1, m2, g)
    np.testing.assert_allclose(
        fmu_final_q(fmus, robot, tau, False, version, integrator), lecture_reference(robot, tau, eom), rtol=0, atol=1e-6
    )


def test_rp_against_the_lecture_equations(fmus):
    l1, m1, m2, izz1, izz2, g = 0.5, 1.0, 1.0, 0.1, 0.05, 9.81
    tau = np.array([6.0, 9.0])

    def eom(q, qd):
        return rp_mvg(q, qd, l1, m1, m2, izz1, izz2, g)

    robot = rp(l1, m1, m2, izz1, izz2, g)
    np.testing.assert_allclose(
        fmu_final_q(fmus, robot, tau, False), lecture_reference(robot, tau, eom), rtol=0, atol=1e-6
    )


def test_input_derivatives_make_the_coupling_second_order(fmus):
    """tau = A sin(w t) sent at communication points. Held over each step (zero-order hold) the
    error in q against the continuous-torque solution (solve_ivp, rtol 1e-11) is O(h); with the
    derivative A w cos(w t) also sent (fmi2SetRealInputDerivatives, linear extrapolation) it is
    O(h^2): halving h halves the first and quarters the second."""
    robot = replace(rr(), name="rr_inputs")
    m1, m2, l1, l2, g = 1.0, 1.0, 1.0, 1.0, 9.81
    amp, w, stop = np.array([3.0, 1.5]), 3.0, 1.0

    def f(t: float, x: np.ndarray) -> np.ndarray:
        q, qd = x[:2], x[2:]
        M, V, G = rr_mvg(q, qd, l1, l2, m1, m2, g)
        return np.concatenate([qd, np.linalg.solve(M, amp * np.sin(w * t) - V - G)])

    ref = solve_ivp(f, (0, stop), np.zeros(4), method="DOP853", rtol=1e-11, atol=1e-12).y[:2, -1]
    path = fmus.get(robot, 2, key="rr-inputs")

    def error(h: float, derivatives: bool) -> float:
        r = Runner(path)
        r.initialize(tolerance=1e-10, friction_model="none")
        for k in range(round(stop / h)):
            t = k * h
            r.set_tau(amp * np.sin(w * t))
            if derivatives:
                r.set_tau_derivatives(amp * w * np.cos(w * t))
            r.step(h)
        q = r.vector("q")
        r.close()
        return float(np.abs(q - ref).max())

    zoh = [error(h, False) for h in (0.02, 0.01)]
    foh = [error(h, True) for h in (0.02, 0.01)]
    assert 1.7 < zoh[0] / zoh[1] < 2.4  # first order
    assert 3.4 < foh[0] / foh[1] < 4.6  # second order
    assert foh[1] < zoh[1] / 20
