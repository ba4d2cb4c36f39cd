"""`manip replay LOG ROBOT --inverse`: a log's positions through inverse dynamics.

The joint positions of a JointState channel (ours: /joint_states; a ROS 2 bag's
sensor_msgs/msg/JointState, positions only is enough) are put on a uniform grid (the median
sampling period; jittered stamps are interpolated, a cubic spline per joint) and differentiated by a
Savitzky–Golay filter (scipy.signal.savgol_filter): a polynomial of degree ``polyorder`` fitted by
least squares to each window of ``window`` seconds, and its derivatives taken at the window's
centre. The central fit has no lag (the window is symmetric); at the two ends the polynomial fitted
to the first and the last window is used (``mode="interp"``), so the first and last half-windows
are less accurate. A longer window smooths more noise and flattens faster motion: the filter's
-3 dB cutoff is about (polyorder + 1) / (3.2 M - 4.6) times the Nyquist frequency, M the half-window
in samples (Schafer, "What is a Savitzky-Golay filter?", IEEE Signal Processing Magazine 2011): 73 Hz
for the default 21 ms window of 1 ms samples at degree 3.

From q, q̇ and q̈: τ = ID(q, q̇, q̈) + τ_f(q̇) (the FMU's smooth friction model, with the robot's
friction parameters), the power τᵢ q̇ᵢ and the friction losses τ_fᵢ q̇ᵢ per joint. They are written
as a run log (/joint_states with the estimated τ as effort, /joint_friction, /input/tau, /energy, /tf),
the recorded positions on /recorded/joint_states and the powers on /inverse/power.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap_ros2.decoder import DecoderFactory

from .core import Dynamics
from .log.read import ChannelDecoder, LogError, namer_for, open_source, read_columns, read_extras
from .robots.robot import Robot

ROS_JOINT_STATE = "sensor_msgs/msg/JointState"
STAMPS = ("header", "log")


class MotionError(ValueError):
    pass


@dataclass
class Motion:
    """Joint positions (and velocities and efforts where the log has them) of one topic."""

    t: np.ndarray  # s, by the chosen stamp
    q: np.ndarray  # (samples, n)
    qd: np.ndarray | None
    effort: np.ndarray | None
    topic: str
    stamp: str
    ignored_joints: list[str]
    qdd: np.ndarray | None = None  # ours: the FMU's own q''


def _joint_state_topics(src) -> dict[str, int]:  # type: ignore[no-untyped-def]
    out = {}
    for cid, ch in sorted(src.channels.items()):
        schema = src.schemas.get(ch.schema_id)
        name = schema.name if schema is not None else ""
        if (ch.message_encoding == "cdr" and name == ROS_JOINT_STATE) or name == "foxglove.JointStates":
            out[ch.topic] = cid
    return out


def _ros_columns(schema, names: list[str], topic: str, path: Path, ignored: set[str]):  # type: ignore[no-untyped-def]
    decode = DecoderFactory().decoder_for("cdr", schema)

    def columns(data: bytes) -> dict[str, float]:
        m = decode(data)
        bag = list(m.name)
        missing = [nm for nm in names if nm not in bag]
        if missing:
            raise MotionError(f"{path}: {topic}: the robot's joints {missing} are not in the message's names {bag}")
        ignored.update(set(bag) - set(names))
        idx = [bag.index(nm) for nm in names]
        out: dict[str, float] = {
            "stamp": m.header.stamp.sec * 1e9 + m.header.stamp.nanosec,
            "positions": float(len(m.position)),
            "joints": float(len(bag)),
        }
        has_v, has_e = len(m.velocity) == len(bag), len(m.effort) == len(bag)
        for k, i in enumerate(idx):
            out[f"q[{k + 1}]"] = m.position[i] if len(m.position) == len(bag) else np.nan
            out[f"qd[{k + 1}]"] = m.velocity[i] if has_v else np.nan
            out[f"tau[{k + 1}]"] = m.effort[i] if has_e else np.nan
        return out

    return columns


def read_motion(
    path: str | Path, robot: Robot, topic: str | None = None, stamp: str = "header", allow_truncated: bool = False
) -> Motion:
    """The positions of ``topic`` (default: /joint_states, or the log's only JointState topic), timed by
    the messages' header stamps or by the log times."""
    if stamp not in STAMPS:
        raise MotionError(f"--stamp must be header or log, got {stamp!r}")
    names = robot.joint_names
    n = len(names)
    try:
        src = open_source(path, allow_truncated)
    except LogError as e:
        raise MotionError(str(e)) from None
    path = src.path
    ignored: set[str] = set()
    try:
        topics = _joint_state_topics(src)
        if not topics:
            raise MotionError(f"{path}: no JointState channel (foxglove.JointStates or {ROS_JOINT_STATE})")
        if topic is None:
            if "/joint_states" in topics:
                topic = "/joint_states"
            elif len(topics) == 1:
                topic = next(iter(topics))
            else:
                raise MotionError(f"{path}: several JointState topics, choose one with --topic: {', '.join(topics)}")
        if topic not in topics:
            raise MotionError(f"{path}: no JointState topic {topic!r}; the log has {', '.join(topics)}")
        cid = topics[topic]
        ch = src.channels[cid]
        schema = src.schemas[ch.schema_id]
        if ch.message_encoding == "cdr":
            dec = ChannelDecoder(None, namer_for(""), _ros_columns(schema, names, topic, path, ignored))
        else:
            from .log.load import decoders_for

            dec = decoders_for(src, {cid: ch})[cid]
            recorded = json.loads(read_extras(src)[0].get("manip", {}).get("joint_names", "[]"))
            if recorded and recorded != names:
                raise MotionError(f"{path}: the log's joints {recorded} are not the robot's {names}")
        blocks = [got[cid] for got in read_columns(src, {cid: dec}, block=100_000) if cid in got]
    except LogError as e:
        raise MotionError(str(e)) from None
    finally:
        src.f.close()
    if not blocks or not sum(len(b) for b in blocks):
        raise MotionError(f"{path}: {topic} has no messages")
    cols = {k: np.concatenate([b.columns[k] for b in blocks]) for k in blocks[0].columns}
    t_ns = np.concatenate([b.t_ns for b in blocks])
    if stamp == "header" and "stamp" in cols:
        t_ns = cols["stamp"].astype(np.int64)
    if "positions" in cols:
        bad = np.flatnonzero(cols["positions"] != cols["joints"])
        if bad.size:
            raise MotionError(f"{path}: {topic}: message {int(bad[0]) + 1} has no position for every joint")
    q = np.column_stack([cols[f"q[{k + 1}]"] for k in range(n)])
    qd = np.column_stack([cols[f"qd[{k + 1}]"] for k in range(n)]) if f"qd[{n}]" in cols else None
    tau = np.column_stack([cols[f"tau[{k + 1}]"] for k in range(n)]) if f"tau[{n}]" in cols else None
    qdd = np.column_stack([cols[f"qdd[{k + 1}]"] for k in range(n)]) if f"qdd[{n}]" in cols else None
    if qd is not None and np.isnan(qd).all():
        qd = None
    if tau is not None and np.isnan(tau).all():
        tau = None
    if not np.isfinite(q).all():
        k = int(np.flatnonzero(~np.isfinite(q).all(axis=1))[0])
        raise MotionError(f"{path}: {topic}: message {k + 1} has a position that is not a finite number")
    order = np.argsort(t_ns, kind="stable")
    if (np.diff(t_ns) < 0).any():  # header stamps of a bag need not come in log order: sorted
        t_ns, q = t_ns[order], q[order]
        qd = qd[order] if qd is not None else None
        tau = tau[order] if tau is not None else None
        qdd = qdd[order] if qdd is not None else None
    keep = np.concatenate([[True], np.diff(t_ns) > 0])  # repeated stamps: the first message
    return Motion(
        t_ns[keep] * 1e-9, q[keep], None if qd is None else qd[keep], None if tau is None else tau[keep],
        topic, stamp, sorted(ignored), None if qdd is None else qdd[keep],
    )  # fmt: skip


def recorded_parameters(path: str | Path, allow_truncated: bool, robot: Robot) -> dict[str, float | str]:
    """The parameters a run of ours was made with (its --set values), where its robot is this one."""
    try:
        src = open_source(path, allow_truncated)
    except LogError as e:
        raise MotionError(str(e)) from None
    try:
        meta = read_extras(src)[0].get("manip", {})
    finally:
        src.f.close()
    if meta.get("robot") != robot.name or meta.get("kind") == "inverse replay":
        return {}
    return dict(json.loads(meta.get("parameters", "{}")))


@dataclass
class Derivatives:
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    h: float
    window: int  # samples


def differentiate(t: np.ndarray, q: np.ndarray, window: float = 0.021, polyorder: int = 3) -> Derivatives:
    """q, q̇, q̈ on a uniform grid from positions at times t (see the module's docstring)."""
    from scipy.interpolate import CubicSpline
    from scipy.signal import savgol_filter

    if not 2 <= polyorder <= 6:
        raise MotionError(f"--polyorder must be 2 to 6 (q'' needs 2), got {polyorder}")
    if len(t) < 2:
        raise MotionError(f"{len(t)} sample: differentiating needs a motion of many samples")
    h = float(np.median(np.diff(t)))
    steps = round((t[-1] - t[0]) / h)
    grid = t[0] + h * np.arange(steps + 1)
    if np.abs(t - (t[0] + h * np.round((t - t[0]) / h))).max() > 1e-6 * h or len(t) != steps + 1:
        q = CubicSpline(t, q, axis=0)(grid)  # jittered or missing stamps: onto the uniform grid
    w = round(window / h) | 1  # odd
    if not polyorder + 2 <= w:
        raise MotionError(f"--window {window:g} s is {w} samples at h = {h:g} s: it needs at least {polyorder + 2}")
    if w > len(grid):
        raise MotionError(f"--window {window:g} s is longer than the motion ({len(grid)} samples of {h:g} s)")
    args = {"window_length": w, "polyorder": polyorder, "delta": h, "axis": 0, "mode": "interp"}
    return Derivatives(
        grid,
        savgol_filter(q, deriv=0, **args),
        savgol_filter(q, deriv=1, **args),
        savgol_filter(q, deriv=2, **args),
        h,
        w,
    )


@dataclass
class InverseResult:
    d: Derivatives
    tau: np.ndarray  # applied torques: ID + friction
    tau_friction: np.ndarray
    power: np.ndarray  # tau_i qd_i
    friction_loss: np.ndarray  # tau_f_i qd_i (>= 0)
    ignored_joints: list[str] = field(default_factory=list)  # in the log, not in the robot


def inverse_dynamics(robot: Robot, d: Derivatives, dyn: Dynamics | None = None) -> InverseResult:
    dyn = dyn or Dynamics(robot)
    tau_id = np.array([dyn.rnea(q, qd, qdd) for q, qd, qdd in zip(d.q, d.qd, d.qdd, strict=True)])
    tau_f = np.array([dyn.friction(qd, "smooth") for qd in d.qd])
    tau = tau_id + tau_f
    return InverseResult(d, tau, tau_f, tau * d.qd, tau_f * d.qd)


def inverse_replay(
    log: str | Path,
    robot: Robot,
    out: str | Path,
    topic: str | None = None,
    stamp: str = "header",
    window: float = 0.021,
    polyorder: int = 3,
    allow_truncated: bool = False,
    argv: list[str] | None = None,
) -> InverseResult:
    """Positions of ``log`` -> q, q̇, q̈ -> τ, written to ``out`` as a run log (see the module's docstring)."""
    import shlex
    import sys

    from . import __version__
    from .log.writer import RunLog
    from .simulate import _display_urdf, _urdf_frames, robot_link_frames

    if not (window > 0 and math.isfinite(window)):
        raise MotionError(f"--window must be a finite number of seconds > 0, got {window}")
    m = read_motion(log, robot, topic, stamp, allow_truncated)
    d = differentiate(m.t, m.q, window, polyorder)
    dyn = Dynamics(robot)
    res = inverse_dynamics(robot, d, dyn)
    res.ignored_joints = m.ignored_joints
    n = robot.n
    t_ns = np.round((d.t - d.t[0]) * 1e9).astype(np.int64)  # the log starts at 0, as a run's does
    poses = [dyn.tool_pose(q) for q in d.q]
    energy = np.array([dyn.energy(q, qd) for q, qd in zip(d.q, d.qd, strict=True)])
    block = np.column_stack([
        t_ns, d.q, d.qd, d.qdd, res.tau_friction, np.array([p for p, _ in poses]), np.array([w for _, w in poses]),
        energy, res.tau, np.zeros((len(t_ns), 3 * n)),  # the mode columns (stuck, at_limit) and tau_limit: 0
    ])  # fmt: skip
    meta = {
        "robot": robot.name, "n": str(n), "joint_names": json.dumps(robot.joint_names), "source": robot.source,
        "joint_types": json.dumps([j.type for j in robot.joints]), "kind": "inverse replay", "log": str(log),
        "topic": m.topic, "stamp": stamp, "window": repr(window), "window_samples": str(d.window),
        "polyorder": str(polyorder), "step": repr(d.h), "stop_time": repr(float(d.t[-1] - d.t[0])),
        "harness_version": __version__, "command": shlex.join(argv if argv is not None else sys.argv),
    }  # fmt: skip
    root, frames = ("world", robot_link_frames(robot)) if not robot.urdf else _urdf_frames(robot)
    w = RunLog(out, robot.joint_names, frames, root, meta, urdf=_display_urdf(robot), dyn=dyn)
    try:
        w.log_block(block)
        t_rec = np.round((m.t - d.t[0]) * 1e9).astype(np.int64)
        qd_rec = m.qd if m.qd is not None else np.full_like(m.q, np.nan)
        eff_rec = m.effort if m.effort is not None else np.full_like(m.q, np.nan)
        for k in range(len(t_rec)):
            w.recorded(int(t_rec[k]), m.q[k], qd_rec[k], eff_rec[k])
        for k in range(len(t_ns)):
            w.power(int(t_ns[k]), res.power[k], res.friction_loss[k])
        h = d.h
        w.metadata("inverse", {
            "work": json.dumps(np.trapezoid(res.power, dx=h, axis=0).tolist()),
            "friction_energy_loss": json.dumps(np.trapezoid(res.friction_loss, dx=h, axis=0).tolist()),
            "max_abs_tau": json.dumps(np.abs(res.tau).max(axis=0).tolist()),
            "ignored_joints": json.dumps(m.ignored_joints),
        })  # fmt: skip
    finally:
        w.close()
    return res
