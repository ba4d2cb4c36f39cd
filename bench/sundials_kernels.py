"""Does fmu/sundials_kernels.c pay for itself? The FMU built four ways (its -O3 vector, matrix and LU
operations on and off, against the system's SUNDIALS and the pinned 7.1.1 of tools/sundials.sh), each
run on 10 s of the Panda with stick-slip friction through build/fmu_driver, interleaved, best and
median of 9, and each against the default build (system SUNDIALS, kernels on) in the same run.

    python bench/sundials_kernels.py      (after `make build`; builds the variants in build-bench/)
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from bench.fmu_sim import FRICTION  # noqa: E402
from harness.fmu.build import build_fmu, fmi_headers  # noqa: E402
from harness.fmu.runner import Runner  # noqa: E402
from harness.robots.presets import panda  # noqa: E402

PINNED = ROOT / "build-sundials" / "host" / "install"


def variant(name: str, pinned: bool, kernels: bool) -> Path:
    out = ROOT / "build-bench" / name
    args = ["-DCMAKE_BUILD_TYPE=Release", "-DMANIP_FMU_ONLY=ON", f"-DFMI_HEADERS_DIR={fmi_headers()}",
            f"-DMANIP_SUNDIALS_KERNELS={'ON' if kernels else 'OFF'}"]  # fmt: skip
    if pinned:
        args.append(f"-DSUNDIALS_ROOT={PINNED}")
    subprocess.run(["cmake", "-S", str(ROOT / "fmu_src"), "-B", str(out), *args], check=True, capture_output=True)
    subprocess.run(["cmake", "--build", str(out), "--target", "manip_fmi2", "-j", "2"], check=True, capture_output=True)
    return out / "manip_fmi2.so"


def main() -> None:
    if not (PINNED / "lib" / "libsundials_cvode.a").exists():
        subprocess.run([str(ROOT / "tools" / "sundials.sh"), "build", "host"], check=True)
    libs = {
        "system, kernels on": variant("system-kernels", False, True),
        "system, kernels off": variant("system-nokernels", False, False),
        "pinned 7.1.1, kernels on": variant("pinned-kernels", True, True),
        "pinned 7.1.1, kernels off": variant("pinned-nokernels", True, False),
    }
    robot = panda().without_limits().with_friction(FRICTION)  # as bench/fmu_sim.py: no stops (q0 = 0 hangs)
    tmp = Path(tempfile.mkdtemp(prefix="manip-bench-"))
    fmu = build_fmu(robot, tmp / "panda.fmu", 2, platforms=("x86_64-linux",))
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp / "x")
    r = Runner(fmu, logging=False)
    vr = r.vr
    scenarios = {
        "hanging": ("9.81", (0.0,) * 7, "0.5,6.0,0.5,4.0,0.5,1.5,0.5"),
        "open-loop": ("-9.81", robot.q0, "3.0"),
    }
    print(f"{'scenario':10s} {'build':28s} {'best s':>8s} {'x real time':>12s} {'median s':>9s} {'best/default':>13s}")
    for name, (g, q0, amp) in scenarios.items():
        sets = [f"{vr['gravity[3]']}={g}", *(f"{vr[f'q0[{i + 1}]']}={v}" for i, v in enumerate(q0))]
        walls: dict[str, list[float]] = {k: [] for k in libs}
        for _ in range(9):
            for k, lib in libs.items():
                cmd = [str(ROOT / "build" / "fmu_driver"), str(lib), (tmp / "x" / "resources").as_uri(), r.md.guid,
                       "10", "0.001", "1e-6", amp, "7", *map(str, r.vr_tau), *sets]  # fmt: skip
                out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
                walls[k].append(float(out.split()[1]))
        base = min(walls["system, kernels on"])
        for k, w in walls.items():
            best, median = min(w), statistics.median(w)
            print(f"{name:10s} {k:28s} {best:8.4f} {10 / best:12.0f} {median:9.4f} {best / base:13.2f}")


if __name__ == "__main__":
    main()
