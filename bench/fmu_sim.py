"""FMU benchmark: 10 s of Panda with stick-slip friction under sinusoidal torques
tau_i = A_i sin(2 t + 0.7 i), 1 ms communication steps, tolerance 1e-6, in two scenarios:

  open-loop   the preset's start pose under gravity, A_i = 3 N m on every joint: the arm
              falls and flails (wrist speeds beyond 50 rad/s);
  hanging     a ceiling-mounted arm (gravity +z) hanging at q = 0, A = (0.5, 6, 0.5, 4,
              0.5, 1.5, 0.5) N m: the pitch joints swing as pendulums, the roll joints
              stick and slip; a bounded motion.

Each scenario runs four ways in the same command:
  1. the FMU from C: build/fmu_driver (dlopen + FMI 2 calls), with CVODE's counters; the
     torques are held over each step (zero-order hold), so they jump at every communication
     point (the FMU corrects CVODE's history for each jump: counter input_jumps);
  2. the same, with the torques' derivatives also sent (fmi2SetRealInputDerivatives): the FMU
     extrapolates them linearly over the step, so they barely jump at communication points;
  3. the FMU through FMPy (harness.fmu.runner), held torques as in 1, and with derivatives as in 2
     (the torques tabulated before the loop, so that it times the FMI calls);
  4. the reference: Pinocchio ABA + scipy LSODA on the same motion (the torques as continuous
     functions, smooth tanh friction in place of stick-slip, one solve_ivp call);
  5. the strongest peer: Pinocchio's ABA in C++ (bench/pin_cvode.cpp) integrated by the same CVODE (the
     system's SUNDIALS: BDF, dense, its own difference-quotient Jacobian) at the same tolerances, the
     torques held over each step, smooth friction (needs a C++ compiler and libeigen3-dev); and the same
     with CVODE's Adams method, the FMU's default.
The arm has no joint stops in these runs (the reference has none). Then the open-loop motion with the
Panda's stops on (its published ranges, plastic stops; docs/joint-limits.md), from C, beside the same run
with them off: the arm falls onto its stops and rests on them instead of flailing. Then the floor: the same
FMU from C on a motion that needs one CVODE step per communication step (no friction, no gravity,
0.01 N m), the fixed cost of a 1 ms co-simulation step.

Runs 1, 2, 3 and the floor are the best of REPEATS = 7 (on a noisy machine single runs vary by
50 %); the runs from C go in 7 rounds of every command, so that a slow spell of a few seconds does not
take all of one scenario's. Prints real-time factors, ratios and counters.
    python bench/fmu_sim.py [--stop 10]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from harness.fmu.build import build_fmu  # noqa: E402
from harness.fmu.runner import Runner  # noqa: E402
from harness.robots.presets import panda  # noqa: E402
from harness.robots.robot import Friction, Robot  # noqa: E402
from tests.conftest import PANDA_LOCK, panda_urdf  # noqa: E402
from tests.pin_ref import pin_model_from_urdf  # noqa: E402

H, TOL, REPEATS, FLOOR_AMP = 1e-3, 1e-6, 7, 0.01
FRICTION = Friction(viscous=0.05, coulomb=0.8, static=1.2, stribeck_velocity=0.05, smooth_velocity=1e-3)


@dataclass(frozen=True)
class Scenario:
    name: str
    gravity_z: float
    q0: tuple[float, ...]
    amp: tuple[float, ...]


def panda_scenarios(robot: Robot) -> list[Scenario]:
    """The two motions: open-loop under gravity (the arm falls and flails), and hanging from a ceiling."""
    n = robot.n
    return [
        Scenario("open-loop", -9.81, tuple(robot.q0), (3.0,) * n),
        Scenario("hanging", 9.81, (0.0,) * n, (0.5, 6.0, 0.5, 4.0, 0.5, 1.5, 0.5)),
    ]


def scenario_sets(vr: dict[str, int], sc: Scenario) -> list[str]:
    """fmu_driver's VR=value arguments for a scenario's gravity and initial angles."""
    return [f"{vr['gravity[3]']}={sc.gravity_z}", *(f"{vr[f'q0[{i + 1}]']}={v}" for i, v in enumerate(sc.q0))]


def floor_sets(vr: dict[str, int]) -> list[str]:
    """The floor's arguments: no gravity, no friction (with FLOOR_AMP torques: one CVODE step per step)."""
    return [f"{vr['gravity[3]']}=0", f"i{vr['friction_model']}=0"]


def unpack(fmu: Path, dest: Path) -> tuple[str, str]:
    """Extract an FMU: its x86_64 Linux binary and its resources' URI, for fmu_driver."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return str(next((dest / "binaries" / "linux64").glob("*.so"))), (dest / "resources").as_uri()


def best_in_rounds(cmds: dict[str, list[str]], rounds: int = REPEATS) -> dict[str, dict[str, float]]:
    """Each fmu_driver command's run with the least wall time (its 'name value' pairs), over `rounds` rounds
    that run every command once: a slow spell of this VM (seconds) lands on a round of each, not on every
    run of one."""
    best: dict[str, dict[str, float]] = {}
    for _ in range(rounds):
        for key, cmd in cmds.items():
            p = subprocess.run(cmd, capture_output=True, text=True)
            if p.returncode:
                sys.exit(f"fmu_driver failed (exit {p.returncode}) for {key}: {p.stderr.strip()}")
            out = p.stdout.split()
            run = dict(zip(out[::2], map(float, out[1::2]), strict=True))
            if key not in best or run["wall"] < best[key]["wall"]:
                best[key] = run
    return best


def fmpy_run(r: Runner, sc: Scenario, steps: int, derivatives: bool = False) -> tuple[float, int]:
    """Best wall time of REPEATS FMPy runs, and the friction events of the last. The torques (and their
    derivatives) are tabulated before the loop, as an input table would be: the loop times the FMI
    calls, not numpy evaluating a sinusoid on 7 numbers per step."""
    amp, phase = np.array(sc.amp), 0.7 * np.arange(len(sc.amp))
    params = {"gravity[3]": sc.gravity_z, **{f"q0[{i + 1}]": v for i, v in enumerate(sc.q0)}}
    t = np.empty(steps)
    t[0] = 0.0
    for k in range(1, steps):  # t += h, as the C driver accumulates it: the same inputs to the last bit
        t[k] = t[k - 1] + H
    arg = 2.0 * t[:, None] + phase
    tau, dtau = list(amp * np.sin(arg)), list(2.0 * amp * np.cos(arg))
    wall = np.inf
    for _ in range(REPEATS):
        r.reset()
        r.initialize(tolerance=TOL, **params)
        t0 = time.perf_counter()
        for k in range(steps):
            r.set_tau(tau[k])
            if derivatives:
                r.set_tau_derivatives(dtau[k])
            r.step(H)
        wall = min(wall, time.perf_counter() - t0)
    return wall, int(r.get("friction_events"))


def reference_run(sc: Scenario, stop: float) -> tuple[float, int]:
    """Pinocchio ABA + LSODA on the same motion: wall time and RHS calls."""
    model = pin_model_from_urdf(str(panda_urdf()), PANDA_LOCK)
    model.gravity.linear = np.array([0.0, 0.0, sc.gravity_z])
    data = model.createData()
    n, fr = model.nv, FRICTION
    amp, phase = np.array(sc.amp), 0.7 * np.arange(n)

    def f(tt: float, x: np.ndarray) -> np.ndarray:
        q, qd = x[:n], x[n:]
        level = fr.coulomb + (fr.static - fr.coulomb) * np.exp(-((qd / fr.stribeck_velocity) ** 2))
        tf = fr.viscous * qd + np.tanh(qd / fr.smooth_velocity) * level
        return np.concatenate([qd, pin.aba(model, data, q, qd, amp * np.sin(2.0 * tt + phase) - tf)])

    x0 = np.concatenate([np.array(sc.q0), np.zeros(n)])
    t0 = time.perf_counter()
    sol = solve_ivp(f, (0, stop), x0, method="LSODA", rtol=TOL, atol=TOL)
    return time.perf_counter() - t0, int(sol.nfev)


def pin_cvode_run(sc: Scenario, stop: float, method: str = "bdf") -> dict[str, float] | None:
    """Pinocchio's ABA in C++ under CVODE (method bdf or adams) on the same motion (bench/pin_cvode.cpp), best
    of REPEATS."""
    from bench.kernels import dump_model, pin_binary

    exe = pin_binary("pin_cvode", ("-lsundials_cvode", "-lsundials_nvecserial"))
    if exe is None:
        return None
    model = pin_model_from_urdf(str(panda_urdf()), PANDA_LOCK)
    model.gravity.linear = np.array([0.0, 0.0, sc.gravity_z])
    fr = FRICTION
    text = dump_model(model, np.zeros((0, 4 * model.nv)), 0)
    text += f"{stop!r} {H!r} {TOL!r} {TOL!r}\n{' '.join(map(repr, sc.amp))}\n{' '.join(map(repr, sc.q0))}\n"
    text += f"{fr.viscous!r} {fr.coulomb!r} {fr.static!r} {fr.stribeck_velocity!r} {fr.smooth_velocity!r}\n"
    runs = []
    for _ in range(REPEATS):
        out = subprocess.run([str(exe), method], input=text, capture_output=True, text=True, check=True).stdout.split()
        runs.append(dict(zip(out[::2], map(float, out[1::2]), strict=True)))
    return min(runs, key=lambda d: d["wall"])


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--stop", type=float, default=10.0)
    args = ap.parse_args()
    stop, steps = args.stop, round(args.stop / H)
    limited = panda().with_friction(FRICTION)
    robot = limited.without_limits()
    n = robot.n
    scenarios = panda_scenarios(robot)
    tmp = Path(tempfile.mkdtemp(prefix="manip-bench-"))
    fmu = build_fmu(robot, tmp / "panda.fmu", 2, friction_model="stick_slip")
    r = Runner(fmu, logging=False)
    vr = r.vr
    head = [str(ROOT / "build" / "fmu_driver"), *unpack(fmu, tmp / "x"), r.md.guid]
    tail = [str(n), *map(str, r.vr_tau)]
    lim_fmu = build_fmu(limited, tmp / "panda-stops.fmu", 2, friction_model="stick_slip")
    lim_md = Runner(lim_fmu, logging=False)
    lim_head = [str(ROOT / "build" / "fmu_driver"), *unpack(lim_fmu, tmp / "xs"), lim_md.md.guid]
    lim_md.close()

    def driver(amp: tuple[float, ...], *sets: str, stops: bool = False) -> list[str]:
        return [*(lim_head if stops else head), str(stop), str(H), str(TOL), ",".join(map(str, amp)), *tail, *sets]

    rtf = lambda wall: stop / wall  # noqa: E731
    print(f"Panda-7, {stop:g} s, stick-slip friction, sinusoidal torques, h = 1 ms, tolerance {TOL:g}")
    print(f"{'scenario / run':48s} {'wall s':>9s} {'x real time':>12s}")
    cmds = {}
    for sc in scenarios:
        cmds[sc.name] = driver(sc.amp, *scenario_sets(vr, sc))
        cmds[sc.name + " + input derivatives"] = driver(sc.amp, *scenario_sets(vr, sc), "derivatives")
    cmds["open-loop, stops on"] = driver(scenarios[0].amp, *scenario_sets(vr, scenarios[0]), stops=True)
    cmds["floor"] = driver((FLOOR_AMP,) * n, *floor_sets(vr))
    counters = best_in_rounds(cmds)
    for sc in scenarios:
        c, cd = counters[sc.name], counters[sc.name + " + input derivatives"]
        fmpy_wall, events = fmpy_run(r, sc, steps)
        fmpy_d_wall, _ = fmpy_run(r, sc, steps, derivatives=True)
        ref_wall, nfev = reference_run(sc, stop)
        print(f"{sc.name + ': FMU from C (dlopen + FMI 2)':48s} {c['wall']:9.4f} {rtf(c['wall']):12.0f}")
        print(f"{sc.name + ': FMU from C, input derivatives':48s} {cd['wall']:9.4f} {rtf(cd['wall']):12.0f}")
        print(f"{sc.name + ': FMU through FMPy':48s} {fmpy_wall:9.4f} {rtf(fmpy_wall):12.0f}")
        print(f"{sc.name + ': FMU through FMPy, input derivatives':48s} {fmpy_d_wall:9.4f} {rtf(fmpy_d_wall):12.0f}")
        print(f"{sc.name + ': Pinocchio ABA + scipy LSODA':48s} {ref_wall:9.4f} {rtf(ref_wall):12.0f}   (nfev {nfev})")
        for method, label in (("bdf", "CVODE"), ("adams", "CVODE Adams")):
            peer = pin_cvode_run(sc, stop, method)
            if peer is None:
                continue
            print(f"{sc.name + ': Pinocchio ABA (C++) + ' + label:48s} {peer['wall']:9.4f} {rtf(peer['wall']):12.0f}   "
                  f"(steps {peer['steps']:.0f}, rhs {peer['rhs']:.0f}, rhs_jac {peer['rhs_jac']:.0f})")  # fmt: skip
            print(f"{'':4s}FMU from C vs Pinocchio C++ + {label}: {peer['wall'] / c['wall']:.2f}x faster")
        print(
            f"{'':4s}FMU from C vs reference: {ref_wall / c['wall']:.1f}x faster (with input derivatives "
            f"{ref_wall / cd['wall']:.1f}x); FMPy over C: "
            f"{(fmpy_wall - c['wall']) / steps * 1e6:.1f} us per step; friction events {c['events']:.0f} "
            f"(FMPy run: {events})"
        )
    off, on = counters["open-loop"], counters["open-loop, stops on"]
    print(f"{'open-loop: stops off (as above, C)':48s} {off['wall']:9.4f} {rtf(off['wall']):12.0f}")
    print(f"{'open-loop: stops on (C)':48s} {on['wall']:9.4f} {rtf(on['wall']):12.0f}")
    print(
        f"{'':4s}stops on / off: {on['wall'] / off['wall']:.2f}x the wall time; stop events {on['limit_events']:.0f}, "
        f"friction events {on['events']:.0f} (off: {off['events']:.0f}); CVODE steps {on['steps']:.0f} "
        f"(off: {off['steps']:.0f})"
    )
    floor = counters["floor"]
    print(f"{'floor: one CVODE step per step (C)':48s} {floor['wall']:9.4f} {rtf(floor['wall']):12.0f}")
    for name, run in counters.items():
        listed = ", ".join(f"{k} {v:.0f}" for k, v in run.items() if k != "wall")
        print(f"{name}: {listed}; {run['wall'] / steps * 1e6:.1f} us per communication step")
    print(
        "targets: FMU from C >= 300x real time (open-loop), >= 450x (hanging), >= 2x Pinocchio C++ + CVODE; "
        "through FMPy >= 60x real time"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
