"""The lecture's closed forms (Chap. 6, "The Structure of Dynamic Equations" and the RP
Lagrange example), written once for every test that uses them."""

from __future__ import annotations

import numpy as np


def rr_mvg(q, qd, l1: float, l2: float, m1: float, m2: float, g: float):
    """M(q), V(q, qd), G(q) of the RR arm (point masses at the link ends, gravity -g Y0)."""
    c1, c2, s2, c12 = np.cos(q[0]), np.cos(q[1]), np.sin(q[1]), np.cos(q[0] + q[1])
    M = np.array(
        [
            [l2**2 * m2 + 2 * l1 * l2 * m2 * c2 + l1**2 * (m1 + m2), l2**2 * m2 + l1 * l2 * m2 * c2],
            [l2**2 * m2 + l1 * l2 * m2 * c2, l2**2 * m2],
        ]
    )
    V = np.array(
        [-m2 * l1 * l2 * s2 * qd[1] ** 2 - 2 * m2 * l1 * l2 * s2 * qd[0] * qd[1], m2 * l1 * l2 * s2 * qd[0] ** 2]
    )
    G = np.array([m2 * l2 * g * c12 + (m1 + m2) * l1 * g * c1, m2 * l2 * g * c12])
    return M, V, G


def rp_mvg(q, qd, l1: float, m1: float, m2: float, izz1: float, izz2: float, g: float):
    """M(q), V(q, qd), G(q) of the RP arm (lecture, "Example: An RP Manipulator -3")."""
    th, d2 = q
    M = np.diag([m1 * l1**2 + izz1 + izz2 + m2 * d2**2, m2])
    V = np.array([2 * m2 * d2 * qd[0] * qd[1], -m2 * d2 * qd[0] ** 2])
    G = np.array([(m1 * l1 + m2 * d2) * g * np.cos(th), m2 * g * np.sin(th)])
    return M, V, G
