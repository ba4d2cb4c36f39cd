"""The inertial-parameter regressor and the base parameters of a robot.

Inverse dynamics is linear in each link's ten inertial parameters πᵢ = (m, m·c, I_o): its mass, first
moment and the inertia tensor about the link frame's origin (Ixx Iyy Izz Ixy Ixz Iyz), so that

    τ = Y(q, q̇, q̈) π + τ₀(q, q̇, q̈)

with τ₀ what does not depend on π (armature, payload). Y is taken from the core's own Newton–Euler
(harness.core.Dynamics.rnea) by that linearity: one model with every link at a well-inside-physical
π̄ (1 kg at the origin, 0.1 kg m² about each axis), and one per parameter with that one moved by δ;
the differences are the columns, exact to rounding since τ is affine in π. Not every combination of
parameters moves the joints: the identifiable ones, the base parameters β = P π, are found from the
column space of the stacked regressor by QR with column pivoting (Gautier 1990): the first r pivoted
columns are independent, the others combinations K of them, β = π_b + K π_d.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import qr

from .core import Dynamics
from .robots.robot import Link, Robot

NAMES = ("mass", "mx", "my", "mz", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz")
DELTA = 0.01
BASE_PI = np.array([1.0, 0.0, 0.0, 0.0, 0.1, 0.1, 0.1, 0.0, 0.0, 0.0])


def link_pi(link: Link) -> np.ndarray:
    """π of a link: (m, m c, inertia about the link origin)."""
    m, c = link.mass, np.array(link.com)
    Ixx, Iyy, Izz, Ixy, Ixz, Iyz = link.inertia
    Ic = np.array([[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]])
    Io = Ic + m * (c @ c * np.eye(3) - np.outer(c, c))  # Steiner
    return np.array([m, *(m * c), Io[0, 0], Io[1, 1], Io[2, 2], Io[0, 1], Io[0, 2], Io[1, 2]])


def pi_link(pi: np.ndarray, name: str = "") -> Link:
    """The link of a π (m > 0)."""
    m = float(pi[0])
    c = pi[1:4] / m
    Io = np.array([[pi[4], pi[7], pi[8]], [pi[7], pi[5], pi[9]], [pi[8], pi[9], pi[6]]])
    Ic = Io - m * (c @ c * np.eye(3) - np.outer(c, c))
    return Link(mass=m, com=(float(c[0]), float(c[1]), float(c[2])),
                inertia=tuple(float(x) for x in (Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2])),  # type: ignore[arg-type]
                name=name)  # fmt: skip


def pseudo_inertia(p: np.ndarray) -> np.ndarray:
    """[[Σ, h], [hᵀ, m]], Σ = ½ tr(I_o) 1 − I_o, of one link's π (Wensing, Kim and Slotine 2017)."""
    Io = np.array([[p[4], p[7], p[8]], [p[7], p[5], p[9]], [p[8], p[9], p[6]]])
    J = np.zeros((4, 4))
    J[:3, :3] = 0.5 * np.trace(Io) * np.eye(3) - Io
    J[:3, 3] = J[3, :3] = p[1:4]
    J[3, 3] = p[0]
    return J


def pseudo_inertia_margins(pi: np.ndarray) -> np.ndarray:
    """Each link's smallest pseudo-inertia eigenvalue, and its mass: all >= 0 where π is physical."""
    out = []
    for k in range(0, len(pi), 10):
        out += [np.linalg.eigvalsh(pseudo_inertia(pi[k : k + 10])).min(), pi[k]]
    return np.array(out)


def physical(pi: np.ndarray) -> bool:
    """Physically consistent: every link's pseudo-inertia positive semidefinite and its mass positive
    (principal moments that satisfy the triangle inequality; point masses and rods included)."""
    for k in range(0, len(pi), 10):
        p = pi[k : k + 10]
        J = pseudo_inertia(p)
        if not (p[0] > 0 and np.linalg.eigvalsh(J).min() >= -1e-9 * max(1.0, np.abs(J).max())):
            return False
    return True


def parameter_names(robot: Robot) -> list[str]:
    return [f"link[{i + 1}].{nm}" for i in range(robot.n) for nm in NAMES]


@dataclass
class Regressor:
    """Y (samples, n, 10 n) and τ₀ (samples, n) at the given states."""

    Y: np.ndarray
    tau0: np.ndarray


def regressor(robot: Robot, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> Regressor:
    n = robot.n
    base_links = tuple(replace(pi_link(BASE_PI), name=ln.name) for ln in robot.links)
    base = replace(robot, links=base_links, joints=tuple(replace(j, friction=type(j.friction)()) for j in robot.joints))
    samples = len(q)
    tau_base = _rnea_all(Dynamics(base), q, qd, qdd)
    Y = np.zeros((samples, n, 10 * n))
    for i in range(n):
        for j in range(10):
            pi = BASE_PI.copy()
            pi[j] += DELTA
            links = list(base_links)
            links[i] = replace(pi_link(pi), name=base_links[i].name)
            Y[:, :, 10 * i + j] = (
                _rnea_all(Dynamics(replace(base, links=tuple(links))), q, qd, qdd) - tau_base
            ) / DELTA
    pi_base = np.tile(BASE_PI, n)
    return Regressor(Y, tau_base - Y @ pi_base)


def _rnea_all(dyn: Dynamics, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
    return np.array([dyn.rnea(a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])


@dataclass
class BaseParameters:
    """β = π[base] + K π[dependent]: which columns, and how the others fold into them."""

    base: np.ndarray  # column indices of the independent parameters
    dependent: np.ndarray
    K: np.ndarray  # (len(base), len(dependent))

    def of(self, pi: np.ndarray) -> np.ndarray:
        return pi[self.base] + self.K @ pi[self.dependent]

    def matrix(self, p: int) -> np.ndarray:
        """P with β = P π (rows: base parameters; p columns)."""
        P = np.zeros((len(self.base), p))
        P[np.arange(len(self.base)), self.base] = 1.0
        P[:, self.dependent] = self.K
        return P

    def names(self, names: list[str], terms: int = 4) -> list[str]:
        out = []
        for k, b in enumerate(self.base):
            parts = [names[b]]
            coef = self.K[k]
            for j in np.argsort(-np.abs(coef))[:terms]:
                if abs(coef[j]) > 1e-9:
                    parts.append(f"{coef[j]:+.4g}·{names[self.dependent[j]]}")
            extra = int((np.abs(coef) > 1e-9).sum()) - terms
            out.append(" ".join(parts) + (f" (+{extra} more)" if extra > 0 else ""))
        return out


def base_parameters(W: np.ndarray, rtol: float = 1e-8, rank: int | None = None) -> BaseParameters:
    """The base parameters of the columns of W (stacked regressor rows), by QR with column pivoting;
    ``rank``: that many (the structural count), where rounding would make W look richer."""
    scale = np.linalg.norm(W, axis=0)
    live = scale > rtol * scale.max()
    Ws = W[:, live] / scale[live]
    _, R, perm = qr(Ws, mode="economic", pivoting=True)
    d = np.abs(np.diag(R))
    r = int((d > rtol * d[0]).sum()) if rank is None else min(rank, len(d))
    cols = np.flatnonzero(live)
    b, dep_live = cols[perm[:r]], cols[perm[r:]]
    # W_d = W_b K (in the scaled columns: R11 Ks = R12, K = diag(1/s_b) Ks diag(s_d))
    Ks = np.linalg.solve(R[:r, :r], R[:r, r:])
    K_live = Ks * scale[dep_live][None, :] / scale[b][:, None]
    dead = np.flatnonzero(~live)  # columns that never move a joint: they fold into nothing
    dependent = np.concatenate([dep_live, dead]).astype(int)
    K = np.concatenate([K_live, np.zeros((r, dead.size))], axis=1)
    order = np.argsort(b)
    return BaseParameters(b[order], dependent, K[order])
