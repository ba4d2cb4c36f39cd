"""Inverse-dynamics replay of position-only logs, and friction identified from a log: against logs made
by our own FMU with known torques and friction, ROS 2 bags (positions only, two topics, jittered log
times), noise, and bad input."""

from __future__ import annotations

import math
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.writer import Writer as Ros2Writer

from harness.fmu.build import robot_of_fmu
from harness.identify import IdentifyError, identify_friction, read_params
from harness.inverse import MotionError, differentiate, inverse_replay, read_motion
from harness.log.load import load
from harness.robots.presets import rr
from harness.robots.robot import Friction
from harness.simulate import apply_sets, simulate
from tests.test_replay import JOINT_STATE_DEF

FRICTION = {  # viscous, and Coulomb with static > dynamic (a Stribeck bump)
    "friction_model": "stick_slip",
    "joint[1].viscous": 0.3, "joint[1].coulomb": 0.5, "joint[1].static": 0.8, "joint[1].stribeck_velocity": 0.02,
    "joint[2].viscous": 0.1, "joint[2].coulomb": 0.2, "joint[2].static": 0.3, "joint[2].stribeck_velocity": 0.02,
}  # fmt: skip
VISCOUS = {"friction_model": "smooth", "joint[1].viscous": 0.4, "joint[2].viscous": 0.2}


def write_bag(path: Path, topics: dict[str, dict]) -> None:
    """JointState topics: names, header stamps, log times, positions (and efforts)."""
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        rows = []
        for topic, d in topics.items():
            for k in range(len(d["stamp"])):
                rows.append((int(d["log"][k]), topic, k))
        for t_log, topic, k in sorted(rows):
            d = topics[topic]
            s = int(d["stamp"][k])
            w.write_message(topic, schema, {
                "header": {"stamp": {"sec": s // 10**9, "nanosec": s % 10**9}, "frame_id": ""},
                "name": d["names"], "position": [float(x) for x in d["q"][k]], "velocity": [],
                "effort": [float(x) for x in d["effort"][k]] if "effort" in d else [],
            }, log_time=t_log, publish_time=t_log)  # fmt: skip
        w.finish()


@pytest.fixture(scope="module")
def viscous_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("inverse")
    res = simulate("rr", 2.0, 1e-3, "sine:3,-2:0.8", d / "sim.mcap", sets=VISCOUS, quiet=True)
    return load(res.out), d


def applied_at_samples(run) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The torque at each communication point, where the held input steps from one value to the next:
    the mean of the two (the differentiator's centred q'' sees both)."""
    tau = run.array("/input/tau", "tau")
    return np.vstack([tau[:1], 0.5 * (tau[1:] + tau[:-1])])


def test_inverse_replay_of_positions_alone_recovers_the_applied_torques(viscous_run, tmp_path):
    """A bag with the positions of an FMU run and nothing else: tau within 0.02 N m of the torque in
    effect (sine inputs of 3 and 2 N m at 0.8 Hz, h = 1 ms, a 21 ms window of degree 3; the first and last
    half-windows excluded), q'' within 0.05 rad/s² of the FMU's own: the filter's smoothing of a q'' that
    steps at every communication point (the inputs are held) and of the arm's fast swings."""
    run, _ = viscous_run
    t_ns = np.round(run.t * 1e9).astype(np.int64)
    q = run.array("/joint_states", "q")
    bag = tmp_path / "positions.mcap"
    write_bag(bag, {"/joint_states": {"names": ["theta1", "theta2"], "stamp": t_ns, "log": t_ns, "q": q}})
    robot = apply_sets(rr(), {k: v for k, v in VISCOUS.items() if k != "friction_model"})
    res = inverse_replay(bag, robot, tmp_path / "inv.mcap")
    inner = slice(15, -15)
    err = np.abs(res.tau - applied_at_samples(run))[inner]
    assert err.max() < 0.02, err.max(axis=0)
    np.testing.assert_allclose(res.d.qdd[inner], run.array("/joint_states", "qdd")[inner], atol=0.05, rtol=0)
    out = load(tmp_path / "inv.mcap")
    np.testing.assert_array_equal(out.array("/joint_states", "tau"), res.tau)  # the estimate is the effort
    np.testing.assert_allclose(out.array("/inverse/power", "power"), res.tau * res.d.qd, rtol=1e-12)
    assert (out.array("/inverse/power", "friction_loss") >= 0).all()  # viscous friction dissipates
    np.testing.assert_array_equal(out.array("/recorded/joint_states", "q"), q)


def test_the_bound_tightens_with_the_step(tmp_path):
    """The same at h = 0.5 ms (and a window of the same 21 samples): the error at least halves."""
    errs = []
    for h in (1e-3, 5e-4):
        res = simulate("rr", 1.0, h, "sine:3,-2:0.8", tmp_path / f"s{h}.mcap", sets=VISCOUS, quiet=True)
        run = load(res.out)
        robot = apply_sets(rr(), {k: v for k, v in VISCOUS.items() if k != "friction_model"})
        d = differentiate(run.t, run.array("/joint_states", "q"), window=21 * h)
        from harness.inverse import inverse_dynamics

        tau = inverse_dynamics(robot, d).tau
        errs.append(np.abs(tau - applied_at_samples(run))[15:-15].max())
    assert errs[1] < 0.5 * errs[0], errs


def test_a_bag_with_two_topics_and_jittered_log_times(viscous_run, tmp_path):
    """The arm and a gripper on two topics; log times delayed by up to 0.4 ms (the recorder's), header
    stamps the sensor's. The default, --stamp header, gives the arm's torques as well as a clean log;
    --stamp log, the delayed times, worse; without --topic the choice is refused."""
    run, _ = viscous_run
    t_ns = np.round(run.t * 1e9).astype(np.int64)
    q = run.array("/joint_states", "q")
    rng = np.random.default_rng(5)
    log_ns = t_ns + rng.integers(0, 400_000, t_ns.size)
    grip = np.column_stack([0.01 * np.sin(run.t), 0.01 * np.sin(run.t)])
    bag = tmp_path / "two.mcap"
    write_bag(bag, {
        "/arm/joint_states": {"names": ["theta2", "theta1", "spare"], "stamp": t_ns, "log": log_ns,
                              "q": np.column_stack([q[:, 1], q[:, 0], np.zeros(len(q))])},
        "/gripper/joint_states": {"names": ["finger1", "finger2"], "stamp": t_ns, "log": log_ns + 1000, "q": grip},
    })  # fmt: skip
    robot = apply_sets(rr(), {k: v for k, v in VISCOUS.items() if k != "friction_model"})
    with pytest.raises(MotionError, match="several JointState topics, choose one with --topic"):
        inverse_replay(bag, robot, tmp_path / "x.mcap")
    with pytest.raises(MotionError, match=r"the robot's joints \['theta1', 'theta2'\] are not in"):
        inverse_replay(bag, robot, tmp_path / "x.mcap", topic="/gripper/joint_states")
    header = inverse_replay(bag, robot, tmp_path / "h.mcap", topic="/arm/joint_states")
    logged = inverse_replay(bag, robot, tmp_path / "l.mcap", topic="/arm/joint_states", stamp="log")
    ref = applied_at_samples(run)
    e_header = np.abs(header.tau - ref)[15:-15].max()
    assert e_header < 0.02
    n = min(len(logged.tau), len(ref)) - 15
    assert np.abs(logged.tau[15:n] - ref[15:n]).max() > 10 * e_header
    assert read_motion(bag, robot, "/arm/joint_states").ignored_joints == ["spare"]


def test_friction_identified_from_an_fmu_log_is_the_simulated_friction(tmp_path):
    """Viscous and Coulomb coefficients (static > dynamic in the run) back to 1e-9 relative: the log has
    the FMU's own q' and q'', and only sliding samples beyond the Stribeck bump are used."""
    res = simulate("rr", 8.0, 1e-3, "sine:6:0.7", tmp_path / "f.mcap", sets=FRICTION, quiet=True)
    ident = identify_friction(res.out, rr(), min_speed=0.2)
    got = {e.name: e.value for e in ident.estimates}
    for name in ("joint[1].viscous", "joint[1].coulomb", "joint[2].viscous", "joint[2].coulomb"):
        assert got[name] == pytest.approx(FRICTION[name], rel=1e-9), name
    text = ident.toml(rr())
    params = tomllib.loads(text)
    assert params["joint[1].static"] == max(rr().joints[0].friction.static, got["joint[1].coulomb"])
    assert all(m > 5000 for m in ident.samples)


def test_identified_friction_with_noisy_positions_is_within_three_standard_errors(tmp_path):
    """A bag of positions (Gaussian noise of 1e-5 rad) and efforts, no velocities: q' and q'' from a
    51 ms Savitzky-Golay window; each estimate lies within 3 of its Newey-West standard errors, and 5 %."""
    res = simulate("rr", 8.0, 1e-3, "sine:6:0.7", tmp_path / "f.mcap", sets=FRICTION, quiet=True)
    run = load(res.out)
    t_ns = np.round(run.t * 1e9).astype(np.int64)
    rng = np.random.default_rng(11)
    q = run.array("/joint_states", "q") + rng.normal(0, 1e-5, (len(t_ns), 2))
    tau = run.array("/input/tau", "tau")
    effort = np.vstack([tau[:1], tau[:-1]])  # the torque in effect at each sample: held from the one before
    bag = tmp_path / "noisy.mcap"
    write_bag(bag, {"/joint_states": {"names": ["theta1", "theta2"], "stamp": t_ns, "log": t_ns, "q": q,
                                      "effort": effort}})  # fmt: skip
    ident = identify_friction(bag, rr(), window=0.051, min_speed=0.5)
    for e in ident.estimates:
        assert abs(e.value - FRICTION[e.name]) < 3 * e.stderr, (e, FRICTION[e.name])
        assert abs(e.value - FRICTION[e.name]) < 0.05 * FRICTION[e.name]


def test_params_toml_goes_to_build_simulate_and_replay(tmp_path):
    res = simulate("rr", 4.0, 1e-3, "sine:6:0.7", tmp_path / "f.mcap", sets=FRICTION, quiet=True)
    out = tmp_path / "params.toml"
    cli = [sys.executable, "-m", "harness.cli"]
    p = subprocess.run([*cli, "identify", str(res.out), "rr", "--out", str(out), "--min-speed", "0.2"],
                       capture_output=True, text=True)  # fmt: skip
    assert p.returncode == 0, p.stderr
    params = read_params(out)
    fmu = tmp_path / "rr.fmu"
    p = subprocess.run([*cli, "build", "rr", "-o", str(fmu), "--params", str(out), "--platform", "x86_64-linux"],
                       capture_output=True, text=True)  # fmt: skip
    assert p.returncode == 0, p.stderr
    built = robot_of_fmu(fmu)
    assert built.joints[0].friction.viscous == pytest.approx(params["joint[1].viscous"], rel=1e-12)
    assert built.joints[1].friction.coulomb == pytest.approx(params["joint[2].coulomb"], rel=1e-12)
    sim = tmp_path / "sim.mcap"
    p = subprocess.run([*cli, "simulate", "rr", "--stop-time", "0.1", "--params", str(out), "--out", str(sim),
                        "--quiet"], capture_output=True, text=True)  # fmt: skip
    assert p.returncode == 0, p.stderr
    import json

    assert json.loads(load(sim).metadata["manip"]["parameters"])["joint[1].viscous"] == params["joint[1].viscous"]
    rep = tmp_path / "rep.mcap"
    p = subprocess.run([*cli, "replay", str(res.out), "rr", "--out", str(rep), "--params", str(out), "--plot",
                        str(tmp_path / "rep.png")], capture_output=True, text=True)  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert (tmp_path / "rep.png").stat().st_size > 10_000


def test_a_motion_that_does_not_excite_friction_is_refused(tmp_path):
    still = {**FRICTION, "gravity[1]": 0.0, "gravity[2]": 0.0, "gravity[3]": 0.0}
    res = simulate("rr", 1.0, 1e-3, "zero", tmp_path / "still.mcap", sets=still, quiet=True)
    with pytest.raises(IdentifyError, match=r"joint 1 \(theta1\) slides faster than --min-speed 0.05 in 0 samples"):
        identify_friction(res.out, rr())
    res = simulate("rr", 1.0, 1e-3, "constant:3,2", tmp_path / "oneway.mcap", sets=VISCOUS, quiet=True)
    with pytest.raises(IdentifyError, match="slides one way only"):
        identify_friction(res.out, rr())


def test_bad_logs_for_inverse_replay_and_identification(tmp_path):
    robot = rr()
    t = np.arange(200) * 1_000_000
    q = np.column_stack([np.sin(t * 1e-9), np.cos(t * 1e-9)])
    names = ["theta1", "theta2"]
    cases = {
        "no positions": ({"/j": {"names": names, "stamp": t, "log": t, "q": np.zeros((200, 0))}}, "has no position"),
        "one sample": ({"/j": {"names": names, "stamp": t[:1], "log": t[:1], "q": q[:1]}}, "1 sample"),
        "NaN": ({"/j": {"names": names, "stamp": t, "log": t, "q": np.where(t[:, None] == t[7], np.nan, q)}},
                "message 8 has a position that is not a finite number"),
        "other joints": ({"/j": {"names": ["a", "b"], "stamp": t, "log": t, "q": q}}, "are not in the message's names"),
    }  # fmt: skip
    for name, (topics, pattern) in cases.items():
        bag = tmp_path / f"{name}.mcap"
        write_bag(bag, topics)
        with pytest.raises(MotionError, match=pattern):
            inverse_replay(bag, robot, tmp_path / "out.mcap")
    bag = tmp_path / "ok.mcap"
    write_bag(bag, {"/j": {"names": names, "stamp": t, "log": t, "q": q}})
    with pytest.raises(MotionError, match=r"no JointState topic '/nope'; the log has /j"):
        inverse_replay(bag, robot, tmp_path / "out.mcap", topic="/nope")
    with pytest.raises(IdentifyError, match="has no efforts: identification needs the measured torques"):
        identify_friction(bag, robot)
    with pytest.raises(MotionError, match=r"--window 0\.5 s is longer than the motion"):
        inverse_replay(bag, robot, tmp_path / "out.mcap", window=0.5)
    assert isinstance(Friction(), Friction)


def random_links(rng: np.random.Generator, robot) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """A Monte Carlo draw of a robot's link parameters, as FMU parameters (physical: random boxes)."""
    from tests.conftest import random_inertia

    sets: dict[str, float] = {}
    for i in range(robot.n):
        m = float(rng.uniform(0.5, 3.0))
        sets[f"link[{i + 1}].mass"] = m
        for k, c in enumerate(rng.uniform(-0.2, 0.2, 3)):
            sets[f"link[{i + 1}].com[{k + 1}]"] = float(c)
        for k, v in enumerate(random_inertia(rng, m)):
            sets[f"link[{i + 1}].inertia[{k + 1}]"] = float(v)
    return sets


@pytest.mark.parametrize(
    ("name", "draws", "stop", "amp"), [("rr", 3, 5.0, "3,3"), ("puma560", 1, 3.0, "30,30,10,1,1,1")]
)
def test_base_inertial_parameters_of_a_monte_carlo_of_inertias(tmp_path, name, draws, stop, amp):
    """Logs of our FMU with random link inertias (viscous friction known), chirp torques from 0.2 to 2 Hz:
    the base parameters (6 of the RR arm's 20, 36 of the PUMA 560's 60) come back to 1e-6 of the
    largest; the consistent set written is physical and has them. A motion that leaves a joint nearly
    still (the PUMA's shoulder at 3 N m) is refused as too weak an excitation."""
    from harness.identify import identify_inertia
    from harness.regressor import link_pi, physical
    from harness.robots.presets import preset

    nominal = preset(name)
    rng = np.random.default_rng(7)
    fr = {f"joint[{i + 1}].viscous": 0.2 for i in range(nominal.n)}
    # no stops: a joint resting on one carries the stop's reaction, which the regressor does not model
    fr |= {f"joint[{i + 1}].{b}": s * math.inf for i in range(nominal.n) for b, s in (("lower", -1), ("upper", 1))}
    for k in range(draws):
        sets = {**random_links(rng, nominal), **fr}
        log = simulate(name, stop, 1e-3, f"chirp:{amp}:0.2:2", tmp_path / f"{name}{k}.mcap",
                       sets={**sets, "friction_model": "smooth"}, quiet=True).out  # fmt: skip
        prior = apply_sets(nominal, fr)  # the nominal inertias: only the friction is known
        ident = identify_inertia(log, prior)
        truth = np.concatenate([link_pi(ln) for ln in apply_sets(nominal, sets).links])
        beta_true = ident.beta_of.of(truth)
        assert np.abs(ident.beta - beta_true).max() < 1e-6 * np.abs(beta_true).max(), (k, ident.beta - beta_true)
        assert ident.links is not None
        found = np.concatenate([link_pi(ln) for ln in ident.links])
        assert physical(found)
        np.testing.assert_allclose(ident.beta_of.of(found), ident.beta, atol=1e-8 * np.abs(ident.beta).max())
        assert len(ident.beta) == {"rr": 6, "puma560": 36}[name]
    if name == "puma560":
        weak = simulate(name, stop, 1e-3, "chirp:3,3,3,3,3,3:0.2:2", tmp_path / "weak.mcap",
                        sets={**sets, "friction_model": "smooth"}, quiet=True).out  # fmt: skip
        with pytest.raises(IdentifyError, match="the motion excites the base parameters too weakly"):
            identify_inertia(weak, prior)


def test_identified_parameters_close_the_loop(tmp_path):
    """log -> identify (inertia and friction together) -> an FMU built with them -> a replay that gives
    the log's trajectory back (its base parameters are the log's)."""
    rng = np.random.default_rng(21)
    fr = {"joint[1].viscous": 0.3, "joint[1].coulomb": 0.4, "joint[1].static": 0.4, "joint[2].viscous": 0.1,
          "joint[2].coulomb": 0.2, "joint[2].static": 0.2}  # fmt: skip
    sets = {**random_links(rng, rr()), "friction_model": "smooth", **fr}
    log = simulate("rr", 5.0, 1e-3, "chirp:3,2:0.2:2", tmp_path / "log.mcap", sets=sets, quiet=True).out
    cli = [sys.executable, "-m", "harness.cli"]
    params = tmp_path / "params.toml"
    p = subprocess.run([*cli, "identify", str(log), "rr", "--params", "all", "--out", str(params)],
                       capture_output=True, text=True)  # fmt: skip
    assert p.returncode == 0, p.stderr
    got = read_params(params)
    for k in ("joint[1].viscous", "joint[1].coulomb", "joint[2].viscous", "joint[2].coulomb"):
        assert got[k] == pytest.approx(sets[k], rel=1e-6), k
    fmu = tmp_path / "identified.fmu"
    p = subprocess.run([*cli, "build", "rr", "-o", str(fmu), "--params", str(params), "--friction", "smooth",
                        "--platform", "x86_64-linux"], capture_output=True, text=True)  # fmt: skip
    assert p.returncode == 0, p.stderr
    from harness.replay import replay

    err = replay(log, str(fmu), tmp_path / "rep.mcap", from_state=True)
    assert max(err["max"]) < 1e-5, err


def test_base_parameters_with_noisy_positions_are_within_three_standard_errors(tmp_path):
    """A bag of positions with 2e-6 rad of Gaussian noise (a 21-bit encoder's step is 3e-6 rad) and
    efforts: q' and q'' from a 51 ms window of degree 5; every base parameter and friction coefficient
    (`all`) within 3 of its Newey-West standard errors."""
    from harness.identify import identify_inertia
    from harness.regressor import link_pi

    rng = np.random.default_rng(21)
    fr = {"joint[1].viscous": 0.3, "joint[1].coulomb": 0.4, "joint[1].static": 0.4, "joint[2].viscous": 0.1,
          "joint[2].coulomb": 0.2, "joint[2].static": 0.2}  # fmt: skip
    links = random_links(rng, rr())
    log = simulate("rr", 8.0, 1e-3, "chirp:3,2:0.2:2", tmp_path / "log.mcap",
                   sets={**links, "friction_model": "smooth", **fr}, quiet=True).out  # fmt: skip
    run = load(log)
    t_ns = np.round(run.t * 1e9).astype(np.int64)
    q = run.array("/joint_states", "q") + np.random.default_rng(5).normal(0, 2e-6, (len(t_ns), 2))
    bag = tmp_path / "noisy.mcap"
    write_bag(bag, {"/joint_states": {"names": ["theta1", "theta2"], "stamp": t_ns, "log": t_ns, "q": q,
                                      "effort": applied_at_samples(run)}})  # fmt: skip
    ident = identify_inertia(bag, apply_sets(rr(), fr), True, window=0.051, min_speed=0.3, polyorder=5)
    truth = np.concatenate([link_pi(ln) for ln in apply_sets(rr(), links).links])
    z = (ident.beta - ident.beta_of.of(truth)) / ident.stderr
    assert np.abs(z).max() < 3, z
    for e in ident.friction:
        assert abs(e.value - fr[e.name]) < 3 * e.stderr, e


def test_the_replay_plot_overlays_recorded_and_replayed_q_with_the_error_below(tmp_path):
    from harness.plot import replay_figure
    from harness.replay import replay

    rec = Path(__file__).resolve().parents[1] / "recordings" / "rr_falling_stick_slip.mcap"
    replay(rec, None, tmp_path / "rep.mcap")
    fig = replay_figure(load(tmp_path / "rep.mcap"))
    axes = fig.axes
    assert len(axes) == 4 and "replay of rr_falling_stick_slip.mcap" in axes[0].get_title()
    recorded, replayed = axes[0].get_lines()
    np.testing.assert_array_equal(recorded.get_ydata(), replayed.get_ydata())  # bitwise: the error row is 0
    assert np.all(axes[1].get_lines()[0].get_ydata() == 0.0)
    assert axes[0].get_ylabel().endswith("q [rad]") and axes[1].get_ylabel() == "error [rad]"
