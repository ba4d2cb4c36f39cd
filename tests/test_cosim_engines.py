"""The arm FMU in a co-simulation engine other than ours: the Open Simulation Platform's libcosim
(libcosimpy, its native library in the wheel), against FMPy given the same communication points.

libcosim keeps time in integer nanoseconds. It calls doStep(t_k, t_{k+1} - t_k) with t_k = k dt / 1e9
computed in double, so its step sizes differ from dt's double in the last bits from step to step; CVODE's
step sequence follows the stop times, and q drifts from a run on another grid by ~1e-8 in 0.2 s (the
"6.6e-7 after 1 s" of issue 17). Given those same points, FMPy's run equals libcosim's bitwise. libcosim
ignores Enumeration variables: the Integer twins friction_model_code and integrator_code choose the
friction model and the integrator (docs/cosimulation.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

from harness.fmu.runner import Runner
from harness.robots.presets import panda, rr

STEP_NS, STEPS = 1_000_000, 500
log_output_level(CosimLogLevel.ERROR)


def libcosim_run(fmu: Path, reals: dict[str, float], ints: dict[str, int], names: list[str]) -> np.ndarray:
    """(STEPS, len(names)) values at t_1 .. t_STEPS from libcosim's fixed-step master, one slave."""
    ex = CosimExecution.from_step_size(step_size=STEP_NS)  # nanoseconds
    slave = CosimLocalSlave(fmu_path=str(fmu), instance_name="arm")
    assert slave.ptr(), "libcosim could not load the FMU"  # libcosimpy would crash on a NULL slave
    i = ex.add_local_slave(slave)
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(i)}
    for name, v in reals.items():
        ex.real_initial_value(i, vr[name], v)
    for name, v in ints.items():
        ex.integer_initial_value(i, vr[name], v)
    obs = CosimObserver.create_time_series()
    ex.add_observer(obs)
    for name in names:
        obs.start_time_series(i, vr[name], CosimVariableType.REAL)
    assert ex.simulate_until((STEPS + 1) * STEP_NS)
    cols = []
    for name in names:
        t_ns, _, values = obs.time_series_real_samples(i, vr[name], 1, STEPS)
        assert t_ns[0] == STEP_NS and len(values) == STEPS
        cols.append(values)
    return np.array(cols).T


def fmpy_run(fmu: Path, params: dict[str, float | str], names: list[str], grid: str = "libcosim") -> np.ndarray:
    """The same through harness.fmu.runner (FMPy), on libcosim's communication points or on t_k = k h."""
    r = Runner(fmu)
    r.initialize(**params)  # no tolerance, as libcosim: the FMU's default 1e-6
    out = []
    for k in range(STEPS):
        if grid == "libcosim":
            t0, t1 = k * STEP_NS / 1e9, (k + 1) * STEP_NS / 1e9
            r.time = t0
            r.step(t1 - t0)
        else:
            r.time = k * 1e-3
            r.step(1e-3)
        out.append(r.get_real(r.vrs(names)))
    r.close()
    return np.array(out)


@pytest.fixture(scope="module")
def arm_fmus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from harness.fmu.build import build_fmu

    root = tmp_path_factory.mktemp("engines")
    return {name: build_fmu(robot, root / f"{name}.fmu", 2, platforms=("x86_64-linux",))
            for name, robot in (("rr", rr()), ("panda", panda()))}  # fmt: skip


def torques(n: int) -> dict[str, float]:
    return {f"tau[{i + 1}]": 0.4 * (-1) ** i for i in range(n)}


@pytest.mark.parametrize("name", ["rr", "panda"])
def test_the_arm_alone_in_libcosim_equals_fmpy_on_the_same_points_bitwise(arm_fmus, name):
    n = 2 if name == "rr" else 7
    names = [f"{b}[{i + 1}]" for b in ("q", "qd") for i in range(n)]
    got = libcosim_run(arm_fmus[name], torques(n), {}, names)
    ref = fmpy_run(arm_fmus[name], torques(n), names)
    assert np.abs(ref[-1, :n]).max() > 1e-2  # it moved
    np.testing.assert_array_equal(got, ref)
    # on FMPy's usual grid (t_k = k h, h = 1e-3) the result differs, as CVODE's stop times do, within what
    # the tolerance (1e-6) allows over 0.5 s
    other = fmpy_run(arm_fmus[name], torques(n), names, grid="multiples")
    assert 0 < np.abs(other - ref)[:, :n].max() < 1e-4


@pytest.mark.parametrize(("code", "item"), [(0, "none"), (1, "smooth")])
def test_the_integer_twin_chooses_the_friction_model_under_libcosim(arm_fmus, code, item):
    fric = {"joint[1].viscous": 0.3, "joint[1].coulomb": 0.5, "joint[1].static": 0.6,
            "joint[2].coulomb": 0.4, "joint[2].static": 0.5}  # fmt: skip
    names = ["q[1]", "q[2]", "tau_friction[1]", "tau_friction[2]"]
    got = libcosim_run(arm_fmus["rr"], {**torques(2), **fric}, {"friction_model_code": code}, names)
    ref = fmpy_run(arm_fmus["rr"], {**torques(2), **fric, "friction_model": item}, names)
    np.testing.assert_array_equal(got, ref)
    default = libcosim_run(arm_fmus["rr"], {**torques(2), **fric}, {}, names)  # stick_slip, the FMU's start
    assert np.abs(default - got).max() > 1e-3


def test_the_integer_twin_chooses_the_integrator_under_libcosim(arm_fmus):
    names = ["q[1]", "q[2]"]
    got = libcosim_run(arm_fmus["rr"], torques(2), {"integrator_code": 0}, names)
    np.testing.assert_array_equal(got, fmpy_run(arm_fmus["rr"], {**torques(2), "integrator": "bdf"}, names))
    assert not np.array_equal(got, fmpy_run(arm_fmus["rr"], torques(2), names))  # Adams differs in the last bits


def test_an_integer_twin_out_of_range_is_refused(arm_fmus):
    r = Runner(arm_fmus["rr"])
    from harness.fmu.runner import FMUError

    with pytest.raises(FMUError, match=r"friction_model_code = 3 is outside \[-1, 2\]"):
        r.initialize(friction_model_code=3)
    r.close()
