"""Pinocchio models built independently of the core's frame code, for reference values."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from harness.robots.robot import Robot


def _rx(a: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("x", a), np.zeros(3))


def _rz(a: float) -> pin.SE3:
    return pin.SE3(pin.utils.rotate("z", a), np.zeros(3))


def _t(x: float, y: float, z: float) -> pin.SE3:
    return pin.SE3(np.eye(3), np.array([x, y, z]))


def pin_model_from_dh(robot: Robot) -> tuple[pin.Model, int]:
    """A Pinocchio model of a DH / MDH chain: joint frames placed by the conventions' own formulas
    (classic: A = Rz(theta) Tz(d) Tx(a) Rx(alpha); Craig: A = Rx(alpha) Tx(a) Rz(theta) Tz(d)).
    Returns the model and the id of the tool frame."""
    model = pin.Model()
    model.gravity.linear = np.array(robot.gravity)
    parent, post_prev = 0, pin.SE3.Identity()
    for i, (j, link) in enumerate(zip(robot.joints, robot.links, strict=True)):
        if j.frame == "dh":
            pre, post = _rz(j.theta) * _t(0, 0, j.d), _t(j.a, 0, 0) * _rx(j.alpha)
        elif j.frame == "mdh":
            pre, post = _rx(j.alpha) * _t(j.a, 0, 0) * _rz(j.theta) * _t(0, 0, j.d), pin.SE3.Identity()
        else:
            raise ValueError("only DH/MDH chains here; URDF robots go through pin.buildModelFromUrdf")
        jm = pin.JointModelRZ() if j.type == "revolute" else pin.JointModelPZ()
        jid = model.addJoint(parent, jm, post_prev * pre, f"j{i + 1}")
        ixx, iyy, izz, ixy, ixz, iyz = link.inertia
        I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        model.appendBodyToJoint(jid, pin.Inertia(link.mass, np.array(link.com), I), post)
        model.armature[i] = j.armature
        parent, post_prev = jid, post
    tool = post_prev * pin.SE3(pin.rpy.rpyToMatrix(np.array(robot.tool_rpy)), np.array(robot.tool_xyz))
    fid = model.addFrame(pin.Frame("tool", parent, 0, tool, pin.FrameType.OP_FRAME))
    return model, fid


def pin_model_from_urdf(path: str, lock: dict[str, float] | None = None) -> pin.Model:
    model = pin.buildModelFromUrdf(str(path))
    if lock:
        q0 = pin.neutral(model)
        ids = []
        for name, val in lock.items():
            jid = model.getJointId(name)
            q0[model.joints[jid].idx_q] = val
            ids.append(jid)
        model = pin.buildReducedModel(model, ids, q0)
    return model


def reference(
    model: pin.Model, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, tau: np.ndarray
) -> dict[str, np.ndarray]:
    data = model.createData()
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    return {
        "tau": pin.rnea(model, data, q, qd, qdd).copy(),
        "M": M.copy(),
        "G": pin.computeGeneralizedGravity(model, data, q).copy(),
        "qdd": pin.aba(model, data, q, qd, tau).copy(),
        "V": (pin.rnea(model, data, q, qd, np.zeros_like(q)) - pin.computeGeneralizedGravity(model, data, q)).copy(),
    }
