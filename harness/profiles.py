"""Input profiles: the torques a run applies, as tau(t, q, qd) held over each step.

    zero                      tau = 0
    constant:V[,V...]         constant torques (one value for every joint, or one per joint)
    step:T:V[,V...]           0 before T, V after
    sine:A[,A...][:F[:P]]     A sin(2 pi F t + P), F in Hz (default 0.5), P in rad (default 0)
    chirp:A[,A...]:F0:F1[:T]  A sin(phase), frequency swept linearly from F0 to F1 Hz over T s
    csv:PATH | PATH.csv       columns time, tau[1]..tau[n] (or tau1..taun): held from each row on
    pd:Q[,Q...][:KP[:KD]]     gravity-compensated PD to joint target Q: G(q) + KP (Q - q) - KD qd
    ct[:A[:F[:KP[:KD]]]]      computed torque on q_d(t) = q0 + A (1 - cos(2 pi F t)):
                              M(q)(qdd_d + KP e + KD e') + V(q, qd) + G(q)

The controllers (pd, ct) run in the harness at the communication step, as a second
co-simulation participant, with the core's M, V and G.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .core import Dynamics

Profile = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


class ProfileError(ValueError):
    pass


def _values(text: str, n: int, what: str) -> np.ndarray:
    try:
        vals = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise ProfileError(f"{what}: expected numbers, got {text!r}") from None
    if not np.all(np.isfinite(vals)):
        raise ProfileError(f"{what}: {text!r}: the values must be finite")
    if vals.size == 1:
        return np.full(n, vals[0])
    if vals.size != n:
        raise ProfileError(f"{what}: {vals.size} values for {n} joints")
    return vals


def _float(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise ProfileError(f"{what}: expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise ProfileError(f"{what}: {text!r} must be a finite number")
    return v


def parse(spec: str, model: Callable[[], Dynamics], q0: np.ndarray, stop_time: float) -> Profile:
    """The profile ``spec`` for a robot starting at q0; ``model()`` gives the core model, asked for only by
    the controllers (pd, ct)."""
    n = len(q0)
    kind, _, rest = spec.partition(":")
    args = rest.split(":") if rest else []
    if spec.endswith(".csv") and kind != "csv":
        kind, args = "csv", [spec]
    if kind == "zero":
        zero = np.zeros(n)
        return lambda t, q, qd: zero
    if kind == "constant":
        v = _values(args[0] if args else "0", n, "constant")
        return lambda t, q, qd: v
    if kind == "step":
        if len(args) != 2:
            raise ProfileError("step needs step:T:VALUES")
        t_step, v = _float(args[0], "step time"), _values(args[1], n, "step")
        zero = np.zeros(n)
        return lambda t, q, qd: v if t >= t_step else zero
    if kind == "sine":
        if not args:
            raise ProfileError("sine needs sine:AMPLITUDE[:FREQUENCY[:PHASE]]")
        a = _values(args[0], n, "sine amplitude")
        f = _float(args[1], "sine frequency") if len(args) > 1 else 0.5
        p = _float(args[2], "sine phase") if len(args) > 2 else 0.0
        return lambda t, q, qd: a * math.sin(2 * math.pi * f * t + p)
    if kind == "chirp":
        if len(args) < 3:
            raise ProfileError("chirp needs chirp:AMPLITUDE:F0:F1[:T]")
        a = _values(args[0], n, "chirp amplitude")
        f0, f1 = _float(args[1], "chirp f0"), _float(args[2], "chirp f1")
        T = _float(args[3], "chirp duration") if len(args) > 3 else stop_time
        k = (f1 - f0) / T
        return lambda t, q, qd: a * math.sin(2 * math.pi * (f0 * t + 0.5 * k * t * t))
    if kind == "csv":
        return _csv_profile(Path(":".join(args)), n)
    if kind == "pd":
        if not args:
            raise ProfileError("pd needs pd:TARGET[:KP[:KD]]")
        target = _values(args[0], n, "pd target")
        kp = _float(args[1], "kp") if len(args) > 1 else 100.0
        kd = _float(args[2], "kd") if len(args) > 2 else 2.0 * math.sqrt(kp)
        dyn = model()
        return lambda t, q, qd: dyn.gravity(q) + kp * (target - q) - kd * qd
    if kind == "ct":
        amp = _values(args[0], n, "ct amplitude") if args else np.full(n, 0.3)
        f = _float(args[1], "ct frequency") if len(args) > 1 else 0.25
        kp = _float(args[2], "kp") if len(args) > 2 else 400.0
        kd = _float(args[3], "kd") if len(args) > 3 else 2.0 * math.sqrt(kp)
        traj = trajectory(q0, amp, f)
        dyn = model()

        def ct(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            qdes, qd_des, qdd_des = traj(t)
            a = qdd_des + kp * (qdes - q) + kd * (qd_des - qd)
            return dyn.mass_matrix(q) @ a + dyn.coriolis(q, qd) + dyn.gravity(q)

        return ct
    raise ProfileError(f"unknown input profile {spec!r}; see `manip simulate --help`")


def trajectory(q0: np.ndarray, amp: np.ndarray, f: float) -> Callable[[float], tuple[np.ndarray, ...]]:
    """q_d = q0 + A (1 - cos w t): starts at rest at q0, smooth, with its derivatives."""
    w = 2 * math.pi * f

    def traj(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c, s = math.cos(w * t), math.sin(w * t)
        return q0 + amp * (1 - c), amp * w * s, amp * w * w * c

    return traj


def _csv_profile(path: Path, n: int) -> Profile:
    if not path.exists():
        raise ProfileError(f"input CSV {path} does not exist")
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if not header:
            raise ProfileError(f"{path}: empty CSV")
        cols = [h.strip() for h in header]
        if cols[0] not in ("time", "t"):
            raise ProfileError(f"{path}: the first column must be 'time', got {cols[0]!r}")
        want = [[f"tau[{i + 1}]", f"tau{i + 1}"] for i in range(n)]
        idx = []
        for names in want:
            hit = [cols.index(c) for c in names if c in cols]
            if not hit:
                raise ProfileError(f"{path}: no column {names[0]} (or {names[1]})")
            idx.append(hit[0])
        rows = []
        for k, row in enumerate(reader, start=2):
            try:
                rows.append([float(row[0]), *(float(row[i]) for i in idx)])
            except (ValueError, IndexError):
                raise ProfileError(f"{path}:{k}: not a row of numbers") from None
    data = np.array(rows)
    if data.size == 0:
        raise ProfileError(f"{path}: no data rows")
    if np.any(np.diff(data[:, 0]) < 0):
        raise ProfileError(f"{path}: time goes backwards")
    times, values = data[:, 0], data[:, 1:]

    def held(t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        k = int(np.searchsorted(times, t, side="right")) - 1
        return values[max(k, 0)] if k >= 0 else np.zeros(n)

    return held
