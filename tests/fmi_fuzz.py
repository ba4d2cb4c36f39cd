"""A seeded fuzzer of FMI call sequences, with the standard's Co-Simulation and Model Exchange state tables as
its oracle.

It calls an FMU's binary directly (ctypes), FMI 2.0 or 3.0, in any order: every function the FMU
exports, random value references (in range, of the wrong type, out of range), values that include NaN,
±inf, 1e308 and denormals, sizes 0 and 10^5, NULL where the standard allows it (and where it does not,
for the arrays of a call with no values), and serialized states flipped, cut and extended.

A quarter of the sequences instantiate the FMU for Model Exchange. For every call the oracle knows the states
the standard allows it in (FMI 2.0.4 sections 3.2.3 and 4.2.4, FMI 3.0 sections 3.3 and 4.2.1, as the
Reference FMUs' masks transcribe them) and which statuses the call may return
from its arguments. A call outside its states must return Error; after any Error only what the standard
permits after an error may succeed (fmi*SetFMUState, fmi*Reset, fmi*FreeInstance, and FMI 2's getters).
Where this FMU refuses what the standard would allow, the table says so: it is never more permissive.

    python -m tests.fmi_fuzz FMU [--calls N] [--seed S]

tests/test_fmi_fuzz.py runs it short in `make test` (and under ASan/UBSan in `make test-asan`);
`make fuzz` runs it long.
"""

from __future__ import annotations

import argparse
import ctypes as C
import math
import random
import re
import sys
import tempfile
import zipfile
from collections import Counter, deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import platform, platform_tuple
from fmpy.model_description import read_model_description

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
# the states: Instantiated, iNitialization, Step, step Discarded, Terminated, Error (Co-Simulation), and
# eVent and Continuous-time (Model Exchange)
ALL = frozenset("INSDTEVC")

# The states each call group is allowed in. Stricter than the standard in one place, noted.
ALLOWED: dict[str, dict[int, frozenset[str]]] = {
    "any": {2: ALL, 3: ALL},
    "setup": {2: frozenset("I")},
    "enter_init": {2: frozenset("I"), 3: frozenset("I")},
    "exit_init": {2: frozenset("N"), 3: frozenset("N")},
    "terminate": {2: frozenset("SDVC"), 3: frozenset("SDVC")},
    "get": {2: frozenset("NSDTEVC"), 3: frozenset("NSDTVC")},  # FMI 2: getters "for diagnostics" in Error
    "set": {2: frozenset("INSVC"), 3: frozenset("INSVC")},  # FMI 3's masks allow Terminated too: refused here
    "get_state": {2: frozenset("INSDTVC"), 3: frozenset("INSDTVC")},  # in Error there is no state worth saving
    "do_step": {2: frozenset("S"), 3: frozenset("S")},
    "input_derivatives": {2: frozenset("INS")},  # Co-Simulation only
    "status": {2: frozenset("SDT")},
    "derivatives": {2: frozenset("NSVCT"), 3: frozenset("NSVCT")},
    # Model Exchange only: refused in every state of a Co-Simulation instance
    "me_set_time": {2: frozenset("VC"), 3: frozenset("VC")},
    "me_set_states": {2: frozenset("C"), 3: frozenset("C")},
    "me_get": {2: frozenset("NVCTE"), 3: frozenset("NVCT")},
    "me_enter_event": {2: frozenset("C"), 3: frozenset("C")},
    "me_update": {2: frozenset("V"), 3: frozenset("V")},
    "me_enter_continuous": {2: frozenset("V"), 3: frozenset("V")},
    "me_completed": {2: frozenset("C"), 3: frozenset("C")},
    "not_provided": {2: frozenset(), 3: frozenset()},
}

SPECIAL = (math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -5e-324, 0.0, -0.0, 2.2e-308)


@dataclass
class Var:
    vr: int
    name: str
    type: str  # Real Integer Boolean Enumeration (FMI 3: Float64 Int32 Boolean Enumeration, mapped)
    causality: str
    lo: float
    hi: float
    start: float

    @property
    def infinite_ok(self) -> bool:
        """A stop or an effort limit: +-inf means none, and the FMU takes it (its description says so)."""
        return re.fullmatch(r"joint\[\d+\]\.(lower|upper|effort_limit)", self.name) is not None

    def settable(self, state: str) -> bool:
        if self.causality == "parameter":
            return state in "IN"
        return self.causality == "input" and state in "INSVC"


@dataclass
class Saved:
    """A state the fuzzer holds: its pointer and the oracle's state and time when it was taken."""

    ptr: C.c_void_p
    state: str
    time: float
    extreme: bool = False


@dataclass
class Report:
    calls: int = 0
    sequences: int = 0
    statuses: Counter = field(default_factory=Counter)
    states: Counter = field(default_factory=Counter)  # the oracle's state before each call
    violations: list[str] = field(default_factory=list)
    deserialized_bad: int = 0

    def line(self) -> str:
        st = ", ".join(f"{k} {v}" for k, v in sorted(self.statuses.items()))
        return (
            f"{self.calls} calls in {self.sequences} sequences ({st}); {self.deserialized_bad} corrupted states "
            f"refused; {len(self.violations)} violations"
        )


def read_variables(md) -> list[Var]:  # type: ignore[no-untyped-def]
    names = {"Float64": "Real", "Int32": "Integer"}
    out = []
    for v in md.modelVariables:
        lo = -math.inf if v.min is None else float(v.min)
        hi = math.inf if v.max is None else float(v.max)
        if v.type == "Enumeration":
            items = [int(it.value) for it in v.declaredType.items]
            lo, hi = min(items), max(items)
        if v.type == "Boolean":
            lo, hi = 0, 1
        start = (
            0.0
            if v.start in (None, "")
            else float(v.start in ("true", True) or v.start)
            if v.type == "Boolean"
            else float(v.start)
        )
        out.append(Var(v.valueReference, v.name, names.get(v.type, v.type), v.causality, lo, hi, start))
    return out


class Fuzzer:
    """One FMU binary, one version; sequences of random calls against the oracle."""

    def __init__(self, fmu: Path, seed: int, workdir: Path) -> None:
        self.md = read_model_description(str(fmu))
        self.version = int(self.md.fmiVersion[0])
        with zipfile.ZipFile(fmu) as z:
            z.extractall(workdir)
        self.root = workdir
        mid = self.md.coSimulation.modelIdentifier
        lib = workdir / "binaries" / (platform if self.version == 2 else platform_tuple) / f"{mid}.so"
        self.dll = C.CDLL(str(lib))
        self.vars = read_variables(self.md)
        self.by_vr = {v.vr: v for v in self.vars}
        self.max_vr = max(self.by_vr)
        self.rng = random.Random(seed)
        self.report = Report()
        self.messages: list[str] = []
        self.history: deque[str] = deque(maxlen=25)  # the last calls, for a violation's report
        self._keep: list[object] = []  # callbacks, alive as long as the library
        if self.version == 2:
            self._bind2()
        else:
            self._bind3()

    # ---- bindings ---------------------------------------------------------------------------------

    def _fn(self, name: str, restype, *argtypes):  # type: ignore[no-untyped-def]
        f = getattr(self.dll, name)
        f.restype = restype
        f.argtypes = list(argtypes)
        return f

    def _bind2(self) -> None:
        from fmpy.fmi2 import fmi2CallbackFunctions

        def logger(env, name, status, category, fmt, message):  # type: ignore[no-untyped-def]
            self.messages.append(f"{status}: {(message or b'').decode(errors='replace')}")

        # the FMU logs every message as ("%s", message): one variadic argument, taken as a sixth
        logger_type = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p, C.c_char_p)
        cb = fmi2CallbackFunctions()
        cb.logger = C.cast(logger_type(logger), type(cb.logger))
        cb.allocateMemory = C.CFUNCTYPE(C.c_void_p, C.c_size_t, C.c_size_t)(lambda n, s: None)
        cb.freeMemory = C.CFUNCTYPE(None, C.c_void_p)(lambda p: None)
        self._keep += [cb, logger, cb.logger]
        self.callbacks2 = cb

    def _bind3(self) -> None:
        from fmpy.fmi3 import fmi3LogMessageCallback

        def log(env, status, category, message):  # type: ignore[no-untyped-def]
            self.messages.append(f"{status}: {message}")

        self.log3 = fmi3LogMessageCallback(log)
        self._keep.append(self.log3)

    # ---- the instance's life --------------------------------------------------------------------

    def instantiate(self, me: bool = False) -> C.c_void_p | None:
        uri = self.root.joinpath("resources").as_uri()
        if self.version == 3 and me:
            f = self._fn("fmi3InstantiateModelExchange", C.c_void_p, C.c_char_p, C.c_char_p, C.c_char_p, C.c_bool,
                         C.c_bool, C.c_void_p, C.c_void_p)  # fmt: skip
            path = str(self.root / "resources").encode()
            if self.rng.random() < 0.05:
                assert f(b"x", self.md.guid.encode(), None, 0, 0, None, self.log3) is None
            h = f(b"fuzz", self.md.guid.encode(), path, 0, self.rng.random() < 0.3, None, self.log3)
            return C.c_void_p(h) if h else None
        if self.version == 2:
            f = self._fn(
                "fmi2Instantiate", C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p, C.c_void_p, C.c_int, C.c_int
            )
            # bad instantiations first, sometimes: each must give NULL, never crash
            r = self.rng.random()
            if r < 0.05:  # neither fmi2ModelExchange (0) nor fmi2CoSimulation (1)
                assert f(b"x", 2, self.md.guid.encode(), uri.encode(), C.byref(self.callbacks2), 0, 0) is None
            elif r < 0.1:
                assert f(b"x", 1, self.md.guid.encode(), b"file:///nonexistent", C.byref(self.callbacks2), 0, 0) is None
            elif r < 0.12:
                assert f(b"x", 1, self.md.guid.encode(), uri.encode(), None, 0, 0) is None
            kind = 0 if me else 1
            logging = self.rng.random() < 0.3
            h = f(b"fuzz", kind, self.md.guid.encode(), uri.encode(), C.byref(self.callbacks2), 0, logging)
        else:
            f = self._fn(
                "fmi3InstantiateCoSimulation",
                C.c_void_p,
                C.c_char_p,
                C.c_char_p,
                C.c_char_p,
                C.c_bool,
                C.c_bool,
                C.c_bool,
                C.c_bool,
                C.c_void_p,
                C.c_size_t,
                C.c_void_p,
                C.c_void_p,
                C.c_void_p,
            )
            path = str(self.root / "resources").encode()
            r = self.rng.random()
            if r < 0.05:  # event mode is not provided
                assert f(b"x", self.md.guid.encode(), path, 0, 0, 1, 0, None, 0, None, self.log3, None) is None
            elif r < 0.1:
                assert f(b"x", self.md.guid.encode(), None, 0, 0, 0, 0, None, 0, None, self.log3, None) is None
            h = f(
                b"fuzz", self.md.guid.encode(), path, 0, self.rng.random() < 0.3, 0, 0, None, 0, None, self.log3, None
            )
        return C.c_void_p(h) if h else None

    def free(self, inst: C.c_void_p) -> None:
        f = self._fn("fmi2FreeInstance" if self.version == 2 else "fmi3FreeInstance", None, C.c_void_p)
        f(inst)

    # ---- values ----------------------------------------------------------------------------------

    def a_vr(self, want: tuple[str, ...]) -> int:
        """Mostly a variable of the wanted types; sometimes another type, or none at all."""
        r = self.rng.random()
        if r < 0.94:
            pool = [v.vr for v in self.vars if v.type in want] or [0]
            return self.rng.choice(pool)
        if r < 0.98:
            return self.rng.randrange(self.max_vr + 1)
        return self.rng.choice((self.max_vr + 1, self.max_vr + 7, 2**31, 2**32 - 1))

    def a_real(self, v: Var | None) -> float:
        r = self.rng.random()
        if r < 0.04:
            return self.rng.choice(SPECIAL)
        if v and v.causality == "parameter" and r < 0.8:  # near its start value: mostly a valid robot
            return v.start * self.rng.uniform(0.5, 1.5) if r < 0.7 else self.rng.uniform(-10.0, 10.0)
        return self.rng.gauss(0.0, 3.0)

    def an_int(self, v: Var | None) -> int:
        if v and self.rng.random() < 0.8 and math.isfinite(v.lo) and math.isfinite(v.hi):
            return self.rng.randint(int(v.lo), int(v.hi))
        return self.rng.choice((-(2**31), 2**31 - 1, -1, 0, 1, 2, 3, 7))

    def size(self) -> int:
        r = self.rng.random()
        return 0 if r < 0.1 else (100_000 if r < 0.11 else self.rng.randint(1, 4))

    # ---- the oracle --------------------------------------------------------------------------------

    def check(self, name: str, group: str, status: int, state: str, expected: set[int] | None, me: bool = False) -> str:
        """The state after the call; a violation is recorded where the status is not one the tables allow."""
        rep = self.report
        rep.calls += 1
        rep.statuses[status] += 1
        rep.states[state] += 1
        allowed = state in ALLOWED[group].get(self.version, frozenset())
        if (group.startswith("me_") and not me) or (group == "input_derivatives" and me):
            allowed = False  # the other interface's calls
        want = (expected if expected is not None else {OK}) if allowed else {ERROR}
        self.history.append(f"{name}@{state}->{status}")
        if status not in want:
            tail = self.messages[-1] if self.messages else ""
            rep.violations.append(
                f"{name} in state {state}: status {status}, expected {sorted(want)} ({tail}); the calls before: "
                + " ".join(list(self.history)[:-1])
            )
        return "E" if status >= ERROR else state

    # ---- one sequence ------------------------------------------------------------------------------

    def sequence(self, length: int) -> None:
        me = self.rng.random() < 0.25
        inst = self.instantiate(me)
        if inst is None:
            self.report.violations.append(f"instantiation failed: {self.messages[-1:]}")
            return
        self.report.sequences += 1
        st = Sequence(self, inst, me)
        try:
            for _ in range(length):
                st.one_call()
        finally:
            st.free_states()
            self.free(inst)

    def run(self, calls: int, length: int = 200) -> Report:
        while self.report.calls < calls:
            self.sequence(self.rng.randint(1, length))
        return self.report


class Sequence:
    """The oracle's view of one instance: its state, time, the states it holds and their bytes."""

    def __init__(self, fz: Fuzzer, inst: C.c_void_p, me: bool = False) -> None:
        self.fz, self.inst, self.me = fz, inst, me
        self.n = sum(1 for v in fz.vars if v.name.startswith("tau["))
        self.state = "I"
        self.time = 0.0
        self.pending = (False, 1e-6, 0.0)  # fmi2SetupExperiment's tolerance and start, for EnterInit
        self.dirty = False  # parameters set since the model last accepted them: outputs may be refused
        self.extreme = False  # inputs near 1e308: finite, accepted, and outputs may overflow (Error, with why)
        self.saved: list[Saved] = []
        self.blobs: list[tuple[bytes, Saved]] = []
        self.state_size: int | None = None
        v = fz.version
        self.calls: list[Callable[[], None]] = [
            self.set_debug_logging,
            self.enter_init,
            self.exit_init,
            self.terminate,
            self.reset,
            self.get_real,
            self.set_real,
            self.get_int,
            self.set_int,
            self.get_bool,
            self.set_bool,
            self.get_state,
            self.set_state,
            self.free_state,
            self.serialize,
            self.deserialize,
            self.do_step,
            self.not_provided,
            self.no_variables,
            self.directional,
            self.me_set_time,
            self.me_set_states,
            self.me_get,
            self.me_enter_event,
            self.me_update,
            self.me_enter_continuous,
            self.me_completed,
        ]
        if v == 2:
            self.calls += [self.setup_experiment, self.input_derivatives, self.status]
        init = [self.set_real, self.enter_init] + ([self.setup_experiment] if v == 2 else [])
        self.progress = {
            "I": [*init, self.enter_init, self.enter_init],
            "N": [self.set_real, self.get_real, self.exit_init, self.exit_init],
            "S": [self.do_step] * 4
            + [
                self.set_real,
                self.get_real,
                self.get_state,
                self.set_state,
                self.serialize,
                self.deserialize,
                self.terminate,
                self.overload,
            ],
            "D": [self.set_state, self.reset, self.terminate, self.get_real],
            "T": [self.reset, self.get_real, self.get_state],
            "E": [self.reset, self.set_state, self.deserialize],
            "V": [self.me_update] * 3 + [self.me_enter_continuous] * 3 + [self.set_real, self.get_real,
                  self.directional, self.terminate],
            "C": [self.me_set_time, self.me_set_states, self.me_get, self.me_get, self.me_completed, self.me_completed,
                  self.me_enter_event, self.set_real, self.get_real, self.get_state, self.set_state, self.directional,
                  self.serialize, self.deserialize],
        }  # fmt: skip
        # the calls a run needs, weighted up: a sequence reaches Step Mode and steps
        self.weights = [1.0] * len(self.calls)
        for k, c in enumerate(self.calls):
            if c in (self.do_step, self.set_real, self.get_real):
                self.weights[k] = 6.0
            elif c is self.not_provided:
                self.weights[k] = 0.3
            elif c in (self.enter_init, self.exit_init, self.get_state, self.set_state, self.reset):
                self.weights[k] = 3.0

    def prefix(self) -> str:
        return "fmi2" if self.fz.version == 2 else "fmi3"

    def one_call(self) -> None:
        """Half the calls an importer's next move from the current state; the rest any call at all."""
        rng = self.fz.rng
        if rng.random() < 0.5:
            rng.choice(self.progress[self.state])()
        else:
            rng.choices(self.calls, self.weights)[0]()

    def done(self, name: str, group: str, status: int, expected: set[int] | None = None) -> int:
        self.state = self.fz.check(name, group, status, self.state, expected, self.me)
        return status

    # ---- life cycle --------------------------------------------------------------------------------

    def set_debug_logging(self) -> None:
        cats = [b"logEvents", b"logStatusError", b"logCalls", b"noSuchCategory", None]
        pick = self.fz.rng.sample(cats, self.fz.rng.randint(0, len(cats)))
        arr = (C.c_char_p * len(pick))(*pick) if pick and self.fz.rng.random() < 0.9 else None
        f = self.fz._fn(f"{self.prefix()}SetDebugLogging", C.c_int, C.c_void_p, C.c_int, C.c_size_t, C.c_void_p)
        self.done("SetDebugLogging", "any", f(self.inst, self.fz.rng.random() < 0.5, len(pick), arr))

    def _tolerance(self) -> tuple[bool, float, float]:
        rng = self.fz.rng
        tol = (
            rng.choice((1e-6, 1e-8, 1e-4)) if rng.random() < 0.8 else rng.choice((0.0, -1.0, math.nan, math.inf, 1e308))
        )
        start = rng.choice((0.0, 0.0, 1.5, -2.0)) if rng.random() < 0.9 else rng.choice((math.nan, math.inf))
        return rng.random() < 0.7, tol, start

    @staticmethod
    def _valid(defined: bool, tol: float, start: float) -> bool:
        return (not defined or (tol > 0 and math.isfinite(tol))) and math.isfinite(start)

    def setup_experiment(self) -> None:
        defined, tol, start = self._tolerance()
        f = self.fz._fn(
            "fmi2SetupExperiment", C.c_int, C.c_void_p, C.c_int, C.c_double, C.c_double, C.c_int, C.c_double
        )
        before = self.state
        if self.done("SetupExperiment", "setup", f(self.inst, defined, tol, start, 0, 0.0)) == OK and before == "I":
            self.pending = (defined, tol, start)

    def enter_init(self) -> None:
        if self.fz.version == 2:
            f = self.fz._fn("fmi2EnterInitializationMode", C.c_int, C.c_void_p)
            defined, tol, start = self.pending
            status = f(self.inst)
        else:
            defined, tol, start = self._tolerance()
            f = self.fz._fn(
                "fmi3EnterInitializationMode",
                C.c_int,
                C.c_void_p,
                C.c_bool,
                C.c_double,
                C.c_double,
                C.c_bool,
                C.c_double,
            )
            status = f(self.inst, defined, tol, start, 0, 0.0)
        before = self.state
        want = {OK} if self._valid(defined, tol, start) else {ERROR}
        if self.done("EnterInitializationMode", "enter_init", status, want) == OK and before == "I":
            self.state, self.time = "N", start

    def exit_init(self) -> None:
        f = self.fz._fn(f"{self.prefix()}ExitInitializationMode", C.c_int, C.c_void_p)
        before = self.state
        # parameters set at random may be refused by the model here (a negative mass): Error, with a message
        if self.done("ExitInitializationMode", "exit_init", f(self.inst), {OK, ERROR}) == OK and before == "N":
            self.state, self.dirty = ("V" if self.me else "S"), False

    def terminate(self) -> None:
        f = self.fz._fn(f"{self.prefix()}Terminate", C.c_int, C.c_void_p)
        before = self.state
        if self.done("Terminate", "terminate", f(self.inst)) == OK and before in "SDVC":
            self.state = "T"

    def reset(self) -> None:
        f = self.fz._fn(f"{self.prefix()}Reset", C.c_int, C.c_void_p)
        if self.done("Reset", "any", f(self.inst)) == OK:
            self.state, self.time, self.pending, self.dirty, self.extreme = "I", 0.0, (False, 1e-6, 0.0), False, False

    # ---- variables --------------------------------------------------------------------------------

    def _refs(self, want: str) -> list[int]:
        n = self.fz.size()
        types = self._types(want)
        if n == 100_000:
            pool = [v.vr for v in self.fz.vars if v.type in types] or [0]
            return [pool[k % len(pool)] for k in range(n)]
        return [self.fz.a_vr(types) for _ in range(n)]

    def _get(self, name: str, want: str, ctype) -> None:  # type: ignore[no-untyped-def]
        refs = self._refs(want)
        n = len(refs)
        vr = (C.c_uint * n)(*refs) if n else None
        out = (ctype * n)() if n else None
        if self.fz.version == 2:
            f = self.fz._fn(f"fmi2Get{name}", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p)
            status = f(self.inst, vr, n, out)
            mismatch = False
        else:
            f = self.fz._fn(f"fmi3Get{name}", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p, C.c_size_t)
            mismatch = n > 0 and self.fz.rng.random() < 0.05
            status = f(self.inst, vr, n, out, n + 1 if mismatch else n)  # nValues > n: arrays are refused
        ok = not mismatch and all(r in self.fz.by_vr and self.fz.by_vr[r].type in self._types(want) for r in refs)
        # before ExitInitializationMode, outputs of parameters the model refuses are refused with them
        want_ok = {OK, ERROR} if (self.dirty and self.state in "IN") or self.extreme else {OK}
        self.done(f"Get{name}", "get", status, want_ok if ok else {ERROR})

    def _types(self, want: str) -> tuple[str, ...]:
        # FMI 2 reads Enumerations with fmi2GetInteger; FMI 3 with fmi3GetInt64
        if want == "Integer" and self.fz.version == 2:
            return ("Integer", "Enumeration")
        return (want,)

    def _set(self, name: str, want: str, ctype, value: Callable[[Var | None], float | int]) -> None:  # type: ignore[no-untyped-def]
        refs = self._refs(want)
        n = len(refs)
        vals = [value(self.fz.by_vr.get(r)) for r in refs]
        vr = (C.c_uint * n)(*refs) if n else None
        arr = (ctype * n)(*vals) if n else None
        if self.fz.version == 2:
            f = self.fz._fn(f"fmi2Set{name}", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p)
            status = f(self.inst, vr, n, arr)
        else:
            f = self.fz._fn(f"fmi3Set{name}", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p, C.c_size_t)
            status = f(self.inst, vr, n, arr, n)
        stored = [arr[k] for k in range(n)] if n else []  # as C received them (c_bool: 0 or 1)
        ok = all(
            r in self.fz.by_vr
            and self.fz.by_vr[r].type in self._types(want)
            and self.fz.by_vr[r].settable(self.state)
            and (math.isfinite(x) or (math.isinf(x) and self.fz.by_vr[r].infinite_ok))
            and self.fz.by_vr[r].lo <= x <= self.fz.by_vr[r].hi
            for r, x in zip(refs, stored, strict=True)
        )
        if self.done(f"Set{name}", "set", status, {OK} if ok else {ERROR}) == OK:
            self.dirty = self.dirty or any(self.fz.by_vr[r].causality == "parameter" for r in refs)
            self.extreme = self.extreme or any(
                self.fz.by_vr[r].causality == "input" and abs(x) >= 1e300 for r, x in zip(refs, stored, strict=True)
            )

    def overload(self) -> None:
        """Every input at 1e300: finite, so accepted, and the next step's motion overflows (a Discard)."""
        inputs = [v.vr for v in self.fz.vars if v.causality == "input"]
        n = len(inputs)
        name = "fmi2SetReal" if self.fz.version == 2 else "fmi3SetFloat64"
        f = self.fz._fn(name, C.c_int, C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p, C.c_size_t)
        status = f(self.inst, (C.c_uint * n)(*inputs), n, (C.c_double * n)(*[1e300] * n), n)  # FMI 2: 5th unused
        if self.done("SetReal(1e300)", "set", status, {OK} if self.state in "INS" else {ERROR}) == OK:
            self.extreme = True

    def get_real(self) -> None:
        self._get("Real" if self.fz.version == 2 else "Float64", "Real", C.c_double)

    def set_real(self) -> None:
        self._set("Real" if self.fz.version == 2 else "Float64", "Real", C.c_double, self.fz.a_real)

    def get_int(self) -> None:
        if self.fz.version == 2 or self.fz.rng.random() < 0.5:
            self._get("Integer" if self.fz.version == 2 else "Int32", "Integer", C.c_int)
        else:
            self._get("Int64", "Enumeration", C.c_int64)

    def set_int(self) -> None:
        if self.fz.version == 2 or self.fz.rng.random() < 0.5:
            self._set("Integer" if self.fz.version == 2 else "Int32", "Integer", C.c_int, self.fz.an_int)
        else:
            self._set("Int64", "Enumeration", C.c_int64, self.fz.an_int)

    def get_bool(self) -> None:
        self._get("Boolean", "Boolean", C.c_int if self.fz.version == 2 else C.c_bool)

    def set_bool(self) -> None:
        self._set("Boolean", "Boolean", C.c_int if self.fz.version == 2 else C.c_bool, self.fz.an_int)

    def no_variables(self) -> None:
        """Types the FMU has no variables of: none is fine, any is an Error."""
        kinds = ("String", "Float32", "Int8", "UInt8", "Int16", "UInt16", "UInt32", "UInt64", "Binary")
        name = "String" if self.fz.version == 2 else self.fz.rng.choice(kinds)
        n = self.fz.rng.choice((0, 0, 1, 3))
        vr = (C.c_uint * n)(*[self.fz.a_vr(("Real",)) for _ in range(n)]) if n else None
        buf = (C.c_uint64 * max(n, 1))()
        get = self.fz.rng.random() < 0.5
        verb = "Get" if get else "Set"
        if self.fz.version == 2:
            f = self.fz._fn(f"fmi2{verb}{name}", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p)
            status = f(self.inst, vr, n, buf)
        elif name == "Binary":  # (instance, vr, nvr, valueSizes, values, nValues)
            sizes = (C.c_size_t * max(n, 1))()
            f = self.fz._fn(f"fmi3{verb}Binary", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p, C.c_void_p,
                            C.c_size_t)  # fmt: skip
            status = f(self.inst, vr, n, sizes, buf, n)
        else:
            f = self.fz._fn(f"fmi3{verb}{name}", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p, C.c_size_t)
            status = f(self.inst, vr, n, buf, n)
        self.done(f"{verb}{name}", "get" if get else "set", status, {OK} if n == 0 else {ERROR})

    # ---- FMU states ----------------------------------------------------------------------------

    def get_state(self) -> None:
        ptr = C.c_void_p()
        f = self.fz._fn(
            f"{self.prefix()}GetFMUstate" if self.fz.version == 2 else "fmi3GetFMUState",
            C.c_int,
            C.c_void_p,
            C.c_void_p,
        )
        before, t = self.state, self.time
        if self.done("GetFMUState", "get_state", f(self.inst, C.byref(ptr))) == OK and before in "INSDTVC":
            self.saved.append(Saved(ptr, before, t, self.extreme))

    def set_state(self) -> None:
        name = "fmi2SetFMUstate" if self.fz.version == 2 else "fmi3SetFMUState"
        f = self.fz._fn(name, C.c_int, C.c_void_p, C.c_void_p)
        if not self.saved or self.fz.rng.random() < 0.05:
            self.done("SetFMUState(NULL)", "any", f(self.inst, None), {ERROR})
            return
        s = self.fz.rng.choice(self.saved)
        if self.done("SetFMUState", "any", f(self.inst, s.ptr)) == OK:
            self.state, self.time, self.extreme = s.state, s.time, s.extreme
            self.dirty = s.state in "IN"  # its parameters: not yet accepted by the model

    def free_state(self) -> None:
        name = "fmi2FreeFMUstate" if self.fz.version == 2 else "fmi3FreeFMUState"
        f = self.fz._fn(name, C.c_int, C.c_void_p, C.c_void_p)
        if not self.saved or self.fz.rng.random() < 0.1:
            self.done("FreeFMUState(NULL)", "any", f(self.inst, None))
            return
        s = self.saved.pop(self.fz.rng.randrange(len(self.saved)))
        self.done("FreeFMUState", "any", f(self.inst, C.byref(s.ptr)))
        if s.ptr.value is not None:
            self.fz.report.violations.append("FreeFMUState did not set *FMUState to NULL")

    def free_states(self) -> None:
        name = "fmi2FreeFMUstate" if self.fz.version == 2 else "fmi3FreeFMUState"
        f = self.fz._fn(name, C.c_int, C.c_void_p, C.c_void_p)
        for s in self.saved:
            f(self.inst, C.byref(s.ptr))
        self.saved.clear()

    def serialize(self) -> None:
        if not self.saved:
            return
        v2 = self.fz.version == 2
        size_fn = self.fz._fn(
            "fmi2SerializedFMUstateSize" if v2 else "fmi3SerializedFMUStateSize",
            C.c_int,
            C.c_void_p,
            C.c_void_p,
            C.c_void_p,
        )
        s = self.fz.rng.choice(self.saved)
        size = C.c_size_t()
        if self.done("SerializedFMUStateSize", "any", size_fn(self.inst, s.ptr, C.byref(size))) != OK:
            return
        if self.state_size is not None and size.value != self.state_size:
            self.fz.report.violations.append(f"serialized size changed: {self.state_size} -> {size.value}")
        self.state_size = size.value
        have = size.value if self.fz.rng.random() < 0.9 else self.fz.rng.randrange(size.value)
        buf = (C.c_uint8 * max(have, 1))()
        f = self.fz._fn(
            "fmi2SerializeFMUstate" if v2 else "fmi3SerializeFMUState",
            C.c_int,
            C.c_void_p,
            C.c_void_p,
            C.c_void_p,
            C.c_size_t,
        )
        if (
            self.done("SerializeFMUState", "any", f(self.inst, s.ptr, buf, have), {OK if have == size.value else ERROR})
            == OK
        ):
            self.blobs.append((bytes(buf)[:have], s))

    def deserialize(self) -> None:
        if not self.blobs:
            return
        data, source = self.fz.rng.choice(self.blobs)
        rng = self.fz.rng
        r = rng.random()
        if r < 0.4:
            bad = data
        elif r < 0.7:  # bytes flipped anywhere
            b = bytearray(data)
            for _ in range(rng.randint(1, 3)):
                b[rng.randrange(len(b))] ^= rng.randint(1, 255)
            bad = bytes(b)
        elif r < 0.9:  # cut
            bad = data[: rng.randrange(len(data))]
        else:  # extended
            bad = data + bytes(rng.randint(1, 16))
        v2 = self.fz.version == 2
        f = self.fz._fn(
            "fmi2DeSerializeFMUstate" if v2 else "fmi3DeserializeFMUState",
            C.c_int,
            C.c_void_p,
            C.c_char_p,
            C.c_size_t,
            C.c_void_p,
        )
        ptr = C.c_void_p()
        intact = bad == data
        status = self.done(
            "DeserializeFMUState", "any", f(self.inst, bad, len(bad), C.byref(ptr)), {OK} if intact else {ERROR}
        )
        if not intact:
            self.fz.report.deserialized_bad += 1
        if status == OK:
            self.saved.append(Saved(ptr, source.state, source.time, source.extreme))

    # ---- stepping --------------------------------------------------------------------------------

    def do_step(self) -> None:
        rng = self.fz.rng
        r = rng.random()
        t = self.time if r < 0.85 else rng.choice((self.time + 1.0, math.nan, math.inf, -1.0))
        h = rng.choice((1e-3, 1e-3, 1e-2, 2e-4, 0.0)) if rng.random() < 0.9 else rng.choice((-1e-3, math.nan, math.inf))
        valid = t == self.time and math.isfinite(h) and h >= 0.0
        before = self.state
        if self.fz.version == 2:
            f = self.fz._fn("fmi2DoStep", C.c_int, C.c_void_p, C.c_double, C.c_double, C.c_int)
            status = f(self.inst, t, h, 1)
        else:
            f = self.fz._fn(
                "fmi3DoStep",
                C.c_int,
                C.c_void_p,
                C.c_double,
                C.c_double,
                C.c_bool,
                C.c_void_p,
                C.c_void_p,
                C.c_void_p,
                C.c_void_p,
            )
            flags = [C.c_bool() for _ in range(3)]
            last = C.c_double()
            outs = [C.byref(x) for x in flags] + [C.byref(last)]
            if rng.random() < 0.1:
                outs = [None] * 4
            status = f(self.inst, t, h, 1, *outs)
        # huge torques overflow the motion: CVODE fails, the step is discarded
        st = self.done("DoStep", "do_step", status, {OK, DISCARD} if valid else {ERROR})
        if before == "S" and st == OK:
            self.time = t + h
        elif before == "S" and st == DISCARD:
            self.state = "D"

    def input_derivatives(self) -> None:
        rng = self.fz.rng
        refs = self._refs("Real")
        n = len(refs)
        orders = [rng.choice((1, 1, 1, 2, 0, -1)) for _ in range(n)]
        vals = [self.fz.a_real(None) for _ in range(n)]
        f = self.fz._fn(
            "fmi2SetRealInputDerivatives", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p, C.c_void_p
        )
        status = f(
            self.inst,
            (C.c_uint * n)(*refs) if n else None,
            n,
            (C.c_int * n)(*orders) if n else None,
            (C.c_double * n)(*vals) if n else None,
        )
        ok = all(
            r in self.fz.by_vr
            and self.fz.by_vr[r].causality == "input"
            and self.fz.by_vr[r].type == "Real"
            and o >= 1
            and math.isfinite(x)
            for r, o, x in zip(refs, orders, vals, strict=True)
        )
        want = ({WARNING} if any(o > 1 for o in orders) else {OK}) if ok else {ERROR}
        self.done("SetRealInputDerivatives", "input_derivatives", status, want)

    def status(self) -> None:
        rng = self.fz.rng
        kind = rng.choice((0, 1, 2, 3, 7, -1))
        typ, ctype, supported = rng.choice(
            (
                ("", C.c_int, (0,)),
                ("Real", C.c_double, (2,)),
                ("Integer", C.c_int, ()),
                ("Boolean", C.c_int, (3,)),
                ("String", C.c_char_p, ()),
            )
        )
        f = self.fz._fn(f"fmi2Get{typ}Status", C.c_int, C.c_void_p, C.c_int, C.c_void_p)
        null = rng.random() < 0.05
        out = ctype()
        status = f(self.inst, kind, None if null else C.byref(out))
        # a status kind the FMU cannot give is a Discard (FMI 2.0.4 section 4.2.3)
        want = {ERROR} if null else ({OK} if kind in supported else {DISCARD})
        self.done(f"Get{typ}Status", "status", status, want)

    def not_provided(self) -> None:
        """Functions the FMU does not provide: output derivatives, Co-Simulation's event mode, clocks."""
        rng = self.fz.rng
        if self.fz.version == 2:
            names = ("fmi2GetRealOutputDerivatives", "fmi2CancelStep")
        else:
            names = (
                "fmi3EnterConfigurationMode",
                "fmi3ExitConfigurationMode",
                "fmi3EnterStepMode",
                "fmi3GetOutputDerivatives",
                "fmi3ActivateModelPartition",
                "fmi3GetClock",
                "fmi3SetClock",
                "fmi3EvaluateDiscreteStates",
                "fmi3GetNumberOfVariableDependencies",
                "fmi3GetVariableDependencies",
                "fmi3GetIntervalDecimal",
                "fmi3GetIntervalFraction",
                "fmi3GetShiftDecimal",
                "fmi3GetShiftFraction",
                "fmi3SetIntervalDecimal",
                "fmi3SetIntervalFraction",
                "fmi3SetShiftDecimal",
                "fmi3SetShiftFraction",
            )
        name = rng.choice(names)
        f = getattr(self.fz.dll, name)
        f.restype = C.c_int
        # every argument a pointer to zeroed memory, or zero: the FMU must refuse before reading any
        scratch = [(C.c_uint64 * 8)() for _ in range(10)]
        args = [C.c_void_p(self.inst.value)] + [
            C.cast(s, C.c_void_p) if rng.random() < 0.5 else C.c_void_p(0) for s in scratch
        ]
        f.argtypes = [C.c_void_p] * len(args)
        self.done(name.removeprefix(self.prefix()), "not_provided", f(*args), {ERROR})


    # ---- Model Exchange and derivatives -------------------------------------------------------------

    def _reals(self, count: int) -> tuple[object, list[float]]:
        rng = self.fz.rng
        vals = [rng.choice(SPECIAL) if rng.random() < 0.03 else rng.gauss(0.0, 1.0) for _ in range(count)]
        return ((C.c_double * count)(*vals) if count and rng.random() > 0.03 else None), vals

    def _count(self) -> int:
        r = self.fz.rng.random()
        return 2 * self.n if r < 0.9 else self.fz.rng.choice((0, 1, 2 * self.n - 1, 2 * self.n + 1, 100_000))

    def me_set_time(self) -> None:
        rng = self.fz.rng
        t = self.time + rng.choice((0.0, 1e-3, 0.01)) if rng.random() < 0.95 else rng.choice((math.nan, math.inf))
        f = self.fz._fn(f"{self.prefix()}SetTime", C.c_int, C.c_void_p, C.c_double)
        before = self.state
        if self.done("SetTime", "me_set_time", f(self.inst, t), {OK} if math.isfinite(t) else {ERROR}) == OK and \
                before in "VC":  # fmt: skip
            self.time = t

    def me_set_states(self) -> None:
        nx = self._count()
        arr, vals = self._reals(nx)
        f = self.fz._fn(f"{self.prefix()}SetContinuousStates", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t)
        ok = nx == 2 * self.n and arr is not None and all(math.isfinite(v) for v in vals)
        if self.done("SetContinuousStates", "me_set_states", f(self.inst, arr, nx), {OK} if ok else {ERROR}) == OK:
            # states near 1e308: finite, accepted, and the outputs' dynamics may overflow (Error, with why)
            self.extreme = self.extreme or any(abs(v) >= 1e300 for v in vals)

    def me_get(self) -> None:
        rng = self.fz.rng
        fn = rng.choice(("GetContinuousStates", "GetNominalsOfContinuousStates", "GetEventIndicators",
                         "GetDerivatives" if self.fz.version == 2 else "GetContinuousStateDerivatives"))  # fmt: skip
        nx = self._count()
        out = (C.c_double * max(nx, 1))() if rng.random() > 0.03 else None
        f = self.fz._fn(f"{self.prefix()}{fn}", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t)
        ok = nx == 2 * self.n and (out is not None or nx == 0)
        # the dynamics of random states and parameters may fail (a singular mass matrix, an overflow): Error
        want = ({OK, ERROR} if fn in ("GetEventIndicators", "GetDerivatives", "GetContinuousStateDerivatives")
                else {OK}) if ok else {ERROR}  # fmt: skip
        self.done(fn, "me_get", f(self.inst, out, nx), want)

    def me_enter_event(self) -> None:
        f = self.fz._fn(f"{self.prefix()}EnterEventMode", C.c_int, C.c_void_p)
        before = self.state
        if self.done("EnterEventMode", "me_enter_event", f(self.inst)) == OK and before == "C":
            self.state = "V"

    def me_update(self) -> None:
        if self.fz.version == 2:
            info = (C.c_int * 6)() if self.fz.rng.random() > 0.05 else None  # fmi2EventInfo: 5 ints, a double
            f = self.fz._fn("fmi2NewDiscreteStates", C.c_int, C.c_void_p, C.c_void_p)
            status = f(self.inst, info)
            ok = info is not None
        else:
            flags = [C.c_bool() for _ in range(5)]
            nxt = C.c_double()
            f = self.fz._fn("fmi3UpdateDiscreteStates", C.c_int, C.c_void_p, *([C.c_void_p] * 6))
            status = f(self.inst, *[C.byref(x) for x in flags], C.byref(nxt))
            ok = True
        # the event's dynamics may fail like GetDerivatives
        self.done("NewDiscreteStates" if self.fz.version == 2 else "UpdateDiscreteStates", "me_update", status,
                  {OK, ERROR} if ok else {ERROR})  # fmt: skip

    def me_enter_continuous(self) -> None:
        f = self.fz._fn(f"{self.prefix()}EnterContinuousTimeMode", C.c_int, C.c_void_p)
        before = self.state
        if self.done("EnterContinuousTimeMode", "me_enter_continuous", f(self.inst)) == OK and before == "V":
            self.state = "C"

    def me_completed(self) -> None:
        a, b = (C.c_int() if self.fz.version == 2 else C.c_bool()), (C.c_int() if self.fz.version == 2 else C.c_bool())
        null = self.fz.rng.random() < 0.05
        f = self.fz._fn(f"{self.prefix()}CompletedIntegratorStep", C.c_int, C.c_void_p, C.c_int, C.c_void_p,
                        C.c_void_p)  # fmt: skip
        status = f(self.inst, 1, None if null else C.byref(a), C.byref(b))
        self.done("CompletedIntegratorStep", "me_completed", status, {ERROR} if null else {OK})

    def directional(self) -> None:
        rng = self.fz.rng
        fz = self.fz
        unknowns = [fz.a_vr(("Real",)) for _ in range(rng.randint(0, 4))]
        knowns = [fz.a_vr(("Real",)) for _ in range(rng.randint(0, 4))]
        nu, nk = len(unknowns), len(knowns)
        seed, _ = self._reals(nk)
        out = (C.c_double * max(nu, 1))()
        u_arr, k_arr = (C.c_uint * max(nu, 1))(*unknowns), (C.c_uint * max(nk, 1))(*knowns)
        if fz.version == 2:
            f = fz._fn("fmi2GetDirectionalDerivative", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p,
                       C.c_size_t, C.c_void_p, C.c_void_p)  # fmt: skip
            status = f(self.inst, u_arr, nu, k_arr, nk, seed, out)
        else:
            f = fz._fn("fmi3GetDirectionalDerivative", C.c_int, C.c_void_p, C.c_void_p, C.c_size_t, C.c_void_p,
                       C.c_size_t, C.c_void_p, C.c_size_t, C.c_void_p, C.c_size_t)  # fmt: skip
            status = f(self.inst, u_arr, nu, k_arr, nk, seed, nk, out, nu)
        # which unknowns and knowns are differentiable is the FMU's to say (Error, with why); never a crash
        self.done("GetDirectionalDerivative", "derivatives", status, {OK, ERROR})


def fuzz(fmu: Path, calls: int, seed: int) -> Report:
    with tempfile.TemporaryDirectory() as tmp:
        return Fuzzer(fmu, seed, Path(tmp)).run(calls)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("fmu", type=Path, nargs="+")
    ap.add_argument("--calls", type=int, default=100_000, help="calls per FMU")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    bad = 0
    for path in args.fmu:
        rep = fuzz(path, args.calls, args.seed)
        print(f"{path.name}: {rep.line()}")
        for v in rep.violations[:20]:
            print("  ", v)
        bad += len(rep.violations)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
