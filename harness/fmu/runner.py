"""Run a manipulator FMU (FMI 2.0 or 3.0 Co-Simulation) through FMPy.

The archive is extracted and the binary loaded once; ``Runner`` keeps one
instance and offers name-based access plus the per-step calls. Those
(``set_tau``, ``step``, ``outputs``) call the FMI functions of the binary FMPy
loaded directly, with value references and buffers prepared once: Python adds
only the ctypes call to each.
"""

from __future__ import annotations

import contextlib
import ctypes as C
import itertools
import shutil
import signal
import tempfile
import threading
import weakref
from collections.abc import Callable, Iterable, Iterator, Sequence
from ctypes import byref
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave

try:
    from fmpy import calloc, free
except ImportError:  # pragma: no cover - older FMPy
    from fmpy.fmi2 import calloc, free  # type: ignore[no-redef]

FRICTION_MODELS = {"none": 0, "smooth": 1, "stick_slip": 2}
STATUS = ("ok", "warning", "discard", "error", "fatal", "pending")
_P_VR, _P_REAL, _P_BOOL = C.POINTER(C.c_uint), C.POINTER(C.c_double), C.POINTER(C.c_bool)
# (name, argtypes after the instance) of the per-step calls, FMI 2 and FMI 3
_STEP_CALLS = {
    2: {
        "set": ("fmi2SetReal", [_P_VR, C.c_size_t, _P_REAL]),
        "get": ("fmi2GetReal", [_P_VR, C.c_size_t, _P_REAL]),
        "set_at": ("fmi2SetReal", [_P_VR, C.c_size_t, C.c_void_p]),  # values at an address (a log's row)
        "get_at": ("fmi2GetReal", [_P_VR, C.c_size_t, C.c_void_p]),
        "do_step": ("fmi2DoStep", [C.c_double, C.c_double, C.c_int]),
        "get_bool": ("fmi2GetBoolean", [_P_VR, C.c_size_t, C.POINTER(C.c_int)]),
        "set_derivatives": ("fmi2SetRealInputDerivatives", [_P_VR, C.c_size_t, C.POINTER(C.c_int), _P_REAL]),
    },
    3: {
        "set": ("fmi3SetFloat64", [_P_VR, C.c_size_t, _P_REAL, C.c_size_t]),
        "get": ("fmi3GetFloat64", [_P_VR, C.c_size_t, _P_REAL, C.c_size_t]),
        "set_at": ("fmi3SetFloat64", [_P_VR, C.c_size_t, C.c_void_p, C.c_size_t]),
        "get_at": ("fmi3GetFloat64", [_P_VR, C.c_size_t, C.c_void_p, C.c_size_t]),
        "do_step": ("fmi3DoStep", [C.c_double, C.c_double, C.c_bool, _P_BOOL, _P_BOOL, _P_BOOL, _P_REAL]),
        "get_bool": ("fmi3GetBoolean", [_P_VR, C.c_size_t, _P_BOOL, C.c_size_t]),
    },
}
INTEGRATORS = {"bdf": 0, "adams": 1}
# manip_fmu_statistics' counters, in the order of config.h's FMU_STAT_*
STATISTICS = (
    "steps", "rhs", "roots", "events", "err_fails", "newton_iters", "lu_setups", "jac_evals", "rhs_jac",
    "reinits", "roots_reused", "input_jumps", "limit_events", "modes_kept", "aba_responses",
    "conv_fails", "solver_switches",
)  # fmt: skip


class FMUError(RuntimeError):
    """An FMI call returned Error or Discard; the message is the FMU's log."""


@dataclass
class LogRecord:
    status: int
    category: str
    message: str


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[list[bool]]:
    """Ctrl-C while FMI calls run, turned into KeyboardInterrupt where the caller checks the flag
    (``hit[0]``, between calls). The FMU logs through a ctypes callback, and a KeyboardInterrupt
    raised inside one is printed and dropped: the interrupt would be lost. Only in the main thread
    with Python's default handler in place (elsewhere nothing changes); a flag still set at the end
    raises there."""
    hit = [False]
    if threading.current_thread() is not threading.main_thread() or (
        signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield hit
        return

    def handler(signum: int, frame: object) -> None:
        hit[0] = True

    signal.signal(signal.SIGINT, handler)
    try:
        yield hit
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if hit[0]:
        raise KeyboardInterrupt


# FMPy's logger proxy (fmpy.logging.addLoggerProxy, which formats the FMI 2 logger's variadic arguments) keeps
# one Python logger for the whole process: the last one registered. Every Runner registers this one function,
# which lives as long as the process, and it finds the instance's log by the callbacks' componentEnvironment:
# a Runner's logger never outlives it, and a closed Runner leaves no dangling logger behind for FMPy's own
# default callbacks to call.
_LOGS: weakref.WeakValueDictionary[int, Any] = weakref.WeakValueDictionary()
_NEXT_ENV = itertools.count(1)


def _log2_dispatch(env: object, name: bytes, status: int, category: bytes, message: bytes) -> None:
    owner = _LOGS.get(env) if isinstance(env, int) else None
    if owner is not None:
        owner._log2(env, name, status, category, message)


_LOGGER2 = fmi2CallbackLoggerTYPE(_log2_dispatch)


def fmi2_callbacks(owner: Any) -> fmi2CallbackFunctions:
    """FMI 2 callbacks whose logger calls owner._log2(env, name, status, category, message) (FMPy's proxy
    formats the messages); keep the returned structure as long as the instance."""
    from fmpy.logging import addLoggerProxy

    env = next(_NEXT_ENV)
    _LOGS[env] = owner
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER2
    cb.componentEnvironment = env
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))
    return cb


@dataclass
class Runner:
    path: Path
    instance_name: str = "manip"
    logging: bool = True
    log: list[LogRecord] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        self.md = read_model_description(str(self.path))
        self.version = int(self.md.fmiVersion[0])
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.n = sum(1 for v in self.md.modelVariables if v.name.startswith("tau["))
        self._dir = tempfile.mkdtemp(prefix="manip-fmu-")
        extract(str(self.path), self._dir)
        cs = self.md.coSimulation
        kw = {
            "guid": self.md.guid,
            "unzipDirectory": self._dir,
            "modelIdentifier": cs.modelIdentifier,
            "instanceName": self.instance_name,
        }
        if self.version == 2:
            self.fmu = FMU2Slave(**kw)
            self._cb = fmi2_callbacks(self)
            self.fmu.instantiate(callbacks=self._cb, loggingOn=self.logging)
        else:
            self.fmu = FMU3Slave(**kw)
            self.fmu.instantiate(loggingOn=self.logging, logMessage=self._log3)
        self.time = 0.0
        self.vr_tau = self.vrs(f"tau[{i + 1}]" for i in range(self.n))
        self._prepare_step_calls()

    # ---- the per-step calls -------------------------------------------------------
    def _prepare_step_calls(self) -> None:
        calls: dict[str, Any] = {}
        for key, (name, args) in _STEP_CALLS[self.version].items():
            fn = self.fmu.dll[name]  # a new function object: FMPy's own prototypes stay untouched
            fn.argtypes, fn.restype = [C.c_void_p, *args], C.c_int
            calls[key] = (name, fn)
        self._calls = calls
        n = self.n
        self._tau, self._dtau = np.zeros(n), np.zeros(n)
        self._tau_vr = (C.c_uint * n)(*self.vr_tau)
        self._tau_ptr, self._dtau_ptr = self._tau.ctypes.data_as(_P_REAL), self._dtau.ctypes.data_as(_P_REAL)
        self._orders = (C.c_int * n)(*([1] * n))
        # a controller FMU (manip build --controller) has no stuck flags: its tau[i] are its outputs
        self.controller = f"stuck[{n}]" not in self.vr
        self._stuck_vr = (C.c_uint * n)(*([] if self.controller else self.vrs(f"stuck[{i + 1}]" for i in range(n))))
        self._at_limit_vr = self.vrs(f"at_limit[{i + 1}]" for i in range(n)) if f"at_limit[{n}]" in self.vr else []
        self._stuck_buf = ((C.c_int if self.version == 2 else C.c_bool) * n)()
        self._flags = [C.c_bool() for _ in range(3)]
        self._last_time = C.c_double()

    def _check(self, key: str, status: int) -> None:
        if status > 1:
            name = self._calls[key][0]
            raise FMUError(f"{name} failed with status {status} ({STATUS[min(status, 5)]}): {self.errors()}")

    def output_reader(self, vrs: Sequence[int]) -> Callable[[], np.ndarray]:
        """A function that reads the Real/Float64 variables ``vrs`` (one FMI call) into a new array;
        value references and buffer are prepared here, once."""
        m = len(vrs)
        vr, buf = (C.c_uint * m)(*vrs), np.zeros(m)
        ptr, fn = buf.ctypes.data_as(_P_REAL), self._calls["get"][1]

        def read() -> np.ndarray:
            c = self.fmu.component
            self._check("get", fn(c, vr, m, ptr) if self.version == 2 else fn(c, vr, m, ptr, m))
            return buf.copy()

        return read

    def output_reader_at(self, vrs: Sequence[int]) -> Callable[[int], None]:
        """Like ``output_reader``, but the function writes the values to the memory at the address it is
        given (a row of harness.log.rows' ring: the outputs go straight into the log, no copy)."""
        m = len(vrs)
        vr, fn = (C.c_uint * m)(*vrs), self._calls["get_at"][1]

        def read_into(address: int) -> None:
            c = self.fmu.component
            self._check("get_at", fn(c, vr, m, address) if self.version == 2 else fn(c, vr, m, address, m))

        return read_into

    # ---- logging ------------------------------------------------------------
    def _log2(self, env: object, name: bytes, status: int, category: bytes, message: bytes) -> None:
        self.log.append(LogRecord(int(status), category.decode(), message.decode()))

    def _log3(self, env: object, status: int, category: bytes, message: bytes) -> None:
        self.log.append(LogRecord(int(status), category.decode(), message.decode()))

    def errors(self) -> str:
        return "; ".join(r.message for r in self.log if r.status >= 2)

    def _call(self, fn, *args):  # type: ignore[no-untyped-def]
        try:
            return fn(*args)
        except Exception as e:
            raise FMUError(f"{e}: {self.errors()}") from None

    # ---- variables ------------------------------------------------------------
    def vrs(self, names: Iterable[str]) -> list[int]:
        return [self.vr[n] for n in names]

    def set(self, **values: float) -> None:
        """Set variables by name; use ``set_values`` for names with brackets."""
        self.set_values(values)

    def set_values(self, values: dict[str, float | int | str]) -> None:
        for name, value in values.items():
            t = self.types[name]
            if t == "Enumeration":
                code = {**FRICTION_MODELS, **INTEGRATORS}.get(value, value) if isinstance(value, str) else value
                if self.version == 2:
                    self._call(self.fmu.setInteger, [self.vr[name]], [int(code)])
                else:
                    self._call(self.fmu.setInt64, [self.vr[name]], [int(code)])
            elif t in ("Integer", "Int32"):
                fn = self.fmu.setInteger if self.version == 2 else self.fmu.setInt32
                self._call(fn, [self.vr[name]], [int(value)])
            elif t == "Boolean":
                self._call(self.fmu.setBoolean, [self.vr[name]], [bool(value)])
            else:
                self._call(self._set_real, [self.vr[name]], [float(value)])

    def _set_real(self, vrs: Sequence[int], values: Sequence[float]) -> None:
        if self.version == 2:
            self.fmu.setReal(vrs, values)
        else:
            self.fmu.setFloat64(vrs, values)

    def set_real(self, vrs: Sequence[int], values: Sequence[float] | np.ndarray) -> None:
        self._call(self._set_real, list(vrs), [float(v) for v in values])

    def get_real(self, vrs: Sequence[int]) -> list[float]:
        return self.fmu.getReal(vrs) if self.version == 2 else self.fmu.getFloat64(vrs)

    def get(self, name: str) -> float | int | bool:
        t = self.types[name]
        vr = [self.vr[name]]
        if t == "Boolean":
            return bool(self.fmu.getBoolean(vr)[0])
        if t in ("Integer", "Int32"):
            return int((self.fmu.getInteger if self.version == 2 else self.fmu.getInt32)(vr)[0])
        if t == "Enumeration":
            return int((self.fmu.getInteger if self.version == 2 else self.fmu.getInt64)(vr)[0])
        return float(self.get_real(vr)[0])

    def vector(self, base: str, count: int | None = None) -> np.ndarray:
        k = self.n if count is None else count
        return np.array(self.get_real(self.vrs(f"{base}[{i + 1}]" for i in range(k))))

    def stuck_flags(self) -> Any:
        """The stuck[i] outputs as a ctypes array (no allocation: the per-step logging path)."""
        n, fn = self.n, self._calls["get_bool"][1]
        c, vr, buf = self.fmu.component, self._stuck_vr, self._stuck_buf
        self._check("get_bool", fn(c, vr, n, buf) if self.version == 2 else fn(c, vr, n, buf, n))
        return buf

    def statistics(self) -> dict[str, int]:
        """The solver's counters (manip_fmu_statistics, exported by the binary beside the FMI calls)."""
        out = (C.c_long * len(STATISTICS))()
        self.fmu.dll.manip_fmu_statistics(C.c_void_p(self.fmu.component), out)
        return dict(zip(STATISTICS, out, strict=True))

    def stuck(self) -> np.ndarray:
        return np.array(self.stuck_flags(), dtype=bool)

    def mode_flags(self) -> tuple[float, ...]:
        """stuck[i] (0/1) then at_limit[i] (-1/0/+1): the modes, which change only at events."""
        fn = self.fmu.getInteger if self.version == 2 else self.fmu.getInt32
        at = fn(self._at_limit_vr) if self._at_limit_vr else [0] * self.n  # FMUs built before the stops
        return (*map(float, self.stuck_flags()), *map(float, at))

    def at_limit(self) -> np.ndarray:
        """The at_limit[i] outputs: -1 on the lower stop, 0 free, +1 on the upper stop."""
        fn = self.fmu.getInteger if self.version == 2 else self.fmu.getInt32
        return np.array(fn(self._at_limit_vr) if self._at_limit_vr else [0] * self.n, dtype=int)

    # ---- life cycle ---------------------------------------------------------------
    def initialize(
        self,
        tolerance: float | None = None,
        start_time: float = 0.0,
        in_init: Callable[[], None] | None = None,
        **params: float | str,
    ) -> None:
        """Initialization mode: the parameters ``params`` are set, then ``in_init`` runs (a master's
        exchange of initial values), then the mode is left."""
        if self.version == 2:
            self._call(self.fmu.setupExperiment, tolerance, start_time)
            self._call(self.fmu.enterInitializationMode)
        else:
            self._call(self.fmu.enterInitializationMode, tolerance, start_time)
        self.set_values(params)
        if in_init is not None:
            in_init()
        self._call(self.fmu.exitInitializationMode)
        self.time = start_time

    def set_tau(self, tau: Sequence[float] | np.ndarray) -> None:
        self._tau[:] = tau
        n, fn = self.n, self._calls["set"][1]
        c = self.fmu.component
        self._check("set", fn(c, self._tau_vr, n, self._tau_ptr) if self.version == 2 else
                    fn(c, self._tau_vr, n, self._tau_ptr, n))  # fmt: skip

    def set_tau_at(self, address: int) -> None:
        """``set_tau`` with the n torques read from memory at ``address`` (see harness.log.rows.Rows.commit)."""
        n, fn = self.n, self._calls["set_at"][1]
        c = self.fmu.component
        self._check("set_at", fn(c, self._tau_vr, n, address) if self.version == 2 else
                    fn(c, self._tau_vr, n, address, n))  # fmt: skip

    def set_tau_derivatives(self, dtau: Sequence[float] | np.ndarray) -> None:
        """d tau / dt at the current communication point (FMI 2 only): the FMU extrapolates the torques
        linearly over the next step instead of holding them."""
        if self.version != 2:
            raise FMUError("input derivatives are an FMI 2 feature (fmi2SetRealInputDerivatives)")
        self._dtau[:] = dtau
        fn = self._calls["set_derivatives"][1]
        self._check("set_derivatives", fn(self.fmu.component, self._tau_vr, self.n, self._orders, self._dtau_ptr))

    def step(self, h: float) -> None:
        fn = self._calls["do_step"][1]
        if self.version == 2:
            status = fn(self.fmu.component, self.time, h, 1)
        else:
            event, terminate, early = self._flags
            status = fn(self.fmu.component, self.time, h, True, event, terminate, early, self._last_time)
        self._check("do_step", status)
        self.time += h

    def step_ns(self, k: int, h: float) -> None:
        """Step k on libcosim's clock: [t_k, t_k+1] with t_k = (k h in integer ns) / 1e9 (the running sum of h
        drifts from it in the last bits, which moves CVODE's path)."""
        ns = round(h * 1e9)
        self.time = k * ns / 1e9
        self.step((k + 1) * ns / 1e9 - self.time)

    def reset(self) -> None:
        self._call(self.fmu.reset)
        self.time = 0.0

    def close(self) -> None:
        try:
            self.fmu.terminate()
        except Exception:
            pass
        self.fmu.freeInstance()
        self.fmu.freeLibrary()
        shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> Runner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
