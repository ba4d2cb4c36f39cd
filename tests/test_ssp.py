"""`manip ssp`: an arm and its controller as an SSP 1.0 package, run by libcosim and by FMPy's SSP
simulation, each against the coupling order it states, reproduced here with our runner, bitwise.

libcosim (a Jacobi master, time in integer ns): in initialization mode it sets the parameter sets and
hands the arm's outputs to the controller and the controller's tau to the arm; then at each step both
FMUs step [t_k, t_k+1] with the inputs they hold, and the outputs are exchanged after it. The arm therefore
applies over [t_k, t_k+1] the tau that the controller computed from the state at t_k-1 and its reference
at t_k (tau_0 from q0 at t = 0): each output is held one step. FMPy's simulate_ssp is a Jacobi master too,
but its connectors start at 0 (the arm's first step has tau = 0) and its time is a running sum of h."""

from __future__ import annotations

import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.ssd import Parameter, ParameterSet, read_ssd, read_ssv
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

from harness.fmu.runner import Runner
from harness.profiles import trajectory
from harness.robots.presets import puma560, rr
from harness.ssp import SSPError, System, read_system, write_ssp

STEP_NS, STEPS = 2_000_000, 500  # 2 ms, 1 s
log_output_level(CosimLogLevel.ERROR)


@pytest.fixture(scope="module")
def systems(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("ssp")
    robots = (("rr", rr()), ("puma560", puma560()))
    return {name: write_ssp(System(robot), root / f"{name}.ssp") for name, robot in robots}


def unpack(ssp: Path, tmp: Path) -> dict[str, tuple[Runner, dict[str, str]]]:
    with zipfile.ZipFile(ssp) as z:
        z.extractall(tmp)
    out = {}
    for comp in ("arm", "controller"):
        values = {p.name: p.value for p in read_ssv(str(tmp / f"resources/{comp}.ssv")).parameters}
        out[comp] = (Runner(tmp / f"resources/{comp}.fmu"), values)
    return out


def typed(r: Runner, values: dict[str, str]) -> dict[str, float | bool]:
    return {k: (v == "true") if r.types[k] == "Boolean" else float(v) for k, v in values.items()}


def state(arm: Runner) -> dict[str, float]:
    q, qd = arm.vector("q"), arm.vector("qd")
    return {**{f"q[{i + 1}]": v for i, v in enumerate(q)}, **{f"qd[{i + 1}]": v for i, v in enumerate(qd)}}


def libcosim_order(ssp: Path, tmp: Path) -> tuple[np.ndarray, np.ndarray]:
    """q of the arm and tau of the controller at t_1 .. t_STEPS, in libcosim's order (module docstring)."""
    fmus = unpack(ssp, tmp)
    (arm, av), (ctrl, cv) = fmus["arm"], fmus["controller"]
    for r, v in ((arm, av), (ctrl, cv)):
        r.fmu.setupExperiment(startTime=0.0)
        r.fmu.enterInitializationMode()
        r.set_values(typed(r, v))
    ctrl.set_values(state(arm))
    arm.set_values({f"tau[{i + 1}]": v for i, v in enumerate(ctrl.vector("tau"))})
    for r in (arm, ctrl):
        r.fmu.exitInitializationMode()
    qs, taus = [], []
    for k in range(STEPS):
        t0, t1 = k * STEP_NS / 1e9, (k + 1) * STEP_NS / 1e9
        for r in (arm, ctrl):
            r.time = t0
            r.step(t1 - t0)
        x, tau = state(arm), ctrl.vector("tau")
        qs.append(arm.vector("q"))
        taus.append(tau)
        ctrl.set_values(x)
        arm.set_tau(tau)
    arm.close()
    ctrl.close()
    return np.array(qs), np.array(taus)


def libcosim_run(ssp: Path) -> tuple[np.ndarray, np.ndarray]:
    ex = CosimExecution.from_ssp_file(ssp_path=str(ssp), step_size=STEP_NS)
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    a, c = index["arm"], index["controller"]
    vr_a = {v.name.decode(): v.reference for v in ex.slave_variables(a)}
    vr_c = {v.name.decode(): v.reference for v in ex.slave_variables(c)}
    n = sum(1 for k in vr_c if k.startswith("tau["))
    obs = CosimObserver.create_time_series()
    ex.add_observer(obs)
    for i in range(n):
        obs.start_time_series(a, vr_a[f"q[{i + 1}]"], CosimVariableType.REAL)
        obs.start_time_series(c, vr_c[f"tau[{i + 1}]"], CosimVariableType.REAL)
    assert ex.simulate_until((STEPS + 1) * STEP_NS)
    q = np.array([obs.time_series_real_samples(a, vr_a[f"q[{i + 1}]"], 1, STEPS)[2] for i in range(n)]).T
    tau = np.array([obs.time_series_real_samples(c, vr_c[f"tau[{i + 1}]"], 1, STEPS)[2] for i in range(n)]).T
    return q, tau


def test_the_ssp_archive_is_valid_and_names_its_connections_by_variable(systems):
    ssp = systems["puma560"]
    with zipfile.ZipFile(ssp) as z:
        assert sorted(z.namelist()) == ["SystemStructure.ssd", "resources/arm.fmu", "resources/arm.ssv",
                                        "resources/controller.fmu", "resources/controller.ssv"]  # fmt: skip
    ssd = read_ssd(str(ssp))  # FMPy validates against the SSP 1.0 schema
    assert [e.name for e in ssd.system.elements] == ["arm", "controller"]
    from defusedxml import ElementTree as SafeET

    with zipfile.ZipFile(ssp) as z:
        root = SafeET.fromstring(z.read("SystemStructure.ssd"))
    de = root.find("{http://ssp-standard.org/SSP1/SystemStructureDescription}DefaultExperiment")
    assert (de.get("startTime"), de.get("stopTime")) == ("0", "2.0")
    _, connections = read_system(ssp)
    assert len(connections) == 3 * 6
    assert {(c.start[1], c.end[1]) for c in connections if c.start[0] == "controller"} == {
        (f"tau[{i}]", f"tau[{i}]") for i in range(1, 7)
    }


@pytest.mark.parametrize("name", ["rr", "puma560"])
def test_libcosim_runs_the_ssp_in_its_stated_order_bitwise(systems, tmp_path, name):
    q, tau = libcosim_run(systems[name])
    q_ref, tau_ref = libcosim_order(systems[name], tmp_path)
    np.testing.assert_array_equal(q, q_ref)
    np.testing.assert_array_equal(tau, tau_ref)
    # and the arm follows its reference with the state one step old: the frictionless RR arm within 2e-3 rad
    # at 2 ms and Kp = 400; the PUMA 560 within 0.05 rad, its Coulomb friction (up to 13 N m at joint 2),
    # which the ct law does not compensate, dominating
    robot = rr() if name == "rr" else puma560()
    traj = trajectory(np.array(robot.start_q), np.full(robot.n, 0.3), 0.25)
    t = np.arange(1, STEPS + 1) * STEP_NS / 1e9
    err = np.abs(q - np.array([traj(tk)[0] for tk in t])).max()
    assert err < (2e-3 if name == "rr" else 0.05), err


def fmpy_order(ssp: Path, tmp: Path, stop: float, h: float) -> np.ndarray:
    """q of the arm in FMPy's simulate_ssp order: connectors start at 0, each component in turn sets its
    inputs, steps and reads its outputs, then the connections are applied; time is a running sum."""
    fmus = unpack(ssp, tmp)
    (arm, av), (ctrl, cv) = fmus["arm"], fmus["controller"]
    for r, v in ((arm, av), (ctrl, cv)):
        r.fmu.setupExperiment(startTime=0.0)
        r.set_values(typed(r, v))  # before initialization, as FMPy sets a parameter set
        r.fmu.enterInitializationMode()
        r.fmu.exitInitializationMode()
    n = arm.n
    tau, x = np.zeros(n), dict.fromkeys(state(arm), 0.0)
    t, qs = 0.0, []
    while t < stop:
        arm.set_tau(tau)
        arm.time = t
        arm.step(h)
        x_new = state(arm)
        ctrl.set_values(x)
        ctrl.time = t
        ctrl.step(h)
        tau, x = ctrl.vector("tau"), x_new
        qs.append(arm.vector("q"))
        t += h
    arm.close()
    ctrl.close()
    return np.array(qs)


def test_fmpys_ssp_simulation_runs_the_ssp_in_its_order_bitwise(systems, tmp_path):
    from fmpy.ssp.simulation import simulate_ssp

    ssp, stop, h = systems["rr"], 0.5, 2e-3
    params = ParameterSet(parameters=[
        Parameter(name=f"{comp}.{p.name}", type=p.type, value=p.value)
        for comp in ("arm", "controller") for p in read_ssv(str(ssp), resource=f"resources/{comp}.ssv").parameters
    ])  # fmt: skip
    res = simulate_ssp(str(ssp), stop_time=stop, step_size=h, parameter_set=params)
    q = np.column_stack([res["arm.q[1]"], res["arm.q[2]"]])
    np.testing.assert_array_equal(q, fmpy_order(ssp, tmp_path, stop, h))
    assert math.isclose(res["time"][1] - res["time"][0], h)


def test_bad_ssp_archives_get_clear_errors(systems, tmp_path):
    good = systems["rr"]

    def rewrite(name: str, change) -> Path:  # type: ignore[no-untyped-def]
        out = tmp_path / name
        with zipfile.ZipFile(good) as zin, zipfile.ZipFile(out, "w") as zout:
            for item in zin.infolist():
                data = change(item.filename, zin.read(item))
                if data is not None:
                    zout.writestr(item, data)
        return out

    missing = rewrite("missing.ssp", lambda f, d: None if f == "resources/controller.fmu" else d)
    with pytest.raises(SSPError, match=r"component 'controller': its FMU 'resources/controller.fmu' is missing"):
        read_system(missing)
    unknown = rewrite("unknown.ssp", lambda f, d: d.replace(b'endConnector="tau[2]"', b'endConnector="torque[2]"')
                      if f == "SystemStructure.ssd" else d)  # fmt: skip
    with pytest.raises(SSPError, match=r"connection controller\.tau\[2\] -> arm\.torque\[2\]: arm has no variable"):
        read_system(unknown)
    backwards = rewrite("backwards.ssp", lambda f, d: d.replace(b'startConnector="tau[1]"', b'startConnector="q[1]"')
                        if f == "SystemStructure.ssd" else d)  # fmt: skip
    with pytest.raises(SSPError, match=r"controller\.q\[1\] is an input, not an output"):
        read_system(backwards)
    with pytest.raises(SSPError, match="not an SSP archive"):
        (tmp_path / "junk.ssp").write_bytes(b"junk")
        read_system(tmp_path / "junk.ssp")


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True)


def test_manip_simulate_runs_the_ssp_in_libcosims_order(systems, tmp_path):
    """`manip simulate SYSTEM.ssp` (Jacobi, each output held one step) against libcosim's run of the same
    archive: q and the controller's tau at every point to 1e-9; /controller carries what the controller
    read (the arm's state one step old), its reference (the closed form) and its tau."""
    from harness.log.load import load

    ssp, h = systems["puma560"], STEP_NS / 1e9
    out = tmp_path / "system.mcap"
    p = run_cli("simulate", str(ssp), "--out", str(out), "--step", repr(h), "--stop-time", repr(STEPS * h), "--quiet")
    assert p.returncode == 0, p.stderr
    q_lc, tau_lc = libcosim_run(ssp)
    run = load(out)
    assert run.metadata["manip"]["coupling"] == "jacobi" and run.metadata["manip"]["robot"] == "puma560"
    q = run.array("/joint_states", "q")
    np.testing.assert_allclose(q[1:], q_lc, rtol=0, atol=1e-9)
    ctrl = run.frames["/controller"]
    assert len(ctrl) == STEPS
    tau = run.array("/controller", "tau")
    np.testing.assert_allclose(tau[1:], tau_lc[:-1], rtol=0, atol=1e-9 * np.abs(tau_lc).max())
    np.testing.assert_array_equal(run.array("/input/tau", "tau")[:STEPS], tau)  # what the arm applied
    np.testing.assert_array_equal(run.array("/controller", "q")[2:], q[1 : STEPS - 1])  # one step old
    robot = puma560()
    traj = trajectory(np.array(robot.start_q), np.full(robot.n, 0.3), 0.25)
    t = np.arange(STEPS) * h
    np.testing.assert_allclose(run.array("/controller", "q_ref"), [traj(tk)[0] for tk in t], rtol=0, atol=1e-12)


def test_manip_simulate_of_the_ssp_in_gauss_seidel_order_is_the_harness_ct_run(tmp_path):
    """--coupling gauss-seidel: the controller reads the arm's state at t_k, as `manip simulate rr --input ct`
    (the controller in Python, the same gains): q to 1e-9 over 2 s."""
    from harness.log.load import load

    ssp = write_ssp(System(rr(), kp=400.0, amplitude=0.3, frequency=0.25), tmp_path / "rr.ssp")
    for args, name in ((["--coupling", "gauss-seidel"], "gs"), (["--input", "ct:0.3:0.25:400"], "ct")):
        target = str(ssp) if name == "gs" else "rr"
        p = run_cli("simulate", target, *args, "--step", "0.002", "--out", str(tmp_path / f"{name}.mcap"), "--quiet")
        assert p.returncode == 0, p.stderr
    q_gs, q_ct = (load(tmp_path / f"{name}.mcap").array("/joint_states", "q") for name in ("gs", "ct"))
    assert q_gs.shape == (1001, 2)
    np.testing.assert_allclose(q_gs, q_ct, rtol=0, atol=1e-9)


def test_manip_simulate_refuses_bad_systems_with_clear_errors(systems, tmp_path):
    good = systems["rr"]
    cases = [
        (["simulate", str(tmp_path / "none.ssp")], "does not exist"),
        (["simulate", str(good), "--input", "ct"], "an SSP brings its own controller"),
        (["simulate", str(good), "--set", "link[1].mass=2"], "must be arm.NAME=VALUE or controller.NAME=VALUE"),
        (["simulate", str(good), "--set", "controller.kq[1]=2"], "no variable 'kq[1]'"),
        (["simulate", "rr", "--coupling", "jacobi"], "--coupling is for an SSP"),
        (["simulate", str(good), "--coupling", "seidel"], "invalid choice: 'seidel'"),
    ]
    for args, message in cases:
        p = run_cli(*args, "--out", str(tmp_path / "x.mcap"), "--quiet")
        assert p.returncode == 2 and message in p.stderr, (args, p.stderr)
        assert "Traceback" not in p.stderr
    # a connection into an arm input the harness does not drive, and a system without a controller
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(tmp_path / "odd.ssp", "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "SystemStructure.ssd":
                data = data.replace(b'arm" endConnector="tau[2]"', b'arm" endConnector="tau[1]"')
            zout.writestr(item, data)
    with zipfile.ZipFile(good) as zin, zipfile.ZipFile(tmp_path / "alone.ssp", "w") as zout:
        # two arms (read before writestr changes the entries' offsets)
        arm = {f"resources/controller.{x}": zin.read(f"resources/arm.{x}") for x in ("fmu", "ssv")}
        for item in zin.infolist():
            data = arm.get(item.filename) or zin.read(item)
            if item.filename == "SystemStructure.ssd":
                head, rest = data.split(b"<ssd:Connections>")
                data = head + b"<ssd:Connections/>" + rest.split(b"</ssd:Connections>")[1]
            zout.writestr(item, data)
    p = run_cli("simulate", str(tmp_path / "alone.ssp"), "--out", str(tmp_path / "y.mcap"))
    assert p.returncode == 2 and "this one has 2 arm(s) and 0 controller(s)" in p.stderr, p.stderr
    assert not (tmp_path / "y.mcap").exists()
    p = run_cli("simulate", str(tmp_path / "odd.ssp"), "--out", str(tmp_path / "z.mcap"))
    assert p.returncode == 2 and "arm.tau[1] is connected twice" in p.stderr
    assert not (tmp_path / "z.mcap").exists(), p.stderr


def test_a_long_ssp_run_logs_from_its_writer_process_as_in_the_foreground(systems, tmp_path, monkeypatch):
    """Runs of BACKGROUND_STEPS or more write their log from a second process: the controller's messages,
    logged between the arm's outputs and its torque at each point, must leave every row as the foreground
    writer does (the same arrays, every row and channel)."""
    import harness.ssp_simulate as ssp_simulate
    from harness.log.load import load

    logs = {}
    for name, threshold in (("fg", 10**9), ("bg", 100)):
        monkeypatch.setattr(ssp_simulate, "BACKGROUND_STEPS", threshold)
        logs[name] = load(ssp_simulate.simulate_system(systems["rr"], tmp_path / f"{name}.mcap", 1e-3, 0.6).out)
    channels = (("/joint_states", "q"), ("/joint_states", "tau"), ("/controller", "tau"), ("/controller", "q"))
    for topic, field in channels:
        a, b = (logs[k].array(topic, field) for k in ("fg", "bg"))
        assert a.shape[0] >= 600
        np.testing.assert_array_equal(a, b)
    t = logs["bg"].t
    assert len(t) == 601 and math.isclose(t[-1], 0.6) and np.all(np.diff(t) > 0)
