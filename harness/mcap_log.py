"""MCAP run logs: written as the simulation goes, read back into numpy and pandas.

Channels (log time = simulation time in ns):

| topic | schema | encoding |
|---|---|---|
| /joint_states | foxglove.JointStates (q, qd, qdd, effort = applied tau) | protobuf |
| /joint_friction | manip.JointFriction (tau_friction, stuck) | json |
| /tf | foxglove.FrameTransforms (every link frame, and the tool) | protobuf |
| /tool_pose | foxglove.PoseInFrame | protobuf |
| /energy | manip.Energy | json |
| /input/tau | manip.JointTorques (the input torques) | json |
| /friction_events | foxglove.Log | protobuf |
| /robot_description | std_msgs/String (the URDF, once) | json |

plus the URDF as an attachment and a ``manip`` metadata record. Chunks are zstd
compressed and reach the file as they fill (the file is flushed after every step,
which costs a system call only when a chunk was written), so a run killed half-way
leaves a readable prefix of whole chunks.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import pandas as pd
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

CHUNK_SIZE = 256 * 1024


def _json_schema(title: str, props: dict[str, Any]) -> bytes:
    return json.dumps({"title": title, "type": "object", "properties": props}).encode()


TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
NUMBERS = {"type": "array", "items": {"type": "number"}}
JSON_SCHEMAS = {
    "manip.JointFriction": _json_schema("manip.JointFriction", {
        "timestamp": TIME, "name": {"type": "array", "items": {"type": "string"}},
        "tau_friction": NUMBERS, "stuck": {"type": "array", "items": {"type": "boolean"}}}),
    "manip.Energy": _json_schema("manip.Energy", {
        "timestamp": TIME, "kinetic": {"type": "number"}, "potential": {"type": "number"},
        "total": {"type": "number"}}),
    "manip.JointTorques": _json_schema("manip.JointTorques", {
        "timestamp": TIME, "name": {"type": "array", "items": {"type": "string"}}, "tau": NUMBERS}),
    "std_msgs/String": _json_schema("std_msgs/String", {"data": {"type": "string"}}),
}  # fmt: skip


class LogError(ValueError):
    """A log that cannot be read: missing, truncated, corrupted, or not one of ours."""


def _stamp(t_ns: int) -> dict[str, int]:
    return {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000}


def _rot_to_quat(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation matrix (Shepperd)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    return float(x), float(y), float(z), float(w)


class RunLog:
    """Writer for one run. Call ``step`` once per communication point, ``event`` for friction events."""

    def __init__(
        self,
        path: str | Path,
        joint_names: Sequence[str],
        link_frames: Sequence[str],
        root_frame: str,
        metadata: dict[str, str],
        urdf: str = "",
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: IO[bytes] = open(self.path, "wb")
        self.w = Writer(self._file, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD, enable_data_crcs=True)
        self.w.start(profile="", library="manip-dynamics harness")
        self.names = list(joint_names)
        self.frames = list(link_frames)
        self.root = root_frame
        ch = {}
        for topic, cls in (
            ("/joint_states", JointStates),
            ("/tf", FrameTransforms),
            ("/tool_pose", PoseInFrame),
            ("/friction_events", Log),
        ):
            sid = self.w.register_schema(
                cls.DESCRIPTOR.full_name, "protobuf", build_file_descriptor_set(cls).SerializeToString()
            )
            ch[topic] = self.w.register_channel(topic, "protobuf", sid)
        for topic, name in (
            ("/joint_friction", "manip.JointFriction"),
            ("/energy", "manip.Energy"),
            ("/input/tau", "manip.JointTorques"),
            ("/robot_description", "std_msgs/String"),
        ):
            sid = self.w.register_schema(name, "jsonschema", JSON_SCHEMAS[name])
            ch[topic] = self.w.register_channel(topic, "json", sid)
        sid = self.w.register_schema(
            JointStates.DESCRIPTOR.full_name, "protobuf", build_file_descriptor_set(JointStates).SerializeToString()
        )
        ch["/recorded/joint_states"] = self.w.register_channel("/recorded/joint_states", "protobuf", sid)
        self.ch = ch
        self.seq = 0
        self.w.add_metadata("manip", metadata)
        if urdf:
            self.w.add_attachment(0, 0, "robot.urdf", "application/xml", urdf.encode())
            self._json("/robot_description", 0, {"data": urdf})
        # messages reused from step to step
        self._js = JointStates()
        for name in self.names:
            self._js.joints.add(name=name)
        self._tf = FrameTransforms()
        for child in [*self.frames, "tool"]:
            self._tf.transforms.add(parent_frame_id=self.root, child_frame_id=child)
        self._pose = PoseInFrame(frame_id=self.root)

    def _json(self, topic: str, t_ns: int, msg: dict[str, Any]) -> None:
        self.w.add_message(self.ch[topic], t_ns, json.dumps(msg).encode(), t_ns, self.seq)

    def step(
        self,
        t_ns: int,
        q: Sequence[float],
        qd: Sequence[float],
        qdd: Sequence[float],
        tau: Sequence[float],
        tau_f: Sequence[float],
        stuck: Sequence[bool],
        p_tool: Sequence[float],
        quat_tool: Sequence[float],
        kinetic: float,
        potential: float,
        T_links: np.ndarray,
        T_tool: np.ndarray,
    ) -> None:
        sec, nsec = divmod(t_ns, 1_000_000_000)
        self.seq += 1
        js = self._js
        js.timestamp.seconds, js.timestamp.nanos = sec, nsec
        for j, a, b, c, d in zip(js.joints, q, qd, qdd, tau, strict=True):
            j.position, j.velocity, j.acceleration, j.effort = a, b, c, d
        self.w.add_message(self.ch["/joint_states"], t_ns, js.SerializeToString(), t_ns, self.seq)
        stamp = {"sec": sec, "nsec": nsec}
        self._json(
            "/joint_friction",
            t_ns,
            {
                "timestamp": stamp,
                "name": self.names,
                "tau_friction": list(map(float, tau_f)),
                "stuck": list(map(bool, stuck)),
            },
        )
        self._json("/input/tau", t_ns, {"timestamp": stamp, "name": self.names, "tau": list(map(float, tau))})
        self._json(
            "/energy",
            t_ns,
            {
                "timestamp": stamp,
                "kinetic": float(kinetic),
                "potential": float(potential),
                "total": float(kinetic + potential),
            },
        )
        tf = self._tf
        for k, T in enumerate([*T_links, T_tool]):
            tr = tf.transforms[k]
            tr.timestamp.seconds, tr.timestamp.nanos = sec, nsec
            tr.translation.x, tr.translation.y, tr.translation.z = float(T[0, 3]), float(T[1, 3]), float(T[2, 3])
            tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w = _rot_to_quat(T)
        self.w.add_message(self.ch["/tf"], t_ns, tf.SerializeToString(), t_ns, self.seq)
        pose = self._pose
        pose.timestamp.seconds, pose.timestamp.nanos = sec, nsec
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = p_tool
        w, x, y, z = quat_tool
        pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, pose.pose.orientation.w = x, y, z, w
        self.w.add_message(self.ch["/tool_pose"], t_ns, pose.SerializeToString(), t_ns, self.seq)
        self._file.flush()

    def recorded(self, t_ns: int, q: Sequence[float], qd: Sequence[float], effort: Sequence[float]) -> None:
        """A recorded joint state beside the simulated one (replay)."""
        msg = JointStates()
        msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, 1_000_000_000)
        for name, a, b, c in zip(self.names, q, qd, effort, strict=True):
            msg.joints.add(name=name, position=a, velocity=b, effort=c)
        self.w.add_message(self.ch["/recorded/joint_states"], t_ns, msg.SerializeToString(), t_ns, self.seq)

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self.w.add_metadata(name, data)

    def event(self, t_ns: int, message: str, level: int = Log.INFO) -> None:
        sec, nsec = divmod(t_ns, 1_000_000_000)
        msg = Log(level=level, message=message, name="friction")
        msg.timestamp.seconds, msg.timestamp.nanos = sec, nsec
        self.w.add_message(self.ch["/friction_events"], t_ns, msg.SerializeToString(), t_ns, self.seq)

    def close(self) -> None:
        if self._file.closed:
            return
        self.w.finish()
        self._file.close()

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---- reading -------------------------------------------------------------------

PROTO = {
    "foxglove.JointStates": JointStates,
    "foxglove.FrameTransforms": FrameTransforms,
    "foxglove.PoseInFrame": PoseInFrame,
    "foxglove.Log": Log,
}


@dataclass
class Run:
    """A log read back: per-channel DataFrames (time in seconds as index) and raw arrays."""

    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    channels: dict[str, int] = field(default_factory=dict)  # topic -> message count
    frames: dict[str, pd.DataFrame] = field(default_factory=dict)
    events: list[tuple[float, str]] = field(default_factory=list)
    truncated: bool = False

    @property
    def joint_names(self) -> list[str]:
        return json.loads(self.metadata.get("manip", {}).get("joint_names", "[]"))

    def array(self, topic: str, prefix: str) -> np.ndarray:
        """Columns ``prefix[...]`` of a channel as an array (messages x joints)."""
        df = self.frames[topic]
        return df[[c for c in df.columns if c.startswith(prefix + "[")]].to_numpy()

    @property
    def t(self) -> np.ndarray:
        return self.frames["/joint_states"].index.to_numpy()


def _rows(records: list[tuple[float, dict[str, Any]]]) -> pd.DataFrame:
    if not records:
        return pd.DataFrame()
    return pd.DataFrame([r for _, r in records], index=pd.Index([t for t, _ in records], name="t"))


def load(path: str | Path, allow_truncated: bool = False) -> Run:
    """Read a run log (CRCs validated). A truncated or corrupted file raises LogError unless
    ``allow_truncated``, in which case the readable prefix is returned with ``truncated = True``."""
    path = Path(path)
    if not path.exists():
        raise LogError(f"{path}: no such file")
    run = Run(path)
    schemas: dict[int, Schema] = {}
    chans: dict[int, Channel] = {}
    rows: dict[str, list[tuple[float, dict[str, Any]]]] = {}
    finished = False
    try:
        with open(path, "rb") as f:
            for rec in StreamReader(f, validate_crcs=True).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    chans[rec.id] = rec
                elif isinstance(rec, Message):
                    _decode(rec, chans, schemas, rows, run)
                elif isinstance(rec, Metadata):
                    run.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment):
                    run.attachments[rec.name] = bytes(rec.data)
            finished = True
    except (McapError, EOFError, ValueError, OSError, KeyError, struct.error) as e:
        if not allow_truncated:
            raise LogError(f"{path}: not a complete MCAP log ({type(e).__name__}: {e})") from None
        run.truncated = True
    if finished and not rows and not run.metadata:
        raise LogError(f"{path}: an empty MCAP file")
    for topic, recs in rows.items():
        run.frames[topic] = _rows(recs)
        run.channels[topic] = len(recs)
    return run


def _decode(
    rec: Message,
    chans: dict[int, Channel],
    schemas: dict[int, Schema],
    rows: dict[str, list[tuple[float, dict[str, Any]]]],
    run: Run,
) -> None:
    ch = chans[rec.channel_id]
    t = rec.log_time * 1e-9
    out: dict[str, Any] = {}
    if ch.message_encoding == "protobuf":
        cls = PROTO.get(schemas[ch.schema_id].name)
        if cls is None:
            return
        m = cls.FromString(rec.data)
        if isinstance(m, JointStates):
            for k, j in enumerate(m.joints):
                out[f"q[{k + 1}]"], out[f"qd[{k + 1}]"] = j.position, j.velocity
                out[f"qdd[{k + 1}]"], out[f"tau[{k + 1}]"] = j.acceleration, j.effort
        elif isinstance(m, FrameTransforms):
            for tr in m.transforms:
                c = tr.child_frame_id
                out.update(
                    {
                        f"{c}.x": tr.translation.x,
                        f"{c}.y": tr.translation.y,
                        f"{c}.z": tr.translation.z,
                        f"{c}.qx": tr.rotation.x,
                        f"{c}.qy": tr.rotation.y,
                        f"{c}.qz": tr.rotation.z,
                        f"{c}.qw": tr.rotation.w,
                    }
                )
        elif isinstance(m, PoseInFrame):
            p, o = m.pose.position, m.pose.orientation
            out = {
                "p_tool[1]": p.x,
                "p_tool[2]": p.y,
                "p_tool[3]": p.z,
                "quat_tool[1]": o.w,
                "quat_tool[2]": o.x,
                "quat_tool[3]": o.y,
                "quat_tool[4]": o.z,
            }
        elif isinstance(m, Log):
            run.events.append((t, m.message))
            return
    else:
        msg = json.loads(rec.data)
        if ch.topic == "/robot_description":
            return
        for key, val in msg.items():
            if key in ("timestamp", "name"):
                continue
            if isinstance(val, list):
                out.update({f"{key}[{k + 1}]": v for k, v in enumerate(val)})
            else:
                out[key] = val
    rows.setdefault(ch.topic, []).append((t, out))


def info(path: str | Path) -> str:
    """The text `manip info` prints."""
    run = load(path)
    meta = run.metadata.get("manip", {})
    lines = [
        f"{run.path}",
        f"  robot: {meta.get('robot', '?')} ({meta.get('n', '?')} joints: {', '.join(run.joint_names)})",
    ]
    t = run.t if "/joint_states" in run.frames else np.array([0.0])
    lines.append(f"  duration: {t[-1] - t[0]:.6g} s ({len(t)} steps)")
    lines.append("  channels:")
    lines += [f"    {topic:20s} {count:8d} messages" for topic, count in sorted(run.channels.items())]
    lines.append(f"    {'/friction_events':20s} {len(run.events):8d} messages")
    if run.attachments:
        lines.append(f"  attachments: {', '.join(run.attachments)}")
    lines.append("  metadata:")
    lines += [f"    {k}: {v if len(v) < 200 else v[:200] + '...'}" for k, v in meta.items()]
    return "\n".join(lines)
