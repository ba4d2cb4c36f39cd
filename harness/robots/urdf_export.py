"""A URDF that Foxglove's 3D panel can draw, for every robot, with nothing installed.

- Robots given as DH / MDH tables (the presets, DH files) get a generated URDF: the chain itself,
  joint i between link frame i-1 and link frame i, named like the log's /tf frames ("world", the
  link frames, "tool"), with simple geometry: a cylinder between consecutive frame origins and a
  short cylinder along each joint axis.
- URDF robots keep their URDF, but visuals whose meshes Foxglove cannot load (package:// and file
  paths: the package is not installed where the log is opened) become the same primitives, and
  collision meshes are dropped.

The joint model is the core's (fmu_src/core/model.c): A_i(q) = Pre_i Motion_z(q) Post_i, with
  DH  (thesis 2.3/2.4): Pre = Rz(theta) Tz(d),                Post = Tx(a) Rx(alpha)
  MDH (Craig):          Pre = Rx(alpha) Tx(a) Rz(theta) Tz(d),  Post = I
so joint i becomes a URDF joint with origin Pre_i and axis z, followed, where Post_i is not the
identity, by a fixed joint with origin Post_i into link frame i. URDF joints are kept as they are.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np

from .robot import Joint, Robot
from .urdf import matrix_rpy, rpy_matrix

Mat = np.ndarray
RADIUS = 0.02  # m, the links' cylinders; joints are drawn at 1.6 times it
LINK_RGBA = "0.85 0.55 0.2 1"
JOINT_RGBA = "0.2 0.4 0.85 1"
TOOL_RGBA = "0.3 0.75 0.3 1"


def link_frames(robot: Robot) -> list[str]:
    """The /tf child frames of the link frames (a URDF robot's are its joints' child links)."""
    return [j.name or f"link{i + 1}" for i, j in enumerate(robot.joints)]


def _T(R: Mat | None = None, p: tuple[float, ...] | Mat = (0.0, 0.0, 0.0)) -> Mat:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    T[:3, 3] = p
    return T


def _rx(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rz(a: float) -> Mat:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def pre_post(j: Joint) -> tuple[Mat, Mat]:
    """Pre_i and Post_i of a DH or MDH joint (model.c's manip_joint_pre_post)."""
    if j.frame == "dh":
        return _T(_rz(j.theta), (0, 0, j.d)), _T(_rx(j.alpha), (j.a, 0, 0))
    if j.frame == "mdh":
        return _T(_rx(j.alpha), (j.a, 0, 0)) @ _T(_rz(j.theta), (0, 0, j.d)), np.eye(4)
    raise ValueError("pre_post takes DH and MDH joints")


def _num(x: float) -> str:
    return repr(float(x))


def _origin(parent: ET.Element, T: Mat) -> None:
    rpy = matrix_rpy(T[:3, :3])
    ET.SubElement(parent, "origin", xyz=" ".join(map(_num, T[:3, 3])), rpy=" ".join(map(_num, rpy)))


def _visual(link: ET.Element, T: Mat, geometry: tuple[str, dict[str, str]], rgba: str, name: str) -> None:
    v = ET.SubElement(link, "visual", name=name)
    _origin(v, T)
    g = ET.SubElement(v, "geometry")
    ET.SubElement(g, geometry[0], geometry[1])
    m = ET.SubElement(v, "material", name=f"{name}_material")
    ET.SubElement(m, "color", rgba=rgba)


def _z_to(v: Mat) -> Mat:
    """A rotation taking the z axis to the unit vector v (Rodrigues)."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, v)
    s, c = float(np.linalg.norm(axis)), float(v @ z)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def _segment(link: ET.Element, a: Mat, b: Mat, name: str, rgba: str = LINK_RGBA) -> None:
    """A cylinder from point a to point b of the link's frame (nothing where they coincide)."""
    d = np.asarray(b, float) - np.asarray(a, float)
    length = float(np.linalg.norm(d))
    if length < 1e-9:
        return
    T = _T(_z_to(d / length), (np.asarray(a) + np.asarray(b)) / 2)
    _visual(link, T, ("cylinder", {"radius": _num(RADIUS), "length": _num(length)}), rgba, name)


def _axis_marker(link: ET.Element, axis: Mat, name: str) -> None:
    """A short, thick cylinder along a joint's axis, at the link frame's origin."""
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    T = _T(_z_to(a))
    _visual(link, T, ("cylinder", {"radius": _num(1.6 * RADIUS), "length": _num(4 * RADIUS)}), JOINT_RGBA, name)


def _limit(j: Joint) -> dict[str, str]:
    big = 1e6  # URDF needs numbers: an unlimited prismatic joint gets a bound no arm reaches
    lo = j.lower if math.isfinite(j.lower) else -big
    hi = j.upper if math.isfinite(j.upper) else big
    return {"lower": _num(lo), "upper": _num(hi), "effort": "0", "velocity": "0"}


def _pretty(root: ET.Element) -> str:
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def generated_urdf(robot: Robot) -> str:
    """The URDF of a robot of DH / MDH joints (see the module's docstring)."""
    root = ET.Element("robot", name=robot.name)
    frames = link_frames(robot)
    names = robot.joint_names
    links = {"world": ET.SubElement(root, "link", name="world")}
    parent = "world"
    for i, j in enumerate(robot.joints):
        if j.frame not in ("dh", "mdh"):
            raise ValueError(f"{robot.name}: joint {names[i]} is a URDF joint: keep the robot's own URDF")
        pre, post = pre_post(j)
        child = frames[i]
        motion = child if np.allclose(post, np.eye(4)) else f"{child}_motion"
        links[motion] = ET.SubElement(root, "link", name=motion)
        if motion != child:
            links[child] = ET.SubElement(root, "link", name=child)
        kind = j.type if (j.type == "prismatic" or math.isfinite(j.lower) or math.isfinite(j.upper)) else "continuous"
        el = ET.SubElement(root, "joint", name=names[i], type=kind)
        ET.SubElement(el, "parent", link=parent)
        ET.SubElement(el, "child", link=motion)
        _origin(el, pre)
        ET.SubElement(el, "axis", xyz="0 0 1")
        if kind != "continuous":
            ET.SubElement(el, "limit", _limit(j))
        # geometry: parent origin -> the joint (fixed in the parent), the joint -> link frame i (fixed in the
        # motion frame), and the joint's axis
        _segment(links[parent], np.zeros(3), pre[:3, 3], f"{names[i]}_to_joint")
        _axis_marker(links[motion], np.array([0.0, 0.0, 1.0]), f"{names[i]}_axis")
        if motion != child:
            fixed = ET.SubElement(root, "joint", name=f"{names[i]}_frame", type="fixed")
            ET.SubElement(fixed, "parent", link=motion)
            ET.SubElement(fixed, "child", link=child)
            _origin(fixed, post)
            _segment(links[motion], np.zeros(3), post[:3, 3], f"{names[i]}_link")
        parent = child
    _tool(root, links[parent], parent, robot)
    return _pretty(root)


def _tool(root: ET.Element, last: ET.Element, last_name: str, robot: Robot) -> None:
    tool = ET.SubElement(root, "link", name="tool")
    el = ET.SubElement(root, "joint", name="tool_frame", type="fixed")
    ET.SubElement(el, "parent", link=last_name)
    ET.SubElement(el, "child", link="tool")
    _origin(el, _T(rpy_matrix(robot.tool_rpy), robot.tool_xyz))
    _segment(last, np.zeros(3), np.array(robot.tool_xyz), "tool_offset")
    s = _num(2.5 * RADIUS)
    _visual(tool, np.eye(4), ("box", {"size": f"{s} {s} {s}"}), TOOL_RGBA, "tool_box")


def _drawable(filename: str) -> bool:
    return filename.startswith(("http://", "https://"))


def display_urdf(robot: Robot) -> str:
    """The URDF a log carries for Foxglove: generated for DH robots; a URDF robot's own, with
    primitives where its meshes cannot be loaded."""
    if not robot.urdf:
        return generated_urdf(robot)
    root = ET.fromstring(robot.urdf)
    links = {ln.get("name"): ln for ln in root.findall("link")}
    replaced: set[str] = set()
    for name, ln in links.items():
        for tag in ("visual", "collision"):
            for el in ln.findall(tag):
                mesh = el.find("geometry/mesh")
                if mesh is not None and not _drawable(mesh.get("filename", "")):
                    ln.remove(el)
                    replaced.add(str(name))
    if not replaced:
        return robot.urdf
    for j in root.findall("joint"):  # a stick from each parent link's origin to its child joints'
        parent, child = j.find("parent"), j.find("child")
        if parent is None or child is None or parent.get("link") not in replaced:
            continue
        o = j.find("origin")
        xyz = np.array([float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()])
        _segment(links[parent.get("link")], np.zeros(3), xyz, f"{j.get('name')}_stick")
        if j.get("type") in ("revolute", "continuous", "prismatic"):
            ax = j.find("axis")
            axis = np.array([float(v) for v in (ax.get("xyz", "1 0 0") if ax is not None else "1 0 0").split()])
            cl = links.get(child.get("link"))
            if cl is not None and np.linalg.norm(axis) > 0:
                _axis_marker(cl, axis, f"{j.get('name')}_axis")
    return _pretty(root)
