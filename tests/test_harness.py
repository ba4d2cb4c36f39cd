"""The harness: MCAP logs (schemas, CRCs, exact round trip, crash safety, bad files), the
recordings, input profiles and the computed-torque controller."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import jsonschema
import numpy as np
import pandas as pd
import pytest
from google.protobuf.unknown_fields import UnknownFieldSet
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory

from harness.fmu.runner import Runner
from harness.log.load import PROTO, load
from harness.log.read import LogError
from harness.log.writer import JSON_SCHEMAS
from harness.profiles import trajectory
from harness.recordings import RECORDINGS, ROOT
from harness.robots.presets import panda, rr
from harness.simulate import fmu_for, simulate

ROOT_DIR = Path(__file__).resolve().parent.parent
STICKY = {
    "q0[1]": 0.3,
    "joint[1].coulomb": 2.0,
    "joint[1].static": 3.0,
    "joint[2].coulomb": 2.0,
    "joint[2].static": 8.0,
}


@pytest.fixture(scope="module")
def rr_log(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("logs") / "rr.mcap"
    simulate("rr", 2.5, 1e-3, "zero", out, sets=STICKY, quiet=True)  # falls, sticks and slips
    return out


def test_every_message_decodes_against_its_schema_and_crcs_validate(rr_log):
    """Protobuf messages are decoded with the FileDescriptorSet the file itself carries (as Foxglove
    does), must leave no byte unparsed, and must equal the decoding with our classes."""
    schemas, chans, counts, decoders = {}, {}, {}, {}
    with open(rr_log, "rb") as f:
        for rec in StreamReader(f, validate_crcs=True).records:
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                chans[rec.id] = rec
            elif isinstance(rec, Message):
                ch = chans[rec.channel_id]
                sch = schemas[ch.schema_id]
                if ch.message_encoding == "protobuf":
                    assert sch.encoding == "protobuf"
                    if sch.id not in decoders:
                        decoders[sch.id] = ProtobufDecoderFactory().decoder_for("protobuf", sch)
                    m = decoders[sch.id](rec.data)
                    assert len(UnknownFieldSet(m)) == 0, ch.topic
                    ours = PROTO[sch.name].FromString(rec.data)
                    assert m.SerializeToString(deterministic=True) == ours.SerializeToString(deterministic=True)
                else:
                    assert sch.encoding == "jsonschema"
                    jsonschema.validate(json.loads(rec.data), json.loads(JSON_SCHEMAS[sch.name]))
                counts[ch.topic] = counts.get(ch.topic, 0) + 1
    with open(rr_log, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == sum(counts.values())
    assert counts["/joint_states"] == counts["/joint_friction"] == counts["/energy"] == counts["/input/tau"] == 2501
    assert counts["/tf"] == counts["/tool_pose"] == 251 and counts["/friction_events"] > 0  # poses at 100 Hz
    # channels appear with their first message: friction events only when there were any
    assert {c.topic for c in chans.values()} >= {
        "/joint_states",
        "/joint_friction",
        "/tf",
        "/tool_pose",
        "/energy",
        "/input/tau",
    }
    assert {s.name for s in schemas.values()} >= {
        "foxglove.JointStates",
        "foxglove.FrameTransforms",
        "foxglove.PoseInFrame",
        "foxglove.Log",
        "manip.JointFriction",
        "manip.JointTorques",
        "manip.Energy",
    }


def test_round_trip_fmu_outputs_to_mcap_is_exact(rr_log):
    """Run the same FMU again by hand and compare every logged number bitwise."""
    run = load(rr_log)
    fmu, _ = fmu_for("rr", 2)

    def row(r: Runner) -> np.ndarray:
        energy = [r.get("kinetic_energy"), r.get("potential_energy")]
        return np.concatenate([*(r.vector(v) for v in ("q", "qd", "qdd", "tau_friction")), r.stuck(), energy])

    with Runner(fmu) as r:
        r.initialize(**STICKY)
        rows = [row(r)]
        for _ in range(2500):
            r.set_tau([0.0, 0.0])
            r.step(1e-3)
            rows.append(row(r))
    want = np.array(rows)
    got = np.hstack(
        [run.array("/joint_states", p) for p in ("q", "qd", "qdd")]
        + [run.array("/joint_friction", p) for p in ("tau_friction", "stuck")]
        + [run.frames["/energy"][["kinetic", "potential"]].to_numpy()]
    )
    np.testing.assert_array_equal(got, want)
    assert 0 < want[:, 8:10].sum() < 2 * 2501  # the stuck flags change during the run
    np.testing.assert_array_equal(run.t, np.round(np.arange(2501) * 1e-3 * 1e9) * 1e-9)
    assert run.metadata["manip"]["robot"] == "rr"


def test_recordings_are_small_and_match_a_fresh_simulation(tmp_path):
    for name, args in RECORDINGS.items():
        path = ROOT / f"{name}.mcap"
        assert path.stat().st_size < 2_000_000, path
        rec = load(path)
        fresh = load(simulate(**args, out=tmp_path / f"{name}.mcap", quiet=True).out)
        np.testing.assert_allclose(
            fresh.array("/joint_states", "q"), rec.array("/joint_states", "q"), rtol=0, atol=1e-9
        )
        assert rec.metadata["manip"]["fmu_sha256"]
        if name.startswith("rr"):  # the falling arm sticks and slips: the events are logged
            assert len(rec.events) > 0 and len(rec.events) == len(fresh.events)


def _processes_mentioning(text: str) -> list[int]:
    """PIDs whose command line contains ``text`` (read from /proc: no subprocess, no LD_PRELOAD)."""
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit() and int(d.name) != os.getpid():
            try:
                if text in (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"):
                    found.append(int(d.name))
            except OSError:
                pass
    return found


SERVED_RUN = """
import sys
import harness.log.background as lw, harness.simulate as sim
assert lw.server_ready(timeout=30.0)
print(lw._server.proc.pid, flush=True)
sim.simulate("panda", 60.0, 1e-3, "zero", sys.argv[1], quiet=True)
"""


@pytest.mark.parametrize("writer", ["forked", "served"])
def test_a_run_killed_half_way_leaves_a_readable_prefix(tmp_path, writer):
    """SIGKILL the simulation half-way. Its writer process (long runs log from a second process),
    forked from it (manip simulate) or by its writer server, sees the simulation gone, finishes the
    log and exits (the server too); had it died too, the chunks already written would remain
    readable (see the truncated-file tests)."""
    out = tmp_path / "killed.mcap"
    server = None
    if writer == "forked":
        cmd = ["-m", "harness.cli", "simulate", "panda", "--stop-time", "60", "--out", str(out), "--quiet"]
        proc = subprocess.Popen([sys.executable, *cmd], cwd=ROOT_DIR)
    else:
        proc = subprocess.Popen([sys.executable, "-c", SERVED_RUN, str(out)], cwd=ROOT_DIR, stdout=subprocess.PIPE)
        server = int(proc.stdout.readline())
    deadline = time.time() + 60
    while time.time() < deadline and (not out.exists() or out.stat().st_size < 1_500_000):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    size, stable = -1, 0
    while stable < 5 and time.time() < deadline:  # let an orphaned writer finish
        stable = stable + 1 if out.stat().st_size == size else 0
        size = out.stat().st_size
        time.sleep(0.1)
    assert _processes_mentioning(str(out)) == [], "the orphaned writer process must exit once the simulation is gone"
    if server is not None:
        while time.time() < deadline and os.path.exists(f"/proc/{server}"):
            time.sleep(0.05)
        assert not os.path.exists(f"/proc/{server}"), "the writer server must exit once the simulation is gone"
    run = load(out)  # the writer closed the log properly
    assert run.channels["/joint_states"] > 100
    assert np.all(np.diff(run.t) > 0) and run.t[-1] < 60.0
    assert run.metadata["manip"]["robot"] == "panda"


@pytest.mark.parametrize("damage", ["corrupt-summary", "garbage", "empty", "directory"])
def test_manip_info_on_a_bad_file_is_one_line_and_non_zero(rr_log, tmp_path, damage):
    data = rr_log.read_bytes()
    bad = tmp_path / f"{damage}.mcap"
    if damage == "corrupt-summary":  # info reads the summary section: its CRC must catch this
        b = bytearray(data)
        for k in range(len(b) - 200, len(b) - 136):
            b[k] ^= 0xFF
        bad.write_bytes(bytes(b))
    elif damage == "garbage":
        bad.write_bytes(b"not an mcap file at all" * 100)
    elif damage == "directory":
        bad.mkdir()
    else:
        bad.write_bytes(b"")
    res = subprocess.run([sys.executable, "-m", "harness.cli", "info", str(bad)], capture_output=True, text=True)
    assert res.returncode != 0
    assert "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr


def test_load_refuses_a_corrupted_data_section(rr_log, tmp_path):
    b = bytearray(rr_log.read_bytes())
    for k in range(len(b) // 3, len(b) // 3 + 64):
        b[k] ^= 0xFF
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(bytes(b))
    with pytest.raises(LogError, match=r"corrupted|CRC|not a complete"):
        load(bad)
    with pytest.raises(LogError):  # a selective load reads the damaged chunk and checks its CRC
        load(bad, channels=["/joint_states"])


def test_manip_info_on_a_truncated_file_gives_the_readable_prefix_and_says_it_is_partial(rr_log, tmp_path):
    """Cut anywhere (inside chunks, between them, in the summary): the counts are those of the
    prefix that a full tolerant load reads, and the output says the file is partial."""
    from harness.log.load import info

    data = rr_log.read_bytes()
    whole = info(rr_log)
    assert "partial" not in whole
    for frac in np.linspace(0.05, 0.995, 23):
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(data[: int(len(data) * frac)])
        text = info(cut)
        assert "partial" in text
        prefix = load(cut, allow_truncated=True)
        assert prefix.truncated
        n = prefix.channels.get("/joint_states", 0)
        assert f"({n} steps)" in text, (frac, text)
        for topic, count in prefix.channels.items():
            assert re.search(rf"{re.escape(topic)}\s+{count} messages", text), (frac, topic, count, text)


def test_computed_torque_tracks_within_the_stated_bound(tmp_path):
    """Computed torque with the exact model (friction off) leaves only the zero-order hold of the
    controller: the torque lags the state by up to h, a disturbance d ~ h |d/dt(qdd_d + Kp e + Kd e')|
    ~ h (w^3 A + Kd w^2 A) = 0.002 (9.3 + 118) ~ 0.25 rad/s^2 for A = 0.3, w = pi, Kp = 400, Kd = 40,
    which the loop turns into |e| ~ d / Kp ~ 6e-4 rad. Bound: 1e-3 rad at h = 2 ms, and it halves with h."""
    errs = {}
    for h in (2e-3, 1e-3):
        out = simulate(
            "panda", 2.0, h, "ct:0.3:0.5", tmp_path / f"ct{h}.mcap", sets={"friction_model": "none"}, quiet=True
        )
        run = load(out.out)
        traj = trajectory(np.array(panda().q0), np.full(7, 0.3), 0.5)
        q = run.array("/joint_states", "q")
        errs[h] = max(np.abs(q[k] - traj(t)[0]).max() for k, t in enumerate(run.t))
    assert errs[2e-3] < 1e-3
    assert errs[1e-3] < 0.6 * errs[2e-3]


def test_input_profiles_and_csv(tmp_path):
    csv = tmp_path / "tau.csv"
    csv.write_text("time,tau[1],tau[2]\n0,1.0,-1.0\n0.5,2.0,0.5\n")
    out = simulate("rr", 1.0, 1e-3, str(csv), tmp_path / "csv.mcap", quiet=True)
    tau = load(out.out).array("/input/tau", "tau")
    np.testing.assert_array_equal(tau[1], [1.0, -1.0])
    np.testing.assert_array_equal(tau[-1], [2.0, 0.5])
    for spec in ("zero", "constant:1,2", "step:0.2:3", "sine:1,2:2", "chirp:1:0.5:3", "pd:0.1,0.2"):
        simulate("rr", 0.3, 1e-3, spec, tmp_path / "p.mcap", quiet=True)
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "harness.cli",
            "simulate",
            "rr",
            "--input",
            "sine:1,2,3",
            "--out",
            str(tmp_path / "x.mcap"),
            "--quiet",
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2 and "3 values for 2 joints" in res.stderr


def test_plot_is_written(rr_log, tmp_path):
    from harness.plot import plot_run

    png = plot_run(rr_log, tmp_path / "run.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000


def test_the_plot_has_units_a_stuck_row_per_joint_and_no_empty_input_panel(tmp_path):
    import matplotlib.pyplot as plt

    from harness.plot import figure

    for spec, robot, panels, units in (
        ("zero", "rr", 4, ["q [rad]", "q̇ [rad/s]", "friction τ_f [N·m]", "stuck"]),
        ("sine:1:2", "rp", 5,
         ["q [rad | m]", "q̇ [rad/s | m/s]", "input τ [N·m | N]", "friction τ_f [N·m | N]", "stuck"]),
    ):
        out = simulate(robot, 0.3, 1e-3, spec, tmp_path / f"{robot}.mcap", quiet=True).out
        run = load(out)
        fig = figure(run)
        axes = fig.axes
        assert [ax.get_ylabel() for ax in axes] == units and len(axes) == panels
        assert [t.get_text() for t in axes[-1].get_yticklabels()] == run.joint_names
        # a stuck joint is a band on its own row, in its own colour
        stuck = run.array("/joint_friction", "stuck").astype(bool)
        bands = axes[-1].collections
        for i, coll in enumerate(bands):
            assert bool(stuck[:, i].any()) == bool(len(coll.get_paths())), (robot, i)
        plt.close(fig)


def test_harness_load_gives_dataframes(rr_log):
    run = load(rr_log)
    df = run.frames["/energy"]
    assert list(df.columns) == ["kinetic", "potential", "total"]
    np.testing.assert_allclose(df["total"], df["kinetic"] + df["potential"], rtol=1e-15)
    assert run.frames["/tf"].shape[0] == 251
    _ = rr()


def test_link_frames_follow_the_lectures_planar_geometry(rr_log):
    """/tf, computed by the log writer from q (link_poses_rows): frame 2 of the RR arm sits at
    l1 (cos q1, sin q1), the tool at l1 (cos q1, sin q1) + l2 (cos q12, sin q12) (l1 = l2 = 1),
    and the tool frame equals the FMU's own tool pose on /tool_pose."""
    run = load(rr_log)
    tf = run.frames["/tf"]
    q = run.frames["/joint_states"].loc[tf.index, ["q[1]", "q[2]"]].to_numpy()
    q1, q12 = q[:, 0], q[:, 0] + q[:, 1]
    np.testing.assert_allclose(tf["theta2.x"], np.cos(q1), atol=1e-12)
    np.testing.assert_allclose(tf["theta2.y"], np.sin(q1), atol=1e-12)
    np.testing.assert_allclose(tf["tool.x"], np.cos(q1) + np.cos(q12), atol=1e-12)
    np.testing.assert_allclose(tf["tool.y"], np.sin(q1) + np.sin(q12), atol=1e-12)
    angle = 2.0 * np.arctan2(tf["tool.qz"], tf["tool.qw"])  # a rotation by q12 about z
    np.testing.assert_allclose(np.cos(angle), np.cos(q12), atol=1e-12)
    np.testing.assert_allclose(np.sin(angle), np.sin(q12), atol=1e-12)
    np.testing.assert_allclose(tf[["tool.qx", "tool.qy"]], 0.0, atol=1e-12)
    pose = run.frames["/tool_pose"]
    for c, p in (("x", "p_tool[1]"), ("y", "p_tool[2]"), ("z", "p_tool[3]"), ("qw", "quat_tool[1]")):
        np.testing.assert_allclose(tf[f"tool.{c}"], pose[p], atol=1e-12)
    assert abs(q[:, 0]).max() > 0.5  # the arm did swing


@pytest.fixture(params=["server", "fork"])
def writer_start(request, monkeypatch):
    """How the writer process starts: forked by the writer server (waited for until it is up), or
    forked from the simulation (the server not up yet)."""
    import harness.log.background as lw

    if request.param == "server":
        assert lw.server_ready(timeout=30.0)
    else:
        monkeypatch.setattr(lw, "server_ready", lambda timeout=0.0: False)
    return request.param


def test_background_writer_equals_the_in_process_writer(tmp_path, monkeypatch, writer_start):
    """A run long enough for the writer process (and its ring of shared blocks to wrap around) logs
    exactly what the in-process writer logs, also when a block's events do not fit beside it in
    shared memory and go through the pipe; the pose channels carry every 10th point (100 Hz at
    1 ms) and the last one, off that grid here."""
    import harness.log.background as lw
    import harness.simulate as sim

    steps = sim.BACKGROUND_STEPS + 3
    args = dict(spec="rr", stop_time=steps * 1e-3, step=1e-3, sets=STICKY, quiet=True)
    forked = len(lw._forked)
    back = load(simulate(**args, out=tmp_path / "back.mcap").out)
    assert len(lw._forked) == forked + (writer_start == "fork")  # it started the way the fixture says
    monkeypatch.setattr(lw, "PAYLOAD", 16)  # every block with an event or a stuck change: the pipe
    piped = load(simulate(**args, out=tmp_path / "piped.mcap").out)
    monkeypatch.setattr(sim, "BACKGROUND_STEPS", 10**9)
    fore = load(simulate(**args, out=tmp_path / "fore.mcap").out)
    assert back.channels == fore.channels and back.events == fore.events and len(back.events) > 0
    assert piped.channels == fore.channels and piped.events == fore.events
    for topic, df in fore.frames.items():
        pd.testing.assert_frame_equal(back.frames[topic], df, check_exact=True)
        pd.testing.assert_frame_equal(piped.frames[topic], df, check_exact=True)
    grid = [*range(0, steps + 1, 10), steps]
    np.testing.assert_array_equal(back.frames["/tf"].index, np.round(np.array(grid) * 1e-3 * 1e9) * 1e-9)
    np.testing.assert_array_equal(back.frames["/tool_pose"].index, back.frames["/tf"].index)
    assert back.t.size == steps + 1 and back.metadata["manip"]["pose_rate"] == "100.0"
    every = load(simulate(**{**args, "stop_time": 0.05}, out=tmp_path / "all.mcap", pose_rate=0).out)
    assert every.channels["/tf"] == every.channels["/joint_states"] == 51
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="--pose-rate must be a rate in Hz >= 0"):
            simulate(**{**args, "stop_time": 0.05}, out=tmp_path / "bad.mcap", pose_rate=bad)


PIPED_RUN = """
import fcntl, os, sys
import harness.log.background as lw
import harness.simulate as sim

real_pipe = os.pipe


def one_page_pipe():
    r, w = real_pipe()
    fcntl.fcntl(w, fcntl.F_SETPIPE_SZ, 4096)
    return r, w


def open_with_a_note(*args, **kwargs):
    log = real_open(*args, **kwargs)
    log.metadata("note", {"text": "x" * 20_000})  # 20 kB through the pipe
    return log


os.pipe = one_page_pipe  # every pipe of the run's log holds one page
lw.PAYLOAD = 16  # every block with an event takes the pipe
real_open, sim.open_log = sim.open_log, open_with_a_note
sim.simulate(spec="rr", stop_time=float(sys.argv[2]), step=1e-3, out=sys.argv[1], quiet=True,
             sets=dict(zip(sys.argv[3::2], map(float, sys.argv[4::2]))))
"""


def test_messages_beyond_the_pipes_buffer_reach_the_background_writer(tmp_path, monkeypatch):
    """What does not fit in shared memory goes to the writer through a pipe, and the count that tells the writer
    to read it comes first: a message beyond the pipe's buffer (64 KiB on Linux) blocks the simulation only until
    the writer reads it. Here every pipe holds one page (4 KiB), every block's events take the pipe, and a
    metadata record of 20 kB exceeds it. The log equals the in-process writer's. With the pipe written
    before the count, this run hung (as did the 60 s Panda log of tests/test_log_read.py at 64 KiB, once a
    block's events filled it)."""
    import harness.simulate as sim

    stop = (sim.BACKGROUND_STEPS + 3) * 1e-3
    out = tmp_path / "piped.mcap"
    sets = [str(x) for kv in STICKY.items() for x in kv]
    p = subprocess.run([sys.executable, "-c", PIPED_RUN, str(out), str(stop), *sets], capture_output=True, text=True,
                       timeout=120, cwd=ROOT_DIR)  # fmt: skip
    assert p.returncode == 0, p.stderr
    piped = load(out)
    assert len(piped.events) > 0 and piped.metadata["note"] == {"text": "x" * 20_000}
    monkeypatch.setattr(sim, "BACKGROUND_STEPS", 10**9)
    fore = load(simulate(spec="rr", stop_time=stop, step=1e-3, sets=STICKY, quiet=True, out=tmp_path / "fore.mcap").out)
    assert piped.channels == fore.channels and piped.events == fore.events
    for topic, df in fore.frames.items():
        pd.testing.assert_frame_equal(piped.frames[topic], df, check_exact=True)


def test_runs_fall_back_to_forked_writers_when_the_server_is_gone(tmp_path):
    """The writer server dies (here: killed): later runs fork their writers from the simulation and
    log the same as before, and the server is not started again."""
    import signal as sig

    import harness.log.background as lw
    import harness.simulate as sim

    assert lw.server_ready(timeout=30.0)
    args = dict(spec="rr", stop_time=(sim.BACKGROUND_STEPS + 3) * 1e-3, step=1e-3, sets=STICKY, quiet=True)
    served = load(simulate(**args, out=tmp_path / "served.mcap").out)
    server = lw._server
    try:
        os.kill(server.proc.pid, sig.SIGKILL)
        server.proc.wait()
        forked = len(lw._forked)
        after = load(simulate(**args, out=tmp_path / "after.mcap").out)
        assert len(lw._forked) == forked + 1 and lw._server is server and not lw.server_ready()
    finally:
        lw._server = None  # the next test starts a fresh one
    for topic, df in served.frames.items():
        pd.testing.assert_frame_equal(after.frames[topic], df, check_exact=True)


def test_a_writer_process_that_dies_is_an_error_not_a_hang(tmp_path, monkeypatch, writer_start):
    """The writer process exits mid-run: the simulation stops with a LogError naming the log
    within a few seconds (it does not wait forever for the writer to hand blocks back)."""
    import harness.log.load as ml
    import harness.simulate as sim
    from tests import writer_faults

    monkeypatch.setattr(sim, "run_log_for", writer_faults.dying)
    t0 = time.time()
    with pytest.raises(ml.LogError, match="the log writer process died"):
        simulate("rr", 20.0, 1e-3, "zero", tmp_path / "dies.mcap", quiet=True)
    assert time.time() - t0 < 10.0


def test_a_writer_process_that_never_finishes_the_file_is_an_error_not_a_hang(tmp_path, monkeypatch, writer_start):
    """The writer process hangs while closing the file: simulate stops with a LogError once
    CLOSE_TIMEOUT has passed (here 1 s), and the writer is killed."""
    import harness.log.load as ml
    import harness.log.rows as rows
    import harness.simulate as sim
    from tests import writer_faults

    monkeypatch.setattr(sim, "run_log_for", writer_faults.never_closing)
    monkeypatch.setattr(rows, "CLOSE_TIMEOUT", 1.0)
    t0 = time.time()
    with pytest.raises(ml.LogError, match=r"writer process failed \(no answer within 1 s\)"):
        simulate("rr", 6.0, 1e-3, "zero", tmp_path / "hangs.mcap", quiet=True)
    assert time.time() - t0 < 10.0


def test_ctrl_c_inside_the_fmus_logger_callback_is_not_lost(tmp_path, monkeypatch):
    """The FMU logs its friction events through a ctypes callback; a KeyboardInterrupt raised in
    one is printed and dropped. Ctrl-C landing there (here: sent from inside the callback at every
    message) still stops the run, at the end of that step."""
    from harness.fmu.runner import Runner

    log2 = Runner._log2

    def interrupted_log2(self, *args):  # type: ignore[no-untyped-def]
        log2(self, *args)
        os.kill(os.getpid(), signal.SIGINT)
        for _ in range(100):  # bytecodes inside the callback, where Python runs the signal handler
            pass

    monkeypatch.setattr(Runner, "_log2", interrupted_log2)
    with pytest.raises(KeyboardInterrupt):
        simulate("rr", 2.5, 1e-3, "zero", tmp_path / "int.mcap", sets=STICKY, quiet=True)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored


def test_the_command_lines_pose_rate_default_is_the_writers():
    import harness.cli
    import harness.log.writer

    assert harness.cli.POSE_RATE == harness.log.writer.POSE_RATE
