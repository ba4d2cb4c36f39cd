"""The FMU of this checkout against the FMU of an earlier revision, on bench/fmu_sim.py's motions, in one run.

A real-time factor on this VM moves by up to 3x from day to day, so a target set as "N x real time" on one
day cannot be checked on another. This script builds the Panda FMU of an earlier revision REV (its own C
sources, its own `manip build`, the same SUNDIALS as build/) beside this checkout's, and times both under
the same C master (build/fmu_driver) in ROUNDS alternating rounds, each keeping its best: the speedup is
measured within the same minutes.

    python bench/fmu_against.py [--rev REV] [--stop 10] [--rounds 8] [--instructions]

On days when the VM's speed moves within seconds, the wall-time ratios scatter (from 1.3x to 1.9x for the same
two binaries); --instructions adds each run's instruction count under valgrind's callgrind, which does not
move, and their ratio.

REV defaults to BASELINE, the revision the Co-Simulation's real-time targets of the analytic-Jacobian
issue were stated against (the last one whose CVODE built its Jacobian from difference quotients). It must
have `bench/fmu_sim.py`'s friction and `build_fmu(..., platforms=...)`, as every revision from it on has.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from fmpy import read_model_description

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench.fmu_sim import (  # noqa: E402
    FLOOR_AMP,
    FRICTION,
    TOL,
    H,
    best_in_rounds,
    floor_sets,
    panda_scenarios,
    scenario_sets,
    unpack,
)
from harness.fmu.build import build_fmu  # noqa: E402
from harness.robots.presets import panda  # noqa: E402

BASELINE = "bfb5a97"

# Run inside the earlier revision's tree, with its harness first on sys.path: its own `manip build`.
PACKAGE = """
import sys
sys.path.insert(0, sys.argv[1])
import harness
from harness.fmu.build import build_fmu
from harness.robots.presets import panda
from harness.robots.robot import Friction
assert harness.__file__.startswith(sys.argv[1]), harness.__file__
v, c, s, sv, smooth = map(float, sys.argv[3:8])
robot = panda().with_friction(Friction(viscous=v, coulomb=c, static=s, stribeck_velocity=sv,
                                       smooth_velocity=smooth)).without_limits()
build_fmu(robot, sys.argv[2], 2, friction_model="stick_slip", platforms=("x86_64-linux",))
"""


def run(cmd: list[str], what: str, cwd: Path | None = None, env: dict[str, str] | None = None) -> None:
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=env)
    if p.returncode:
        sys.exit(f"fmu_against: {what} failed (exit {p.returncode}):\n{p.stdout[-2000:]}{p.stderr[-2000:]}")


def cmake_cache(key: str) -> str:
    """A value from build/CMakeCache.txt (`make build` configured it)."""
    for line in (ROOT / "build" / "CMakeCache.txt").read_text().splitlines():
        if line.startswith(key + ":"):
            return line.split("=", 1)[1]
    return ""


def revision_fmu(rev: str, work: Path) -> Path:
    """The Panda FMU of revision REV: its tree from `git archive`, its C library, its own packaging."""
    tree = work / "tree"
    tree.mkdir()
    archive = work / "tree.tar"
    run(["git", "-C", str(ROOT), "archive", "--format=tar", "-o", str(archive), rev], f"git archive {rev}")
    with tarfile.open(archive) as t:
        t.extractall(tree, filter="data")
    build = tree / "build"
    run(["cmake", "-S", str(tree / "fmu_src"), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
         f"-DFMI_HEADERS_DIR={cmake_cache('FMI_HEADERS_DIR')}", f"-DSUNDIALS_ROOT={cmake_cache('SUNDIALS_ROOT')}"],
        f"configuring {rev}'s fmu_src")  # fmt: skip
    run(
        ["cmake", "--build", str(build), "-j", "2", "--target", "manipcore", "manip_fmi2"],
        f"building {rev}'s manipcore and manip_fmi2",
    )
    fmu = work / "panda.fmu"
    fr = FRICTION
    args = [fr.viscous, fr.coulomb, fr.static, fr.stribeck_velocity, fr.smooth_velocity]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    run([sys.executable, "-c", PACKAGE, str(tree), str(fmu), *map(repr, args)], f"packaging {rev}'s FMU",
        cwd=tree, env=env)  # fmt: skip
    return fmu


def instructions(cmd: list[str]) -> int:
    """The instructions one fmu_driver run executes, counted by valgrind's callgrind (deterministic)."""
    p = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *cmd], capture_output=True,
                       text=True)  # fmt: skip
    found = re.search(r"Collected : (\d+)", p.stderr)
    if p.returncode or not found:
        sys.exit(f"fmu_against: callgrind failed (exit {p.returncode}): {p.stderr[-2000:]}")
    return int(found.group(1))


class Driven:
    """One FMU under build/fmu_driver: its binary, resources, GUID and value references."""

    def __init__(self, fmu: Path, dest: Path) -> None:
        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.head = [str(ROOT / "build" / "fmu_driver"), *unpack(fmu, dest), md.guid]
        n = sum(1 for name in self.vr if name.startswith("tau["))
        self.tail = [str(n), *(str(self.vr[f"tau[{i + 1}]"]) for i in range(n))]

    def command(self, stop: float, amp: tuple[float, ...], sets: list[str]) -> list[str]:
        return [*self.head, str(stop), str(H), str(TOL), ",".join(map(str, amp)), *self.tail, *sets]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rev", default=BASELINE, help=f"the earlier revision (default {BASELINE})")
    ap.add_argument("--stop", type=float, default=10.0, help="simulated seconds per run")
    ap.add_argument("--rounds", type=int, default=8, help="alternating rounds (each side keeps its best)")
    ap.add_argument("--instructions", action="store_true", help="also count each run's instructions (callgrind)")
    args = ap.parse_args()
    if args.stop <= 0 or args.rounds < 1:
        ap.error("--stop must be > 0 and --rounds >= 1")
    if not (ROOT / "build" / "fmu_driver").exists():
        sys.exit("fmu_against: build/fmu_driver not found: run `make build`")
    rev = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", f"{args.rev}^{{commit}}"],
                         capture_output=True, text=True)  # fmt: skip
    if rev.returncode:
        sys.exit(f"fmu_against: {args.rev!r} is not a revision of this repository ({rev.stderr.strip()})")
    head = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"], capture_output=True,
                          text=True).stdout.strip()  # fmt: skip
    robot = panda().with_friction(FRICTION).without_limits()
    with tempfile.TemporaryDirectory(prefix="manip-against-") as tmp:
        work = Path(tmp)
        (work / "rev").mkdir()
        sides = {
            rev.stdout.strip(): Driven(revision_fmu(args.rev, work / "rev"), work / "rev" / "x"),
            head: Driven(build_fmu(robot, work / "head.fmu", 2, friction_model="stick_slip",
                                   platforms=("x86_64-linux",)), work / "x"),
        }  # fmt: skip
        motions = [(sc.name, sc.amp, sc) for sc in panda_scenarios(robot)]
        motions.append(("floor", (FLOOR_AMP,) * robot.n, None))
        print(
            f"Panda-7, {args.stop:g} s, h = {H:g} s, tolerance {TOL:g}; {args.rounds} alternating rounds, best of each"
        )
        print(
            f"{'motion':10s} {'revision':>14s} {'wall s':>9s} {'x real time':>12s} {'CVODE steps':>12s} {'all rhs':>8s}"
        )
        for name, amp, sc in motions:
            cmds = {
                label: d.command(args.stop, amp, floor_sets(d.vr) if sc is None else scenario_sets(d.vr, sc))
                for label, d in sides.items()
            }
            best = best_in_rounds(cmds, args.rounds)
            for label, r in best.items():
                print(f"{name:10s} {label:>14s} {r['wall']:9.4f} {args.stop / r['wall']:12.0f} {r['steps']:12.0f} "
                      f"{r['rhs'] + r.get('rhs_jac', 0):8.0f}")  # fmt: skip
            old, new = (best[k]["wall"] for k in sides)
            print(f"{'':10s} {head} is {old / new:.2f}x as fast as {rev.stdout.strip()}")
            if args.instructions:
                old, new = (instructions(cmds[k]) for k in sides)
                print(f"{'':10s} instructions {old / 1e6:.1f}M and {new / 1e6:.1f}M: {old / new:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
