"""Replay of MCAP logs through the FMU: our recordings bitwise, a ROS 2 bag written here with
mcap-ros2-support, and every kind of bad log."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import Writer
from mcap_ros2.writer import Writer as Ros2Writer

from harness.log.load import load
from harness.recordings import RECORDINGS, ROOT
from harness.replay import ReplayError, replay
from harness.simulate import simulate

JOINT_STATE_DEF = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


@pytest.mark.parametrize("name", sorted(RECORDINGS))
def test_every_recording_replays_bitwise(name, tmp_path):
    rec = ROOT / f"{name}.mcap"
    err = replay(rec, None, tmp_path / "replay.mcap")
    assert err["max"] == [0.0] * len(err["max"])
    a, b = load(rec), load(tmp_path / "replay.mcap")
    np.testing.assert_array_equal(b.array("/joint_states", "q"), a.array("/joint_states", "q"))
    np.testing.assert_array_equal(b.array("/recorded/joint_states", "q"), a.array("/joint_states", "q"))
    assert json.loads(b.metadata["manip.replay"]["max"]) == err["max"]


def write_bag(path: Path, t_ns, names, q, qd, effort, order=None) -> None:
    order = order if order is not None else list(range(len(names)))
    with open(path, "wb") as f:
        w = Ros2Writer(f)
        schema = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        for k, t in enumerate(t_ns):
            w.write_message("/joint_states", schema, {
                "header": {"stamp": {"sec": int(t // 10**9), "nanosec": int(t % 10**9)}, "frame_id": ""},
                "name": [names[i] for i in order], "position": [float(q[k][i]) for i in order],
                "velocity": [float(qd[k][i]) for i in order], "effort": [float(effort[k][i]) for i in order],
            }, log_time=int(t), publish_time=int(t))  # fmt: skip
        w.finish()


@pytest.fixture(scope="module")
def sim_and_bag(tmp_path_factory):
    d = tmp_path_factory.mktemp("bag")
    res = simulate("rr", 1.0, 1e-3, "sine:3,-2:0.8", d / "sim.mcap", quiet=True)
    run = load(res.out)
    q, qd = run.array("/joint_states", "q"), run.array("/joint_states", "qd")
    tau = run.array("/input/tau", "tau")
    t_ns = np.round(run.t * 1e9).astype(np.int64)
    bag = d / "bag.mcap"
    write_bag(bag, t_ns, ["theta1", "theta2"], q, qd, tau, order=[1, 0])  # names out of the robot's order
    return run, bag, t_ns, q, qd, tau


def test_a_ros2_bag_replays_onto_the_simulation_it_came_from(sim_and_bag, tmp_path):
    run, bag, *_ = sim_and_bag
    err = replay(bag, "rr", tmp_path / "rep.mcap", from_state=True)
    assert max(err["max"]) < 1e-9, err
    rep = load(tmp_path / "rep.mcap")
    np.testing.assert_allclose(rep.array("/joint_states", "q"), run.array("/joint_states", "q"), atol=1e-9, rtol=0)


def test_replay_cli_prints_errors(sim_and_bag, tmp_path):
    _, bag, *_ = sim_and_bag
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "replay",
            str(bag),
            "rr",
            "--out",
            str(tmp_path / "r.mcap"),
            "--from-state",
            "--quiet",
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    assert "RMS error q" in res.stdout and len(res.stdout.strip().splitlines()) == 4


def bad_cli(args: list[str]) -> str:
    res = subprocess.run([sys.executable, "-m", "harness.cli", "replay", *args], capture_output=True, text=True)
    assert res.returncode != 0 and "Traceback" not in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    return res.stderr


def test_missing_channels(tmp_path):
    path = tmp_path / "empty.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("x", "jsonschema", b"{}")
        ch = w.register_channel("/other", "json", sid)
        w.add_message(ch, 0, b"{}", 0)
        w.finish()
    assert "no /input/tau channel and no sensor_msgs/msg/JointState" in bad_cli(
        [str(path), "rr", "--out", str(tmp_path / "o.mcap")]
    )


def test_unknown_joint_names(sim_and_bag, tmp_path):
    _, _, t_ns, q, qd, tau = sim_and_bag
    bag = tmp_path / "names.mcap"
    write_bag(bag, t_ns[:10], ["shoulder", "elbow"], q, qd, tau)
    assert "not in the bag's JointState names" in bad_cli([str(bag), "rr", "--out", str(tmp_path / "o.mcap")])


def test_timestamps_going_backwards(sim_and_bag, tmp_path):
    _, _, t_ns, q, qd, tau = sim_and_bag
    t = t_ns[:20].copy()
    t[10] = t[5]
    bag = tmp_path / "back.mcap"
    write_bag(bag, t, ["theta1", "theta2"], q, qd, tau)
    assert "timestamps go backwards" in bad_cli([str(bag), "rr", "--out", str(tmp_path / "o.mcap")])


def test_truncated_log_needs_the_explicit_flag(tmp_path):
    data = (ROOT / "rr_falling_stick_slip.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    assert "--allow-truncated" in bad_cli([str(cut), "rr", "--out", str(tmp_path / "o.mcap")])
    with pytest.raises(ReplayError):
        replay(cut, "rr", tmp_path / "o.mcap")
    err = replay(cut, "rr", tmp_path / "prefix.mcap", allow_truncated=True)
    assert max(err["max"]) == 0.0  # the readable prefix replays bitwise
    assert 0 < len(load(tmp_path / "prefix.mcap").t) < 2501
