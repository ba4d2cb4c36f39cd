"""Run logs read back: per-channel DataFrames, by channel and time window (harness.log.read
finds the messages and decodes blocks of them), and the summary `manip info` prints."""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from mcap.records import Channel

from .read import LogError
from .schemas import ControllerState, Energy, JointFriction, JointLimits, JointPower, JointTorques

if TYPE_CHECKING:  # pandas only where logs are read: it is most of a simulating process's memory,
    import pandas as pd  # which the writer's fork copies the page tables of

__all__ = ["PROTO", "LogError", "Run", "info", "iter_blocks", "load"]

# ---- reading (harness.log.read finds the messages and decodes blocks of them) ---------

PROTO = {
    "foxglove.JointStates": JointStates,
    "foxglove.FrameTransforms": FrameTransforms,
    "foxglove.PoseInFrame": PoseInFrame,
    "foxglove.Log": Log,
    "manip.JointFriction": JointFriction,
    "manip.JointTorques": JointTorques,
    "manip.Energy": Energy,
    "manip.JointPower": JointPower,
    "manip.JointLimits": JointLimits,
    "manip.ControllerState": ControllerState,
}


@dataclass
class Run:
    """A log read back: per-channel DataFrames (time in seconds as index) and raw arrays."""

    path: Path
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    channels: dict[str, int] = field(default_factory=dict)  # topic -> message count (loaded)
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


def message_columns(m: Any) -> dict[str, Any]:
    """The columns of one decoded message (what the vectorized decoder gives for many)."""
    out: dict[str, Any] = {}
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
    else:  # manip.*: scalars by name, repeated numbers as name[1..n]
        values = {f.name: getattr(m, f.name) for f in m.DESCRIPTOR.fields if f.name not in ("timestamp", "name")}
        out = flat_columns({k: v if isinstance(v, float | int) else list(v) for k, v in values.items()})
    return out


def flat_columns(fields: dict[str, Any]) -> dict[str, Any]:
    """Columns of a message: lists as key[1..n] (the FMU's variable names), scalars as they are."""
    out: dict[str, Any] = {}
    for key, val in fields.items():
        if isinstance(val, list):
            out.update({f"{key}[{k + 1}]": v for k, v in enumerate(val)})
        else:
            out[key] = val
    return out


def decoders_for(src: Any, chosen: dict[int, Channel]) -> dict[int, Any]:
    """A harness.log.read ChannelDecoder per channel we can decode (protobuf of PROTO, JSON); Log raw."""
    from .read import ChannelDecoder, json_decoder, namer_for

    out = {}
    for cid, ch in chosen.items():
        schema = src.schemas.get(ch.schema_id)
        if ch.message_encoding == "protobuf" and schema is not None and schema.name in PROTO:
            cls = PROTO[schema.name]
            if cls is Log:
                out[cid] = ChannelDecoder(None, namer_for(""), lambda d: None, raw=True)
            else:
                out[cid] = ChannelDecoder(
                    cls, namer_for(schema.name), lambda d, c=cls: message_columns(c.FromString(d))
                )
        elif ch.message_encoding == "json":
            out[cid] = ChannelDecoder(None, namer_for(""), json_decoder(ch.topic))
    return out


def load(
    path: str | Path,
    channels: Sequence[str] | None = None,
    start: float | None = None,
    end: float | None = None,
    allow_truncated: bool = False,
) -> Run:
    """Read a run log: every channel, or those of ``channels`` (topics), messages with log times in
    [start, end] seconds (inclusive, as DataFrame.loc slices). Only the chunks that hold them are read
    (chunk CRCs checked; a complete load checks the data section's CRC too). A truncated or corrupted
    file raises LogError unless ``allow_truncated``: then the readable prefix, with ``truncated = True``."""
    import pandas as pd

    from .read import check_data_crc, open_source, read_columns, read_extras, select_channels

    src = open_source(path, allow_truncated)
    try:
        if channels is None and start is None and end is None and not src.truncated:
            check_data_crc(src.f, src.size, src.path)
        run = Run(src.path)
        run.metadata, run.attachments = read_extras(src)
        chosen = select_channels(src, channels)
        decoders = decoders_for(src, chosen)
        (got,) = read_columns(src, decoders, start, end)
        run.truncated = src.truncated
        for cid, cols in got.items():
            topic = chosen[cid].topic
            t = cols.t_ns * 1e-9
            if decoders[cid].raw:
                raw = cols.columns.get("_raw", [])
                run.events += [(float(tt), Log.FromString(b).message) for tt, b in zip(t, raw, strict=True)]
                continue
            if not cols.columns:
                continue
            run.frames[topic] = pd.DataFrame(cols.columns, index=pd.Index(t, name="t"), copy=False)
            run.channels[topic] = len(cols)
        if not run.truncated and not run.frames and not run.metadata and channels is None:
            raise LogError(f"{run.path}: an empty MCAP file")
        return run
    finally:
        src.f.close()


def iter_blocks(
    path: str | Path, channels: Sequence[str], block: int = 10_000, allow_truncated: bool = False
) -> Iterator[dict[str, tuple[np.ndarray, dict[str, np.ndarray]]]]:
    """The chosen channels' messages block by block (about ``block`` messages of a channel each), in
    file order, for logs of any length: {topic: (log times in ns, {column: array})} per block."""
    from .read import open_source, read_columns, select_channels

    src = open_source(path, allow_truncated)
    try:
        chosen = select_channels(src, channels)
        decoders = decoders_for(src, chosen)
        for got in read_columns(src, decoders, block=block):
            yield {chosen[cid].topic: (cols.t_ns, cols.columns) for cid, cols in got.items() if len(cols)}
    finally:
        src.f.close()


from .info import info  # noqa: E402 - harness.log.load.info, as before
