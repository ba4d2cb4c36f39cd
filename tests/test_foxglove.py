"""The URDF every log carries for Foxglove's 3D panel: parsed by an independent URDF parser
(Pinocchio's), its link frames must sit where the log's /tf puts them, at any q."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from harness.core import Dynamics
from harness.log.load import load
from harness.robots.presets import preset
from harness.robots.robot import Robot
from harness.robots.urdf_export import display_urdf, link_frames
from harness.simulate import simulate
from tests.conftest import random_chain


def frame_poses_by_urdf(urdf: str, robot: Robot, q: np.ndarray) -> dict[str, pin.SE3]:
    """World poses of every link of the URDF at joint values q (by the robot's joint names)."""
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    qp = pin.neutral(model)
    for name, v in zip(robot.joint_names, q, strict=True):
        jm = model.joints[model.getJointId(name)]
        if jm.nq == 2:  # continuous: (cos, sin)
            qp[jm.idx_q : jm.idx_q + 2] = np.cos(v), np.sin(v)
        else:
            qp[jm.idx_q] = v
    pin.framesForwardKinematics(model, data, qp)
    return {f.name: data.oMf[k] for k, f in enumerate(model.frames) if f.type == pin.BODY}


def quat_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    return pin.Quaternion(w, x, y, z).matrix()


@pytest.mark.parametrize("name", ["rr", "rp", "puma560", "random-dh", "random-mdh"])
def test_generated_urdf_frames_match_the_link_poses_of_tf(name, rng):
    robot = random_chain(rng, 6, frame=name.split("-")[1]) if name.startswith("random") else preset(name)
    urdf = display_urdf(robot)
    dyn = Dynamics(robot)
    frames = [*link_frames(robot), "tool"]
    for _ in range(5):
        q = rng.uniform(-2, 2, robot.n)
        poses = dyn.link_poses(q)  # what /tf logs: x y z qw qx qy qz of the link frames and the tool
        by_urdf = frame_poses_by_urdf(urdf, robot, q)
        for f, p in zip(frames, poses, strict=True):
            np.testing.assert_allclose(by_urdf[f].translation, p[:3], atol=1e-12, err_msg=f)
            np.testing.assert_allclose(by_urdf[f].rotation, quat_matrix(*p[3:]), atol=1e-12, err_msg=f)


def test_every_link_frame_has_geometry_and_no_mesh(rng):
    for robot in (preset("rr"), preset("puma560"), preset("panda"), random_chain(rng, 4)):
        root = ET.fromstring(display_urdf(robot))
        assert root.find(".//mesh") is None, robot.name
        shapes = root.findall(".//visual/geometry/*")
        axes = [v for v in root.iter("visual") if v.get("name", "").endswith("_axis")]
        sticks = [v for v in root.iter("visual") if not v.get("name", "").endswith("_axis")]
        assert len(axes) >= robot.n and len(sticks) >= 2, robot.name  # every joint drawn (a URDF may lock more)
        assert {s.tag for s in shapes} <= {"cylinder", "box", "sphere"}


def test_the_panda_keeps_its_kinematics_with_primitive_visuals():
    robot = preset("panda")
    urdf = display_urdf(robot)
    orig, shown = pin.buildModelFromXML(robot.urdf), pin.buildModelFromXML(urdf)
    assert [f.name for f in orig.frames] == [f.name for f in shown.frames]
    q = pin.randomConfiguration(orig)
    a, b = orig.createData(), shown.createData()
    pin.framesForwardKinematics(orig, a, q)
    pin.framesForwardKinematics(shown, b, q)
    for k in range(len(orig.frames)):
        assert a.oMf[k].isApprox(b.oMf[k], 1e-14)


def test_the_demo_log_carries_a_urdf_with_geometry_named_like_tf(tmp_path):
    out = tmp_path / "rr.mcap"
    simulate("rr", 0.2, 1e-3, "zero", out, quiet=True)
    run = load(out)
    urdf = run.attachments["robot.urdf"].decode()
    root = ET.fromstring(urdf)
    links = {ln.get("name") for ln in root.findall("link")}
    tf_children = {c.rsplit(".", 1)[0] for c in run.frames["/tf"].columns}
    assert tf_children <= links and "world" in links
    assert root.findall(".//visual/geometry/cylinder")


def test_the_shipped_layout_is_the_generated_one_and_plots_fields_a_log_has(tmp_path):
    import json
    import re
    from pathlib import Path

    from harness.foxglove_layout import layout_json

    shipped = Path(__file__).resolve().parents[1] / "docs" / "foxglove-layout.json"
    regenerate = "python -m harness.foxglove_layout > docs/foxglove-layout.json"
    assert shipped.read_text() == layout_json(), regenerate
    doc = json.loads(shipped.read_text())
    panels = []

    def walk(c):  # type: ignore[no-untyped-def]
        if c.get("type") == "panel":
            panels.append(c)
        for it in c.get("items", []):
            walk(it["content"])

    walk(doc["content"])
    assert {p["panelType"] for p in panels} == {"ThreeDee", "Plot", "Log"}
    out = tmp_path / "panda.mcap"
    simulate("panda", 0.1, 1e-3, "sine:1", out, quiet=True)
    run = load(out)
    paths = [s["value"] for p in panels if p["panelType"] == "Plot" for s in p["config"]["paths"]]
    assert len(paths) == 5 * 7
    columns = {"position": "q", "velocity": "qd", "effort": "tau"}
    for path in paths:
        m = re.fullmatch(r"(/[a-z_]+)\.(?:joints\[(\d)\]\.([a-z]+)|([a-z_]+)\[(\d)\])", path)
        assert m, path
        topic = m.group(1)
        col = f"{columns[m.group(3)]}[{int(m.group(2)) + 1}]" if m.group(3) else f"{m.group(4)}[{int(m.group(5)) + 1}]"
        assert col in run.frames[topic].columns, path
    log_panel = next(p for p in panels if p["panelType"] == "Log")
    assert log_panel["config"]["topicToRender"] == "/friction_events"
