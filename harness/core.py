"""ctypes access to the C dynamics core (fmu_src/core, libmanipcore.so).

``Dynamics(robot)`` owns one C model. Every method returns numpy arrays and
raises ``CoreError`` with the core's message when the core refuses.
"""

from __future__ import annotations

import ctypes as C
import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .robots.robot import Joint, Robot

Array = NDArray[np.float64]

MANIP_DH, MANIP_MDH, MANIP_URDF = 0, 1, 2
FRAME_CODE = {"dh": MANIP_DH, "mdh": MANIP_MDH, "urdf": MANIP_URDF}
TYPE_CODE = {"revolute": 0, "prismatic": 1}
FRICTION_MODEL = {"none": 0, "smooth": 1, "stick_slip": 2}
STATUS = {1: "invalid argument", 2: "out of memory", 3: "singular", 4: "wrong call order"}
TASK_ROWS = {"vx": 0, "vy": 1, "vz": 2, "wx": 3, "wy": 4, "wz": 5}


class CoreError(RuntimeError):
    """The C core refused a call; the message is the core's."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status


class _Friction(C.Structure):
    _fields_ = [(k, C.c_double) for k in ("viscous", "coulomb", "static_", "stribeck_velocity", "smooth_velocity")]


class _Joint(C.Structure):
    _fields_ = [
        ("type", C.c_int),
        ("frame", C.c_int),
        ("a", C.c_double),
        ("alpha", C.c_double),
        ("d", C.c_double),
        ("theta", C.c_double),
        ("xyz", C.c_double * 3),
        ("rpy", C.c_double * 3),
        ("axis", C.c_double * 3),
        ("armature", C.c_double),
        ("friction", _Friction),
        ("lower", C.c_double),
        ("upper", C.c_double),
        ("restitution", C.c_double),
        ("effort_limit", C.c_double),
    ]


class _Link(C.Structure):
    _fields_ = [("mass", C.c_double), ("com", C.c_double * 3), ("inertia", C.c_double * 6)]


class _ModelHead(C.Structure):
    """The public prefix of struct manip_model (manip.h)."""

    _fields_ = [
        ("n", C.c_int),
        ("joint", C.POINTER(_Joint)),
        ("link", C.POINTER(_Link)),
        ("gravity", C.c_double * 3),
        ("tool_xyz", C.c_double * 3),
        ("tool_rpy", C.c_double * 3),
        ("payload_mass", C.c_double),
        ("payload_com", C.c_double * 3),
    ]


def library_path() -> Path:
    """Where libmanipcore.so is: $MANIP_CORE_LIB, else the repository's build/."""
    env = os.environ.get("MANIP_CORE_LIB")
    if env:
        return Path(env)
    here = Path(__file__).resolve().parent
    for cand in (here / "lib" / "libmanipcore.so", here.parent / "build" / "libmanipcore.so"):
        if cand.exists():
            return cand
    raise FileNotFoundError("libmanipcore.so not found: run `make build` (or set MANIP_CORE_LIB to the library's path)")


_lib: C.CDLL | None = None


def _load() -> C.CDLL:
    global _lib
    if _lib is not None:
        return _lib
    lib = C.CDLL(str(library_path()))
    P = C.POINTER(C.c_double)
    M = C.c_void_p
    sigs: dict[str, tuple[object, list[object]]] = {
        "manip_create": (M, [C.c_int, C.c_char_p, C.c_size_t]),
        "manip_free": (None, [M]),
        "manip_error": (C.c_char_p, [M]),
        "manip_finalize": (C.c_int, [M]),
        "manip_forward_kinematics": (C.c_int, [M, P, P, P]),
        "manip_jacobian": (C.c_int, [M, P, C.c_int, P]),
        "manip_jacobian_dot_qd": (C.c_int, [M, P, P, C.c_int, P]),
        "manip_tool_pose": (C.c_int, [M, P, P, P]),
        "manip_link_poses": (C.c_int, [M, P, P]),
        "manip_link_poses_rows": (C.c_int, [M, C.c_int, P, C.c_long, P]),
        "manip_rnea": (C.c_int, [M, P, P, P, C.c_double, P]),
        "manip_gravity": (C.c_int, [M, P, P]),
        "manip_coriolis": (C.c_int, [M, P, P, P]),
        "manip_bias": (C.c_int, [M, P, P, P]),
        "manip_mass_matrix": (C.c_int, [M, P, P]),
        "manip_config_space": (C.c_int, [M, P, P, P]),
        "manip_aba": (C.c_int, [M, P, P, P, P]),
        "manip_fd_cholesky": (C.c_int, [M, P, P, P, P]),
        "manip_lagrange": (C.c_int, [M, P, P, P, P]),
        "manip_cartesian": (C.c_int, [M, P, P, C.c_int, C.c_uint, P, P, P]),
        "manip_energy": (C.c_int, [M, P, P, P, P]),
        "manip_friction_torques": (C.c_int, [M, C.c_int, P, P]),
        "manip_stick_slip_solve": (C.c_int, [M, P, P, P, C.POINTER(C.c_int), P, P, P]),
        "manip_stick_slip_indicators": (None, [M, C.POINTER(C.c_int), P, P, P, P]),
        "manip_rnea_derivatives": (C.c_int, [M, P, P, P, P, P]),
        "manip_wrench_torque_derivative": (C.c_int, [M, P, P, P]),
        "manip_fd_derivatives": (
            C.c_int,
            [M, P, P, P, P, C.c_int, C.POINTER(C.c_int), C.POINTER(C.c_int), P, P, P, P, P, P],
        ),
        "manip_stick_slip_modes": (
            C.c_int,
            [M, P, P, P, C.POINTER(C.c_int), P, P, P, C.POINTER(C.c_int)],
        ),
    }
    for name, (res, args) in sigs.items():
        fn = getattr(lib, name)
        fn.restype = res
        fn.argtypes = args
    _lib = lib
    return lib


def _ptr(a: Array) -> C._Pointer:  # type: ignore[name-defined]
    return a.ctypes.data_as(C.POINTER(C.c_double))


def _vec(x: ArrayLike, n: int, name: str) -> Array:
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    return a


def fill_joint(dst: _Joint, j: Joint) -> None:
    dst.type = TYPE_CODE[j.type]
    dst.frame = FRAME_CODE[j.frame]
    dst.a, dst.alpha, dst.d, dst.theta = j.a, j.alpha, j.d, j.theta
    dst.xyz[:], dst.rpy[:], dst.axis[:] = j.xyz, j.rpy, j.axis
    dst.armature = j.armature
    dst.lower, dst.upper, dst.restitution, dst.effort_limit = j.lower, j.upper, j.restitution, j.effort_limit
    f = j.friction
    dst.friction.viscous, dst.friction.coulomb, dst.friction.static_ = f.viscous, f.coulomb, f.static
    dst.friction.stribeck_velocity, dst.friction.smooth_velocity = f.stribeck_velocity, f.smooth_velocity


class Dynamics:
    """One C model of ``robot``. Not thread-safe: use one instance per thread."""

    def __init__(self, robot: Robot) -> None:
        self._lib = _load()
        self.robot = robot
        self.n = n = robot.n
        msg = C.create_string_buffer(256)
        self._m = self._lib.manip_create(n, msg, 256)
        if not self._m:
            raise CoreError(1, msg.value.decode())
        head = C.cast(self._m, C.POINTER(_ModelHead)).contents
        for i, (j, link) in enumerate(zip(robot.joints, robot.links, strict=True)):
            fill_joint(head.joint[i], j)
            dst = head.link[i]
            dst.mass = link.mass
            dst.com[:] = link.com
            dst.inertia[:] = link.inertia
        head.gravity[:] = robot.gravity
        head.tool_xyz[:] = robot.tool_xyz
        head.tool_rpy[:] = robot.tool_rpy
        head.payload_mass = robot.payload_mass
        head.payload_com[:] = robot.payload_com
        self._check(self._lib.manip_finalize(self._m))

    def __del__(self) -> None:
        m = getattr(self, "_m", None)
        if m:
            self._lib.manip_free(m)
            self._m = None

    def _check(self, status: int) -> None:
        if status != 0:
            raise CoreError(status, self._lib.manip_error(self._m).decode())

    # ---- kinematics ------------------------------------------------------
    def forward_kinematics(self, q: ArrayLike) -> tuple[Array, Array]:
        """World transforms of link frames 1..n (n x 4 x 4) and of the tool (4 x 4)."""
        qv = _vec(q, self.n, "q")
        T = np.zeros((self.n, 4, 4))
        Tt = np.zeros((4, 4))
        self._check(self._lib.manip_forward_kinematics(self._m, _ptr(qv), _ptr(T), _ptr(Tt)))
        return T, Tt

    def jacobian(self, q: ArrayLike, local: bool = False) -> Array:
        """Geometric tool Jacobian, 6 x n, rows [v; w], in the base (or tool) frame."""
        qv = _vec(q, self.n, "q")
        J = np.zeros((6, self.n))
        self._check(self._lib.manip_jacobian(self._m, _ptr(qv), int(local), _ptr(J)))
        return J

    def jacobian_dot_qd(self, q: ArrayLike, qd: ArrayLike, local: bool = False) -> Array:
        qv, qdv = _vec(q, self.n, "q"), _vec(qd, self.n, "qd")
        out = np.zeros(6)
        self._check(self._lib.manip_jacobian_dot_qd(self._m, _ptr(qv), _ptr(qdv), int(local), _ptr(out)))
        return out

    def tool_pose(self, q: ArrayLike) -> tuple[Array, Array]:
        """Tool position (3) and quaternion (w, x, y, z)."""
        qv = _vec(q, self.n, "q")
        p, quat = np.zeros(3), np.zeros(4)
        self._check(self._lib.manip_tool_pose(self._m, _ptr(qv), _ptr(p), _ptr(quat)))
        return p, quat

    def link_poses(self, q: ArrayLike) -> Array:
        """Poses of link frames 1..n and of the tool, (n + 1) x 7: x y z qw qx qy qz."""
        qv = _vec(q, self.n, "q")
        out = np.zeros((self.n + 1, 7))
        self._check(self._lib.manip_link_poses(self._m, _ptr(qv), _ptr(out)))
        return out

    def link_poses_many(self, Q: ArrayLike) -> Array:
        """link_poses for every row of Q (rows x n, or a column block of a wider float64 table,
        read in place): (rows, n + 1, 7)."""
        Qa = np.asarray(Q, dtype=np.float64)
        if Qa.ndim != 2 or Qa.shape[1] != self.n or Qa.strides[1] != 8 or Qa.strides[0] % 8:
            Qa = np.ascontiguousarray(Qa, dtype=np.float64).reshape(-1, self.n)
        rows = Qa.shape[0]
        out = np.zeros((rows, self.n + 1, 7))
        if rows:
            self._check(self._lib.manip_link_poses_rows(self._m, rows, _ptr(Qa), Qa.strides[0] // 8, _ptr(out)))
        return out

    # ---- dynamics --------------------------------------------------------
    def rnea(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, gravity_scale: float = 1.0) -> Array:
        qv, qdv, qddv = _vec(q, self.n, "q"), _vec(qd, self.n, "qd"), _vec(qdd, self.n, "qdd")
        tau = np.zeros(self.n)
        self._check(self._lib.manip_rnea(self._m, _ptr(qv), _ptr(qdv), _ptr(qddv), gravity_scale, _ptr(tau)))
        return tau

    def rnea_derivatives(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike) -> tuple[Array, Array]:
        """d tau / dq and d tau / dqd (n x n) of tau = RNEA(q, qd, qdd) (d tau / dqdd is the mass matrix)."""
        qv, qdv, qddv = _vec(q, self.n, "q"), _vec(qd, self.n, "qd"), _vec(qdd, self.n, "qdd")
        dq, dqd = np.zeros((self.n, self.n)), np.zeros((self.n, self.n))
        self._check(self._lib.manip_rnea_derivatives(self._m, _ptr(qv), _ptr(qdv), _ptr(qddv), _ptr(dq), _ptr(dqd)))
        return dq, dqd

    def wrench_torque_derivative(self, q: ArrayLike, wrench: ArrayLike) -> Array:
        """d (J^T w) / dq (n x n) for a tool wrench w = [f; n] fixed in the base frame."""
        qv, wv = _vec(q, self.n, "q"), _vec(wrench, 6, "wrench")
        out = np.zeros((self.n, self.n))
        self._check(self._lib.manip_wrench_torque_derivative(self._m, _ptr(qv), _ptr(wv), _ptr(out)))
        return out

    def fd_derivatives(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        tau: ArrayLike,
        wrench: ArrayLike | None = None,
        friction: str = "none",
        stuck: ArrayLike | None = None,
        at_limit: ArrayLike | None = None,
        direction: ArrayLike | None = None,
    ) -> tuple[Array, Array, Array, Array, Array]:
        """qdd = FD(q, qd, tau + J^T w) in a friction mode (stuck and at_limit joints locked), and dqdd/dq,
        dqdd/dqd, dqdd/dtau (n x n) and dqdd/dw (n x 6)."""
        n = self.n
        qv, qdv, tv = _vec(q, n, "q"), _vec(qd, n, "qd"), _vec(tau, n, "tau")
        wv = None if wrench is None else _vec(wrench, 6, "wrench")
        st = None if stuck is None else np.ascontiguousarray(stuck, dtype=np.intc)
        al = None if at_limit is None else np.ascontiguousarray(at_limit, dtype=np.intc)
        dv = None if direction is None else _vec(direction, n, "direction")
        qdd, a, b, c, d = np.zeros(n), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, 6))

        def ip(x: NDArray[np.intc] | None) -> Any:
            return None if x is None else x.ctypes.data_as(C.POINTER(C.c_int))

        self._check(
            self._lib.manip_fd_derivatives(
                self._m, _ptr(qv), _ptr(qdv), _ptr(tv), None if wv is None else _ptr(wv), FRICTION_MODEL[friction],
                ip(st), ip(al), None if dv is None else _ptr(dv), _ptr(qdd), _ptr(a), _ptr(b), _ptr(c), _ptr(d),
            )
        )  # fmt: skip
        return qdd, a, b, c, d

    def mass_matrix(self, q: ArrayLike) -> Array:
        qv = _vec(q, self.n, "q")
        M = np.zeros((self.n, self.n))
        self._check(self._lib.manip_mass_matrix(self._m, _ptr(qv), _ptr(M)))
        return M

    def coriolis(self, q: ArrayLike, qd: ArrayLike) -> Array:
        qv, qdv = _vec(q, self.n, "q"), _vec(qd, self.n, "qd")
        V = np.zeros(self.n)
        self._check(self._lib.manip_coriolis(self._m, _ptr(qv), _ptr(qdv), _ptr(V)))
        return V

    def gravity(self, q: ArrayLike) -> Array:
        qv = _vec(q, self.n, "q")
        G = np.zeros(self.n)
        self._check(self._lib.manip_gravity(self._m, _ptr(qv), _ptr(G)))
        return G

    def config_space(self, q: ArrayLike) -> tuple[Array, Array]:
        """B(q) (n x n(n-1)/2) and C(q) (n x n) with V = B [qd qd] + C [qd^2]."""
        qv = _vec(q, self.n, "q")
        B = np.zeros((self.n, self.n * (self.n - 1) // 2))
        Cm = np.zeros((self.n, self.n))
        self._check(self._lib.manip_config_space(self._m, _ptr(qv), _ptr(B), _ptr(Cm)))
        return B, Cm

    def aba(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> Array:
        qv, qdv, tv = _vec(q, self.n, "q"), _vec(qd, self.n, "qd"), _vec(tau, self.n, "tau")
        qdd = np.zeros(self.n)
        self._check(self._lib.manip_aba(self._m, _ptr(qv), _ptr(qdv), _ptr(tv), _ptr(qdd)))
        return qdd

    def fd_cholesky(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike) -> Array:
        qv, qdv, tv = _vec(q, self.n, "q"), _vec(qd, self.n, "qd"), _vec(tau, self.n, "tau")
        qdd = np.zeros(self.n)
        self._check(self._lib.manip_fd_cholesky(self._m, _ptr(qv), _ptr(qdv), _ptr(tv), _ptr(qdd)))
        return qdd

    def lagrange(self, q: ArrayLike) -> tuple[Array, Array, Array]:
        """The thesis' trace formula: D (n x n), D_ijk (n x n x n), D_i (n)."""
        qv = _vec(q, self.n, "q")
        n = self.n
        D, Dijk, g = np.zeros((n, n)), np.zeros((n, n, n)), np.zeros(n)
        self._check(self._lib.manip_lagrange(self._m, _ptr(qv), _ptr(D), _ptr(Dijk), _ptr(g)))
        return D, Dijk, g

    def cartesian(
        self, q: ArrayLike, qd: ArrayLike, rows: tuple[str, ...], local: bool = False
    ) -> tuple[Array, Array, Array]:
        """Mx, Vx, Gx for the task rows named in ``rows`` (vx vy vz wx wy wz)."""
        qv, qdv = _vec(q, self.n, "q"), _vec(qd, self.n, "qd")
        mask = 0
        for r in rows:
            mask |= 1 << TASK_ROWS[r]
        n = self.n
        Mx, Vx, Gx = np.zeros((n, n)), np.zeros(n), np.zeros(n)
        self._check(
            self._lib.manip_cartesian(self._m, _ptr(qv), _ptr(qdv), int(local), mask, _ptr(Mx), _ptr(Vx), _ptr(Gx))
        )
        return Mx, Vx, Gx

    def energy(self, q: ArrayLike, qd: ArrayLike) -> tuple[float, float]:
        qv, qdv = _vec(q, self.n, "q"), _vec(qd, self.n, "qd")
        k, u = C.c_double(), C.c_double()
        self._check(self._lib.manip_energy(self._m, _ptr(qv), _ptr(qdv), C.byref(k), C.byref(u)))
        return k.value, u.value

    # ---- friction --------------------------------------------------------
    def friction(self, qd: ArrayLike, model: str = "smooth") -> Array:
        qdv = _vec(qd, self.n, "qd")
        out = np.zeros(self.n)
        self._check(self._lib.manip_friction_torques(self._m, FRICTION_MODEL[model], _ptr(qdv), _ptr(out)))
        return out

    def stick_slip_solve(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, stuck: ArrayLike, direction: ArrayLike | None = None
    ) -> tuple[Array, Array]:
        """qdd and tau_f given the stuck set (stuck joints hold, qdd_i = 0)."""
        qv, qdv, tv = _vec(q, self.n, "q"), _vec(qd, self.n, "qd"), _vec(tau, self.n, "tau")
        st = np.ascontiguousarray(stuck, dtype=np.intc)
        dv = _vec(direction if direction is not None else np.zeros(self.n), self.n, "direction")
        qdd, tf = np.zeros(self.n), np.zeros(self.n)
        self._check(
            self._lib.manip_stick_slip_solve(
                self._m,
                _ptr(qv),
                _ptr(qdv),
                _ptr(tv),
                st.ctypes.data_as(C.POINTER(C.c_int)),
                _ptr(dv),
                _ptr(qdd),
                _ptr(tf),
            )
        )
        return qdd, tf

    def stick_slip_indicators(
        self, stuck: ArrayLike, qd: ArrayLike, tau_f: ArrayLike, direction: ArrayLike | None = None
    ) -> Array:
        st = np.ascontiguousarray(stuck, dtype=np.intc)
        qdv, tfv = _vec(qd, self.n, "qd"), _vec(tau_f, self.n, "tau_f")
        dv = None if direction is None else _ptr(_vec(direction, self.n, "direction"))
        g = np.zeros(self.n)
        self._lib.manip_stick_slip_indicators(
            self._m, st.ctypes.data_as(C.POINTER(C.c_int)), dv, _ptr(qdv), _ptr(tfv), _ptr(g)
        )
        return g

    def stick_slip_modes(
        self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike
    ) -> tuple[NDArray[np.intc], Array, Array, Array, int]:
        """Consistent stuck set for joints at rest: (stuck, dir, qdd, tau_f, released)."""
        qv, qdv, tv = _vec(q, self.n, "q"), _vec(qd, self.n, "qd"), _vec(tau, self.n, "tau")
        st = np.ones(self.n, dtype=np.intc)
        dv, qdd, tf = np.zeros(self.n), np.zeros(self.n), np.zeros(self.n)
        rel = C.c_int()
        self._check(
            self._lib.manip_stick_slip_modes(
                self._m,
                _ptr(qv),
                _ptr(qdv),
                _ptr(tv),
                st.ctypes.data_as(C.POINTER(C.c_int)),
                _ptr(dv),
                _ptr(qdd),
                _ptr(tf),
                C.byref(rel),
            )
        )
        return st, dv, qdd, tf, rel.value
