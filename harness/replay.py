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
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from mcap.records import Message, Metadata
from mcap_ros2.decoder import DecoderFactory

from .core import Dynamics
from .mcap_log import LogError, Records
from .robot import Robot
from .schemas import JointTorques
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


def read_recording(path: str | Path, robot: Robot, allow_truncated: bool = False) -> Recorded:
    names = robot.joint_names
    meta: dict[str, str] = {}
    inputs: list[tuple[int, list[float]]] = []
    states: list[tuple[int, list[float], list[float], list[float] | None]] = []
    ros_topic: str | None = None
    decode_ros = None
    try:
        records = Records(path, allow_truncated)
        path = records.path
        for rec in records:
            if isinstance(rec, Metadata) and rec.name == "manip":
                meta = dict(rec.metadata)
            if not isinstance(rec, Message):
                continue
            ch, schema = records.schema_of(rec)
            if ch.topic == "/input/tau":
                if ch.message_encoding == "protobuf":
                    m = JointTorques.FromString(rec.data)
                    got, tau = list(m.name), list(m.tau)
                else:  # the JSON of logs written before manip.JointTorques
                    msg = json.loads(rec.data)
                    got, tau = msg["name"], msg["tau"]
                if got != names:
                    unknown = sorted(set(got) - set(names))
                    raise ReplayError(
                        f"{path}: /input/tau joints {got} do not match the robot's {names}"
                        + (f" (unknown: {unknown})" if unknown else "")
                    )
                inputs.append((rec.log_time, tau))
            elif ch.topic == "/joint_states" and ch.message_encoding == "protobuf":
                m = JointStates.FromString(rec.data)
                states.append((rec.log_time, [j.position for j in m.joints], [j.velocity for j in m.joints], None))
            elif ch.message_encoding == "cdr" and schema is not None and schema.name == ROS_JOINT_STATE:
                if decode_ros is None:
                    decode_ros = DecoderFactory().decoder_for("cdr", schema)
                ros_topic = ros_topic or ch.topic
                m = decode_ros(rec.data)
                idx = _match(list(m.name), names, path)
                eff = list(m.effort)
                if len(eff) != len(m.name):
                    raise ReplayError(
                        f"{path}: {ch.topic} message at {rec.log_time * 1e-9:.9f} s has {len(eff)} "
                        f"efforts for {len(m.name)} joints"
                    )
                pos = [m.position[i] for i in idx] if len(m.position) == len(m.name) else [np.nan] * len(idx)
                vel = [m.velocity[i] for i in idx] if len(m.velocity) == len(m.name) else [0.0] * len(idx)
                states.append((rec.log_time, pos, vel, [eff[i] for i in idx]))
    except LogError as e:
        hint = "" if allow_truncated else "; --allow-truncated replays the readable prefix"
        raise ReplayError(f"{e}{hint}") from None
    if inputs:
        kind = "manip"
        t_in = np.array([t for t, _ in inputs], dtype=np.int64)
        tau = np.array([v for _, v in inputs])
        _check_monotonic(t_in, "/input/tau")
    elif states and states[0][3] is not None:
        kind = "ros2"
        t_in = np.array([t for t, *_ in states], dtype=np.int64)
        tau = np.array([e for *_, e in states])
        _check_monotonic(t_in, f"{ros_topic}")
    else:
        raise ReplayError(f"{path}: no /input/tau channel and no {ROS_JOINT_STATE} channel with efforts")
    st = np.array([t for t, *_ in states], dtype=np.int64)
    _check_monotonic(st, "/joint_states")
    params = json.loads(meta.get("parameters", "{}")) if kind == "manip" else {}
    return Recorded(
        t_in,
        tau,
        st,
        np.array([s[1] for s in states]).reshape(len(states), -1),
        np.array([s[2] for s in states]).reshape(len(states), -1),
        kind,
        params,
        meta.get("robot", ""),
    )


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
) -> dict[str, list[float]]:
    if interpolate not in ("zoh", "linear"):
        raise ReplayError(f"--interpolate must be zoh or linear, got {interpolate!r}")
    if spec is None:
        from .mcap_log import load

        spec = load(log, allow_truncated=allow_truncated).metadata.get("manip", {}).get("robot", "")
        if not spec:
            raise ReplayError(f"{log}: no robot recorded in the log: give ROBOT or FMU")
    fmu, robot = fmu_for(spec, version)
    rec = read_recording(log, robot, allow_truncated)
    t_in = rec.t_ns
    if step is None:
        dt = np.diff(t_in)
        step = float(np.median(dt)) * 1e-9 if dt.size else 1e-3
    t0 = int(t_in[0])
    steps = round(float(t_in[-1] - t0) * 1e-9 / step)
    sets: dict[str, float | str] = dict(rec.parameters)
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
