"""`manip simulate`: forward dynamics of the FMU through FMPy, logged to MCAP.

The FMU is loaded and instantiated once. Per communication step the harness
makes the FMI calls (set tau, doStep, get the outputs) and, when logging, one
forward-kinematics call for the link frames.
"""

from __future__ import annotations

import hashlib
import json
import re
import shlex
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from . import __version__
from .core import Dynamics, library_path
from .fmu_build import build_fmu, parse_robot_file, robot_file, robot_of_fmu
from .fmu_runner import Runner
from .mcap_log import RunLog
from .profiles import parse as parse_profile
from .robot import Robot
from .robots import resolve

DEFAULT_ROBOT = "rr"
CACHE = Path.home() / ".cache" / "manip" / "fmus"
EVENT_TIME = re.compile(r"t = (\S+): (.*)")


@dataclass
class Result:
    out: Path
    steps: int
    wall: float
    events: int
    q: np.ndarray  # final state
    qd: np.ndarray


def fmu_for(
    spec: str, version: int, tip: str | None = None, lock: dict[str, float] | None = None
) -> tuple[Path, Robot]:
    """The FMU for ROBOT (built and cached when needed) or the FMU file itself, and its robot."""
    if spec.endswith(".fmu"):
        path = Path(spec)
        if not path.exists():
            raise FileNotFoundError(f"FMU {spec!r} does not exist")
        return path, robot_of_fmu(path)
    robot = resolve(spec, tip=tip, lock=lock)
    lib = library_path().parent / f"manip_fmi{version}.so"
    key = hashlib.sha256(f"{version}\n{robot_file(robot)}\n{lib.stat().st_mtime_ns}".encode()).hexdigest()[:16]
    path = CACHE / f"{robot.name}-fmi{version}-{key}.fmu"
    if not path.exists():
        build_fmu(robot, path, version)
    return path, robot


def apply_sets(robot: Robot, sets: dict[str, float]) -> Robot:
    """The robot as the FMU will see it after --set NAME=VALUE (for the harness's own model)."""
    text = robot_file(robot)
    _, values = parse_robot_file(text)
    unknown = [k for k in sets if k not in values and k not in ("friction_model", "integrator", "max_step")]
    if unknown:
        raise ValueError(f"--set: {', '.join(unknown)} is not a parameter of {robot.name}")
    lines = [
        ln
        for ln in text.splitlines()
        if ln.split(" ")[0] not in sets or ln.startswith(("manip-robot", "n ", "joint ", "#"))
    ]
    lines += [f"{k} {float(v)!r}" for k, v in sets.items() if k in values]
    new, _ = parse_robot_file("\n".join(lines) + "\n")
    return replace(
        new,
        name=robot.name,
        urdf=robot.urdf,
        source=robot.source,
        joints=tuple(replace(j, name=o.name) for j, o in zip(new.joints, robot.joints, strict=True)),
    )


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
) -> Result:
    sets = dict(sets or {})
    fmu, robot = fmu_for(spec, version)
    numeric = {k: float(v) for k, v in sets.items() if k not in ("friction_model", "integrator")}
    model_robot = apply_sets(robot, numeric)
    dyn = Dynamics(model_robot)
    q0 = np.array(model_robot.q0) if model_robot.q0 else np.zeros(robot.n)
    tau_of = parse_profile(profile, dyn, q0, stop_time)
    runner = Runner(fmu)
    n = runner.n
    names = robot.joint_names
    out_vrs = runner.vrs(
        [
            *(f"{b}[{i + 1}]" for b in ("q", "qd", "qdd", "tau_friction") for i in range(n)),
            "p_tool[1]",
            "p_tool[2]",
            "p_tool[3]",
            *(f"quat_tool[{k}]" for k in range(1, 5)),
            "kinetic_energy",
            "potential_energy",
        ]
    )
    stuck_vrs = runner.vrs(f"stuck[{i + 1}]" for i in range(n))
    steps = round(stop_time / step)
    writer = None
    if log:
        meta = {
            "robot": robot.name,
            "n": str(n),
            "joint_names": json.dumps(names),
            "source": robot.source,
            "parameters": json.dumps(sets),
            "fmu": fmu.name,
            "fmu_sha256": hashlib.sha256(fmu.read_bytes()).hexdigest(),
            "fmi_version": f"{version}.0",
            "tolerance": str(tolerance if tolerance is not None else 1e-6),
            "step": repr(step),
            "stop_time": repr(stop_time),
            "input": profile,
            "harness_version": __version__,
            "command": shlex.join(argv if argv is not None else sys.argv),
        }
        root = "world"
        link_frames = [j.name or f"link{i + 1}" for i, j in enumerate(robot.joints)]
        if robot.urdf:
            root, link_frames = _urdf_frames(robot)
        writer = RunLog(out, names, link_frames, root, meta, urdf=robot.urdf)
    t0 = time.perf_counter()
    try:
        runner.initialize(tolerance=tolerance, **sets)
        vals = np.array(runner.get_real(out_vrs))
        stuck = runner.fmu.getBoolean(stuck_vrs)
        tau = tau_of(0.0, vals[:n], vals[n : 2 * n])
        if writer:
            _log_step(writer, dyn, 0, vals, tau, stuck, n)
        n_log = 0
        for k in tqdm(range(steps), disable=quiet or steps < 2000, unit="step", desc=robot.name, leave=False):
            t = k * step
            tau = tau_of(t, vals[:n], vals[n : 2 * n])
            runner.set_tau(tau)
            runner.step(step)
            vals = np.array(runner.get_real(out_vrs))
            if writer:
                stuck = runner.fmu.getBoolean(stuck_vrs)
                _log_step(writer, dyn, round((k + 1) * step * 1e9), vals, tau, stuck, n)
                if len(runner.log) > n_log:
                    for rec in runner.log[n_log:]:
                        m = EVENT_TIME.match(rec.message)
                        if rec.category == "logEvents" and m:
                            writer.event(round(float(m.group(1)) * 1e9), m.group(2))
                    n_log = len(runner.log)
        wall = time.perf_counter() - t0
        events = int(runner.get("friction_events"))
    finally:
        if writer:
            writer.close()
        runner.close()
    result = Result(Path(out), steps, wall, events, vals[:n].copy(), vals[n : 2 * n].copy())
    if plot and log:
        from .plot import plot_run

        plot_run(out, plot)
    return result


def _log_step(writer: RunLog, dyn: Dynamics, t_ns: int, vals: np.ndarray, tau: np.ndarray, stuck: list, n: int) -> None:
    q = vals[:n]
    T, Tt = dyn.forward_kinematics(q)
    writer.step(
        t_ns,
        q,
        vals[n : 2 * n],
        vals[2 * n : 3 * n],
        tau,
        vals[3 * n : 4 * n],
        stuck,
        vals[4 * n : 4 * n + 3],
        vals[4 * n + 3 : 4 * n + 7],
        vals[4 * n + 7],
        vals[4 * n + 8],
        T,
        Tt,
    )


def _urdf_frames(robot: Robot) -> tuple[str, list[str]]:
    """The URDF's root link and the child link of each moving joint (the frames Foxglove's URDF layer uses)."""
    import xml.etree.ElementTree as ET

    root = ET.fromstring(robot.urdf)
    child = {j.get("name"): j.find("child").get("link") for j in root.findall("joint")}  # type: ignore[union-attr]
    parents = {j.find("child").get("link") for j in root.findall("joint")}  # type: ignore[union-attr]
    roots = [ln.get("name") for ln in root.findall("link") if ln.get("name") not in parents]
    return str(roots[0]), [str(child.get(j.name, j.name)) for j in robot.joints]
