"""`manip identify LOG ROBOT --params friction --out PARAMS.toml`: joint friction from a log.

The measured torques τ (the log's efforts: ours, the applied torques; a ROS 2 bag's JointState
efforts) minus the rigid-body inverse dynamics of the robot's own inertial parameters,
ID(q, q̇, q̈), leave the friction torques. On the samples where joint i slides fast enough for
the Stribeck bump to have died out (|q̇ᵢ| > ``min_speed``), they are linear in the joint's
viscous and Coulomb coefficients:

    τᵢ − IDᵢ(q, q̇, q̈) = F_v,i q̇ᵢ + F_c,i sgn(q̇ᵢ)

solved by least squares, joint by joint, with each estimate's standard error and the fit's RMS
residual. q̇ and q̈ are the log's where it has them (ours: the FMU's own outputs), else from the
positions by the Savitzky–Golay differentiator of harness.inverse; its window makes neighbouring
residuals correlated, so the standard errors are Newey and West's (1987), with the window as the
lag: (AᵀA)⁻¹ S (AᵀA)⁻¹, S = Σₗ (1 − l/(L+1)) Σₜ rₜ rₜ₋ₗ (aₜ aₜ₋ₗᵀ + aₜ₋ₗ aₜᵀ) / (1 + [l = 0]).
A joint with fewer than MIN_SAMPLES sliding samples, or sliding
one way only (F_c and F_v cannot then be told apart from a constant), is refused with a message.

PARAMS.toml holds FMU parameter names and values (`"joint[1].viscous" = 0.2`), each estimate
commented with its standard error; `manip build/simulate/replay --params PARAMS.toml` take it. Static
friction is not identified (it needs break-away events): the robot's own is kept, raised to the
identified Coulomb coefficient where it would fall below it.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .core import Dynamics
from .inverse import MotionError, differentiate, read_motion
from .robots.robot import Robot

MIN_SAMPLES = 20
MAX_PARAMS_BYTES = 1 << 20


class IdentifyError(ValueError):
    pass


@dataclass
class Estimate:
    name: str  # the FMU parameter
    value: float
    stderr: float


@dataclass
class Identification:
    estimates: list[Estimate]
    residual_rms: list[float]  # per joint, N m or N
    samples: list[int]  # sliding samples used, per joint
    source: str

    def toml(self, robot: Robot) -> str:
        lines = [f"# {self.source}", "# estimate  # standard error; per joint: sliding samples, RMS residual"]
        lines += _friction_lines(robot, self.estimates)
        for i, (r, m) in enumerate(zip(self.residual_rms, self.samples, strict=True), start=1):
            lines.append(f"# joint[{i}]: {m} sliding samples, RMS residual {r:.3g}")
        return "\n".join(lines) + "\n"


def _friction_lines(robot: Robot, estimates: list[Estimate]) -> list[str]:
    """PARAMS.toml lines of friction estimates, and each joint's static friction kept, at least its
    Coulomb estimate."""
    lines = [f'"{e.name}" = {e.value!r}  # ± {e.stderr:.3g}' for e in estimates]
    coulomb = {e.name.split(".")[0]: e.value for e in estimates if e.name.endswith(".coulomb")}
    for i, j in enumerate(robot.joints, start=1):
        if f"joint[{i}]" in coulomb:
            static = max(j.friction.static, coulomb[f"joint[{i}]"])
            lines.append(f'"joint[{i}].static" = {static!r}  # kept (not identified), at least the Coulomb estimate')
    return lines


@dataclass
class Samples:
    """The motion and torques identification works on: q, q̇, q̈ and τ at the same instants."""

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray
    lag: int  # samples over which the residuals are correlated (the differentiator's window)
    topic: str
    count: int


def _samples(log: str | Path, robot: Robot, topic: str | None, stamp: str, window: float,
             allow_truncated: bool, polyorder: int = 3, min_speed: float = 0.05) -> Samples:  # fmt: skip
    if not (min_speed > 0 and math.isfinite(min_speed)):
        raise IdentifyError(f"--min-speed must be a finite number > 0, got {min_speed}")
    try:
        m = read_motion(log, robot, topic, stamp, allow_truncated)
    except MotionError as e:
        raise IdentifyError(str(e)) from None
    if m.effort is None:
        raise IdentifyError(f"{log}: {m.topic} has no efforts: identification needs the measured torques")
    if len(m.t) < MIN_SAMPLES:
        raise IdentifyError(f"{log}: {m.topic} has {len(m.t)} samples: at least {MIN_SAMPLES} are needed")
    if m.qd is not None and m.qdd is not None:
        # ours: the FMU's own q' and q''. A row's q'' is the FMU's at t with the torque held up to t, its
        # effort the torque applied from t on (docs/logging.md): q'' of row k goes with the effort of row k - 1
        q, qd, qdd, tau = m.q[1:], m.qd[1:], m.qdd[1:], m.effort[:-1]
    elif m.qd is not None:
        q, qd, tau, t = m.q, m.qd, m.effort, m.t
        h = float(np.median(np.diff(t)))
        # q'' from the velocities, one derivative of the same filter (on the log's own grid)
        from scipy.signal import savgol_filter

        w = max(5, round(window / h) | 1)
        if w > len(t):
            raise IdentifyError(f"--window {window:g} s is longer than the motion ({len(t)} samples)")
        if not 2 <= polyorder <= 6 or polyorder + 2 > w:
            raise IdentifyError(f"--polyorder must be 2 to 6 and below the window's {w} samples, got {polyorder}")
        qdd = savgol_filter(qd, w, polyorder, deriv=1, delta=h, axis=0, mode="interp")
    else:
        try:
            d = differentiate(m.t, m.q, window, polyorder)
        except MotionError as e:
            raise IdentifyError(str(e)) from None
        q, qd, qdd = d.q, d.qd, d.qdd
        tau = np.column_stack([np.interp(d.t, m.t, m.effort[:, i]) for i in range(robot.n)])
    if not (np.isfinite(qd).all() and np.isfinite(tau).all()):
        raise IdentifyError(f"{log}: {m.topic} has velocities or efforts that are not finite numbers")
    lag = 0 if m.qdd is not None else max(1, round(window / float(np.median(np.diff(m.t)))))
    return Samples(q, qd, qdd, tau, lag, m.topic, len(m.t))


def _sliding(robot: Robot, qd: np.ndarray, min_speed: float, both_ways: bool) -> np.ndarray:
    """Which samples of each joint slide fast enough; ``both_ways``: refuse a joint whose friction the
    motion does not excite."""
    sliding = np.abs(qd) > min_speed
    for i in range(robot.n if both_ways else 0):
        k = int(sliding[:, i].sum())
        name = robot.joint_names[i]
        if k < MIN_SAMPLES:
            raise IdentifyError(
                f"joint {i + 1} ({name}) slides faster than --min-speed {min_speed:g} in {k} samples: at least "
                f"{MIN_SAMPLES} are needed to identify its friction (the motion does not excite it)"
            )
        v = qd[sliding[:, i], i]
        if (v > 0).all() or (v < 0).all():
            raise IdentifyError(
                f"joint {i + 1} ({name}) slides one way only: its Coulomb and viscous friction cannot be told apart "
                "from the motion (it must move both ways)"
            )
    return sliding


def identify_friction(
    log: str | Path,
    robot: Robot,
    topic: str | None = None,
    stamp: str = "header",
    window: float = 0.021,
    min_speed: float = 0.05,
    allow_truncated: bool = False,
    polyorder: int = 3,
) -> Identification:
    s = _samples(log, robot, topic, stamp, window, allow_truncated, polyorder, min_speed)
    q, qd, qdd, tau = s.q, s.qd, s.qdd, s.tau
    dyn = Dynamics(robot)
    tau_id = np.array([dyn.rnea(a, b, c) for a, b, c in zip(q, qd, qdd, strict=True)])
    y = tau - tau_id
    sliding = _sliding(robot, qd, min_speed, both_ways=True)
    estimates, rms, used = [], [], []
    for i in range(robot.n):
        v = qd[sliding[:, i], i]
        A = np.column_stack([v, np.sign(v)])
        theta, *_ = np.linalg.lstsq(A, y[sliding[:, i], i], rcond=None)
        r = y[sliding[:, i], i] - A @ theta
        se = _newey_west(A, r, s.lag)
        estimates += [
            Estimate(f"joint[{i + 1}].viscous", float(theta[0]), float(se[0])),
            Estimate(f"joint[{i + 1}].coulomb", float(theta[1]), float(se[1])),
        ]
        rms.append(float(np.sqrt(np.mean(r**2))))
        used.append(len(v))
    source = f"manip identify {log} {robot.name} --params friction: {s.topic} ({s.count} samples, stamps: {stamp})"
    return Identification(estimates, rms, used, source)


@dataclass
class InertialIdentification:
    """Base parameters (and friction, with `all`), and a physically consistent set of link parameters."""

    names: list[str]  # of the base parameters: a column, and what folds into it
    beta: np.ndarray
    stderr: np.ndarray
    beta_of: object  # BaseParameters: β of any π
    links: list | None  # harness.robots.robot.Link per link, or None where no consistent set was found
    friction: list[Estimate]
    residual_rms: list[float]
    samples: list[int]
    source: str

    def toml(self, robot: Robot) -> str:
        lines = [f"# {self.source}"]
        lines.append(f"# {len(self.beta)} base inertial parameters (estimate ± standard error):")
        for name, b, se in zip(self.names, self.beta, self.stderr, strict=True):
            lines.append(f"#   {b:.10g} ± {se:.3g}  = {name}")
        if self.links is None:
            lines.append("# no physically consistent set of link parameters has these base parameters near the")
            lines.append("# robot's own: the links are left as they are")
        else:
            lines.append("# a physically consistent set with these base parameters, nearest the robot's own:")
            for i, ln in enumerate(self.links, start=1):
                lines.append(f'"link[{i}].mass" = {ln.mass!r}')
                lines += [f'"link[{i}].com[{k + 1}]" = {float(v)!r}' for k, v in enumerate(ln.com)]
                lines += [f'"link[{i}].inertia[{k + 1}]" = {float(v)!r}' for k, v in enumerate(ln.inertia)]
        lines += _friction_lines(robot, self.friction)
        for i, (r, m) in enumerate(zip(self.residual_rms, self.samples, strict=True), start=1):
            lines.append(f"# joint[{i}]: {m} samples used, RMS residual {r:.3g}")
        return "\n".join(lines) + "\n"


def identify_inertia(
    log: str | Path,
    robot: Robot,
    with_friction: bool = False,
    topic: str | None = None,
    stamp: str = "header",
    window: float = 0.021,
    min_speed: float = 0.05,
    allow_truncated: bool = False,
    polyorder: int = 3,
) -> InertialIdentification:
    """The base inertial parameters (harness.regressor), with the robot's friction known, or identified
    together with it (``with_friction``: viscous and Coulomb per joint)."""
    from .regressor import base_parameters, link_pi, parameter_names, regressor

    s = _samples(log, robot, topic, stamp, window, allow_truncated, polyorder, min_speed)
    n, p = robot.n, 10 * robot.n
    # rows: a joint at a sample where it slides (a stuck joint's friction torque is whatever holds it)
    sliding = _sliding(robot, s.qd, min_speed, both_ways=with_friction)
    reg = regressor(robot, s.q, s.qd, s.qdd)
    y = s.tau - reg.tau0
    cols = [reg.Y]
    if with_friction:
        F = np.zeros((len(s.q), n, 2 * n))
        for i in range(n):
            F[:, i, 2 * i] = s.qd[:, i]
            F[:, i, 2 * i + 1] = np.sign(s.qd[:, i])
        cols.append(F)
    else:
        dyn = Dynamics(robot)
        y = y - np.array([dyn.friction(v, "smooth") for v in s.qd])
    Wall = np.concatenate(cols, axis=2)
    W, yv = Wall[sliding], y[sliding]  # (rows, columns) in sample order, joints within a sample
    # the structural base parameters, from a rich synthetic excitation of the same robot
    rng = np.random.default_rng(0)
    m_rand = max(4 * p, 200)
    synthetic = regressor(robot, *(rng.normal(size=(m_rand, n)) for _ in range(3))).Y.reshape(-1, p)
    structural = base_parameters(synthetic)
    # the log's own pivots (its best-conditioned columns), as many as the robot has base parameters
    bp = base_parameters(W[:, :p])
    if len(bp.base) >= len(structural.base):
        bp = base_parameters(W[:, :p], rank=len(structural.base))
    if len(bp.base) < len(structural.base):
        raise IdentifyError(
            f"the motion excites {len(bp.base)} of the robot's {len(structural.base)} base inertial parameters: "
            "a richer motion is needed (more joints moving, faster, over more of the workspace)"
        )
    A = W[:, bp.base] if not with_friction else np.concatenate([W[:, bp.base], W[:, p:]], axis=1)
    sv = np.linalg.svd(A / np.linalg.norm(A, axis=0), compute_uv=False)
    if sv[-1] < 1e-8 * sv[0]:
        what = "the base parameters and friction" if with_friction else "the base parameters"
        raise IdentifyError(
            f"the motion excites {what} too weakly to tell them apart (the regressor's smallest singular value is "
            f"{sv[-1] / sv[0]:.1e} of its largest): a richer motion is needed"
        )
    theta, *_ = np.linalg.lstsq(A, yv, rcond=None)
    r = yv - A @ theta
    se = _newey_west(A, r, s.lag * n)
    nb = len(bp.base)
    beta, beta_se = theta[:nb], se[:nb]
    friction = []
    if with_friction:
        for i in range(n):
            friction += [
                Estimate(f"joint[{i + 1}].viscous", float(theta[nb + 2 * i]), float(se[nb + 2 * i])),
                Estimate(f"joint[{i + 1}].coulomb", float(theta[nb + 2 * i + 1]), float(se[nb + 2 * i + 1])),
            ]
    prior = np.concatenate([link_pi(ln) for ln in robot.links])
    links = _consistent_links(robot, bp.matrix(p), beta, prior)
    joint_of_row = np.nonzero(sliding)[1]
    rms = [float(np.sqrt(np.mean(r[joint_of_row == i] ** 2))) for i in range(n)]
    used = [int(sliding[:, i].sum()) for i in range(n)]
    what = "all" if with_friction else "inertia"
    source = f"manip identify {log} {robot.name} --params {what}: {s.topic} ({s.count} samples, stamps: {stamp})"
    return InertialIdentification(bp.names(parameter_names(robot)), beta, beta_se, bp, links, friction, rms, used,
                                  source)  # fmt: skip


def _consistent_links(robot: Robot, P: np.ndarray, beta: np.ndarray, prior: np.ndarray):  # type: ignore[no-untyped-def]
    """Link parameters with P π = β and every link's pseudo-inertia J positive semidefinite (physically
    consistent), nearest the prior's pseudo-inertias (Frobenius norm); None if none is found.

    Both sets are convex in the J's (π is linear in them): Dykstra's alternating projections between the
    affine set and the cone of positive semidefinite J's (clipping each J's eigenvalues) converge to the
    point of their intersection nearest the prior, where there is one."""
    from dataclasses import replace

    from .regressor import physical, pi_link, pseudo_inertia

    n = robot.n
    iu = np.triu_indices(4)
    w = np.where(iu[0] == iu[1], 1.0, np.sqrt(2.0))  # x = w * J[iu]: |x| is J's Frobenius norm

    def J_of(x: np.ndarray, i: int) -> np.ndarray:
        J = np.zeros((4, 4))
        J[iu] = x[10 * i : 10 * i + 10] / w
        return J + np.triu(J, 1).T

    def pi_of_J(J: np.ndarray) -> np.ndarray:
        S = J[:3, :3]
        Io = np.trace(S) * np.eye(3) - S
        return np.array([J[3, 3], *J[:3, 3], Io[0, 0], Io[1, 1], Io[2, 2], Io[0, 1], Io[0, 2], Io[1, 2]])

    # π = T x, block diagonal and linear: its columns are π of the unit J's
    T1 = np.zeros((10, 10))
    for k in range(10):
        e = np.zeros(10 * n)
        e[k] = 1.0
        T1[:, k] = pi_of_J(J_of(e, 0))
    A = P @ np.kron(np.eye(n), T1)
    A_pinv = np.linalg.pinv(A, rcond=1e-12)
    bs = max(1.0, float(np.abs(beta).max()))

    def onto_affine(x: np.ndarray) -> np.ndarray:
        return x - A_pinv @ (A @ x - beta)

    def onto_cone(x: np.ndarray) -> np.ndarray:
        """Onto J ⪰ δ 1, δ a millionth of the link's size: the last affine step then stays inside."""
        out = np.empty_like(x)
        for i in range(n):
            lam, V = np.linalg.eigh(J_of(x, i))
            Jc = (V * np.maximum(lam, margin[i])) @ V.T
            out[10 * i : 10 * i + 10] = w * Jc[iu]
        return out

    x0 = np.concatenate([w * pseudo_inertia(prior[10 * i : 10 * i + 10])[iu] for i in range(n)])
    margin = [1e-6 * max(np.abs(pseudo_inertia(prior[10 * i : 10 * i + 10])).max(), 1e-9) for i in range(n)]
    Tn = np.kron(np.eye(n), T1)

    def accept(x: np.ndarray) -> np.ndarray | None:
        pi_c = Tn @ x
        ok = physical(pi_c) and np.abs(P @ pi_c - beta).max() <= 1e-8 * bs and bool(np.all(pi_c[0::10] > 0))
        return pi_c if ok else None

    y, p, q = x0.copy(), np.zeros_like(x0), np.zeros_like(x0)
    pi = None
    for it in range(3000):
        z = onto_affine(y + p)
        p = y + p - z
        y_new = onto_cone(z + q)
        q = z + q - y_new
        y = y_new
        if it % 50 == 0 and (pi := accept(onto_affine(y))) is not None:
            break
    if pi is None:  # near the intersection: the last stretch with J = L Lᵀ, positive semidefinite by construction
        pi = accept(np.linalg.solve(Tn, _refine_cholesky(n, [J_of(y, i) for i in range(n)], P, beta, bs, pi_of_J)))
    if pi is None:
        return None
    return [replace(pi_link(pi[10 * i : 10 * i + 10]), name=ln.name) for i, ln in enumerate(robot.links)]


def _refine_cholesky(n, Js, P, beta, bs, pi_of_J):  # type: ignore[no-untyped-def]
    """π = π(L₁ L₁ᵀ, ...) with P π = β, by Levenberg-Marquardt over the L's from the given J's."""
    from scipy.optimize import least_squares

    tril = np.tril_indices(4)

    def pi_of(v: np.ndarray) -> np.ndarray:
        out = np.empty(10 * n)
        for i in range(n):
            L = np.zeros((4, 4))
            L[tril] = v[10 * i : 10 * i + 10]
            out[10 * i : 10 * i + 10] = pi_of_J(L @ L.T)
        return out

    x0 = np.concatenate([np.linalg.cholesky(J + 1e-12 * np.abs(J).max() * np.eye(4))[tril] for J in Js])
    v = least_squares(lambda v: (P @ pi_of(v) - beta) / bs, x0, method="trf", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                      max_nfev=500).x  # fmt: skip
    return pi_of(v)


def _newey_west(A: np.ndarray, r: np.ndarray, lag: int) -> np.ndarray:
    """Standard errors of least-squares estimates with residuals correlated up to ``lag`` samples."""
    m = len(r)
    u = A * r[:, None]
    S = u.T @ u
    for lg in range(1, min(lag, m - 1) + 1):
        G = u[lg:].T @ u[:-lg]
        S += (1.0 - lg / (lag + 1.0)) * (G + G.T)
    inv = np.linalg.inv(A.T @ A)
    cov = inv @ S @ inv * m / max(m - A.shape[1], 1)
    return np.sqrt(np.maximum(np.diag(cov), 0.0))


def read_params(path: str | Path) -> dict[str, float | str]:
    """A PARAMS.toml: FMU parameter names and values (numbers, or an enumeration's item name)."""
    path = Path(path)
    try:
        if path.is_dir():
            raise IdentifyError(f"--params: {path} is a directory")
        if path.stat().st_size > MAX_PARAMS_BYTES:
            raise IdentifyError(f"--params: {path} is larger than 1 MB")
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise IdentifyError(f"--params: {path}: no such file") from None
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise IdentifyError(f"--params: {path}: not a TOML file ({str(e).splitlines()[0]})") from None
    out: dict[str, float | str] = {}
    for k, v in data.items():
        if isinstance(v, bool) or not isinstance(v, int | float | str):
            raise IdentifyError(f"--params: {path}: {k} = {v!r}: a parameter is a number (or an enumeration's name)")
        if isinstance(v, float) and not math.isfinite(v):
            raise IdentifyError(f"--params: {path}: {k} = {v!r} is not a finite number")
        out[k] = float(v) if not isinstance(v, str) else v
    return out
