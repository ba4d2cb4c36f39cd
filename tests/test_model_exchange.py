"""Model Exchange (fmu_src/fmu/model_exchange.c): the arm FMU integrated by its importer.

- FMPy's ME simulation (CVode) and a fmusim-style loop of our own (scipy's DOP853 between the events, the
  FMI calls in the standard's order) against the Co-Simulation run of the same FMU: q to 1e-6 at
  tolerance 1e-10, smooth friction, FMI 2 and 3.
- Stick-slip under ME: a joint held below break-away does not move at all (|dq| = 0), breaks away at
  tau = its static limit (the closed form t* = static / slope of a torque ramp) to 1e-6, as the
  Co-Simulation does, and the arm gains no energy beyond the work of its torque.
- The directional (and FMI 3 adjoint) derivatives against central differences of the FMU's own values.
- ME's call sequences: refused out of order with a message, state saved and restored bitwise.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model
from scipy.integrate import solve_ivp

from harness.fmu.build import build_fmu
from harness.fmu.runner import LogRecord, Runner, fmi2_callbacks
from harness.robots.presets import panda, puma560

H = 1e-2


@pytest.fixture(scope="module")
def fmus(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    root = tmp_path_factory.mktemp("me")
    cache: dict[tuple[str, int], Path] = {}

    def get(name: str, version: int) -> Path:
        if (name, version) not in cache:
            robot = puma560() if name == "puma560" else panda().without_limits()
            out = root / f"{name}-{version}.fmu"
            cache[name, version] = build_fmu(robot, out, version, platforms=("x86_64-linux",))
        return cache[name, version]

    return get


def names(base: str, n: int) -> list[str]:
    return [f"{base}[{i + 1}]" for i in range(n)]


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("name", ["puma560", "panda"])
def test_fmpy_model_exchange_equals_the_co_simulation(fmus, name, version):
    path = fmus(name, version)
    n = 6 if name == "puma560" else 7
    out = names("q", n)
    kw = dict(stop_time=1.0, relative_tolerance=1e-10, output_interval=H, start_values={"friction_model": 1},
              output=out)  # fmt: skip
    me = simulate_fmu(str(path), fmi_type="ModelExchange", solver="CVode", **kw)
    cs = simulate_fmu(str(path), fmi_type="CoSimulation", **kw)
    q_me = np.column_stack([me[o] for o in out])
    q_cs = np.column_stack([cs[o] for o in out])
    assert q_me.shape == q_cs.shape == (101, n)
    assert np.abs(q_cs[-1] - q_cs[0]).max() > 0.1  # the arm moves (it falls)
    np.testing.assert_allclose(q_me, q_cs, rtol=0, atol=1e-6)


class Loop:
    """A fmusim-style Model Exchange loop over FMPy's low-level classes: an integrator of its own (scipy's
    DOP853) between events, which it locates on the event indicators' sign changes by bisection."""

    def __init__(self, path: Path, version: int, start: dict[str, float], tau=None) -> None:  # type: ignore[no-untyped-def]
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        import tempfile
        import zipfile

        self.dir = tempfile.mkdtemp()
        zipfile.ZipFile(path).extractall(self.dir)
        cls = FMU2Model if version == 2 else FMU3Model
        kw = {"guid": self.md.guid}  # FMPy takes the FMI 3 instantiation token as guid too
        self.fmu = cls(unzipDirectory=self.dir, modelIdentifier=self.md.modelExchange.modelIdentifier,
                       instanceName="loop", **kw)  # fmt: skip
        self.version = version
        self.log: list[LogRecord] = []  # the FMU's messages
        if version == 2:
            self._cb = fmi2_callbacks(self)  # kept as long as the instance (FMPy's proxy calls its logger)
            self.fmu.instantiate(callbacks=self._cb)
        else:
            self.fmu.instantiate(logMessage=self._log3)
        self.n = len([v for v in self.md.modelVariables if v.name.startswith("tau[")])
        self.tau = tau or (lambda t: np.zeros(self.n))
        self.nx, self.nz = 2 * self.n, 2 * self.n
        if version == 2:
            self.fmu.setupExperiment(tolerance=1e-10, startTime=0.0)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(tolerance=1e-10, startTime=0.0)
        self.set_real(start)
        self.fmu.exitInitializationMode()
        self.update()
        self.fmu.enterContinuousTimeMode()

    def _log2(self, env: object, name: bytes, status: int, category: bytes, message: bytes) -> None:
        self.log.append(LogRecord(int(status), category.decode(), message.decode()))

    def _log3(self, env: object, status: int, category: bytes, message: bytes) -> None:
        self.log.append(LogRecord(int(status), category.decode(), message.decode()))

    def _read(self, fn, count: int) -> np.ndarray:  # type: ignore[no-untyped-def]
        buf = (ctypes.c_double * count)()
        fn(buf, count)
        return np.array(buf)

    def states(self) -> np.ndarray:
        return self._read(self.fmu.getContinuousStates, self.nx)

    def derivatives(self) -> np.ndarray:
        return self._read(self.fmu.getDerivatives if self.version == 2 else self.fmu.getContinuousStateDerivatives,
                          self.nx)  # fmt: skip

    def set_states(self, x: np.ndarray) -> None:
        self.fmu.setContinuousStates((ctypes.c_double * self.nx)(*x), self.nx)

    def set_real(self, values: dict[str, float]) -> None:
        for k, v in values.items():
            var = next(x for x in self.md.modelVariables if x.name == k)
            if var.type in ("Enumeration", "Integer", "Int32", "Int64"):
                (self.fmu.setInteger if self.version == 2 else self.fmu.setInt64)([self.vr[k]], [int(v)])
            else:
                (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)([self.vr[k]], [float(v)])

    def get_real(self, keys: list[str]) -> np.ndarray:
        fn = self.fmu.getReal if self.version == 2 else self.fmu.getFloat64
        return np.array(fn([self.vr[k] for k in keys]))

    def update(self) -> bool:
        """The event iteration; whether the states changed."""
        changed = False
        while True:
            if self.version == 2:
                info = self.fmu.newDiscreteStates()
                need, changed = info[0], changed or bool(info[3])
            else:
                need, _, _, values_changed, _, _ = self.fmu.updateDiscreteStates()
                changed = changed or bool(values_changed)
            if not need:
                return changed

    def f(self, t: float, x: np.ndarray) -> np.ndarray:
        self.fmu.setTime(t)
        self.set_real(dict(zip(names("tau", self.n), self.tau(t), strict=True)))
        self.set_states(x)
        return self.derivatives()

    def z(self, t: float, x: np.ndarray) -> np.ndarray:
        self.f(t, x)
        return self._read(self.fmu.getEventIndicators, self.nz)

    def run(self, stop: float, h: float) -> tuple[np.ndarray, np.ndarray, list[float]]:
        t, x = 0.0, self.states()
        ts, xs, events = [t], [x.copy()], []
        while t < stop - 1e-12:
            t1 = min(t + h, stop)
            z0 = self.z(t, x)
            sol = solve_ivp(self.f, (t, t1), x, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True)
            x1 = sol.y[:, -1]
            z1 = self.z(t1, x1)
            if np.any((z0 > 0) & (z1 <= 0)):  # an event in (t, t1]: bisect to 1e-12 s
                lo, hi = t, t1
                while hi - lo > 1e-12:
                    mid = 0.5 * (lo + hi)
                    zm = self.z(mid, sol.sol(mid))
                    if np.any((z0 > 0) & (zm <= 0)):
                        hi = mid
                    else:
                        lo = mid
                t1, x1 = hi, sol.sol(hi)
                self.f(t1, x1)
                self.fmu.enterEventMode()
                if self.update():
                    x1 = self.states()
                self.fmu.enterContinuousTimeMode()
                events.append(t1)
            else:
                self.f(t1, x1)
            self.fmu.completedIntegratorStep()
            t, x = t1, x1
            ts.append(t)
            xs.append(x.copy())
        return np.array(ts), np.array(xs), events

    def close(self) -> None:
        try:
            self.fmu.terminate()
        except Exception:  # an instance in the error state: freed all the same
            pass
        self.fmu.freeInstance()


@pytest.mark.parametrize("version", [2, 3])
def test_a_fmusim_style_loop_equals_the_co_simulation(fmus, version):
    path = fmus("puma560", version)
    loop = Loop(path, version, {"friction_model": 1})
    t, x, _ = loop.run(0.5, H)
    loop.close()
    cs = Runner(path)
    cs.initialize(tolerance=1e-10, friction_model="smooth")
    q_cs = [cs.vector("q")]
    for _ in range(len(t) - 1):
        cs.step(H)
        q_cs.append(cs.vector("q"))
    cs.close()
    np.testing.assert_allclose(x[:, :6], np.array(q_cs), rtol=0, atol=1e-6)


STATIC_1 = puma560().joints[0].friction.static  # N m


@pytest.mark.parametrize("version", [2, 3])
def test_stick_slip_under_model_exchange(fmus, version):
    """The PUMA 560 without gravity and a torque ramp tau_1 = 10 t on its base joint: every joint holds
    exactly (q = q0, bit for bit) until tau_1 reaches joint 1's static limit, at t* = static / 10; then
    joint 1 slips. ME (FMPy's CVode, and our loop) and CS (the ramp passed as input derivatives, so that
    CVODE's root finder sees the same continuous torque) find t* to 1e-6; the kinetic energy stays below
    the work the torque did."""
    path = fmus("puma560", version)
    t_star = STATIC_1 / 10.0
    zero_g = {"gravity[1]": 0.0, "gravity[2]": 0.0, "gravity[3]": 0.0}
    # FMPy, ME, CVode: the ramp as a linear input table
    t_in = np.array([0.0, 4.0])
    sig = np.zeros(2, dtype=[("time", float)] + [(f"tau[{i + 1}]", float) for i in range(6)])
    sig["time"], sig["tau[1]"] = t_in, 10.0 * t_in
    out = names("q", 6) + names("qd", 6) + names("stuck", 6) + ["kinetic_energy"]
    me = simulate_fmu(str(path), fmi_type="ModelExchange", solver="CVode", stop_time=4.0, relative_tolerance=1e-10,
                      output_interval=1e-3, start_values=zero_g, input=sig, output=out)  # fmt: skip
    q = np.column_stack([me[o] for o in names("q", 6)])
    before = me["time"] < t_star - 1e-6
    assert before.sum() > 2000
    assert np.all(q[before] == q[0])  # held exactly
    slip = np.flatnonzero(me["stuck[1]"] == 0)
    assert abs(me["time"][slip[0]] - t_star) < 1e-6, (me["time"][slip[0]], t_star)
    assert np.all(me["stuck[2]"] == 1) and np.all(q[:, 1:] == q[0, 1:])  # no torque reaches the others
    # work of tau_1 = 10 t over q1: K(t) <= integral tau_1 qd_1 dt (trapezoid on the 1 ms grid)
    t, qd1 = me["time"], me["qd[1]"]
    work = np.concatenate([[0.0], np.cumsum(0.5 * np.diff(t) * (10 * t[1:] * qd1[1:] + 10 * t[:-1] * qd1[:-1]))])
    assert me["kinetic_energy"][-1] > 1.0 and np.all(me["kinetic_energy"] <= work + 1e-6 * (1 + work))
    # our loop
    loop = Loop(path, version, zero_g, tau=lambda t: np.array([10.0 * t, 0, 0, 0, 0, 0]))
    tl, xl, events = loop.run(3.0, 0.05)
    loop.close()
    assert abs(events[0] - t_star) < 1e-6
    assert np.all(xl[tl < events[0], :6] == xl[0, :6])
    # CS with the ramp's derivative: the break-away event at t*, as the log says
    cs = Runner(path)
    cs.initialize(tolerance=1e-10, **zero_g)
    h = 0.05
    for k in range(60):
        cs.set_tau(np.array([10.0 * k * h, 0, 0, 0, 0, 0]))
        if version == 2:
            cs.set_tau_derivatives(np.array([10.0, 0, 0, 0, 0, 0]))
        cs.step(h)
    if version == 2:
        slips = [float(r.message.split(":")[0][4:]) for r in cs.log if "joint 1 slips" in r.message]
        assert abs(slips[0] - t_star) < 1e-6, slips
    cs.close()


def central(f, x: np.ndarray, h: float = 1e-6) -> np.ndarray:  # type: ignore[no-untyped-def]
    return np.column_stack([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))])


@pytest.mark.parametrize("version", [2, 3])
def test_directional_derivatives_against_central_differences(fmus, version):
    path = fmus("puma560", version)
    loop = Loop(path, version, {"friction_model": 1})
    fmu, vr, n = loop.fmu, loop.vr, 6
    rng = np.random.default_rng(3)
    x0 = np.concatenate([np.array(puma560().start_q) + rng.uniform(-0.2, 0.2, n), rng.uniform(-1, 1, n)])
    u0 = rng.uniform(-5, 5, n)
    states, inputs = names("q", n) + names("qd", n), names("tau", n)
    pose = names("p_tool", 3) + names("quat_tool", 4)
    energies = ["kinetic_energy", "potential_energy"]
    unknowns = names("qd", n) + names("qdd", n) + names("tau_friction", n) + pose + energies

    def values(x: np.ndarray, u: np.ndarray) -> np.ndarray:
        loop.set_states(x)
        loop.set_real(dict(zip(inputs, u, strict=True)))
        return loop.get_real(unknowns)

    def analytic(knowns: list[str], adjoint: bool = False) -> np.ndarray:
        values(x0, u0)
        ku, kk = [vr[k] for k in unknowns], [vr[k] for k in knowns]
        if adjoint:
            return np.array([fmu.getAdjointDerivative(ku, kk, list(e), len(kk)) for e in np.eye(len(ku))])
        if version == 2:
            cols = [fmu.getDirectionalDerivative(ku, kk, list(e)) for e in np.eye(len(kk))]
        else:
            cols = [fmu.getDirectionalDerivative(ku, kk, list(e)) for e in np.eye(len(kk))]
        return np.array(cols).T

    d_x = analytic(states)
    d_u = analytic(inputs)
    ref_x = central(lambda x: values(x, u0), x0)
    ref_u = central(lambda u: values(x0, u), u0)
    scale = max(1.0, np.abs(ref_x).max())
    assert np.abs(d_x - ref_x).max() / scale < 1e-6
    assert np.abs(d_u - ref_u).max() / max(1.0, np.abs(ref_u).max()) < 1e-6
    if version == 3:  # the adjoint is the transpose
        np.testing.assert_allclose(analytic(states, adjoint=True), d_x, rtol=1e-12, atol=1e-12 * scale)
    loop.close()


def test_model_exchange_calls_out_of_order_are_refused(fmus, tmp_path):
    path = fmus("puma560", 2)
    loop = Loop(path, 2, {})
    fmu = loop.fmu
    with pytest.raises(Exception, match="fmi2SetContinuousStates"):
        fmu.setContinuousStates((ctypes.c_double * 5)(), 5)  # 12 states
    assert "SetContinuousStates: 5 values given, the FMU has 12" in loop.log[-1].message
    loop.close()
    loop = Loop(path, 2, {})
    with pytest.raises(Exception, match="fmi2SetContinuousStates"):
        loop.set_states(np.full(12, math.nan))
    assert "state 1 (q[1]) = nan is not finite" in loop.log[-1].message
    loop.close()
    loop = Loop(path, 2, {})
    with pytest.raises(Exception, match="fmi2NewDiscreteStates"):
        loop.fmu.newDiscreteStates()  # in Continuous-Time Mode
    assert "fmi2NewDiscreteStates must not be called in state Continuous-Time Mode" in loop.log[-1].message
    loop.close()
    cs = Runner(path)  # a Co-Simulation instance has no Model Exchange calls
    cs.initialize()
    fn = cs.fmu.dll.fmi2SetTime
    fn.argtypes, fn.restype = [ctypes.c_void_p, ctypes.c_double], ctypes.c_int
    assert fn(cs.fmu.component, 0.5) == 3  # fmi2Error
    assert "fmi2SetTime must not be called in state Step Mode" in cs.errors()
    cs.close()
    me = Loop(path, 2, {})  # and a Model Exchange instance no doStep
    with pytest.raises(Exception, match="fmi2DoStep"):
        me.fmu.fmi2DoStep(me.fmu.component, 0.0, 0.1, 1)
    me.close()


def test_model_exchange_state_is_saved_and_restored_bitwise(fmus):
    path = fmus("puma560", 3)
    loop = Loop(path, 3, {})
    loop.run(0.3, 0.05)
    state = loop.fmu.getFMUState()
    x0, dx0 = loop.states(), loop.derivatives()
    loop.run(0.3, 0.05)
    assert np.any(loop.states() != x0)
    loop.fmu.setFMUState(state)
    np.testing.assert_array_equal(loop.states(), x0)
    np.testing.assert_array_equal(loop.derivatives(), dx0)
    loop.fmu.freeFMUState(state)
    loop.close()
