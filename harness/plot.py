"""`--plot`: q, q̇, the input torque and the friction torque against time, and below them one row
per joint showing when it is stuck (a band in the joint's colour). Where the arm has stops, the times a
joint rests on one are shaded on the q panel in its colour and hatched in its row, and the stops'
reactions get a panel. Units on every axis: rad, rad/s and N·m for revolute joints, m, m/s and N for
prismatic ones. The input panel is left out where the input is zero throughout."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from .log.load import Run, load

matplotlib.rcParams["svg.hashsalt"] = "manip-dynamics"  # the SVG's ids fixed: the same log, the same file

UNITS = {"revolute": ("rad", "rad/s", "N·m"), "prismatic": ("m", "m/s", "N")}


def _unit(types: list[str], k: int) -> str:
    """The axis unit: one for all joints, or both where revolute and prismatic joints mix."""
    found = sorted({UNITS[t][k] for t in types}, key=lambda u: [UNITS["revolute"][k], UNITS["prismatic"][k]].index(u))
    return " | ".join(found)


def _intervals(t: np.ndarray, on: np.ndarray) -> list[tuple[float, float]]:
    """(start, width) of the runs of True in ``on`` over the samples t (each held until the next)."""
    if not on.any():
        return []
    edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    t_end = np.append(t[1:], t[-1])
    return [(float(t[a]), float(t_end[b - 1] - t[a])) for a, b in zip(starts, stops, strict=True)]


def plot_run(log: str | Path, png: str | Path) -> Path:
    fig = figure(load(log))
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    # an SVG without a date, so that the same log gives the same file (docs/images/demo.svg)
    fig.savefig(png, dpi=110, **({"metadata": {"Date": None}} if png.suffix == ".svg" else {}))
    plt.close(fig)
    return png


def figure(run: Run) -> Figure:
    meta = run.metadata.get("manip", {})
    t = run.t
    names = run.joint_names
    n = len(names)
    types = json.loads(meta.get("joint_types", "null")) or ["revolute"] * n
    q, qd = run.array("/joint_states", "q"), run.array("/joint_states", "qd")
    tau = run.array("/input/tau", "tau")
    tf = run.array("/joint_friction", "tau_friction")
    stuck = run.array("/joint_friction", "stuck").astype(bool)
    limits = "/joint_limits" in run.frames
    at_limit = run.array("/joint_limits", "at_limit") != 0 if limits else np.zeros_like(stuck)
    panels = [(q, "q", 0), (qd, "q̇", 1)]
    if np.any(tau != 0):
        panels.append((tau, "input τ", 2))
    panels.append((tf, "friction τ_f", 2))
    if at_limit.any():
        panels.append((run.array("/joint_limits", "tau_limit"), "stop reaction τ_limit", 2))
    heights = [3] * len(panels) + [0.35 * n + 0.6]
    fig, axes = plt.subplots(
        len(panels) + 1, 1, sharex=True, figsize=(10, 2.3 * len(panels) + 0.5 * n + 1), height_ratios=heights
    )
    for ax, (data, label, k) in zip(axes, panels, strict=False):
        for i in range(data.shape[1]):
            ax.plot(t, data[:, i], lw=1, color=f"C{i}", label=f"{names[i]} [{UNITS[types[i]][k]}]")
        ax.set_ylabel(f"{label} [{_unit(types, k)}]")
        ax.grid(alpha=0.3)
    for i in range(n):  # on a stop: shaded on the q panel
        for start, width in _intervals(t, at_limit[:, i]):
            axes[0].axvspan(start, start + width, color=f"C{i}", alpha=0.12, lw=0)
    band = axes[-1]
    for i in range(n):
        band.broken_barh(_intervals(t, stuck[:, i]), (n - 1 - i + 0.15, 0.7), color=f"C{i}", alpha=0.8)
    for i in range(n) if limits else ():  # after the stuck bands: one collection per joint each
        band.broken_barh(_intervals(t, at_limit[:, i]), (n - 1 - i + 0.15, 0.7), facecolor="none",
                         edgecolor=f"C{i}", hatch="////", lw=0.8)  # fmt: skip
    band.set_yticks([n - 1 - i + 0.5 for i in range(n)], names, fontsize=8)
    band.set_ylim(0, n)
    band.set_ylabel("stuck | on a stop (hatched)" if limits else "stuck")
    band.grid(alpha=0.3, axis="x")
    band.set_xlabel("t [s]")
    band.set_xlim(t[0], t[-1])
    axes[0].legend(loc="upper right", fontsize=8, ncol=min(n, 4))
    what = "stuck by friction or on a stop (shaded)" if limits else "stuck by friction"
    axes[0].set_title(f"{meta.get('robot', '')}: joint states, torques, and when each joint is {what}")
    fig.tight_layout()
    return fig


def replay_figure(run: Run, quantity: str = "q") -> Figure:
    """A replay's log: per joint, the recorded and the replayed q (forward replay) or effort and the
    estimated τ (inverse replay, where the log has efforts; else its smoothed q against the recorded),
    and below each the difference, on the replay's time grid."""
    meta = run.metadata.get("manip", {})
    names = run.joint_names
    n = len(names)
    types = json.loads(meta.get("joint_types", "null")) or ["revolute"] * n
    t = run.t
    rec = run.frames["/recorded/joint_states"]
    t_rec = rec.index.to_numpy()
    key, k_unit = ("q", 0) if quantity == "q" else ("tau", 2)
    ours = run.array("/joint_states", key)
    theirs = run.array("/recorded/joint_states", key)
    if quantity == "tau" and np.isnan(theirs).all():  # positions only: the smoothed q against the recorded
        key, k_unit, ours, theirs = "q", 0, run.array("/joint_states", "q"), run.array("/recorded/joint_states", "q")
    label = {"q": "q", "tau": "τ"}[key]
    fig, axes = plt.subplots(2 * n, 1, sharex=True, figsize=(10, 2.6 * n + 1), height_ratios=[3, 1.4] * n)
    for i in range(n):
        unit = UNITS[types[i]][k_unit]
        top, bottom = axes[2 * i], axes[2 * i + 1]
        top.plot(t_rec, theirs[:, i], lw=1.6, color="0.6", label="recorded")
        top.plot(t, ours[:, i], lw=1, color=f"C{i}", label="replayed" if quantity == "q" else "inverse dynamics")
        top.set_ylabel(f"{names[i]}\n{label} [{unit}]", fontsize=8)
        top.grid(alpha=0.3)
        err = ours[:, i] - np.interp(t, t_rec, theirs[:, i])
        bottom.plot(t, err, lw=1, color=f"C{i}")
        bottom.set_ylabel(f"error [{unit}]", fontsize=8)
        bottom.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(t[0], t[-1])
    what = "inverse dynamics" if meta.get("kind") == "inverse replay" else "replay"
    source = run.metadata.get("manip.replay", {}).get("log") or meta.get("log") or run.path.name
    axes[0].set_title(f"{meta.get('robot', '')}: {what} of {Path(source).name}")
    fig.tight_layout()
    return fig


def plot_replay(log: str | Path, png: str | Path, quantity: str = "q") -> Path:
    fig = replay_figure(load(log), quantity)
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png
