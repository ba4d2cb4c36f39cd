"""`--plot`: q, qd, tau and friction against time, with the stuck intervals shaded."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from .log.load import load


def plot_run(log: str | Path, png: str | Path) -> Path:
    run = load(log)
    t = run.t
    names = run.joint_names
    q, qd = run.array("/joint_states", "q"), run.array("/joint_states", "qd")
    tau = run.array("/input/tau", "tau")
    tf = run.array("/joint_friction", "tau_friction")
    stuck = run.array("/joint_friction", "stuck").astype(bool)
    fig, axes = plt.subplots(4, 1, sharex=True, figsize=(10, 9))
    for ax, data, label in zip(axes, (q, qd, tau, tf), ("q", "qd", "tau", "tau_friction"), strict=True):
        for i in range(data.shape[1]):
            line = ax.plot(t, data[:, i], lw=1, label=names[i] if i < len(names) else f"joint {i + 1}")[0]
            s = stuck[:, i]
            if label == "q" and s.any():
                ax.fill_between(
                    t,
                    0,
                    1,
                    where=s,
                    transform=ax.get_xaxis_transform(),
                    color=line.get_color(),
                    alpha=0.12,
                    step="post",
                )
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1:]:
        for i in range(stuck.shape[1]):
            if stuck[:, i].any():
                ax.fill_between(
                    t,
                    0,
                    1,
                    where=stuck[:, i],
                    transform=ax.get_xaxis_transform(),
                    color=f"C{i}",
                    alpha=0.12,
                    step="post",
                )
    axes[0].legend(loc="upper right", fontsize=8, ncol=min(len(names), 4))
    axes[0].set_title(f"{run.metadata.get('manip', {}).get('robot', '')}: shaded = joint stuck")
    axes[-1].set_xlabel("t [s]")
    fig.tight_layout()
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return png
