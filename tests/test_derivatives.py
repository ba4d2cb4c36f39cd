"""The core's analytic derivatives (fmu_src/core/rnea_derivatives.c, fd_derivatives.c) against Pinocchio's
computeRNEADerivatives / computeABADerivatives (1e-9 of the largest entry) on example-robot-data's Panda and
UR5, the PUMA 560 and random DH, MDH and URDF chains with prismatic joints up to n = 20; and, with friction,
stuck joints, joints on a stop and a tool wrench (which Pinocchio's rigid-body derivatives do not have),
against central differences of the core's own forward dynamics (1e-6)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from harness import Dynamics
from harness.robots.presets import puma560
from harness.robots.urdf import load_urdf
from tests.conftest import PANDA_LOCK, panda_urdf, random_chain, random_inertia, ur5_urdf, with_random_friction
from tests.pin_ref import pin_model_from_dh, pin_model_from_urdf

TOL_PIN, TOL_FD = 1e-9, 1e-6


def rel(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.max(np.abs(got - want))) / max(1.0, float(np.max(np.abs(want))))


def random_urdf(rng: np.random.Generator, n: int, path: Path) -> Path:
    """A serial URDF chain: random joint origins (xyz, rpy), random unit axes, revolute and prismatic."""
    links = ['<link name="base"/>']
    joints = []
    for i in range(n):
        m = float(rng.uniform(0.2, 3.0))
        ixx, iyy, izz, ixy, ixz, iyz = (repr(float(v)) for v in random_inertia(rng, m))
        com = " ".join(f"{v:.6f}" for v in rng.uniform(-0.2, 0.2, 3))
        links.append(
            f'<link name="l{i + 1}"><inertial><origin xyz="{com}" rpy="0 0 0"/><mass value="{m:.6f}"/>'
            f'<inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="{ixz}" iyz="{iyz}"/>'
            "</inertial></link>"
        )
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        kind = "prismatic" if rng.random() < 0.3 else "revolute"
        xyz = " ".join(f"{v:.6f}" for v in rng.uniform(-0.4, 0.4, 3))
        rpy = " ".join(f"{v:.6f}" for v in rng.uniform(-math.pi, math.pi, 3))
        joints.append(
            f'<joint name="j{i + 1}" type="{kind}"><parent link="{"base" if i == 0 else f"l{i}"}"/>'
            f'<child link="l{i + 1}"/><origin xyz="{xyz}" rpy="{rpy}"/>'
            f'<axis xyz="{" ".join(repr(float(v)) for v in axis)}"/>'
            '<limit lower="-1e6" upper="1e6" effort="0" velocity="10"/></joint>'
        )
    path.write_text(f'<robot name="random{n}">{"".join(links)}{"".join(joints)}</robot>')
    return path


def pin_derivatives(model: pin.Model, q, qd, qdd, tau):  # type: ignore[no-untyped-def]
    data = model.createData()
    pin.computeRNEADerivatives(model, data, q, qd, qdd)
    rnea = (data.dtau_dq.copy(), data.dtau_dv.copy())
    data = model.createData()
    pin.computeABADerivatives(model, data, q, qd, tau)
    Minv = np.triu(data.Minv) + np.triu(data.Minv, 1).T
    return rnea, (data.ddq_dq.copy(), data.ddq_dv.copy(), Minv)


def compare_with_pinocchio(dyn: Dynamics, model: pin.Model, rng: np.random.Generator, states: int = 3) -> None:
    n = dyn.n
    for _ in range(states):
        q, qd, qdd, tau = rng.uniform(-1.5, 1.5, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n), rng.uniform(-5, 5, n)
        (dq_ref, dqd_ref), (ddq_dq_ref, ddq_dqd_ref, Minv_ref) = pin_derivatives(model, q, qd, qdd, tau)
        dq, dqd = dyn.rnea_derivatives(q, qd, qdd)
        assert rel(dq, dq_ref) < TOL_PIN, ("dtau/dq", rel(dq, dq_ref))
        assert rel(dqd, dqd_ref) < TOL_PIN, ("dtau/dqd", rel(dqd, dqd_ref))
        qdd_fd, a, b, c, _ = dyn.fd_derivatives(q, qd, tau)
        assert rel(qdd_fd, dyn.aba(q, qd, tau)) < TOL_PIN
        for name, got, want in (("dqdd/dq", a, ddq_dq_ref), ("dqdd/dqd", b, ddq_dqd_ref), ("dqdd/dtau", c, Minv_ref)):
            assert rel(got, want) < TOL_PIN, (name, rel(got, want))


def test_panda_and_ur5_against_pinocchio(rng):
    compare_with_pinocchio(Dynamics(load_urdf(panda_urdf(), lock=PANDA_LOCK)),
                           pin_model_from_urdf(str(panda_urdf()), PANDA_LOCK), rng)  # fmt: skip
    compare_with_pinocchio(Dynamics(load_urdf(ur5_urdf())), pin_model_from_urdf(str(ur5_urdf())), rng)


def test_puma560_against_pinocchio(rng):
    robot = puma560()
    compare_with_pinocchio(Dynamics(robot), pin_model_from_dh(robot)[0], rng)


@pytest.mark.parametrize("n", [1, 2, 5, 7, 12, 20])
@pytest.mark.parametrize("frame", ["dh", "mdh", "mixed"])
def test_random_dh_chains_against_pinocchio(rng, n, frame):
    robot = random_chain(rng, n, frame)
    compare_with_pinocchio(Dynamics(robot), pin_model_from_dh(robot)[0], rng, states=2)


@pytest.mark.parametrize("n", [3, 8, 20])
def test_random_urdf_chains_against_pinocchio(rng, tmp_path, n):
    path = random_urdf(rng, n, tmp_path / f"r{n}.urdf")
    robot = load_urdf(path)
    assert robot.n == n
    compare_with_pinocchio(Dynamics(robot), pin_model_from_urdf(str(path)), rng, states=2)


def central(f, x: np.ndarray, h: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))])


@pytest.mark.parametrize("friction", ["none", "smooth", "stick_slip"])
@pytest.mark.parametrize("robot_name", ["panda", "puma560", "chain20"])
def test_forward_dynamics_derivatives_with_friction_locked_joints_and_a_wrench(rng, friction, robot_name):
    """Smooth friction (viscous + tanh, Stribeck), stick-slip sliding modes (the Coulomb sign of each
    mode), two joints stuck and one on a stop (their rows exactly 0, and their qdd), and a tool wrench J^T w:
    against central differences of the same forward dynamics."""
    if robot_name == "panda":
        robot = load_urdf(panda_urdf(), lock=PANDA_LOCK)
    elif robot_name == "puma560":
        robot = puma560()
    else:
        robot = random_chain(rng, 20)
    robot = with_random_friction(rng, robot)
    dyn, n = Dynamics(robot), robot.n
    q, qd, tau, w = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-5, 5, n), rng.uniform(-3, 3, 6)
    stuck, at_limit = np.zeros(n, dtype=np.intc), np.zeros(n, dtype=np.intc)
    if friction == "stick_slip":
        stuck[[1, n - 2]] = 1
        at_limit[n // 2] = 1
        qd[stuck == 1] = 0.0
        qd[at_limit != 0] = 0.0
    direction = np.where(qd >= 0, 1.0, -1.0)

    def fd(q_=q, qd_=qd, tau_=tau, w_=w) -> np.ndarray:  # type: ignore[no-untyped-def]
        return dyn.fd_derivatives(q_, qd_, tau_, w_, friction, stuck, at_limit, direction)[0]

    qdd, a, b, c, d = dyn.fd_derivatives(q, qd, tau, w, friction, stuck, at_limit, direction)
    refs = {
        "dqdd/dq": (a, central(lambda x: fd(q_=x), q)),
        "dqdd/dqd": (b, central(lambda x: fd(qd_=x), qd)),
        "dqdd/dtau": (c, central(lambda x: fd(tau_=x), tau)),
        "dqdd/dw": (d, central(lambda x: fd(w_=x), w)),
    }
    for name, (got, want) in refs.items():
        assert rel(got, want) < TOL_FD, (name, rel(got, want))
    locked = (stuck == 1) | (at_limit != 0)
    for got, _ in refs.values():
        assert np.all(got[locked] == 0.0)
    assert np.all(qdd[locked] == 0.0)
    if friction == "none":  # no friction and no wrench: dqdd/dtau is M^-1 exactly as Pinocchio's
        assert rel(c @ dyn.mass_matrix(q), np.eye(n)) < TOL_PIN


def test_wrench_torque_derivative_and_bad_input(rng):
    robot = random_chain(rng, 7)
    dyn = Dynamics(robot)
    q, w = rng.uniform(-1, 1, 7), rng.uniform(-2, 2, 6)
    d = dyn.wrench_torque_derivative(q, w)
    assert rel(d, central(lambda x: dyn.jacobian(x).T @ w, q)) < TOL_FD
    from harness.core import CoreError

    with pytest.raises(CoreError, match="q"):
        dyn.rnea_derivatives(np.full(7, np.nan), np.zeros(7), np.zeros(7))
    with pytest.raises(CoreError, match="wrench"):
        dyn.fd_derivatives(q, np.zeros(7), np.zeros(7), np.array([0, 0, np.inf, 0, 0, 0]))
