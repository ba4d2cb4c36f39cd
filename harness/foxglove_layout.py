"""The Foxglove layout shipped in docs/foxglove-layout.json, made with foxglove-sdk's own layout
types (foxglove.layouts): the 3D panel (the robot's URDF from /robot_description, placed by /tf),
plots of q, q̇, the friction torque τ_f and the stops' reactions τ_limit per joint, the friction events, and
the input torques.

    python -m harness.foxglove_layout [JOINTS] > docs/foxglove-layout.json

Series for joints a log does not have stay empty, so one layout (7 joints: the Panda) serves
every robot up to seven joints; so does the τ_limit plot for an arm without stops (no /joint_limits).
"""

from __future__ import annotations

import json
import sys

import foxglove.layouts as fl

JOINTS = 7


def _plot(title: str, series: list[tuple[str, str]]) -> fl.PlotPanel:
    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(paths=[fl.PlotSeries(value=v, label=lab) for v, lab in series], show_legend=True),
    )


def layout(joints: int = JOINTS) -> fl.Layout:
    js = lambda field: [(f"/joint_states.joints[{i}].{field}", f"joint {i + 1}") for i in range(joints)]  # noqa: E731
    friction = [(f"/joint_friction.tau_friction[{i}]", f"joint {i + 1}") for i in range(joints)]
    stops = [(f"/joint_limits.tau_limit[{i}]", f"joint {i + 1}") for i in range(joints)]
    plots = fl.SplitContainer(
        direction="column",
        items=[
            fl.SplitItem(content=_plot("q [rad | m]", js("position"))),
            fl.SplitItem(content=_plot("q̇ [rad/s | m/s]", js("velocity"))),
            fl.SplitItem(content=_plot("friction τ_f [N·m | N]", friction)),
            fl.SplitItem(content=_plot("stop reaction τ_limit [N·m | N]", stops)),
            fl.SplitItem(content=_plot("applied τ [N·m | N]", js("effort"))),
        ],
    )
    three_d = fl.ThreeDeePanel(title="arm")  # the URDF from /robot_description, placed by /tf
    events = fl.LogPanel(title="friction events", config=fl.LogConfig(topic_to_render="/friction_events"))
    left = fl.SplitContainer(
        direction="column", items=[fl.SplitItem(proportion=3, content=three_d), fl.SplitItem(content=events)]
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row", items=[fl.SplitItem(proportion=3, content=left), fl.SplitItem(proportion=2, content=plots)]
        )
    )


def layout_json(joints: int = JOINTS) -> str:
    return json.dumps(json.loads(layout(joints).to_json()), indent=2, ensure_ascii=False) + "\n"


if __name__ == "__main__":
    sys.stdout.write(layout_json(int(sys.argv[1]) if len(sys.argv) > 1 else JOINTS))
