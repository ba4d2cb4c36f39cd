"""`manip simulate`: forward dynamics of the FMU through FMPy, logged to MCAP.

The FMU is loaded and instantiated once. Per communication step the harness
makes the FMI calls (set tau, doStep, get the outputs) and, when logging, one
forward-kinematics call for the link frames.
"""

from __future__ import annotations

import functools
import hashlib
import json
import re
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from operator import mul
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import __version__
from .core import Dynamics, library_path
from .fmu.build import build_fmu, parse_robot_file, robot_file, robot_from_values, robot_of_fmu
from .fmu.runner import Runner, deferred_interrupts
from .log.rows import BackgroundLog, ForegroundLog, Rows
from .log.writer import POSE_RATE, RunLog
from .profiles import parse as parse_profile
from .robots.resolve import resolve
from .robots.robot import Robot
from .robots.urdf_export import display_urdf
from .robots.urdf_export import link_frames as robot_link_frames

DEFAULT_ROBOT = "rr"
BACKGROUND_STEPS = 5000  # runs at least this long write their log from a second process
CACHE = Path.home() / ".cache" / "manip" / "fmus"
EVENT_TIME = re.compile(r"t = (\S+): (.*)")


@dataclass
class Result:
    out: Path | None
    steps: int
    wall: float
    events: int
    q: np.ndarray  # final state
    qd: np.ndarray
    energy: tuple[float, float] = (0.0, 0.0)  # kinetic + potential at the start and at the end
    # with summary=True (batch), else None:
    max_abs_qdd: float | None = None
    friction_loss: float | None = None  # energy dissipated by friction, integral of tau_f . qd dt (trapezoid)
    input_work: float | None = None  # work of the applied torques, integral of tau . qd dt (tau held, trapezoid)
    limit_events: int = 0  # impacts on the stops and departures from them


def fmu_for(
    spec: str, version: int, tip: str | None = None, lock: dict[str, float] | None = None
) -> tuple[Path, Robot]:
    """The FMU for ROBOT (built and cached when needed) or the FMU file itself, and its robot."""
    if spec.endswith(".fmu"):
        path = Path(spec)
        if not path.exists():
            raise FileNotFoundError(f"FMU {spec!r} does not exist")
        return path, robot_of_fmu(path)
    return fmu_for_robot(resolve(spec, tip=tip, lock=lock), version)


def fmu_for_robot(robot: Robot, version: int) -> tuple[Path, Robot]:
    """The FMU of a robot, built from this installation's binaries (and cached)."""
    lib = library_path().parent / f"manip_fmi{version}.so"
    key = hashlib.sha256(f"{version}\n{robot_file(robot)}\n{lib.stat().st_mtime_ns}".encode()).hexdigest()[:16]
    path = CACHE / f"{robot.name}-fmi{version}-{key}.fmu"
    if not path.exists():
        build_fmu(robot, path, version)
    return path, robot


@functools.lru_cache(maxsize=16)
def _parameters(robot: Robot) -> tuple[tuple[tuple[str, ...], ...], dict[str, float]]:
    """The robot's FMU parameters by name (cached: batch runs apply --set to the same robot)."""
    _, values = parse_robot_file(robot_file(robot))
    return tuple((j.type, j.frame) for j in robot.joints), values


# Parameters that replace one field of one link or joint (batch runs set these): applied in place
# of rebuilding the whole robot from its parameter table, which costs about 0.5 ms per run.
_FIELD = re.compile(
    r"(?:(link|joint)\[(\d+)\]\.(mass|com|inertia|viscous|coulomb|static|stribeck_velocity|smooth_velocity|armature)"
    r"|(q0|gravity|payload_mass|payload_com|qd0))(?:\[(\d+)\])?$"
)
_FRICTION_FIELDS = ("viscous", "coulomb", "static", "stribeck_velocity", "smooth_velocity")


def _set_fields(robot: Robot, sets: dict[str, float]) -> Robot | None:
    """apply_sets for link, joint friction/armature, q0, gravity and payload parameters; None if a
    parameter is of another kind (kinematic constants, tool frame)."""
    links, joints = list(robot.links), list(robot.joints)
    top: dict[str, object] = {}
    for name, value in sets.items():
        m = _FIELD.match(name)
        if not m:
            return None
        kind, idx, fld, whole, comp = m.groups()
        v, k = float(value), int(comp) - 1 if comp else None
        if kind == "link":
            ln = links[int(idx) - 1]
            cur = getattr(ln, fld)
            links[int(idx) - 1] = replace(ln, **{fld: v if k is None else (*cur[:k], v, *cur[k + 1 :])})
        elif kind == "joint":
            j = joints[int(idx) - 1]
            if fld in _FRICTION_FIELDS:
                joints[int(idx) - 1] = replace(j, friction=replace(j.friction, **{fld: v}))
            else:
                joints[int(idx) - 1] = replace(j, **{fld: v})
        elif whole != "qd0":  # qd0 is the FMU's start velocity, not part of the model
            cur = top.get(whole, getattr(robot, whole))
            if whole == "q0" and not cur:  # no start pose given: the FMU starts at q = 0
                cur = (0.0,) * robot.n
            top[whole] = v if k is None else (*cur[:k], v, *cur[k + 1 :])  # type: ignore[misc]
    return replace(robot, links=tuple(links), joints=tuple(joints), **top)  # type: ignore[arg-type]


def apply_sets(robot: Robot, sets: dict[str, float]) -> Robot:
    """The robot as the FMU will see it after --set NAME=VALUE (for the harness's own model)."""
    if not sets:
        return robot
    kinds, values = _parameters(robot)
    unknown = [k for k in sets if k not in values and k not in ("friction_model", "integrator", "max_step")]
    if unknown:
        raise ValueError(f"--set: {', '.join(unknown)} is not a parameter of {robot.name}")
    fast = _set_fields(robot, {k: v for k, v in sets.items() if k in values})
    if fast is not None:
        return fast
    new = robot_from_values(list(kinds), {**values, **{k: float(v) for k, v in sets.items() if k in values}})
    return replace(
        new,
        name=robot.name,
        urdf=robot.urdf,
        source=robot.source,
        joints=tuple(
            replace(j, name=o.name, lower=o.lower, upper=o.upper) for j, o in zip(new.joints, robot.joints, strict=True)
        ),
    )


TauSource = Callable[[int, float, np.ndarray, np.ndarray], np.ndarray]


def t_ns(k: int, step: float) -> int:
    """The k-th communication point in integer ns (the log's time stamps; libcosim's clock)."""
    return k * round(step * 1e9)


class Session:
    """One FMU instance, reused run after run (reset in between), as batch workers use it."""

    def __init__(self, fmu: Path, robot: Robot) -> None:
        self.fmu, self.robot = Path(fmu), robot
        self.runner = Runner(self.fmu)
        self.version = self.runner.version
        n = self.n = self.runner.n
        outputs = self.runner.vrs([
            *(f"{b}[{i + 1}]" for b in ("q", "qd", "qdd", "tau_friction") for i in range(n)),
            "p_tool[1]", "p_tool[2]", "p_tool[3]", *(f"quat_tool[{k}]" for k in range(1, 5)),
            "kinetic_energy", "potential_energy",
        ])  # fmt: skip
        self.read_outputs = self.runner.output_reader(outputs)
        self.read_outputs_into = self.runner.output_reader_at(outputs)  # straight into a log's row
        limits = [f"tau_limit[{i + 1}]" for i in range(n)]
        self.read_limits_into = (  # the stops' reactions, into their columns of the row (FMUs with stops)
            self.runner.output_reader_at(self.runner.vrs(limits)) if limits[-1] in self.runner.vr else None
        )
        self.used = False
        self.sha256 = hashlib.sha256(self.fmu.read_bytes()).hexdigest()

    def close(self) -> None:
        self.runner.close()

    def run(
        self,
        tau_source: TauSource,
        steps: int,
        step: float,
        sets: dict[str, float | str],
        writer: Rows | None = None,
        tolerance: float | None = None,
        quiet: bool = True,
        on_step: Callable[[int, np.ndarray], None] | None = None,
        summary: bool = False,
        in_init: Callable[[], None] | None = None,
        ns_grid: bool = False,
    ) -> Result:
        """Initialize with ``sets`` and run ``steps`` steps; tau_source(k, t_k, q, qd) gives the torque held
        over [t_k, t_k + h]. Logged: the state at every t_k with the torque applied from t_k (ZOH). With a
        writer the outputs are read into its rows and the torque set from there; ``vals`` (also what
        ``on_step`` gets) is then a view that the writer reuses later: copy what you keep. ``summary``:
        also track max |qdd| and integrate the input work and the friction loss, per step in Python (batch
        summaries); otherwise Python adds nothing per step but the FMI calls, the input and the log.
        ``in_init`` runs in the FMU's initialization mode, after ``sets`` (a master's initial exchange).
        ``ns_grid``: libcosim's time, communication points t_k = (k h in integer ns) / 1e9 and steps of
        t_k+1 - t_k; otherwise t_k is the running sum of h (FMPy's)."""
        r, n, read_outputs, read_into = self.runner, self.n, self.read_outputs, self.read_outputs_into
        read_limits = self.read_limits_into if writer is not None and writer.limits else None
        t0 = time.perf_counter()
        if self.used:
            r.reset()
        self.used = True
        r.log.clear()  # the last run's messages: a batch worker's instance lives for thousands of runs
        r.initialize(tolerance=tolerance, in_init=in_init, **sets)
        vals = writer.read_outputs(read_into, read_limits) if writer else read_outputs()
        n_log = len(r.log)
        energy0 = float(vals[4 * n + 7] + vals[4 * n + 8])
        max_qdd = loss = work = 0.0
        tau = np.zeros(n)
        # the modes (stuck, at_limit) change only at friction and stop events, each of which the FMU logs:
        # read them again only after a step that logged something (every step when the FMU's logging is off)
        if writer:
            writer.modes(r.mode_flags())
        every_step = not r.logging
        ks = range(steps) if quiet or steps < 2000 else tqdm(range(steps), unit="step", leave=False)
        # Ctrl-C becomes KeyboardInterrupt here, between steps: inside the FMU's logger callback it was lost
        with deferred_interrupts() as interrupted:
            for k in ks:
                t = k * step
                tau = tau_source(k, t, vals[:n], vals[n : 2 * n])
                if summary:
                    vl0, tl = vals.tolist(), list(tau)
                if writer:
                    r.set_tau_at(writer.commit(round(t * 1e9), tau))
                else:
                    r.set_tau(tau)
                if ns_grid:
                    r.step_ns(k, step)
                else:
                    r.step(step)
                vals = writer.read_outputs(read_into, read_limits) if writer else read_outputs()
                if summary:  # Python floats: cheaper than numpy reductions on n values
                    vl = vals.tolist()
                    max_qdd = max(max_qdd, *map(abs, vl[2 * n : 3 * n]))
                    qd0, qd1 = vl0[n : 2 * n], vl[n : 2 * n]
                    loss += (
                        0.5 * step * (sum(map(mul, vl0[3 * n : 4 * n], qd0)) + sum(map(mul, vl[3 * n : 4 * n], qd1)))
                    )
                    work += 0.5 * step * (sum(map(mul, tl, qd0)) + sum(map(mul, tl, qd1)))
                if on_step:
                    on_step(k, vals)
                if writer and (len(r.log) > n_log or every_step):
                    writer.modes(r.mode_flags())
                    for rec in r.log[n_log:]:
                        m = EVENT_TIME.match(rec.message)
                        if rec.category == "logEvents" and m:
                            writer.event(round(float(m.group(1)) * 1e9), m.group(2))
                    n_log = len(r.log)
                if not writer and len(r.log) > 10_000:  # keep memory bounded on long unlogged runs
                    del r.log[:-100]
                if interrupted[0]:
                    raise KeyboardInterrupt
        if writer:
            writer.commit(round(steps * step * 1e9), tau)
        return Result(
            writer.path if writer else None,
            steps,
            time.perf_counter() - t0,
            int(r.get("friction_events")),
            vals[:n].copy(),
            vals[n : 2 * n].copy(),
            (energy0, float(vals[4 * n + 7] + vals[4 * n + 8])),
            *((max_qdd, loss, work) if summary else (None, None, None)),
            int(r.get("limit_events")) if "limit_events" in r.vr else 0,
        )


def run_metadata(
    robot: Robot,
    session: Session,
    sets: dict,
    step: float,
    stop_time: float,
    profile: str,
    tolerance: float | None,
    argv: list[str] | None,
) -> dict[str, str]:
    return {
        "robot": robot.name, "n": str(robot.n), "joint_names": json.dumps(robot.joint_names), "source": robot.source,
        "joint_types": json.dumps([j.type for j in robot.joints]),
        "parameters": json.dumps(sets), "fmu": session.fmu.name, "fmu_sha256": session.sha256,
        "fmi_version": f"{session.version}.0", "tolerance": str(tolerance if tolerance is not None else 1e-6),
        "step": repr(step), "stop_time": repr(stop_time), "input": profile, "harness_version": __version__,
        "command": shlex.join(argv if argv is not None else sys.argv),
    }  # fmt: skip


def open_log(
    out: str | Path,
    robot: Robot,
    meta: dict[str, str],
    dyn: Dynamics,
    step: float,
    background: bool = False,
    pose_rate: float = POSE_RATE,
) -> Rows:
    """The run's log; ``background``: written by a second process (long runs, see BackgroundLog).
    /tf and /tool_pose at most ``pose_rate`` Hz (0: at every communication point), the other channels
    at every point."""
    if not pose_rate >= 0.0 or pose_rate == float("inf"):
        raise ValueError(f"--pose-rate must be a rate in Hz >= 0 (0: every step), got {pose_rate}")
    pose_every = max(1, round(1.0 / (pose_rate * step))) if pose_rate > 0 else 1
    meta = {**meta, "pose_rate": repr(1.0 / (pose_every * step))}
    root = "world"
    link_frames = robot_link_frames(robot)
    if robot.urdf:
        root, link_frames = _urdf_frames(robot)
    urdf = _display_urdf(robot)  # what Foxglove's 3D panel draws: geometry for every robot

    # /joint_limits where the arm has stops: the robot's own, or ones set for this run
    limits = robot.has_stops or any(k.endswith((".lower", ".upper")) for k in json.loads(meta.get("parameters", "{}")))
    if background:
        frames = (robot.joint_names, link_frames, root)
        make = functools.partial(run_log_for, out, *frames, meta, urdf, pose_every, dyn.robot, limits)
        return BackgroundLog(out, robot.n, make, limits)
    log = RunLog(
        out, robot.joint_names, link_frames, root, meta, urdf=urdf, dyn=dyn, pose_every=pose_every, limits=limits
    )
    return ForegroundLog(log, robot.n)


def run_log_for(
    out: str | Path,
    joint_names: list[str],
    link_frames: list[str],
    root: str,
    meta: dict[str, str],
    urdf: str,
    pose_every: int,
    model: Robot,
    limits: bool = False,
) -> RunLog:
    """A run's RunLog with a core model of its own (in the writer process, see open_log)."""
    return RunLog(
        out, joint_names, link_frames, root, meta, urdf=urdf, dyn=Dynamics(model), pose_every=pose_every, limits=limits
    )


def _check_enumerations(sets: dict[str, float | str]) -> None:
    """Enumeration parameters by item name, checked before a log is opened."""
    from .fmu.runner import FRICTION_MODELS, INTEGRATORS

    for name, items in (("friction_model", FRICTION_MODELS), ("integrator", INTEGRATORS)):
        v = sets.get(name)
        if isinstance(v, str) and v not in items:
            raise ValueError(f"--set {name}: {v!r} is not one of {', '.join(items)}")


def simulate(
    spec: str = DEFAULT_ROBOT,
    stop_time: float = 2.0,
    step: float = 1e-3,
    profile: str = "zero",
    out: str | Path = "runs/demo.mcap",
    version: int = 2,
    sets: dict[str, float | str] | None = None,
    plot: str | Path | None = None,
    quiet: bool = False,
    tolerance: float | None = None,
    log: bool = True,
    argv: list[str] | None = None,
    pose_rate: float = POSE_RATE,
) -> Result:
    sets = dict(sets or {})
    _check_enumerations(sets)
    long_run = round(stop_time / step) >= BACKGROUND_STEPS
    fmu, robot = fmu_for(spec, version)
    model_robot = apply_sets(robot, {k: float(v) for k, v in sets.items() if k not in ("friction_model", "integrator")})
    dyn = Dynamics(model_robot)
    q0 = np.array(model_robot.start_q)
    tau_of = parse_profile(profile, lambda: dyn, q0, stop_time)
    session = Session(fmu, robot)
    writer = None
    try:
        if log:
            meta = run_metadata(robot, session, sets, step, stop_time, profile, tolerance, argv)
            writer = open_log(out, robot, meta, dyn, step, background=long_run, pose_rate=pose_rate)
        result = session.run(
            lambda k, t, q, qd: tau_of(t, q, qd), round(stop_time / step), step, sets, writer, tolerance, quiet
        )
    finally:
        if writer:
            writer.close()
        session.close()
    if plot and log:
        from .plot import plot_run

        plot_run(out, plot)
    return result


@functools.lru_cache(maxsize=16)
def _display_urdf(robot: Robot) -> str:
    return display_urdf(robot)


def _urdf_frames(robot: Robot) -> tuple[str, list[str]]:
    """The URDF's root link and the child link of each moving joint (the frames Foxglove's URDF layer uses)."""
    root, frames = _urdf_links(robot.urdf)
    return root, [frames.get(j.name, j.name) for j in robot.joints]


@functools.lru_cache(maxsize=16)
def _urdf_links(urdf: str) -> tuple[str, dict[str, str]]:
    """The root link and each joint's child link (parsed once per URDF: a millisecond per run otherwise)."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(urdf)
    child = {j.get("name"): j.find("child").get("link") for j in root.findall("joint")}  # type: ignore[union-attr]
    parents = {j.find("child").get("link") for j in root.findall("joint")}  # type: ignore[union-attr]
    roots = [ln.get("name") for ln in root.findall("link") if ln.get("name") not in parents]
    return str(roots[0]), {str(k): str(v) for k, v in child.items()}
