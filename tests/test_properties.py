"""Structural properties of the dynamics, each against an independent quantity."""

from __future__ import annotations

import numpy as np
import pytest

from harness import Dynamics
from harness.robots.urdf import load_urdf
from tests.conftest import PANDA_LOCK, panda_urdf, random_chain


def robots(rng: np.random.Generator):
    yield load_urdf(panda_urdf(), lock=PANDA_LOCK)
    for n in (2, 5, 9):
        yield random_chain(rng, n)


def test_mass_matrix_is_symmetric_positive_definite(rng):
    for robot in robots(rng):
        dyn = Dynamics(robot)
        for _ in range(10):
            M = dyn.mass_matrix(rng.uniform(-3, 3, dyn.n))
            np.testing.assert_array_equal(M, M.T)
            assert np.linalg.eigvalsh(M).min() > 0.0


def test_Mdot_minus_2C_is_skew(rng):
    """With C_ij = sum_k D_ijk qd_k from the thesis' D_ijk: C qd = h, and Mdot (finite
    differences of the CRBA's M along qd) equals C + C^T, so Mdot - 2C is skew."""
    for robot in robots(rng):
        dyn = Dynamics(robot)
        q, qd = rng.uniform(-2, 2, dyn.n), rng.uniform(-2, 2, dyn.n)
        _, Dijk, _ = dyn.lagrange(q)
        C = np.einsum("ijk,k->ij", Dijk, qd)
        eps = 1e-6
        Mdot = (dyn.mass_matrix(q + eps * qd) - dyn.mass_matrix(q - eps * qd)) / (2 * eps)
        S = Mdot - 2 * C
        scale = max(1.0, float(np.abs(Mdot).max()))
        assert np.abs(S + S.T).max() < 1e-7 * scale
        np.testing.assert_allclose(C @ qd, dyn.coriolis(q, qd), atol=1e-10 * scale)


def test_forward_of_inverse_dynamics_is_identity(rng):
    for robot in robots(rng):
        dyn = Dynamics(robot)
        for _ in range(5):
            q, qd, qdd = rng.uniform(-2, 2, dyn.n), rng.uniform(-2, 2, dyn.n), rng.uniform(-4, 4, dyn.n)
            tau = dyn.rnea(q, qd, qdd)
            np.testing.assert_allclose(dyn.aba(q, qd, tau), qdd, rtol=1e-9, atol=1e-9)
            np.testing.assert_allclose(dyn.fd_cholesky(q, qd, tau), qdd, rtol=1e-9, atol=1e-9)


def test_aba_equals_cholesky_up_to_n50(rng):
    for n in (1, 4, 20, 50):
        dyn = Dynamics(random_chain(rng, n))
        q, qd, tau = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)
        a, c = dyn.aba(q, qd, tau), dyn.fd_cholesky(q, qd, tau)
        np.testing.assert_allclose(a, c, rtol=1e-8, atol=1e-8 * max(1.0, np.abs(c).max()))


def test_energies(rng):
    """k = 1/2 qd^T M qd (computed link by link, not from M); dU/dq = G (central differences)."""
    for robot in robots(rng):
        dyn = Dynamics(robot)
        q, qd = rng.uniform(-2, 2, dyn.n), rng.uniform(-2, 2, dyn.n)
        k, _ = dyn.energy(q, qd)
        assert k == pytest.approx(0.5 * qd @ dyn.mass_matrix(q) @ qd, rel=1e-12)
        eps = 1e-6
        grad = np.array(
            [(dyn.energy(q + eps * e, qd)[1] - dyn.energy(q - eps * e, qd)[1]) / (2 * eps) for e in np.eye(dyn.n)]
        )
        np.testing.assert_allclose(grad, dyn.gravity(q), rtol=1e-6, atol=1e-7)


def test_payload_adds_its_point_mass_inertia(rng):
    """A point payload m_p at the tool adds m_p Jp^T Jp to M, with Jp the Jacobian of the payload point
    (v_p = v_tool + w x r): the parallel-axis merge in the core against kinematics alone."""
    from dataclasses import replace

    robot = random_chain(rng, 4)
    mp, pc = 2.5, np.array([0.05, -0.02, 0.1])
    loaded = Dynamics(replace(robot, payload_mass=mp, payload_com=tuple(pc)))
    base = Dynamics(robot)
    q = rng.uniform(-2, 2, 4)
    _, Tt = base.forward_kinematics(q)
    r = Tt[:3, :3] @ pc
    J = base.jacobian(q)
    Jp = J[:3] - np.cross(r, J[3:].T).T
    np.testing.assert_allclose(loaded.mass_matrix(q), base.mass_matrix(q) + mp * Jp.T @ Jp, rtol=1e-11, atol=1e-12)
