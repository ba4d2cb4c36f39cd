"""The controller FMU (`manip build ROBOT --controller gravity|pd|ct`): its torques against the core's M, V
and G, the clipping, the internal reference, and an arm + controller pair of FMUs against the harness's
own computed-torque run."""

from __future__ import annotations

import math
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from harness.core import Dynamics
from harness.fmu.build import build_fmu
from harness.fmu.runner import FMUError, Runner
from harness.profiles import trajectory
from harness.robots.presets import preset, puma560, rr

LAWS = ("gravity", "pd", "ct")


@pytest.fixture(scope="module")
def controllers(tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    root = tmp_path_factory.mktemp("controllers")
    cache: dict[tuple[str, str, int], Path] = {}

    def get(robot: str, law: str, version: int = 2) -> Path:
        if (robot, law, version) not in cache:
            r = puma560() if robot == "puma560" else preset(robot)
            cache[robot, law, version] = build_fmu(r, root / f"{robot}-{law}-{version}.fmu", version,
                                                   platforms=("x86_64-linux",), controller=law)  # fmt: skip
        return cache[robot, law, version]

    return get


def inputs(n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {b: rng.uniform(-1.0, 1.0, n) for b in ("q", "qd", "q_ref", "qd_ref", "qdd_ref")}


def by_name(values: dict[str, np.ndarray]) -> dict[str, float]:
    return {f"{b}[{i + 1}]": float(v[i]) for b, v in values.items() for i in range(len(v))}


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("robot", ["puma560", "rp", "panda"])
def test_the_controllers_torque_is_the_cores_law(controllers, robot, law, version):
    """gravity G(q); pd G + Kp e + Kd e'; ct M (qdd_ref + Kp e + Kd e') + V + G: to 1e-12 of the largest."""
    path = controllers(robot, law, version)
    model = Dynamics(puma560() if robot == "puma560" else preset(robot))
    n = model.n
    rng = np.random.default_rng(3)
    kp, kd = rng.uniform(10.0, 500.0, n), rng.uniform(1.0, 50.0, n)
    r = Runner(path)
    r.initialize(**by_name({"kp": kp, "kd": kd}))
    for _ in range(5):
        u = inputs(n, rng)
        r.set_values(by_name(u))
        got = r.vector("tau")
        q, qd = u["q"], u["qd"]
        e, ed = u["q_ref"] - q, u["qd_ref"] - qd
        G = model.gravity(q)
        ref = {
            "gravity": G,
            "pd": G + kp * e + kd * ed,
            "ct": model.mass_matrix(q) @ (u["qdd_ref"] + kp * e + kd * ed) + model.coriolis(q, qd) + G,
        }[law]
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        r.step(1e-3)  # the law has no state: a step changes nothing but the time
        np.testing.assert_array_equal(r.vector("tau"), got)
    r.close()


def test_tau_max_clips_each_joint(controllers):
    r = Runner(controllers("puma560", "gravity"))
    r.initialize(**{"tau_max[2]": 5.0, "tau_max[3]": 0.0})  # 0: no clipping
    q = np.array([0.0, 0.3, -0.5, 0.0, 0.2, 0.0])
    r.set_values(by_name({"q": q}))
    G = Dynamics(puma560()).gravity(q)
    assert abs(G[1]) > 5.0
    expect = G.copy()
    expect[1] = math.copysign(5.0, G[1])
    np.testing.assert_allclose(r.vector("tau"), expect, rtol=0, atol=1e-12 * np.abs(G).max())
    r.close()


def test_the_internal_reference_is_the_harness_trajectory(controllers):
    """ref_internal: q_ref = ref_q0 + A (1 - cos 2 pi f t), as `--input ct`; with Kp = Kd = 0 the ct law's
    acceleration is qdd_ref alone, so tau = M qdd_ref + V + G at the FMU's time."""
    robot = rr()
    model = Dynamics(robot)
    q0, amp, f = np.array([0.2, -0.4]), np.array([0.3, 0.5]), 0.7
    r = Runner(controllers("rr", "ct"))
    r.initialize(ref_internal=True, ref_frequency=f, **by_name({"ref_q0": q0, "ref_amplitude": amp,
                                                                 "kp": np.zeros(2), "kd": np.zeros(2)}))  # fmt: skip
    q, qd = np.array([0.1, 0.2]), np.array([-0.3, 0.4])
    r.set_values(by_name({"q": q, "qd": qd, "q_ref": np.full(2, 9.0)}))  # inputs ignored
    traj = trajectory(q0, amp, f)
    for k in range(40):
        t = k * 0.05
        _, _, qdd_ref = traj(t)
        ref = model.mass_matrix(q) @ qdd_ref + model.coriolis(q, qd) + model.gravity(q)
        np.testing.assert_allclose(r.vector("tau"), ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        r.step(0.05)
    r.close()


def test_an_arm_and_its_ct_controller_equal_the_harness_ct_run(controllers, tmp_path):
    """Two FMUs coupled at every 2 ms communication point: the controller reads the arm's q, qd at t_k and
    its tau is held over [t_k, t_k+1] (the harness's order, a Gauss-Seidel master with the controller first).
    Against `manip simulate rr --input ct` (the controller in Python): q to 1e-9 over 2 s, and the tracking
    error under the bound the harness test states (1e-3 rad at h = 2 ms)."""
    from harness.log.load import load
    from harness.simulate import simulate

    h, steps, amp, f, kp = 2e-3, 1000, 0.3, 0.25, 400.0
    robot = rr()
    log = simulate("rr", steps * h, h, f"ct:{amp}:{f}:{kp}", tmp_path / "ct.mcap", quiet=True).out
    q_harness = load(log).array("/joint_states", "q")
    arm = Runner(build_fmu(robot, tmp_path / "rr.fmu", 2, platforms=("x86_64-linux",)))
    ctrl = Runner(controllers("rr", "ct"))
    arm.initialize()
    q0 = arm.vector("q")
    values = {"ref_q0": q0, "ref_amplitude": np.full(2, amp), "kp": np.full(2, kp), "kd": np.full(2, 2 * math.sqrt(kp))}
    ctrl.initialize(ref_internal=True, ref_frequency=f, **by_name(values))
    qs = [q0]
    for _ in range(steps):
        ctrl.set_values(by_name({"q": arm.vector("q"), "qd": arm.vector("qd")}))
        arm.set_tau(ctrl.vector("tau"))
        arm.step(h)
        ctrl.step(h)
        qs.append(arm.vector("q"))
    q = np.array(qs)
    np.testing.assert_allclose(q, q_harness, rtol=0, atol=1e-9)
    t = np.arange(steps + 1) * h
    q_des = np.array([trajectory(q0, np.full(2, amp), f)(tk)[0] for tk in t])
    assert np.abs(q - q_des).max() < 1e-3
    arm.close()
    ctrl.close()


def test_bad_input_to_a_controller(controllers, tmp_path):
    r = Runner(controllers("rr", "pd"))
    with pytest.raises(FMUError, match=r"kp\[1\] = -1 is outside"):
        r.initialize(**{"kp[1]": -1.0})
    r.close()
    r = Runner(controllers("rr", "pd"))
    assert "q0[1]" not in r.vr and "joint[1].coulomb" not in r.vr  # the arm's start and friction are not its own
    r.initialize()
    with pytest.raises(Exception, match="fmi2GetFMUstate"):
        r.fmu.getFMUstate()
    assert "the pd controller FMU has no FMU state" in r.errors()
    r.close()
    # an unknown law in robot.txt is refused at instantiation, naming the line
    path = controllers("rr", "pd")
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(path) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "resources/robot.txt":
                data = data.replace(b"controller pd", b"controller pid")
            zout.writestr(item, data)
    with pytest.raises(Exception):  # noqa: B017 (FMPy raises its own on a NULL instance)
        Runner(bad)
    p = subprocess.run([sys.executable, "-m", "harness.cli", "build", "rr", "-o", str(tmp_path / "x.fmu"),
                        "--controller", "pid"], capture_output=True, text=True)  # fmt: skip
    assert p.returncode == 2 and "invalid choice: 'pid'" in p.stderr and not (tmp_path / "x.fmu").exists()
