"""Kernel benchmark: ns per call of ID, M, FD (ABA), FD (Cholesky) and the derivatives of ID and FD against
Pinocchio (rnea, crba, aba, computeRNEADerivatives, computeABADerivatives).

Both sides are timed in compiled code, in the same run, on the same models and states:
ours through a C loop (build/libbench_kernels.so) over the model harness.Dynamics built,
Pinocchio's rnea, crba and aba through bench/pin_kernels.cpp, compiled here header-only
against the headers the `pin` wheel ships (cmeel.prefix) and Debian's Eigen (libeigen3-dev).
Pinocchio's Python bindings are timed as well, with their per-call overhead, for reference.
This VM's speed changes for seconds at a time, so each model is timed in ROUNDS alternating rounds (ours,
then Pinocchio's, iters / ROUNDS calls each) and each side keeps its best round.

    python bench/kernels.py [--iters N]
"""

from __future__ import annotations

import argparse
import ctypes as C
import shutil
import site
import subprocess
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from harness import Dynamics  # noqa: E402
from harness.robots.robot import Robot  # noqa: E402
from harness.robots.urdf import load_urdf  # noqa: E402
from tests.conftest import PANDA_LOCK, example_robot_data_dir, random_chain  # noqa: E402
from tests.pin_ref import pin_model_from_dh, pin_model_from_urdf  # noqa: E402

BOOST_DEFS = [
    "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
    "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
    "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
    "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
]


def pin_binary(name: str = "pin_kernels", libs: tuple[str, ...] = ()) -> Path | None:
    """Compile bench/NAME.cpp once (about 2 minutes; linked with libs); None if no compiler or Eigen."""
    exe = ROOT / "build" / "bench" / name
    src = ROOT / "bench" / f"{name}.cpp"
    if exe.exists() and exe.stat().st_mtime > src.stat().st_mtime:
        return exe
    inc = next(
        (
            Path(p) / "cmeel.prefix" / "include"
            for p in site.getsitepackages()
            if (Path(p) / "cmeel.prefix" / "include" / "pinocchio").is_dir()
        ),
        None,
    )
    cxx = shutil.which("g++") or shutil.which("c++")
    if inc is None or cxx is None or not Path("/usr/include/eigen3").is_dir():
        print(
            "note: no C++ compiler, pinocchio headers or /usr/include/eigen3 (apt-get install libeigen3-dev):"
            " Pinocchio is timed from Python only"
        )
        return None
    exe.parent.mkdir(parents=True, exist_ok=True)
    print(f"compiling bench/{name}.cpp against the pin wheel's headers (header-only, -O3) ...", flush=True)
    subprocess.run(
        [
            cxx,
            "-std=c++17",
            "-O3",
            "-DNDEBUG",
            *BOOST_DEFS,
            f"-I{inc}",
            "-I/usr/include/eigen3",
            str(src),
            "-o",
            str(exe),
            *libs,
        ],
        check=True,
    )
    return exe


JOINT_CODES = {
    "JointModelRX": "RX",
    "JointModelRY": "RY",
    "JointModelRZ": "RZ",
    "JointModelPX": "PX",
    "JointModelPY": "PY",
    "JointModelPZ": "PZ",
    "JointModelRevoluteUnaligned": "RU",
    "JointModelPrismaticUnaligned": "PU",
}


def dump_model(model: pin.Model, states: np.ndarray, iters: int) -> str:
    n = model.nv
    lines = [f"{n} {iters} {len(states)}"]
    for i in range(1, model.njoints):
        jm = model.joints[i]
        code = JOINT_CODES[jm.shortname()]
        axis = np.asarray(jm.axis) if code in ("RU", "PU") else np.zeros(3)
        M = model.jointPlacements[i]
        Y = model.inertias[i]
        I = Y.inertia
        vals = [
            *axis,
            *M.rotation.ravel(),
            *M.translation,
            Y.mass,
            *Y.lever,
            I[0, 0],
            I[0, 1],
            I[1, 1],
            I[0, 2],
            I[1, 2],
            I[2, 2],
            model.armature[i - 1],
        ]
        lines.append(f"{model.parents[i]} {code} " + " ".join(repr(float(v)) for v in vals))
    lines.append(" ".join(repr(float(v)) for v in model.gravity.linear))
    for s in states:
        lines.append(" ".join(repr(float(v)) for v in s))
    return "\n".join(lines) + "\n"


def time_python(fn, iters: int) -> float:
    for _ in range(iters // 10):
        fn()
    t0 = time.perf_counter()
    for _ in range(iters):
        fn()
    return (time.perf_counter() - t0) / iters * 1e9


def python_timings(model: pin.Model, s: np.ndarray, iters: int) -> list[float]:
    """Pinocchio's rnea, crba and aba called from Python (binding overhead included)."""
    n, data = model.nv, model.createData()
    q, v, a, t = s[:n], s[n : 2 * n], s[2 * n : 3 * n], s[3 * n :]
    return [
        time_python(partial(pin.rnea, model, data, q, v, a), iters),
        time_python(partial(pin.crba, model, data, q), iters),
        time_python(partial(pin.aba, model, data, q, v, t), iters),
    ]


ROUNDS = 3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iters", type=int, default=200_000, help="calls per kernel (scaled down for large n)")
    args = ap.parse_args()

    lib = C.CDLL(str(ROOT / "build" / "libbench_kernels.so"))
    lib.bench_kernel.restype = C.c_double
    lib.bench_kernel.argtypes = [C.c_void_p, C.c_int, C.POINTER(C.c_double), C.c_int, C.c_int]
    exe = pin_binary()

    rng = np.random.default_rng(1)
    erd = example_robot_data_dir()
    panda = erd / "panda_description" / "urdf" / "panda.urdf"
    ur5 = erd / "ur_description" / "urdf" / "ur5_robot.urdf"
    cases: list[tuple[str, Robot, pin.Model]] = [
        ("Panda-7", load_urdf(panda, lock=PANDA_LOCK), pin_model_from_urdf(str(panda), PANDA_LOCK)),
        ("UR5-6", load_urdf(ur5), pin_model_from_urdf(str(ur5))),
    ]
    for n in (2, 7, 20, 50):
        robot = random_chain(rng, n, frame="mdh", armature=False)
        cases.append((f"chain-{n}", robot, pin_model_from_dh(robot)[0]))

    head = f"{'model':9s} {'kernel':10s} {'ours ns':>9s} {'pin C++ ns':>10s} {'ratio':>6s} {'pin py ns':>10s}"
    print(head)
    print("-" * len(head))
    names = ["ID (rnea)", "M (crba)", "FD (aba)", "FD (chol)", "dID", "dFD"]
    pin_of = [0, 1, 2, 2, 3, 4]  # Pinocchio kernel compared with: rnea, crba, aba, aba, RNEA/ABA derivatives
    overhead = None
    for label, robot, model in cases:
        n = robot.n
        iters = max(2000, args.iters * 7 // max(n, 7))
        states = np.concatenate(
            [
                rng.uniform(-1.5, 1.5, (16, n)),
                rng.uniform(-2, 2, (16, n)),
                rng.uniform(-3, 3, (16, n)),
                rng.uniform(-5, 5, (16, n)),
            ],
            axis=1,
        )
        dyn = Dynamics(robot)
        buf = np.ascontiguousarray(states)
        ptr, per_round = buf.ctypes.data_as(C.POINTER(C.c_double)), iters // ROUNDS
        ours, pinc = [float("inf")] * 6, [float("nan")] * 5
        for _ in range(ROUNDS):
            ours = [min(o, lib.bench_kernel(dyn._m, k, ptr, len(buf), per_round)) for k, o in enumerate(ours)]
            if exe is None:
                continue
            out = subprocess.run(
                [str(exe)], input=dump_model(model, states, per_round), capture_output=True, text=True, check=True
            ).stdout.split()
            pinc = [float(v) if p != p else min(p, float(v)) for p, v in zip(pinc, out[:5], strict=True)]
            # the same model on both sides: tau and qdd of the first state agree
            s = states[0]
            tau0 = dyn.rnea(s[:n], s[n : 2 * n], s[2 * n : 3 * n])
            qdd0 = dyn.aba(s[:n], s[n : 2 * n], s[3 * n :])
            assert abs(np.linalg.norm(tau0) - float(out[5])) < 1e-8 * max(1, float(out[5])), "models differ (tau)"
            assert abs(np.linalg.norm(qdd0) - float(out[6])) < 1e-7 * max(1, float(out[6])), "models differ (qdd)"
        pyt = python_timings(model, states[0], iters // 10)
        if overhead is None:
            overhead = time_python(partial(pin.neutral, model), iters // 10)
        for k in range(6):
            ref = pinc[pin_of[k]]
            ratio = ours[k] / ref if ref == ref else float("nan")
            py = pyt[pin_of[k]] if pin_of[k] < len(pyt) else float("nan")
            print(f"{label:9s} {names[k]:10s} {ours[k]:9.0f} {ref:10.0f} {ratio:6.2f} {py:10.0f}")
    print(f"\nPinocchio Python binding overhead (pin.neutral on Panda): {overhead:.0f} ns per call")
    print("ratio = ours / Pinocchio C++ (header-only, -O3); targets: FD on Panda-7 <= 0.5 x aba, ID <= 0.6 x rnea, "
          "dFD (dqdd/dq, dqdd/dqd, M^-1) <= 0.6 x computeABADerivatives")
    return 0


if __name__ == "__main__":
    sys.exit(main())
