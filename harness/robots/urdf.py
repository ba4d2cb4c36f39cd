"""URDF -> Robot: the serial chain from the root link to a tip link.

- fixed joints are merged (their links' inertias lumped into the moving link);
- continuous joints are revolute;
- ``<dynamics damping friction>`` become viscous and Coulomb (= static) friction;
- ``tip`` picks the chain on a branched tree; ``lock`` freezes joints at a value;
- floating and planar joints, and mimic joints, are refused.
The XML is read with defusedxml (no DTD, entity or external reference is expanded), and the file is
untrusted: sizes are bounded, every number is checked, and a malformed tree (unknown links, a link with
two parents, cycles, several roots) gets a URDFError that names what is wrong.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import defusedxml.ElementTree as SafeET
import numpy as np
from defusedxml import DefusedXmlException
from numpy.typing import NDArray

from .robot import Friction, Joint, Link, Robot

Mat = NDArray[np.float64]


class URDFError(ValueError):
    pass


MAX_URDF_BYTES = 64 << 20  # the Panda's is 30 kB: anything near this is not a robot description
MAX_DEPTH = 900  # links from the root (the tree is walked recursively)


def _number(text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise URDFError(f"{what}: {text!r} is not a number") from None
    if not math.isfinite(v):
        raise URDFError(f"{what}: {text!r} is not a finite number")
    return v


def _floats(text: str | None, n: int, default: float = 0.0, what: str = "value") -> tuple[float, ...]:
    if text is None:
        return (default,) * n
    parts = text.split()
    if len(parts) != n:
        raise URDFError(f"{what}: expected {n} numbers, got {text[:80]!r}")
    return tuple(_number(v, what) for v in parts)


def _attr(el: ET.Element, key: str, default: float, what: str) -> float:
    text = el.get(key)
    return default if text is None else _number(text, f"{what} {key}")


def rpy_matrix(rpy: tuple[float, ...]) -> Mat:
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def matrix_rpy(R: Mat) -> tuple[float, float, float]:
    """Inverse of rpy_matrix (R = Rz(y) Ry(p) Rx(r))."""
    p = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if abs(math.cos(p)) < 1e-12:
        return (math.atan2(-R[1, 2], R[1, 1]), p, 0.0)
    return (math.atan2(R[2, 1], R[2, 2]), p, math.atan2(R[1, 0], R[0, 0]))


def _tf(xyz: tuple[float, ...], rpy: tuple[float, ...]) -> Mat:
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rpy)
    T[:3, 3] = xyz
    return T


def _origin(el: ET.Element | None, what: str = "origin") -> Mat:
    if el is None:
        return np.eye(4)
    o = el.find("origin")
    if o is None:
        return np.eye(4)
    return _tf(
        _floats(o.get("xyz"), 3, what=f"{what} <origin xyz>"), _floats(o.get("rpy"), 3, what=f"{what} <origin rpy>")
    )


def _motion(jtype: str, axis: Mat, value: float) -> Mat:
    """Joint motion at a locked value: rotation about / translation along axis."""
    T = np.eye(4)
    if jtype == "prismatic":
        T[:3, 3] = axis * value
    else:
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        T[:3, :3] = np.eye(3) + math.sin(value) * k + (1 - math.cos(value)) * (k @ k)
    return T


@dataclass
class _Body:
    """Mass, first moment and second moment (about the origin) in some frame."""

    m: float = 0.0
    h: Mat | None = None  # m * com
    S: Mat | None = None  # int r r^T dm

    def add(self, mass: float, com: Mat, Ic: Mat, T: Mat) -> None:
        """Add a rigid body (inertia Ic about its COM, in its frame) placed at T."""
        R, p = T[:3, :3], T[:3, 3]
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is refused in link()
            c = R @ com + p
            I = R @ Ic @ R.T
            Sc = 0.5 * np.trace(I) * np.eye(3) - I  # second moment about the COM
            self.m += mass
            self.h = (self.h if self.h is not None else np.zeros(3)) + mass * c
            self.S = (self.S if self.S is not None else np.zeros((3, 3))) + Sc + mass * np.outer(c, c)

    def link(self, name: str) -> Link:
        if self.m <= 0.0 or self.h is None or self.S is None:
            return Link(mass=self.m, name=name)
        with np.errstate(over="ignore", invalid="ignore"):
            c = self.h / self.m
            Sc = self.S - self.m * np.outer(c, c)
            I = np.trace(Sc) * np.eye(3) - Sc
        if not (np.all(np.isfinite(I)) and np.all(np.isfinite(c)) and math.isfinite(self.m)):
            raise URDFError(f"link {name!r}: its lumped mass and inertia overflow (numbers near 1e308?)")
        return Link(
            mass=float(self.m),
            com=(float(c[0]), float(c[1]), float(c[2])),
            inertia=tuple(float(x) for x in (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])),  # type: ignore[arg-type]
            name=name,
        )


def _inertial(link_el: ET.Element) -> tuple[float, Mat, Mat]:
    """mass, inertia about the COM (inertial axes), inertial frame in the link frame."""
    iel = link_el.find("inertial")
    if iel is None:
        return 0.0, np.zeros((3, 3)), np.eye(4)
    what = f"link {link_el.get('name')!r}"
    mel = iel.find("mass")
    mass = _attr(mel, "value", 0.0, f"{what} <mass>") if mel is not None else 0.0
    if mass < 0.0:
        raise URDFError(f"{what} <mass value>: {mass} is negative")
    i_el = iel.find("inertia")
    keys = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
    v = {k: _attr(i_el, k, 0.0, f"{what} <inertia>") if i_el is not None else 0.0 for k in keys}
    Ic = np.array([[v["ixx"], v["ixy"], v["ixz"]], [v["ixy"], v["iyy"], v["iyz"]], [v["ixz"], v["iyz"], v["izz"]]])
    return mass, Ic, _origin(iel, f"{what} <inertial>")


def _axis(j: ET.Element) -> Mat:
    el = j.find("axis")
    what = f"joint {j.get('name')!r} <axis xyz>"
    axis = np.array(_floats(el.get("xyz"), 3, what=what)) if el is not None else np.array([1.0, 0.0, 0.0])
    scale = float(np.max(np.abs(axis)))  # first to the largest component: 1e308 does not overflow the norm
    if scale == 0.0:
        raise URDFError(f"joint {j.get('name')!r} has a zero axis")
    axis = axis / scale
    return axis / float(np.linalg.norm(axis))


def _limit(lim: ET.Element | None, key: str, default: float, what: str) -> float:
    """A joint limit: finite where given (the URDF spec's lower and upper are numbers)."""
    return default if lim is None else _attr(lim, key, default, f"{what} <limit>")


def _child(j: ET.Element) -> str:
    el = j.find("child")
    return el.get("link", "") if el is not None else ""


def load_urdf(
    source: str | Path,
    tip: str | None = None,
    lock: dict[str, float] | None = None,
    name: str | None = None,
) -> Robot:
    """Read a URDF file (or URDF text) into a Robot: the chain from the root link to ``tip``."""
    is_text = str(source).lstrip().startswith("<")
    if is_text:
        text = str(source)
    else:
        size = Path(source).stat().st_size
        if size > MAX_URDF_BYTES:
            raise URDFError(f"{source}: {size} bytes: a URDF larger than {MAX_URDF_BYTES >> 20} MB is refused")
        text = Path(source).read_text(errors="replace")
    if len(text) > MAX_URDF_BYTES:
        raise URDFError(f"URDF text of {len(text)} characters: larger than {MAX_URDF_BYTES >> 20} MB is refused")
    try:
        root = SafeET.fromstring(text, forbid_dtd=True)
    except ET.ParseError as e:
        raise URDFError(f"URDF is not valid XML: {e}") from None
    except DefusedXmlException as e:
        raise URDFError(f"URDF refused: {e} (DTDs, entities and external references are not read)") from None
    if root.tag != "robot":
        raise URDFError(f"the XML's root element is <{root.tag}>, not <robot>")
    lock = dict(lock or {})
    links: dict[str, ET.Element] = {}
    for el in root.findall("link"):
        ln = el.get("name")
        if not ln:
            raise URDFError("a <link> has no name")
        if ln in links:
            raise URDFError(f"link {ln!r} is defined twice")
        links[ln] = el
    joints = root.findall("joint")
    parent_joint: dict[str, ET.Element] = {}
    children: dict[str, list[ET.Element]] = {}
    joint_names: set[str] = set()
    for j in joints:
        jn = j.get("name")
        if not jn:
            raise URDFError("a <joint> has no name")
        if jn in joint_names:
            raise URDFError(f"joint {jn!r} is defined twice")
        joint_names.add(jn)
        jn, jt = j.get("name", "?"), j.get("type", "")
        if jt in ("floating", "planar"):
            raise URDFError(
                f"joint {jn!r} is {jt}: a floating or planar base is not supported (fixed-base chains only)"
            )
        if jt not in ("revolute", "continuous", "prismatic", "fixed"):
            raise URDFError(f"joint {jn!r} has unknown type {jt!r}")
        par = j.find("parent")
        if par is None or not _child(j):
            raise URDFError(f"joint {jn!r} lacks a parent or child")
        for end in (par.get("link", ""), _child(j)):
            if end not in links:
                raise URDFError(f"joint {jn!r} names link {end!r}, which is not defined")
        if _child(j) in parent_joint:
            raise URDFError(
                f"link {_child(j)!r} is the child of two joints ({parent_joint[_child(j)].get('name')!r} "
                f"and {jn!r}): a URDF is a tree"
            )
        parent_joint[_child(j)] = j
        children.setdefault(par.get("link", ""), []).append(j)
    roots = [ln for ln in links if ln not in parent_joint]
    if len(roots) != 1:
        raise URDFError(f"URDF must have exactly one root link, found {roots[:10]}")
    # every link reached from the root, and not too deep for the recursive walks below
    depth = {roots[0]: 0}
    todo = deque([roots[0]])
    while todo:
        ln = todo.popleft()
        for j in children.get(ln, []):
            depth[_child(j)] = depth[ln] + 1
            todo.append(_child(j))
    if len(depth) != len(links):
        cut = sorted(set(links) - set(depth))[:10]
        raise URDFError(f"links {cut} are not connected to the root {roots[0]!r} (a cycle?)")
    if max(depth.values()) > MAX_DEPTH:
        raise URDFError(f"the URDF tree is {max(depth.values())} links deep: at most {MAX_DEPTH} are read")
    unknown = set(lock) - {j.get("name") for j in joints}
    if unknown:
        raise URDFError(f"--lock names unknown joints: {', '.join(sorted(unknown))}")

    def movable(j: ET.Element) -> bool:
        return j.get("type") != "fixed" and j.get("name") not in lock

    def has_motion(ln: str) -> bool:
        return any(movable(j) or has_motion(_child(j)) for j in children.get(ln, []))

    if tip is None:  # follow the unique branch that still has moving joints
        cur, last = roots[0], None
        while True:
            branches = [j for j in children.get(cur, []) if movable(j) or has_motion(_child(j))]
            if not branches:
                break
            if len(branches) > 1:
                names = ", ".join(_child(j) for j in branches)
                raise URDFError(f"the URDF tree branches at link {cur!r} (into {names}): choose the chain with --tip")
            cur = _child(branches[0])
            if movable(branches[0]):
                last = cur
        if last is None:
            raise URDFError("the URDF has no moving joint")
        tip = last
    if tip not in links:
        raise URDFError(f"--tip {tip!r} is not a link of this URDF")
    path: list[ET.Element] = []
    cur = tip
    while cur in parent_joint:
        path.append(parent_joint[cur])
        cur = parent_joint[cur].find("parent").get("link", "")  # type: ignore[union-attr]
    path.reverse()
    chain = [j for j in path if movable(j)]
    if not chain:
        raise URDFError(f"the chain from {roots[0]!r} to {tip!r} has no moving joint")
    index = {j.get("name"): k for k, j in enumerate(chain)}
    for j in chain:
        if j.find("mimic") is not None:
            raise URDFError(f"joint {j.get('name')!r} is a mimic joint: mimic joints are not supported (lock it)")

    # One pass from the root: each link's owner (the moving joint it rides on,
    # -1 for the fixed base) and its pose in the owner's frame; inertias are lumped.
    bodies = [_Body() for _ in chain]
    out_joints: list[Joint] = [Joint()] * len(chain)
    tool = np.eye(4)

    def visit(ln: str, owner: int, T: Mat) -> None:
        nonlocal tool
        mass, Ic, Ti = _inertial(links[ln])
        if owner >= 0 and mass > 0.0:
            bodies[owner].add(mass, np.zeros(3), Ic, T @ Ti)
        if ln == tip:
            tool = T
        for j in children.get(ln, []):
            jn, jt = j.get("name", ""), j.get("type", "")
            To = T @ _origin(j, f"joint {jn!r}")
            if jn in index:
                k = index[jn]
                dyn = j.find("dynamics")
                what = f"joint {jn!r}"
                fric = _attr(dyn, "friction", 0.0, f"{what} <dynamics>") if dyn is not None else 0.0
                damping = _attr(dyn, "damping", 0.0, f"{what} <dynamics>") if dyn is not None else 0.0
                if fric < 0.0 or damping < 0.0:
                    raise URDFError(f"{what} <dynamics>: damping and friction must be >= 0")
                lim = j.find("limit") if jt != "continuous" else None
                lower = _limit(lim, "lower", -math.inf, what)
                upper = _limit(lim, "upper", math.inf, what)
                effort = j.find("limit")  # continuous joints have an effort limit too, and no stops
                effort_limit = _limit(effort, "effort", math.inf, what) if effort is not None else math.inf
                if not lower <= upper:
                    raise URDFError(f"{what} <limit>: lower = {lower} > upper = {upper}")
                if effort_limit < 0.0:
                    raise URDFError(f"{what} <limit>: effort = {effort_limit} must be >= 0")
                axis = _axis(j)
                out_joints[k] = Joint(
                    type="prismatic" if jt == "prismatic" else "revolute",
                    frame="urdf",
                    xyz=(float(To[0, 3]), float(To[1, 3]), float(To[2, 3])),
                    rpy=matrix_rpy(To[:3, :3]),
                    axis=(float(axis[0]), float(axis[1]), float(axis[2])),
                    friction=Friction(viscous=damping, coulomb=fric, static=fric),
                    name=jn,
                    lower=lower,
                    upper=upper,
                    effort_limit=effort_limit if effort_limit > 0.0 else math.inf,  # URDF: effort="0" is unset
                )
                visit(_child(j), k, np.eye(4))
            elif jt == "fixed" or jn in lock:
                if jt != "fixed":
                    To = To @ _motion(jt, _axis(j), lock[jn])
                visit(_child(j), owner, To)
            elif owner >= 0:
                raise URDFError(
                    f"joint {jn!r} branches off the chain to {tip!r}: lock it (--lock {jn}=VALUE) or pick another --tip"
                )
            # a moving branch off the fixed base does not load the chain: skip it

    visit(roots[0], -1, np.eye(4))
    out_links = [b.link(_child(chain[k])) for k, b in enumerate(bodies)]
    return Robot(
        name=name or root.get("name", "urdf"),
        joints=tuple(out_joints),
        links=tuple(out_links),
        tool_xyz=(float(tool[0, 3]), float(tool[1, 3]), float(tool[2, 3])),
        tool_rpy=matrix_rpy(tool[:3, :3]),
        source="URDF text" if is_text else str(source),
        urdf=text,
    )
