"""`manip replay`: feed a recorded log's torques to the FMU and compare the trajectories.

Reads the /input/tau channel of our own logs, or the efforts of a ROS 2 bag's
sensor_msgs/msg/JointState messages (cdr, decoded with mcap-ros2-support), joints
matched to the robot by name. The torques are applied at their timestamps on the
replay's step grid, held (zoh) or interpolated (linear). The output log has the
replayed trajectory on the usual channels and the recorded one on
/recorded/joint_states; RMS and max error of q per joint go to the metadata.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mcap_ros2.decoder import DecoderFactory

from .core import Dynamics
from .log.load import decoders_for
from .log.read import ChannelDecoder, LogError, namer_for, open_source, read_columns, read_extras
from .log.schemas import JointTorques
from .robots.robot import Robot
from .simulate import Session, apply_sets, fmu_for, open_log, run_metadata

ROS_JOINT_STATE = "sensor_msgs/msg/JointState"


class ReplayError(ValueError):
    pass


@dataclass
class Recorded:
    t_ns: np.ndarray  # input sample times
    tau: np.ndarray  # (samples, n)
    state_t_ns: np.ndarray  # recorded state times
    q: np.ndarray
    qd: np.ndarray
    kind: str  # "manip" or "ros2"
    parameters: dict[str, float | str]
    robot_name: str


def _check_monotonic(t: np.ndarray, what: str) -> None:
    bad = np.nonzero(np.diff(t) < 0)[0]
    if bad.size:
        k = int(bad[0]) + 1
        raise ReplayError(
            f"timestamps go backwards on {what}: message {k} at {t[k] * 1e-9:.9f} s comes after {t[k - 1] * 1e-9:.9f} s"
        )


def _ros_decoder(schema, names: list[str], topic: str, path: Path):  # type: ignore[no-untyped-def]
    """A JointState (cdr) message as columns in the robot's joint order: q, qd, effort, header stamp."""
    decode = DecoderFactory().decoder_for("cdr", schema)

    def columns(data: bytes) -> dict[str, float]:
        m = decode(data)
        idx = _match(list(m.name), names, path)
        out: dict[str, float] = {"stamp": m.header.stamp.sec * 1e9 + m.header.stamp.nanosec}
        ok_pos, ok_vel, ok_eff = (len(v) == len(m.name) for v in (m.position, m.velocity, m.effort))
        for k, i in enumerate(idx):
            out[f"q[{k + 1}]"] = m.position[i] if ok_pos else np.nan
            out[f"qd[{k + 1}]"] = m.velocity[i] if ok_vel else 0.0
            out[f"effort[{k + 1}]"] = m.effort[i] if ok_eff else np.nan
        out["efforts"] = float(len(m.effort))
        out["joints"] = float(len(m.name))
        return out

    return columns


def _torques_checker(names: list[str], path: Path):  # type: ignore[no-untyped-def]
    """/input/tau (manip.JointTorques) as columns, its joint names checked against the robot's: the
    vectorized decoder calls this for the first message of every layout and for every other message."""

    def columns(data: bytes) -> dict[str, float]:
        m = JointTorques.FromString(data)
        if list(m.name) != names:
            unknown = sorted(set(m.name) - set(names))
            raise ReplayError(
                f"{path}: /input/tau joints {list(m.name)} do not match the robot's {names}"
                + (f" (unknown: {unknown})" if unknown else "")
            )
        return {f"tau[{k + 1}]": v for k, v in enumerate(m.tau)}

    return columns


def _gather(
    blocks: list[tuple[np.ndarray, dict[str, np.ndarray]]], prefix: str, n: int
) -> tuple[np.ndarray, np.ndarray]:
    t = np.concatenate([b[0] for b in blocks]) if blocks else np.zeros(0, dtype=np.int64)
    cols = [np.concatenate([b[1][f"{prefix}[{k + 1}]"] for b in blocks]) if blocks else np.zeros(0) for k in range(n)]
    return t, np.column_stack(cols) if cols else np.zeros((t.size, 0))


def read_recording(
    path: str | Path, robot: Robot, allow_truncated: bool = False, topic: str | None = None, stamp: str = "header"
) -> Recorded:
    """The inputs and states of a log, read in blocks (harness.log.read): /input/tau and /joint_states
    of ours, or a ROS 2 bag's JointState (cdr) channel (``topic``, default: the first), timed by the
    messages' header stamps or the log times (``stamp``; ours: the same)."""
    if stamp not in ("header", "log"):
        raise ReplayError(f"--stamp must be header or log, got {stamp!r}")
    names = robot.joint_names
    n = len(names)
    hint = "" if allow_truncated else "; --allow-truncated replays the readable prefix"
    try:
        src = open_source(path, allow_truncated)
    except LogError as e:
        raise ReplayError(f"{e}{hint}") from None
    path = src.path
    try:
        meta = read_extras(src)[0].get("manip", {})
        topics = src.topics()
        decoders: dict[int, ChannelDecoder] = {}
        ros_topic = None
        if "/input/tau" in topics and topic in (None, "/joint_states", "/input/tau"):
            kind = "manip"
            decoders[topics["/input/tau"]] = ChannelDecoder(
                JointTorques, namer_for("manip.JointTorques"), _torques_checker(names, path)
            )
            if "/joint_states" in topics:
                js = topics["/joint_states"]
                decoders[js] = decoders_for(src, {js: src.channels[js]})[js]
        else:
            kind = "ros2"
            states = {}
            for cid, ch in sorted(src.channels.items()):
                schema = src.schemas.get(ch.schema_id)
                if ch.message_encoding == "cdr" and schema is not None and schema.name == ROS_JOINT_STATE:
                    states.setdefault(ch.topic, (cid, schema))
            if topic is not None and topic not in states:
                raise ReplayError(f"{path}: no {ROS_JOINT_STATE} topic {topic!r}; the log has {sorted(states)}")
            if not states:
                raise ReplayError(f"{path}: no /input/tau channel and no {ROS_JOINT_STATE} channel with efforts")
            ros_topic = topic if topic is not None else next(iter(states))
            cid, schema = states[ros_topic]
            decoders[cid] = ChannelDecoder(None, namer_for(""), _ros_decoder(schema, names, ros_topic, path))
        by_topic: dict[str, list[tuple[np.ndarray, dict[str, np.ndarray]]]] = {}
        for got in read_columns(src, decoders, block=100_000):
            for cid, cols in got.items():
                if len(cols):
                    by_topic.setdefault(src.channels[cid].topic, []).append((cols.t_ns, cols.columns))
        truncated = src.truncated
    except LogError as e:
        raise ReplayError(f"{e}{hint}") from None
    finally:
        src.f.close()
    del truncated
    if kind == "manip":
        t_in, tau = _gather(by_topic.get("/input/tau", []), "tau", n)
        if not t_in.size:
            raise ReplayError(f"{path}: the /input/tau channel has no messages")
        _check_monotonic(t_in, "/input/tau")
        st, q = _gather(by_topic.get("/joint_states", []), "q", n)
        _, qd = _gather(by_topic.get("/joint_states", []), "qd", n)
    else:
        blocks = by_topic.get(ros_topic or "", [])
        if not blocks:
            raise ReplayError(f"{path}: {ros_topic} has no messages")
        efforts = np.concatenate([b[1]["efforts"] for b in blocks])
        joints = np.concatenate([b[1]["joints"] for b in blocks])
        st, q = _gather(blocks, "q", n)
        bad = np.flatnonzero(efforts != joints)
        if bad.size:
            k = int(bad[0])
            raise ReplayError(
                f"{path}: {ros_topic} message at {st[k] * 1e-9:.9f} s has {int(efforts[k])} "
                f"efforts for {int(joints[k])} joints (a log of positions: `manip replay --inverse`)"
            )
        if stamp == "header":
            st = np.concatenate([b[1]["stamp"] for b in blocks]).astype(np.int64)
        _, qd = _gather(blocks, "qd", n)
        _, tau = _gather(blocks, "effort", n)
        t_in = st
        _check_monotonic(t_in, f"{ros_topic}")
    _check_monotonic(st, "/joint_states")
    params = json.loads(meta.get("parameters", "{}")) if kind == "manip" else {}
    return Recorded(t_in, tau, st, q, qd, kind, params, meta.get("robot", ""))


def _recorded_robot(log: str | Path, allow_truncated: bool) -> str:
    try:
        src = open_source(log, allow_truncated)
    except LogError as e:
        raise ReplayError(str(e)) from None
    try:
        return read_extras(src)[0].get("manip", {}).get("robot", "")
    finally:
        src.f.close()


def _match(bag_names: list[str], robot_names: list[str], path: Path) -> list[int]:
    unknown = sorted(set(robot_names) - set(bag_names))
    if unknown:
        raise ReplayError(f"{path}: the robot's joints {unknown} are not in the bag's JointState names {bag_names}")
    return [bag_names.index(nm) for nm in robot_names]


def replay(
    log: str | Path,
    spec: str | None,
    out: str | Path,
    version: int = 2,
    interpolate: str = "zoh",
    from_state: bool = False,
    allow_truncated: bool = False,
    step: float | None = None,
    quiet: bool = True,
    argv: list[str] | None = None,
    topic: str | None = None,
    stamp: str = "header",
    params: dict[str, float | str] | None = None,
) -> dict[str, list[float]]:
    if interpolate not in ("zoh", "linear"):
        raise ReplayError(f"--interpolate must be zoh or linear, got {interpolate!r}")
    if spec is None:
        spec = _recorded_robot(log, allow_truncated)
        if not spec:
            raise ReplayError(f"{log}: no robot recorded in the log: give ROBOT or FMU")
    fmu, robot = fmu_for(spec, version)
    rec = read_recording(log, robot, allow_truncated, topic, stamp)
    t_in = rec.t_ns
    if step is None:
        dt = np.diff(t_in)
        step = float(np.median(dt)) * 1e-9 if dt.size else 1e-3
    t0 = int(t_in[0])
    steps = round(float(t_in[-1] - t0) * 1e-9 / step)
    sets: dict[str, float | str] = {**rec.parameters, **(params or {})}
    if from_state and rec.q.size:
        for i in range(robot.n):
            sets[f"q0[{i + 1}]"] = float(rec.q[0, i])
            sets[f"qd0[{i + 1}]"] = float(rec.qd[0, i])
    model = apply_sets(robot, {k: float(v) for k, v in sets.items() if k not in ("friction_model", "integrator")})
    dyn = Dynamics(model)
    tau_at = _sampler(t_in, rec.tau, interpolate)
    session = Session(fmu, robot)
    meta = run_metadata(
        robot, session, sets, step, steps * step, f"replay of {Path(log).name} ({interpolate})", None, argv
    )
    writer = open_log(out, robot, meta, dyn, step)
    q_rep: list[np.ndarray] = []
    try:
        for k in range(len(rec.state_t_ns)):
            writer.recorded(int(rec.state_t_ns[k]), rec.q[k], rec.qd[k], np.zeros(robot.n))
        q_rep.append(np.full(robot.n, np.nan))

        def source(k: int, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            return tau_at(t0 + round(t * 1e9))

        def keep(k: int, vals: np.ndarray) -> None:
            q_rep.append(vals[: robot.n].copy())

        session.run(source, steps, step, sets, writer, None, quiet, on_step=keep)
        q_sim = np.array(q_rep[1:])
        t_sim = t0 + np.round((np.arange(steps) + 1) * step * 1e9).astype(np.int64)
        err = _errors(t_sim, q_sim, rec.state_t_ns, rec.q)
        writer.metadata(
            "manip.replay",
            {
                "log": str(log),
                "rms": json.dumps(err["rms"]),
                "max": json.dumps(err["max"]),
                "joint_names": json.dumps(robot.joint_names),
            },
        )
    finally:
        writer.close()
        session.close()
    return err


def _sampler(t_ns: np.ndarray, tau: np.ndarray, mode: str):  # type: ignore[no-untyped-def]
    def zoh(t: int) -> np.ndarray:
        k = int(np.searchsorted(t_ns, t, side="right")) - 1
        return tau[max(k, 0)]

    def linear(t: int) -> np.ndarray:
        return np.array([np.interp(t, t_ns, tau[:, i]) for i in range(tau.shape[1])])

    return zoh if mode == "zoh" else linear


def _errors(t_sim: np.ndarray, q_sim: np.ndarray, t_rec: np.ndarray, q_rec: np.ndarray) -> dict[str, list[float]]:
    """q errors at the recorded samples inside the replayed span (the simulated q interpolated there)."""
    mask = (t_rec >= t_sim[0]) & (t_rec <= t_sim[-1]) & np.all(np.isfinite(q_rec), axis=1)
    if not mask.any():
        return {"rms": [float("nan")] * q_sim.shape[1], "max": [float("nan")] * q_sim.shape[1]}
    e = np.array([np.interp(t_rec[mask], t_sim, q_sim[:, i]) - q_rec[mask, i] for i in range(q_sim.shape[1])]).T
    return {"rms": [float(v) for v in np.sqrt((e**2).mean(axis=0))], "max": [float(v) for v in np.abs(e).max(axis=0)]}
