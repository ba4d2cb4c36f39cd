"""The lecture's RP arm (Lagrange example): tau_1, tau_2, M, V, G, energies."""

from __future__ import annotations

import numpy as np

from harness import Dynamics
from harness.robots.presets import rp


def test_rp_equations_of_motion(rng):
    for _ in range(25):
        l1, m1, m2, izz1, izz2 = rng.uniform(0.1, 2.0, 5)
        g = rng.uniform(1, 20)
        dyn = Dynamics(rp(l1, m1, m2, izz1, izz2, g))
        q = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(-1, 1)])
        qd, qdd = rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)
        th, d2 = q
        t1 = (
            (m1 * l1**2 + izz1 + izz2 + m2 * d2**2) * qdd[0]
            + 2 * m2 * d2 * qd[0] * qd[1]
            + (m1 * l1 + m2 * d2) * g * np.cos(th)
        )
        t2 = m2 * qdd[1] - m2 * d2 * qd[0] ** 2 + m2 * g * np.sin(th)
        np.testing.assert_allclose(dyn.rnea(q, qd, qdd), [t1, t2], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(
            dyn.mass_matrix(q), np.diag([m1 * l1**2 + izz1 + izz2 + m2 * d2**2, m2]), rtol=1e-10, atol=1e-12
        )
        np.testing.assert_allclose(
            dyn.coriolis(q, qd), [2 * m2 * d2 * qd[0] * qd[1], -m2 * d2 * qd[0] ** 2], rtol=1e-10, atol=1e-12
        )
        np.testing.assert_allclose(
            dyn.gravity(q), [(m1 * l1 + m2 * d2) * g * np.cos(th), m2 * g * np.sin(th)], rtol=1e-10, atol=1e-12
        )
        # k = 1/2 (m1 l1^2 + Izz1 + Izz2 + m2 d2^2) th_dot^2 + 1/2 m2 d2_dot^2;  u = (m1 l1 + m2 d2) g sin th
        k, u = dyn.energy(q, qd)
        np.testing.assert_allclose(
            k, 0.5 * (m1 * l1**2 + izz1 + izz2 + m2 * d2**2) * qd[0] ** 2 + 0.5 * m2 * qd[1] ** 2, rtol=1e-10
        )
        np.testing.assert_allclose(u, (m1 * l1 + m2 * d2) * g * np.sin(th), rtol=1e-10, atol=1e-12)
