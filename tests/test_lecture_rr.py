"""The lecture's RR arm: every printed closed form, at random parameters and states (rel. error 1e-10)."""

from __future__ import annotations

import numpy as np
import pytest

from harness import CoreError, Dynamics
from harness.robots.presets import rr
from tests.lecture import rr_mvg

RTOL = 1e-10


def close(got: np.ndarray, want: np.ndarray) -> None:
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=RTOL * max(1.0, float(np.max(np.abs(want)))))


def cases(rng: np.random.Generator, k: int = 25):
    for _ in range(k):
        l1, l2, m1, m2 = rng.uniform(0.2, 2.0, 4)
        g = rng.uniform(1.0, 20.0)
        q = rng.uniform(-np.pi, np.pi, 2)
        if abs(np.sin(q[1])) < 0.2:  # keep off the singularity for Cartesian terms
            q[1] += 0.5
        yield l1, l2, m1, m2, g, q, rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)


def test_joint_torques_match_the_newton_euler_example(rng):
    for l1, l2, m1, m2, g, q, qd, qdd in cases(rng):
        dyn = Dynamics(rr(l1, l2, m1, m2, g))
        c1, c2, s2, c12 = np.cos(q[0]), np.cos(q[1]), np.sin(q[1]), np.cos(q.sum())
        t1 = (
            m2 * l2**2 * (qdd[0] + qdd[1])
            + m2 * l1 * l2 * c2 * (2 * qdd[0] + qdd[1])
            + (m1 + m2) * l1**2 * qdd[0]
            - m2 * l1 * l2 * s2 * qd[1] ** 2
            - 2 * m2 * l1 * l2 * s2 * qd[0] * qd[1]
            + m2 * l2 * g * c12
            + (m1 + m2) * l1 * g * c1
        )
        t2 = (
            m2 * l1 * l2 * c2 * qdd[0]
            + m2 * l1 * l2 * s2 * qd[0] ** 2
            + m2 * l2 * g * c12
            + m2 * l2**2 * (qdd[0] + qdd[1])
        )
        close(dyn.rnea(q, qd, qdd), np.array([t1, t2]))


def test_M_V_G_B_C(rng):
    for l1, l2, m1, m2, g, q, qd, _ in cases(rng):
        dyn = Dynamics(rr(l1, l2, m1, m2, g))
        M, V, G = rr_mvg(q, qd, l1, l2, m1, m2, g)
        s2 = np.sin(q[1])
        close(dyn.mass_matrix(q), M)
        close(dyn.coriolis(q, qd), V)
        close(dyn.gravity(q), G)
        B, C = dyn.config_space(q)
        close(B, np.array([[-2 * m2 * l1 * l2 * s2], [0.0]]))
        close(C, np.array([[0.0, -m2 * l1 * l2 * s2], [m2 * l1 * l2 * s2, 0.0]]))
        close(B @ np.array([qd[0] * qd[1]]) + C @ qd**2, V)


def test_jacobian_and_cartesian_dynamics(rng):
    for l1, l2, m1, m2, g, q, qd, _ in cases(rng):
        dyn = Dynamics(rr(l1, l2, m1, m2, g))
        c1, c2, s2, s12, c12 = np.cos(q[0]), np.cos(q[1]), np.sin(q[1]), np.sin(q.sum()), np.cos(q.sum())
        # ^3J in the tool frame {3}, rows (x, y)
        J = dyn.jacobian(q, local=True)
        close(J[:2], np.array([[l1 * s2, 0.0], [l1 * c2 + l2, l2]]))
        Jdot = np.array([[l1 * c2 * qd[1], 0.0], [-l1 * s2 * qd[1], 0.0]])
        close(dyn.jacobian_dot_qd(q, qd, local=True)[:2], Jdot @ qd)
        Mx, Vx, Gx = dyn.cartesian(q, qd, ("vx", "vy"), local=True)
        close(Mx, np.diag([m2 + m1 / s2**2, m2]))
        close(Gx, np.array([m1 * g * c1 / s2 + m2 * g * s12, m2 * g * c12]))
        # Vx = J^-T (V - M J^-1 Jdot qd), from the lecture's definition with its printed J, Jdot
        Jl = np.array([[l1 * s2, 0.0], [l1 * c2 + l2, l2]])
        M, V = dyn.mass_matrix(q), dyn.coriolis(q, qd)
        close(Vx, np.linalg.solve(Jl.T, V - M @ np.linalg.solve(Jl, Jdot @ qd)))
        # the lecture's printed second row of Vx
        close(Vx[1], m2 * l1 * s2 * qd[0] ** 2 + m2 * l1 * s2 * qd[0] * qd[1])


def test_printed_Vx():
    """Vx as the lecture prints it (both rows), independently of the definition used above."""
    rng = np.random.default_rng(7)
    for l1, l2, m1, m2, g, q, qd, _ in cases(rng, 10):
        dyn = Dynamics(rr(l1, l2, m1, m2, g))
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        _, Vx, _ = dyn.cartesian(q, qd, ("vx", "vy"), local=True)
        want = np.array(
            [
                -(m2 * l1 * c2 + m2 * l2) * qd[0] ** 2
                - m2 * l2 * qd[1] ** 2
                - (2 * m2 * l2 + m2 * l1 * c2 + m1 * l1 * c2 / s2**2) * qd[0] * qd[1],
                m2 * l1 * s2 * qd[0] ** 2 + m2 * l1 * s2 * qd[0] * qd[1],
            ]
        )
        close(Vx, want)


def test_cartesian_dynamics_refuses_the_singular_pose():
    dyn = Dynamics(rr())
    for q2 in (0.0, np.pi):
        with pytest.raises(CoreError, match="singular"):
            dyn.cartesian([0.3, q2], [0.1, 0.2], ("vx", "vy"), local=True)
    with pytest.raises(CoreError, match="square Jacobian"):
        dyn.cartesian([0.3, 1.0], [0.0, 0.0], ("vx", "vy", "vz"))
