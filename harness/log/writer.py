"""MCAP run logs, written as the simulation goes (harness.log.load reads them back).

Channels (log time = simulation time in ns):

| topic | schema | encoding |
|---|---|---|
| /joint_states | foxglove.JointStates (q, qd, qdd, effort = applied tau) | protobuf |
| /joint_friction | manip.JointFriction (tau_friction, stuck) | protobuf |
| /tf | foxglove.FrameTransforms (every link frame, and the tool) | protobuf |
| /tool_pose | foxglove.PoseInFrame | protobuf |
| /energy | manip.Energy | protobuf |
| /input/tau | manip.JointTorques (the input torques) | protobuf |
| /joint_limits | manip.JointLimits (tau_limit, at_limit: -1 / 0 / +1), where the arm has stops | protobuf |
| /friction_events | foxglove.Log (friction and stop events) | protobuf |
| /robot_description | std_msgs/String (the URDF, once) | json |

(manip.* in harness/schemas.py) plus the URDF as an attachment and a ``manip`` metadata
record. The state channels carry every communication point; the pose channels /tf and
/tool_pose at most ``pose_every``-th one and the last (see POSE_RATE). Written with
foxglove-sdk's MCAP writer, read with the mcap package. Chunks are zstd compressed
and reach the file as they fill (and the writer is flushed every FLUSH_EVERY steps),
so a run killed half-way leaves a readable prefix.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap_protobuf.schema import build_file_descriptor_set

from .schemas import ControllerState, Energy, JointFriction, JointLimits, JointPower, JointTorques
from .templates import Template, varint5

CHUNK_SIZE = 256 * 1024
ZSTD_LEVEL = 1  # against 3: 10 % less writer CPU, files within 0.3 % of the size (doubles compress little)
# Hz, the default cap of the pose channels: like robot_state_publisher's publish_frequency (20 Hz by
# default), the 3D panel needs display rate, not the integration's 1 kHz; both are functions of q
POSE_RATE = 100.0
FLUSH_EVERY = 1000  # communication points between explicit flushes of the writer (~0.4 ms each)


def _json_schema(title: str, props: dict[str, Any]) -> bytes:
    return json.dumps({"title": title, "type": "object", "properties": props}).encode()


JSON_SCHEMAS = {"std_msgs/String": _json_schema("std_msgs/String", {"data": {"type": "string"}})}


def _split(msgs: np.ndarray) -> list[bytes]:
    """The rows of a (rows, bytes) array of messages as bytes objects (one copy, then slices)."""
    data, size = msgs.tobytes(), msgs.shape[1]
    return [data[i : i + size] for i in range(0, len(data), size)]


class RunLog:
    """Writer for one run: ``log_block`` for blocks of communication points (harness.log.rows), ``event``
    for friction events, ``recorded`` and ``metadata``."""

    def __init__(
        self,
        path: str | Path,
        joint_names: Sequence[str],
        link_frames: Sequence[str],
        root_frame: str,
        metadata: dict[str, str],
        urdf: str = "",
        dyn: Any = None,
        pose_every: int = 1,
        limits: bool = False,
    ) -> None:
        self.path = Path(path)
        self.limits = limits  # the arm has stops: /joint_limits at every point
        self.dyn = dyn  # harness.core.Dynamics: the link frames of log_block
        self.pose_every = max(1, int(pose_every))  # /tf and /tool_pose at every pose_every-th point, and the last
        self._pose_last: tuple[int, bytes, bytes] | None = None  # the last row's poses when off the grid
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # foxglove-sdk's MCAP writer (Rust): about 1 us per message, where the pure-Python writer takes 4-8
        self._ctx = foxglove.Context()
        self.w = foxglove.open_mcap(
            self.path,
            allow_overwrite=True,
            context=self._ctx,
            # compression in the writer thread: no third busy thread beside the simulation and the writer
            writer_options=MCAPWriteOptions(
                compression=MCAPCompression.Zstd,
                compression_level=ZSTD_LEVEL,
                chunk_size=CHUNK_SIZE,
                profile="",
                compression_threads=0,
            ),
        )
        self.names = list(joint_names)
        self.frames = list(link_frames)
        self.root = root_frame
        ch: dict[str, foxglove.Channel] = {}
        proto = {
            cls: foxglove.Schema(
                name=cls.DESCRIPTOR.full_name,
                encoding="protobuf",
                data=build_file_descriptor_set(cls).SerializeToString(),
            )
            for cls in (
                JointStates, FrameTransforms, PoseInFrame, Log, JointFriction, JointTorques, Energy, JointLimits
            )
        }  # fmt: skip
        for topic, cls in (
            ("/joint_states", JointStates),
            ("/joint_friction", JointFriction),
            ("/tf", FrameTransforms),
            ("/tool_pose", PoseInFrame),
            ("/energy", Energy),
            ("/input/tau", JointTorques),
            ("/friction_events", Log),
            ("/recorded/joint_states", JointStates),
            *((("/joint_limits", JointLimits),) if limits else ()),
        ):
            ch[topic] = foxglove.Channel(topic, schema=proto[cls], message_encoding="protobuf", context=self._ctx)
        schema = foxglove.Schema(name="std_msgs/String", encoding="jsonschema", data=JSON_SCHEMAS["std_msgs/String"])
        ch["/robot_description"] = foxglove.Channel(
            "/robot_description", schema=schema, message_encoding="json", context=self._ctx
        )
        self.ch = ch
        self.seq = 0
        self._closed = False
        self.w.write_metadata("manip", metadata)
        if urdf:
            self.w.attach(
                log_time=0, create_time=0, name="robot.urdf", media_type="application/xml", data=urdf.encode()
            )
            self._json("/robot_description", 0, {"data": urdf})
        self._templates()

    def _templates(self) -> None:
        """Byte templates of the per-step protobuf messages (see pb_template). Block columns:
        0 t_ns | 1.. the FMU outputs q qd qdd tau_f p_tool quat_tool(w x y z) kinetic potential | tau |
        stuck | at_limit | tau_limit | link poses (x y z qw qx qy qz per frame, the tool last)."""
        n = len(self.names)
        w = 4 * n + 9
        self._width = 1 + w + 4 * n
        P = self._width  # first pose column

        def joint_states(dbl, stamp):  # type: ignore[no-untyped-def]
            m = JointStates()
            m.timestamp.seconds, m.timestamp.nanos = stamp(0, 1)
            for k, name in enumerate(self.names):
                m.joints.add(
                    name=name,
                    position=dbl(1 + k),
                    velocity=dbl(1 + n + k),
                    acceleration=dbl(1 + 2 * n + k),
                    effort=dbl(1 + w + k),
                )
            return m.SerializeToString()

        def transforms(dbl, stamp):  # type: ignore[no-untyped-def]
            m = FrameTransforms()
            for f, child in enumerate([*self.frames, "tool"]):
                tr = m.transforms.add(parent_frame_id=self.root, child_frame_id=child)
                tr.timestamp.seconds, tr.timestamp.nanos = stamp(0, 1)
                c = P + 7 * f
                tr.translation.x, tr.translation.y, tr.translation.z = dbl(c), dbl(c + 1), dbl(c + 2)
                tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w = (
                    dbl(c + 4),
                    dbl(c + 5),
                    dbl(c + 6),
                    dbl(c + 3),
                )
            return m.SerializeToString()

        def tool_pose(dbl, stamp):  # type: ignore[no-untyped-def]
            m = PoseInFrame(frame_id=self.root)
            m.timestamp.seconds, m.timestamp.nanos = stamp(0, 1)
            c = 1 + 4 * n
            m.pose.position.x, m.pose.position.y, m.pose.position.z = dbl(c), dbl(c + 1), dbl(c + 2)
            o = m.pose.orientation
            o.w, o.x, o.y, o.z = dbl(c + 3), dbl(c + 4), dbl(c + 5), dbl(c + 6)
            return m.SerializeToString()

        def joint_friction(dbl, stamp):  # type: ignore[no-untyped-def]
            m = JointFriction(name=self.names, tau_friction=[dbl(1 + 3 * n + k) for k in range(n)], stuck=[True] * n)
            m.timestamp.seconds, m.timestamp.nanos = stamp(0, 1)
            return m.SerializeToString()

        def joint_torques(dbl, stamp):  # type: ignore[no-untyped-def]
            m = JointTorques(name=self.names, tau=[dbl(1 + w + k) for k in range(n)])
            m.timestamp.seconds, m.timestamp.nanos = stamp(0, 1)
            return m.SerializeToString()

        def energy(dbl, stamp):  # type: ignore[no-untyped-def]
            m = Energy(kinetic=dbl(w - 1), potential=dbl(w), total=dbl(P))  # P: the total, appended to the block
            m.timestamp.seconds, m.timestamp.nanos = stamp(0, 1)
            return m.SerializeToString()

        def joint_limits(dbl, stamp):  # type: ignore[no-untyped-def]
            m = JointLimits(name=self.names, tau_limit=[dbl(1 + w + 3 * n + k) for k in range(n)], at_limit=[1] * n)
            m.timestamp.seconds, m.timestamp.nanos = stamp(0, 1)
            return m.SerializeToString()

        self._tpl = {  # in the order of the per-row messages (see log_block)
            "/joint_states": Template(joint_states),
            "/joint_friction": Template(joint_friction, tail_bools=range(1 + w + n, 1 + w + 2 * n)),
            "/input/tau": Template(joint_torques),
            "/energy": Template(energy),
        }
        if self.limits:
            self._tpl["/joint_limits"] = Template(joint_limits, tail_sints=range(1 + w + 2 * n, 1 + w + 3 * n))
        self._pose_tpl = {"/tf": Template(transforms), "/tool_pose": Template(tool_pose)}

    def _json(self, topic: str, t_ns: int, msg: dict[str, Any]) -> None:
        self.ch[topic].log(json.dumps(msg).encode(), log_time=t_ns)

    def log_block(self, block: np.ndarray, events: Sequence[tuple[int, int, Any]] = ()) -> None:
        """Many communication points (rows laid out as in _templates, without the poses). ``events``:
        (row, t_ns, message) friction events and controller messages (``_pending``), each written after
        the messages of its row (row -1:
        before the first row), so that the file keeps the order in which things happened."""
        n, rows = len(self.names), block.shape[0]
        pending = sorted(events, key=lambda e: e[0])
        e = 0
        while e < len(pending) and pending[e][0] < 0:
            self._pending(pending[e][1], pending[e][2])
            e += 1
        if rows:
            t_ns = block[:, 0].astype(np.int64)
            stamps = varint5(np.stack([t_ns // 1_000_000_000, t_ns % 1_000_000_000], axis=1))
            total = block[:, 4 * n + 8] + block[:, 4 * n + 9]  # kinetic + potential
            ext = np.column_stack([block, total])
            js, fr, tq, en, *lim = (_split(tpl.fill(ext, stamps)) for tpl in self._tpl.values())
            # the pose rows: the grid of pose_every, plus the block's last row (written at close if it stays last)
            on_grid = (np.arange(self.seq, self.seq + rows) % self.pose_every) == 0
            pose_rows = np.flatnonzero(on_grid | (np.arange(rows) == rows - 1))
            poses = self.dyn.link_poses_many(block[pose_rows, 1 : 1 + n])
            full = np.concatenate([block[pose_rows], poses.reshape(len(pose_rows), -1)], axis=1)
            tf, tp = (_split(tpl.fill(full, stamps[pose_rows])) for tpl in self._pose_tpl.values())
            pose_of_row = [-1] * rows
            for j, k in enumerate(pose_rows.tolist()):
                if on_grid[k]:
                    pose_of_row[k] = j
            self._pose_last = None if on_grid[-1] else (int(t_ns[-1]), tf[-1], tp[-1])
            # the SDK's channel.log wraps base.log with checks we do not need: call base.log directly
            log_js, log_fr, log_tq, log_en, *log_lim = (self.ch[topic].base.log for topic in self._tpl)
            log_tf, log_tp = self.ch["/tf"].base.log, self.ch["/tool_pose"].base.log
            for k, t in enumerate(t_ns.tolist()):
                log_js(js[k], t, None)
                log_fr(fr[k], t, None)
                log_tq(tq[k], t, None)
                log_en(en[k], t, None)
                if lim:
                    log_lim[0](lim[0][k], t, None)
                j = pose_of_row[k]
                if j >= 0:
                    log_tf(tf[j], t, None)
                    log_tp(tp[j], t, None)
                while e < len(pending) and pending[e][0] == k:
                    self._pending(pending[e][1], pending[e][2])
                    e += 1
        for _, t_ev, message in pending[e:]:  # rows beyond the block: keep them anyway
            self._pending(t_ev, message)
        self.seq += rows
        if self.seq // FLUSH_EVERY != (self.seq - rows) // FLUSH_EVERY:
            self.w.flush()

    def _pending(self, t_ns: int, item: str | tuple[str, Any]) -> None:
        """A message handed over with a block (harness.log.rows): a friction or stop event (its text), or
        ("controller", signals)."""
        if isinstance(item, str):
            self.event(t_ns, item)
        else:
            self.controller(t_ns, item[1])

    def recorded(self, t_ns: int, q: Sequence[float], qd: Sequence[float], effort: Sequence[float]) -> None:
        """A recorded joint state beside the simulated one (replay)."""
        msg = JointStates()
        msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, 1_000_000_000)
        for name, a, b, c in zip(self.names, q, qd, effort, strict=True):
            msg.joints.add(name=name, position=a, velocity=b, effort=c)
        self.ch["/recorded/joint_states"].log(msg.SerializeToString(), log_time=t_ns)

    def _channel(self, topic: str, cls: Any) -> None:
        """A protobuf channel made on first use (those of some runs only)."""
        if topic not in self.ch:
            schema = foxglove.Schema(name=cls.DESCRIPTOR.full_name, encoding="protobuf",
                                     data=build_file_descriptor_set(cls).SerializeToString())  # fmt: skip
            self.ch[topic] = foxglove.Channel(topic, schema=schema, message_encoding="protobuf", context=self._ctx)

    def power(self, t_ns: int, power: Sequence[float], friction_loss: Sequence[float]) -> None:
        """Per-joint power and friction loss (inverse replay), on /inverse/power (made on first use)."""
        self._channel("/inverse/power", JointPower)
        msg = JointPower(name=self.names, power=list(power), friction_loss=list(friction_loss))
        msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, 1_000_000_000)
        self.ch["/inverse/power"].log(msg.SerializeToString(), log_time=t_ns)

    def controller(self, t_ns: int, signals: dict[str, Sequence[float]]) -> None:
        """A controller FMU's signals at t_ns (ControllerState: q, qd, q_ref, qd_ref, qdd_ref, tau), on
        /controller (made on first use: SSP runs)."""
        self._channel("/controller", ControllerState)
        msg = ControllerState(name=self.names, **{k: list(v) for k, v in signals.items()})
        msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, 1_000_000_000)
        self.ch["/controller"].log(msg.SerializeToString(), log_time=t_ns)

    def metadata(self, name: str, data: dict[str, str]) -> None:
        self.w.write_metadata(name, data)

    def event(self, t_ns: int, message: str, level: int = Log.INFO) -> None:
        sec, nsec = divmod(t_ns, 1_000_000_000)
        msg = Log(level=level, message=message, name="friction")
        msg.timestamp.seconds, msg.timestamp.nanos = sec, nsec
        self.ch["/friction_events"].log(msg.SerializeToString(), log_time=t_ns)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._pose_last is not None:  # the run's last state, off the pose grid
            t, tf, tp = self._pose_last
            self.ch["/tf"].base.log(tf, t, None)
            self.ch["/tool_pose"].base.log(tp, t, None)
        self.w.close()

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
