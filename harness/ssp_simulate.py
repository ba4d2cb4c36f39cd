"""`manip simulate SYSTEM.ssp`: an SSP of an arm and its controller (`manip ssp`), run by the harness and
logged to MCAP as `manip simulate ROBOT` logs a run, with the controller's signals on /controller.

The arm runs in a harness Session (its outputs, events and modes logged as always); the controller FMU in a
Runner beside it. The connections are the SSP's, by variable name: controller outputs to the arm's tau[i],
arm outputs to controller inputs. Two coupling orders, at every communication point t_k = k h:

  jacobi (default; libcosim's, tests/test_ssp.py): in initialization mode the controller reads the arm's
      initial outputs and the arm its initial tau; then both step [t_k, t_k+1] with the inputs they hold
      and the outputs are exchanged after it. Each output is held one step: the arm applies over
      [t_k, t_k+1] the tau the controller computed from the arm's state at t_k-1 (tau_0 from x_0).
  gauss-seidel (`manip simulate ROBOT --input ct`'s): the controller reads the arm's state at t_k, and its
      tau is held over [t_k, t_k+1].

Time: with jacobi libcosim's clock, t_k = (k h in integer ns) / 1e9 and steps of t_k+1 - t_k (so that the
run is libcosim's to the bit); with gauss-seidel the harness's, t_k the running sum of h.

/controller (manip.ControllerState) at t_k: the q, qd the controller read, its reference q_ref, qd_ref,
qdd_ref at t_k, and the tau the arm applies from t_k.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .core import Dynamics
from .fmu.build import robot_of_fmu
from .fmu.runner import Runner
from .log.rows import Rows
from .profiles import trajectory
from .simulate import BACKGROUND_STEPS, Result, Session, TauSource, apply_sets, open_log, run_metadata, t_ns
from .ssp import Package, SSPError, open_system

COUPLINGS = ("jacobi", "gauss-seidel")
Pair = tuple[str, str]


def _roles(pkg: Package, path: Path) -> tuple[str, str]:
    """The arm's and the controller's component names: FMUs built by `manip build` (the controller's
    robot.txt names its law)."""
    import zipfile

    arms, ctrls = [], []
    for name, fmu in pkg.fmus.items():
        try:
            with zipfile.ZipFile(fmu) as z:
                text = z.read("resources/robot.txt").decode()
        except (zipfile.BadZipFile, KeyError):
            raise SSPError(f"{path}: component {name!r} is not an FMU built by `manip build`") from None
        (ctrls if any(line.startswith("controller ") for line in text.splitlines()) else arms).append(name)
    if len(arms) != 1 or len(ctrls) != 1:
        raise SSPError(f"{path}: `manip simulate` runs an SSP of one arm and one controller FMU (`manip ssp`); "
                       f"this one has {len(arms)} arm(s) and {len(ctrls)} controller(s)")  # fmt: skip
    return arms[0], ctrls[0]


def _wiring(pkg: Package, arm: str, ctrl: str, n: int, path: Path) -> tuple[list[tuple[int, str]], list[Pair]]:
    """(arm tau index, controller output) and (arm output, controller input) pairs of the connections."""
    to_arm: list[tuple[int, str]] = []
    to_ctrl: list[Pair] = []
    for c in pkg.connections:
        (a, av), (b, bv) = c.start, c.end
        if (a, b) == (ctrl, arm):
            i = next((i for i in range(n) if bv == f"tau[{i + 1}]"), None)
            if i is None:
                raise SSPError(f"{path}: connection {a}.{av} -> {b}.{bv}: the harness feeds the arm its "
                               "tau[i] inputs only")  # fmt: skip
            to_arm.append((i, av))
        elif (a, b) == (arm, ctrl):
            to_ctrl.append((av, bv))
        else:
            raise SSPError(f"{path}: connection {a}.{av} -> {b}.{bv} is not between the arm and its controller")
    return to_arm, to_ctrl


def simulate_system(
    ssp: str | Path,
    out: str | Path,
    step: float = 1e-3,
    stop_time: float | None = None,
    coupling: str = "jacobi",
    sets: dict[str, float | str] | None = None,
    tolerance: float | None = None,
    quiet: bool = True,
    argv: list[str] | None = None,
    pose_rate: float | None = None,
) -> Result:
    """Run SYSTEM.ssp (module docstring) to ``stop_time`` (default: its default experiment's) and log it.
    ``sets``: COMPONENT.NAME = value, over the SSP's parameter values."""
    if coupling not in COUPLINGS:
        raise ValueError(f"--coupling must be one of {', '.join(COUPLINGS)}, got {coupling!r}")
    ssp = Path(ssp)
    with tempfile.TemporaryDirectory() as tmp:
        pkg = open_system(ssp, Path(tmp))
        arm, ctrl = _roles(pkg, ssp)
        for key, value in (sets or {}).items():
            comp, _, var = key.partition(".")
            if comp not in (arm, ctrl) or not var:
                raise ValueError(f"--set {key}: must be {arm}.NAME=VALUE or {ctrl}.NAME=VALUE")
            pkg.values[comp][var] = value
        stop = stop_time if stop_time is not None else pkg.stop_time
        if stop is None:
            raise SSPError(f"{ssp}: no stop time in its ssd:DefaultExperiment: give --stop-time")
        if pkg.start_time != 0.0:
            raise SSPError(f"{ssp}: the harness starts at t = 0; its default experiment starts at {pkg.start_time}")
        if abs(step * 1e9 - round(step * 1e9)) > 1e-6:
            raise ValueError(f"--step {step!r}: an SSP's communication step is a whole number of ns (libcosim's clock)")
        steps = round(stop / step)
        robot = robot_of_fmu(pkg.fmus[arm])
        to_arm, to_ctrl = _wiring(pkg, arm, ctrl, robot.n, ssp)
        arm_sets = {k: v for k, v in pkg.values[arm].items() if not isinstance(v, bool)}
        model = apply_sets(robot, {k: float(v) for k, v in arm_sets.items() if not isinstance(v, str)})
        dyn = Dynamics(model)
        session = Session(pkg.fmus[arm], robot)
        controller = Runner(pkg.fmus[ctrl])
        writer = None
        try:
            for comp, runner in ((arm, session.runner), (ctrl, controller)):
                unknown = [k for k in pkg.values[comp] if k not in runner.vr]
                if unknown:
                    raise SSPError(f"--set {comp}.{unknown[0]}: component {comp!r} has no variable {unknown[0]!r}")
            tau_source, in_init = _coupling(session, controller, pkg.values[ctrl], to_arm, to_ctrl, coupling,
                                            tolerance, step, lambda: writer)  # fmt: skip
            meta = run_metadata(robot, session, arm_sets, step, stop, f"ssp:{ssp.name}", tolerance, argv)
            meta |= {"system": ssp.name, "coupling": coupling, "controller_parameters": json.dumps(pkg.values[ctrl])}
            kw = {} if pose_rate is None else {"pose_rate": pose_rate}
            writer = open_log(out, robot, meta, dyn, step, background=steps >= BACKGROUND_STEPS, **kw)
            return session.run(tau_source, steps, step, arm_sets, writer, tolerance, quiet, in_init=in_init,
                               ns_grid=coupling == "jacobi")  # fmt: skip
        finally:
            if writer:
                writer.close()
            session.close()
            controller.close()


Reference = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


def _coupling(
    session: Session,
    controller: Runner,
    ctrl_values: dict[str, float | int | bool | str],
    to_arm: list[tuple[int, str]],
    to_ctrl: list[tuple[str, str]],
    coupling: str,
    tolerance: float | None,
    step: float,
    get_writer: Callable[[], Rows | None],
) -> tuple[TauSource, Callable[[], None]]:
    """The Session's tau source and initialization hook for the coupling order (module docstring)."""
    arm = session.runner
    n = session.n
    read_arm = arm.output_reader(arm.vrs(a for a, _ in to_ctrl))
    ctrl_in = controller.vrs(b for _, b in to_ctrl)
    read_tau = controller.output_reader(controller.vrs(c for _, c in to_arm))
    tau_index = [i for i, _ in to_arm]
    read_measured = controller.output_reader(controller.vrs(f"{b}[{i + 1}]" for b in ("q", "qd") for i in range(n)))
    held = np.zeros(n)
    reference: Reference = _no_reference  # the controller's, once it is initialized

    def exchange() -> None:  # the arm's outputs to the controller's inputs
        controller.set_real(ctrl_in, read_arm())

    def tau_now() -> np.ndarray:
        tau = np.zeros(n)
        tau[tau_index] = read_tau()
        return tau

    def init_controller() -> None:  # in the arm's initialization mode
        nonlocal reference, held

        def initial_exchange() -> None:
            nonlocal held
            exchange()
            held = tau_now()
            arm.set_values({f"tau[{i + 1}]": float(held[i]) for i in range(n)})

        controller.initialize(tolerance, in_init=initial_exchange if coupling == "jacobi" else None,
                              **ctrl_values)  # type: ignore[arg-type]
        reference = _reference(controller)

    def log(k: int, tau: np.ndarray) -> None:
        writer = get_writer()
        if writer is not None:
            x = read_measured()
            q_ref, qd_ref, qdd_ref = reference(controller.time)  # the time at which it computed tau
            writer.controller(t_ns(k, step), {"q": x[:n], "qd": x[n:], "q_ref": q_ref, "qd_ref": qd_ref,
                                                      "qdd_ref": qdd_ref, "tau": tau})  # fmt: skip

    def step_controller(k: int) -> None:  # [t_k, t_k+1] on the arm's grid (Session.run's ns_grid)
        if coupling == "jacobi":
            controller.step_ns(k, step)
        else:
            controller.step(step)

    def jacobi(k: int, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        nonlocal held
        tau = held
        log(k, tau)
        exchange()  # x_k: the controller steps [t_k, t_k+1] with it, and its tau is the arm's from t_k+1
        step_controller(k)
        held = tau_now()
        return tau

    def gauss_seidel(k: int, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        exchange()
        tau = tau_now()
        log(k, tau)
        step_controller(k)
        return tau

    return (jacobi if coupling == "jacobi" else gauss_seidel), init_controller


def _no_reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    raise AssertionError("the controller's reference is read after its initialization")


def _reference(controller: Runner) -> Reference:
    """The controller's reference as a function of t: its internal one (ref_internal, the harness's
    q0 + A (1 - cos 2 pi f t)), or the q_ref, qd_ref, qdd_ref inputs it holds."""
    if "ref_internal" in controller.vr and controller.get("ref_internal"):
        return trajectory(controller.vector("ref_q0"), controller.vector("ref_amplitude"),
                          float(controller.get("ref_frequency")))  # type: ignore[return-value]  # fmt: skip
    return lambda t: (controller.vector("q_ref"), controller.vector("qd_ref"), controller.vector("qdd_ref"))
