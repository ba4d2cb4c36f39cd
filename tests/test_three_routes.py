"""Newton-Euler (ours) vs the thesis' Lagrangian trace formula (ours, independent code)
vs Pinocchio, on example-robot-data's Panda (fingers locked) and UR5 and on random DH/MDH
chains of mixed revolute and prismatic joints up to n = 20. tau, M, G, V and qdd to 1e-9."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from harness import Dynamics
from harness.robots.urdf import load_urdf
from tests.conftest import PANDA_LOCK, panda_urdf, random_chain, ur5_urdf
from tests.pin_ref import pin_model_from_dh, pin_model_from_urdf, reference

TOL = 1e-9


def assert_close(name: str, got: np.ndarray, want: np.ndarray) -> None:
    scale = max(1.0, float(np.max(np.abs(want))))
    err = float(np.max(np.abs(got - want))) / scale
    assert err < TOL, f"{name}: relative error {err:.3e}"


def compare(dyn: Dynamics, model: pin.Model, rng: np.random.Generator, states: int = 5) -> None:
    n = dyn.n
    for _ in range(states):
        q, qd, qdd, tau = rng.uniform(-1.5, 1.5, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n), rng.uniform(-5, 5, n)
        ref = reference(model, q, qd, qdd, tau)
        D, Dijk, g = dyn.lagrange(q)
        h = np.einsum("ijk,j,k->i", Dijk, qd, qd)
        # Newton-Euler vs Pinocchio
        assert_close("tau (NE vs pin)", dyn.rnea(q, qd, qdd), ref["tau"])
        assert_close("M (CRBA vs pin)", dyn.mass_matrix(q), ref["M"])
        assert_close("G (NE vs pin)", dyn.gravity(q), ref["G"])
        assert_close("V (NE vs pin)", dyn.coriolis(q, qd), ref["V"])
        assert_close("qdd (ABA vs pin)", dyn.aba(q, qd, tau), ref["qdd"])
        assert_close("qdd (Cholesky vs pin)", dyn.fd_cholesky(q, qd, tau), ref["qdd"])
        # Lagrange trace formula vs both
        assert_close("D (trace vs pin)", D, ref["M"])
        assert_close("g (trace vs pin)", g, ref["G"])
        assert_close("h (trace vs NE)", h, dyn.coriolis(q, qd))
        assert_close("tau (trace vs pin)", D @ qdd + h + g, ref["tau"])


def test_panda_urdf(rng):
    robot = load_urdf(panda_urdf(), lock=PANDA_LOCK)
    assert robot.n == 7
    compare(Dynamics(robot), pin_model_from_urdf(str(panda_urdf()), PANDA_LOCK), rng)


def test_ur5_urdf(rng):
    robot = load_urdf(ur5_urdf())
    assert robot.n == 6
    compare(Dynamics(robot), pin_model_from_urdf(str(ur5_urdf())), rng)


@pytest.mark.parametrize("n", [1, 2, 3, 5, 7, 12, 20])
@pytest.mark.parametrize("frame", ["dh", "mdh", "mixed"])
def test_random_chains(rng, n, frame):
    for _ in range(3):
        robot = random_chain(rng, n, frame)
        model, _ = pin_model_from_dh(robot)
        compare(Dynamics(robot), model, rng, states=2)


def test_tool_jacobian_against_pinocchio(rng):
    for n in (3, 7, 12):
        robot = random_chain(rng, n)
        model, fid = pin_model_from_dh(robot)
        data = model.createData()
        dyn = Dynamics(robot)
        q = rng.uniform(-2, 2, n)
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        Jw = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        Jl = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)
        assert_close("J base", dyn.jacobian(q), Jw)
        assert_close("J tool", dyn.jacobian(q, local=True), Jl)
        _, Tt = dyn.forward_kinematics(q)
        assert_close("tool pose", Tt, data.oMf[fid].homogeneous)
        p, quat = dyn.tool_pose(q)
        assert_close("tool position", p, data.oMf[fid].translation)
        R = pin.Quaternion(quat[0], quat[1], quat[2], quat[3]).toRotationMatrix()
        assert_close("tool quaternion", R, data.oMf[fid].rotation)


def test_jacobian_dot_against_pinocchio(rng):
    robot = random_chain(rng, 6)
    model, fid = pin_model_from_dh(robot)
    data = model.createData()
    dyn = Dynamics(robot)
    q, qd = rng.uniform(-2, 2, 6), rng.uniform(-2, 2, 6)
    pin.forwardKinematics(model, data, q, qd, np.zeros(6))
    pin.updateFramePlacements(model, data)
    # classical acceleration of the tool origin at qdd = 0, world-aligned
    a = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    assert_close("Jdot qd", dyn.jacobian_dot_qd(q, qd), np.concatenate([a.linear, a.angular]))


def test_urdf_forward_kinematics_matches_pinocchio(rng):
    robot = load_urdf(panda_urdf(), lock=PANDA_LOCK)
    model = pin_model_from_urdf(str(panda_urdf()), PANDA_LOCK)
    data = model.createData()
    dyn = Dynamics(robot)
    q = rng.uniform(-1.5, 1.5, 7)
    pin.forwardKinematics(model, data, q)
    T, _ = dyn.forward_kinematics(q)
    for i in range(7):
        assert_close(f"T_{i + 1}", T[i], data.oMi[i + 1].homogeneous)
