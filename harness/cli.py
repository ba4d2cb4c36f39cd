"""The `manip` command."""

from __future__ import annotations

import argparse
import math
import os
import sys
from typing import TYPE_CHECKING

from . import __version__

if TYPE_CHECKING:
    import numpy as np

# Subcommands import what they need: `manip info` reads a log without loading the FMU's machinery.
POSE_RATE = 100.0  # the default of --pose-rate: harness.log.writer.POSE_RATE (checked by a test)

# The errors a bad argument, robot, FMU or log raises, by module: reported in one line, exit status 2.
ERRORS = {
    "harness.core": "CoreError",
    "harness.robots.urdf": "URDFError",
    "harness.robots.dh_table": "DHTableError",
    "harness.fmu.build": "BuildError",
    "harness.fmu.runner": "FMUError",
    "harness.log.read": "LogError",
    "harness.profiles": "ProfileError",
    "harness.batch": "BatchError",
    "harness.inverse": "MotionError",
    "harness.identify": "IdentifyError",
    "harness.replay": "ReplayError",
}


def _known_errors() -> tuple[type[BaseException], ...]:
    """Those of ERRORS whose modules were imported (no other can have been raised)."""
    found: list[type[BaseException]] = [ValueError, FileNotFoundError]
    for module, name in ERRORS.items():
        if module in sys.modules:
            found.append(getattr(sys.modules[module], name))
    return tuple(found)


def _number(text: str, flag: str) -> float:
    """A finite number given on the command line, or a one-line error naming its option."""
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{flag}: {text!r} is not a number") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise ValueError(f"{flag}: {text} must be a finite number")
    return v


def _floats(text: str | None, n: int, name: str) -> np.ndarray:
    import numpy as np

    if text is None:
        return np.zeros(n)
    vals = np.array([_number(v, f"--{name}") for v in text.replace(",", " ").split()])
    if vals.shape != (n,):
        raise ValueError(f"--{name} needs {n} values, got {len(vals)}")
    return vals


def _writable(path: str, flag: str, suffix: str | None = None) -> str:
    """An output file, checked before any work: not a directory, its folder made, writable."""
    from pathlib import Path

    p = Path(path)
    if suffix and p.suffix.lower() != suffix:
        raise ValueError(f"{flag}: {path!r} must end in {suffix}")
    if p.is_dir():
        raise ValueError(f"{flag}: {path!r} is a directory")
    folder = p.parent
    while not folder.exists() and folder != folder.parent:  # the folders to make: made by the run, not here
        folder = folder.parent
    if not folder.is_dir() or not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"{flag}: cannot write {path!r}: {str(folder)!r} is not a writable directory")
    if folder == p.parent:
        existed = p.exists()
        try:
            with open(p, "ab"):
                pass
            if not existed:
                p.unlink()
        except OSError as e:
            raise ValueError(f"{flag}: cannot write {path!r}: {e.strerror or e}") from None
    return path


def _scheduler(text: str) -> str:
    """--scheduler: a Dask address, SCHEME://HOST:PORT (tcp, tls, ...)."""
    scheme, sep, rest = text.partition("://")
    host, colon, port = rest.rpartition(":")
    known = scheme in ("tcp", "tls", "ws", "wss", "inproc", "ucx")
    if not sep or not known or not colon or not host or not port.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r} is not a Dask scheduler address (tcp://HOST:PORT or tls://HOST:PORT)")
    return text


def _pairs(items: list[str], flag: str, what: str) -> dict[str, str]:
    """NAME=VALUE arguments of a repeated option, in order."""
    out = {}
    for it in items:
        name, _, val = it.partition("=")
        if not name or not val:
            raise ValueError(f"{flag} expects {what}=VALUE, got {it!r}")
        out[name] = val
    return out


def _lock(items: list[str]) -> dict[str, float]:
    return {k: _number(v, f"--lock {k}") for k, v in _pairs(items, "--lock", "JOINT").items()}


def cmd_dynamics(args: argparse.Namespace) -> int:
    import numpy as np

    from .core import Dynamics
    from .robots.resolve import resolve

    robot = resolve(args.robot, tip=args.tip, lock=_lock(args.lock))
    dyn = Dynamics(robot)
    q0 = np.array(robot.start_q)
    q = _floats(args.q, robot.n, "q") if args.q else q0
    qd = _floats(args.qd, robot.n, "qd")
    np.set_printoptions(precision=6, suppress=True, linewidth=120)
    print(f"robot {robot.name}: n = {robot.n} ({', '.join(robot.joint_names)})")
    print(f"q  = {q}\nqd = {qd}")
    print(f"M(q) =\n{dyn.mass_matrix(q)}")
    print(f"V(q, qd) = {dyn.coriolis(q, qd)}")
    print(f"G(q) = {dyn.gravity(q)}")
    print(f"qdd(tau = 0) = {dyn.aba(q, qd, np.zeros(robot.n))}")
    k, u = dyn.energy(q, qd)
    print(f"kinetic energy = {k:.6g} J, potential energy = {u:.6g} J")
    return 0


def _positive(what: str = "a finite number of seconds"):  # type: ignore[no-untyped-def]
    """An argparse type: a finite number > 0 (NaN, inf, 0 and negatives refused)."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (v > 0.0 and v != float("inf")):
            raise argparse.ArgumentTypeError(f"{text} must be {what} > 0")
        return v

    return parse


def _tolerance(text: str) -> float:
    v = _positive("a finite number")(text)
    if not v < 1.0:
        raise argparse.ArgumentTypeError(f"{text} must be below 1")
    return v


MAX_STEPS = 10**9  # a billion steps is days of computing and a terabyte of log: surely a typo


def _check_grid(stop: float, step: float) -> int:
    """The number of steps: the stop time must be a whole number of steps (to 1e-9 of a step)."""
    if step > stop:
        raise ValueError(f"--step {step:g} is longer than --stop-time {stop:g}")
    if stop / step > MAX_STEPS:
        raise ValueError(f"--stop-time {stop:g} / --step {step:g} is {stop / step:.3g} steps: at most {MAX_STEPS:.0e}")
    steps = round(stop / step)
    if abs(steps * step - stop) > 1e-9 * step:
        raise ValueError(f"--stop-time {stop:g} is not a whole number of --step {step:g} steps ({stop / step:.6g})")
    return steps


def _platforms(text: str) -> tuple[str, ...]:
    from .fmu.platforms import PlatformError, parse_platforms

    try:
        return parse_platforms(text)
    except PlatformError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def cmd_build(args: argparse.Namespace) -> int:
    from .fmu.build import build_fmu
    from .fmu.platforms import KNOWN
    from .robots.resolve import resolve

    _writable(args.output, "-o/--output", ".fmu")
    robot = resolve(args.robot, tip=args.tip, lock=_lock(args.lock))
    if args.no_limits:
        robot = robot.without_limits()
    if args.params:
        from .identify import read_params
        from .simulate import apply_sets

        params = read_params(args.params)
        robot = apply_sets(robot, {k: float(v) for k, v in params.items() if not isinstance(v, str)})
    platforms = args.platform or KNOWN
    out = build_fmu(robot, args.output, version=args.fmi, friction_model=args.friction, platforms=platforms,
                    controller=args.controller)  # fmt: skip
    what = f"a {args.controller} controller of {robot.name}" if args.controller else robot.name
    print(f"{out}: {what}, {robot.n} joints, FMI {args.fmi}.0 Co-Simulation, {', '.join(platforms)}")
    return 0


def _sets(items: list[str]) -> dict[str, float | str]:
    out: dict[str, float | str] = {}
    for name, val in _pairs(items, "--set", "NAME").items():
        try:
            out[name] = float(val)
        except ValueError:
            if not val.isidentifier():
                raise ValueError(f"--set {name}: {val!r} is neither a number nor an enumeration item") from None
            out[name] = val  # enumerations by name: friction_model=smooth
    return out


def cmd_ssp(args: argparse.Namespace) -> int:
    from .robots.resolve import resolve
    from .ssp import System, write_ssp

    _writable(args.output, "-o/--output", ".ssp")
    if not (args.stop_time > 0 and math.isfinite(args.stop_time)):
        raise ValueError(f"--stop-time must be a time > 0 in s, got {args.stop_time}")
    values: dict[str, dict[str, float]] = {"arm": {}, "controller": {}}
    for name, val in _sets(args.set).items():
        comp, _, var = name.partition(".")
        if comp not in values or not var or isinstance(val, str):
            raise ValueError(f"--set {name}={val}: must be arm.NAME=NUMBER or controller.NAME=NUMBER")
        values[comp][var] = val
    robot = resolve(args.robot, tip=args.tip, lock=_lock(args.lock))
    system = System(robot, args.controller, _number(str(args.kp), "--kp"),
                    None if args.kd is None else _number(str(args.kd), "--kd"), args.amplitude, args.frequency,
                    args.stop_time, values["arm"], values["controller"])  # fmt: skip
    out = write_ssp(system, args.output)
    print(f"{out}: {robot.name} and its {args.controller} controller, SSP 1.0 (FMI 2.0 FMUs, x86_64-linux)")
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    import numpy as np

    if args.robot.endswith(".ssp"):
        return _simulate_system(args)
    if args.coupling is not None:
        raise ValueError("--coupling is for an SSP (manip simulate SYSTEM.ssp)")
    args.stop_time = 2.0 if args.stop_time is None else args.stop_time
    args.input = "zero" if args.input is None else args.input
    _check_grid(args.stop_time, args.step)
    sets = _sets(args.set)
    if args.params:
        from .identify import read_params

        sets = {**read_params(args.params), **sets}  # --set wins
    _writable(args.out, "--out")
    if args.plot:
        _writable(args.plot, "--plot")

    from .log import background as log_writer
    from .simulate import simulate

    log_writer.SERVER = False  # one run in this process: its writer is forked (see harness.log.background)

    res = simulate(
        args.robot,
        args.stop_time,
        args.step,
        args.input,
        args.out,
        args.fmi,
        sets,
        args.plot,
        args.quiet,
        args.tolerance,
        argv=["manip", *args.argv],
        pose_rate=args.pose_rate,
    )
    if not args.quiet:
        print(
            f"{res.out}: {res.steps} steps in {res.wall:.2f} s, {res.events} friction events, "
            f"{res.limit_events} stop events, q = {np.round(res.q, 6)}"
        )
    return 0


def _simulate_system(args: argparse.Namespace) -> int:
    """`manip simulate SYSTEM.ssp`: the arm and its controller of an SSP (harness.ssp_simulate)."""
    from pathlib import Path

    import numpy as np

    from .ssp_simulate import simulate_system

    if args.input is not None or args.params or args.plot or args.fmi != 2:
        raise ValueError("an SSP brings its own controller and FMUs: --input, --params, --plot and --fmi are "
                         "for a robot")  # fmt: skip
    if not Path(args.robot).is_file():
        raise ValueError(f"SSP {args.robot!r} does not exist")
    if args.stop_time is not None:
        _check_grid(args.stop_time, args.step)
    _writable(args.out, "--out")
    res = simulate_system(args.robot, args.out, args.step, args.stop_time, args.coupling or "jacobi",
                          _sets(args.set), args.tolerance, args.quiet, ["manip", *args.argv],
                          args.pose_rate)  # fmt: skip
    if not args.quiet:
        print(f"{res.out}: {res.steps} steps in {res.wall:.2f} s, {res.events} friction events, "
              f"{res.limit_events} stop events, q = {np.round(res.q, 6)}")  # fmt: skip
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    from .replay import replay

    _writable(args.out, "--out")
    if args.plot:
        _writable(args.plot, "--plot")
    params = {}
    if args.params:
        from .identify import read_params

        params = read_params(args.params)
    if args.inverse:
        return _inverse_replay(args, params)
    err = replay(
        args.log,
        args.robot,
        args.out,
        args.fmi,
        args.interpolate,
        args.from_state,
        args.allow_truncated,
        quiet=args.quiet,
        argv=["manip", *args.argv],
        topic=args.topic,
        stamp=args.stamp,
        params=params,
    )
    if args.plot:
        from .plot import plot_replay

        plot_replay(args.out, args.plot)
    print(f"{args.out}: replay of {args.log}")
    print(f"{'joint':>8s} {'RMS error q':>14s} {'max error q':>14s}")
    for i, (r, m) in enumerate(zip(err["rms"], err["max"], strict=True)):
        print(f"{i + 1:8d} {r:14.6g} {m:14.6g}")
    return 0


def _replay_robot(args: argparse.Namespace, params: dict[str, float | str]):  # type: ignore[no-untyped-def]
    """The robot of a replay: ROBOT, or the one the log names; with --params applied."""
    from .inverse import recorded_parameters
    from .replay import _recorded_robot
    from .robots.resolve import resolve
    from .simulate import apply_sets, fmu_for

    spec = args.robot or _recorded_robot(args.log, args.allow_truncated)
    if not spec:
        raise ValueError(f"{args.log}: no robot recorded in the log: give ROBOT")
    robot = fmu_for(spec, 2)[1] if spec.endswith(".fmu") else resolve(spec)
    # our logs: the parameters the run was made with (as forward replay uses them), then --params
    sets = {**recorded_parameters(args.log, args.allow_truncated, robot), **params}
    return apply_sets(robot, {k: float(v) for k, v in sets.items() if not isinstance(v, str)})


def _inverse_replay(args: argparse.Namespace, params: dict[str, float | str]) -> int:
    import numpy as np

    from .inverse import inverse_replay

    robot = _replay_robot(args, params)
    res = inverse_replay(args.log, robot, args.out, args.topic, args.stamp, args.window, args.polyorder,
                         args.allow_truncated, argv=["manip", *args.argv])  # fmt: skip
    if args.plot:
        from .plot import plot_replay

        plot_replay(args.out, args.plot, quantity="tau")
    d = res.d
    print(f"{args.out}: inverse dynamics of {args.log}: {len(d.t)} samples of {d.h:g} s, "
          f"Savitzky-Golay window {d.window} samples")  # fmt: skip
    if res.ignored_joints:
        print(f"joints in the log but not in the robot, ignored: {', '.join(res.ignored_joints)}")
    work = np.trapezoid(res.power, dx=d.h, axis=0)
    loss = np.trapezoid(res.friction_loss, dx=d.h, axis=0)
    print(f"{'joint':>8s} {'max |tau|':>12s} {'work':>12s} {'friction loss':>14s}")
    for i in range(robot.n):
        print(f"{i + 1:8d} {np.abs(res.tau[:, i]).max():12.6g} {work[i]:12.6g} {loss[i]:14.6g}")
    return 0


def cmd_identify(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .identify import identify_friction, identify_inertia

    _writable(args.out, "--out", ".toml")
    robot = _replay_robot(args, {})
    common = (args.topic, args.stamp, args.window, args.min_speed, args.allow_truncated, args.polyorder)
    if args.params == "friction":
        ident = identify_friction(args.log, robot, *common)
        rows = [(e.name, e.value, e.stderr) for e in ident.estimates]
    else:
        ident = identify_inertia(args.log, robot, args.params == "all", *common)  # type: ignore[assignment]
        rows = [(nm, float(b), float(se)) for nm, b, se in zip(ident.names, ident.beta, ident.stderr, strict=True)]
        rows += [(e.name, e.value, e.stderr) for e in ident.friction]
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(ident.toml(robot))
    print(f"{args.out}: {ident.source}")
    width = max(22, *(len(r[0]) for r in rows))
    print(f"{'parameter':>{width}s} {'estimate':>14s} {'std. error':>12s}")
    for name, value, se in rows:
        print(f"{name:>{width}s} {value:14.6g} {se:12.3g}")
    for i, (r, m) in enumerate(zip(ident.residual_rms, ident.samples, strict=True), start=1):
        print(f"joint {i}: {m} samples used, RMS residual {r:.3g}")
    if args.params != "friction" and getattr(ident, "links", None) is None:
        print("no physically consistent set of link parameters has these base parameters: the links are unchanged")
    return 0


def cmd_batch(args: argparse.Namespace) -> int:
    from .batch import run_batch

    if args.workers is not None and args.workers < 0:
        raise ValueError(f"--workers: {args.workers} must be >= 0 (0: serially, in this process)")
    if os.path.exists(args.out) and not os.path.isdir(args.out):
        raise ValueError(f"--out: {args.out!r} is not a directory")
    df = run_batch(args.spec, args.out, args.workers, args.scheduler, args.quiet)
    ok = int((df["status"] == "ok").sum()) if not df.empty else 0
    print(f"{args.out}/summary.parquet: {len(df)} runs, {ok} ok, {len(df) - ok} failed")
    return 0


def cmd_info(args: argparse.Namespace) -> int:
    from .log.info import info

    print(info(args.log))
    return 0


def _motion_args(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--topic", help="the JointState topic of a bag with several (default: /joint_states, or the only one)"
    )
    p.add_argument("--stamp", choices=("header", "log"), default="header",
                   help="time samples by the messages' header stamps (default: when the sensor sampled) or by the "
                   "log times (when the recorder received them)")  # fmt: skip
    p.add_argument("--window", type=_positive(), default=0.021,
                   help="the Savitzky-Golay differentiator's window in s (default 0.021)")
    p.add_argument("--polyorder", type=int, default=3, help="the Savitzky-Golay degree, 2 to 6 (default 3)")


def _robot_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("robot", help="preset (rr, rp, puma560, panda), a .urdf file or a DH table (.toml/.yaml)")
    p.add_argument("--tip", help="URDF: the link that ends the chain (on a branched tree)")
    p.add_argument("--lock", action="append", default=[], metavar="JOINT=VALUE", help="URDF: lock a joint")


class Parser(argparse.ArgumentParser):
    """argparse, with a bad argument reported in one line (`manip: error: ...`, exit status 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"manip: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="manip", description="Manipulator dynamics: the FMU and its harness")
    p.add_argument("--version", action="version", version=f"manip {__version__}")
    sub = p.add_subparsers(dest="command")
    b = sub.add_parser("build", help="package a robot as an FMU")
    _robot_args(b)
    b.add_argument("-o", "--output", required=True, help="the .fmu to write")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    b.add_argument(
        "--friction",
        choices=("none", "smooth", "stick_slip"),
        default="stick_slip",
        help="start value of the friction_model parameter (default stick_slip)",
    )
    b.add_argument(
        "--controller",
        choices=("gravity", "pd", "ct"),
        help="a controller FMU of the robot instead of the arm: gravity compensation, gravity-compensated PD or "
        "computed torque, from the same model (docs/controller.md)",
    )
    b.add_argument(
        "--no-limits",
        action="store_true",
        help="no joint stops and no effort limits (the robot's own are dropped; docs/joint-limits.md)",
    )
    b.add_argument(
        "--platform",
        type=_platforms,
        default=None,
        help="binaries to pack, NAME[,NAME...] of x86_64-linux, aarch64-linux, x86_64-windows and source "
        "(default: all four)",
    )
    b.add_argument("--params", help="a PARAMS.toml of parameter values (`manip identify` writes one)")
    b.set_defaults(func=cmd_build)
    sp = sub.add_parser("ssp", help="an arm and its controller as an SSP package (docs/controller.md)")
    _robot_args(sp)
    sp.add_argument("-o", "--output", required=True, help="the .ssp to write")
    sp.add_argument("--controller", choices=("gravity", "pd", "ct"), default="ct", help="the law (default ct)")
    sp.add_argument("--kp", type=float, default=400.0, help="proportional gain (default 400)")
    sp.add_argument("--kd", type=float, default=None, help="derivative gain (default 2 sqrt(kp))")
    sp.add_argument("--amplitude", type=float, default=0.3, help="reference amplitude A in q0 + A (1 - cos 2 pi f t)")
    sp.add_argument("--frequency", type=float, default=0.25, help="reference frequency f in Hz (default 0.25)")
    sp.add_argument("--stop-time", type=float, default=2.0, help="the default experiment's stop time (default 2)")
    sp.add_argument("--set", action="append", default=[], metavar="COMPONENT.NAME=VALUE",
                    help="a parameter value in the SSP: arm.link[2].mass=1.5, controller.kp[1]=200")  # fmt: skip
    sp.set_defaults(func=cmd_ssp)
    s = sub.add_parser("simulate", help="simulate a robot's FMU through FMPy and log the run to MCAP")
    s.add_argument("robot", nargs="?", default="rr",
                   help="preset, .urdf, DH table or .fmu (default: rr), or an SSP of an arm and its controller "
                   "(`manip ssp`)")  # fmt: skip
    s.add_argument("--stop-time", type=_positive(), default=None,
                   help="seconds, > 0 and a whole number of steps (default 2; an SSP's: its default experiment's)")
    s.add_argument("--step", type=_positive(), default=1e-3,
                   help="communication step in s, > 0 and at most the stop time (default 1e-3)")
    s.add_argument(
        "--input",
        default=None,
        help="input profile: zero, constant:V, step:T:V, sine:A[:F[:P]], "
        "chirp:A:F0:F1[:T], a .csv file, pd:TARGET[:KP[:KD]], ct[:A[:F[:KP[:KD]]]] (harness/profiles.py)",
    )
    s.add_argument("--out", default="runs/demo.mcap", help="the MCAP log (default runs/demo.mcap)")
    s.add_argument("--fmi", type=int, choices=(2, 3), default=2)
    s.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="set an FMU parameter")
    s.add_argument("--params", help="a PARAMS.toml of parameter values (`manip identify` writes one; --set wins)")
    s.add_argument("--tolerance", type=_tolerance, help="relative tolerance in (0, 1) (default: the FMU's, 1e-6)")
    s.add_argument(
        "--pose-rate",
        type=float,
        default=POSE_RATE,
        help=f"most /tf and /tool_pose messages per second (default {POSE_RATE:g}; 0: every step); "
        "the other channels log every step",
    )
    s.add_argument("--plot", help="write a PNG of q, qd, tau and friction")
    s.add_argument("--coupling", choices=("jacobi", "gauss-seidel"),
                   help="an SSP's coupling order: jacobi (libcosim's, the default) or gauss-seidel (--input ct's)")
    s.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    s.set_defaults(func=cmd_simulate)
    r = sub.add_parser("replay", help="replay a log's torques (ours, or a ROS 2 bag's JointState efforts)")
    r.add_argument("log")
    r.add_argument("robot", nargs="?", help="preset, .urdf, DH table or .fmu (default: the log's robot)")
    r.add_argument("--out", required=True, help="the replay's MCAP log")
    r.add_argument("--fmi", type=int, choices=(2, 3), default=2)
    r.add_argument("--interpolate", choices=("zoh", "linear"), default="zoh")
    r.add_argument("--from-state", action="store_true", help="start from the recorded initial q, qd")
    r.add_argument("--allow-truncated", action="store_true", help="replay the readable prefix of a truncated log")
    r.add_argument("--quiet", action="store_true")
    r.add_argument("--params", help="a PARAMS.toml of parameter values (`manip identify` writes one)")
    r.add_argument("--plot", help="a PNG of the recorded and replayed q per joint, the error below (--inverse: tau)")
    _motion_args(r)
    r.add_argument("--inverse", action="store_true",
                   help="replay the positions through inverse dynamics (logs of positions alone; docs/replay.md)")
    r.set_defaults(func=cmd_replay)
    idf = sub.add_parser("identify", help="identify friction and inertial parameters from a log's motion and efforts")
    idf.add_argument("log")
    idf.add_argument("robot", nargs="?", help="preset, .urdf, DH table or .fmu (default: the log's robot)")
    idf.add_argument("--params", choices=("friction", "inertia", "all"), default="friction",
                     help="what to identify: friction (viscous and Coulomb per joint; the default), inertia (the base "
                     "inertial parameters, friction known), or all (both together)")  # fmt: skip
    idf.add_argument("--out", required=True, help="the PARAMS.toml to write")
    _motion_args(idf)
    idf.add_argument("--min-speed", type=_positive("a speed in rad/s or m/s"), default=0.05,
                     help="samples of a joint faster than this are sliding (default 0.05)")
    idf.add_argument("--allow-truncated", action="store_true", help="use the readable prefix of a truncated log")
    idf.set_defaults(func=cmd_identify)
    bt = sub.add_parser("batch", help="run the simulations of a sweep / Monte Carlo spec on Dask")
    bt.add_argument("spec", help="the batch spec (TOML; see harness/batch.py)")
    bt.add_argument("--out", required=True, help="output directory: runs/, results/, summary.parquet")
    bt.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core; 0: serial)")
    bt.add_argument(
        "--scheduler",
        type=_scheduler,
        help="address of an existing Dask scheduler, e.g. tcp://10.0.0.5:8786, or tls://... with the TLS settings "
        "of Dask's configuration (docs/batch.md)",
    )
    bt.add_argument("--quiet", action="store_true")
    bt.set_defaults(func=cmd_batch)
    i = sub.add_parser("info", help="print the robot, duration, channels and metadata of a run log")
    i.add_argument("log")
    i.set_defaults(func=cmd_info)
    d = sub.add_parser("dynamics", help="print M, V, G and qdd of a robot at a state")
    _robot_args(d)
    d.add_argument("--q", help="joint positions, space or comma separated (default: the robot's q0)")
    d.add_argument("--qd", help="joint velocities (default: zero)")
    d.set_defaults(func=cmd_dynamics)
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    if args.command is None:  # `manip` alone: the main job, the default robot to runs/demo.mcap
        argv = ["simulate"]
        args = build_parser().parse_args(argv)
    args.argv = argv
    try:
        rc = int(args.func(args))
        sys.stdout.flush()  # here, where a closed pipe is caught, not in the interpreter's exit
        return rc
    except BrokenPipeError:  # `manip info LOG | head`: a closed output pipe ends quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except Exception as e:
        if not isinstance(e, _known_errors()):
            raise
        print(f"manip: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
