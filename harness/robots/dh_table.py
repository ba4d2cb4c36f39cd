"""DH-table robot files (TOML or YAML).

name = "my_arm"
convention = "dh"            # classic DH (thesis eq. 2.3/2.4) or "mdh" (Craig)
gravity = [0, 0, -9.81]
tool = { xyz = [0, 0, 0.1], rpy = [0, 0, 0] }
q0 = [0, 0]

[[joint]]
type = "revolute"            # or "prismatic"
a = 0.0                      # MDH: a_{i-1}
alpha = 1.5707963267948966   # MDH: alpha_{i-1}
d = 0.1
theta = 0.0
armature = 0.0
friction = { viscous = 0.1, coulomb = 0.2, static = 0.3, stribeck_velocity = 0.0 }
mass = 1.0
com = [0, 0, 0.05]
inertia = [0.01, 0.01, 0.005, 0, 0, 0]   # Ixx Iyy Izz Ixy Ixz Iyz about the COM
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import yaml

from .robot import Friction, Joint, Link, Robot

JOINT_KEYS = {"type", "a", "alpha", "d", "theta", "armature", "friction", "mass", "com", "inertia", "name"}
TOP_KEYS = {"name", "convention", "gravity", "tool", "q0", "joint", "payload_mass", "payload_com", "source"}


class DHTableError(ValueError):
    pass


def _vec(x: Any, n: int, what: str) -> tuple[float, ...]:
    if not isinstance(x, list | tuple) or len(x) != n:
        raise DHTableError(f"{what} must be a list of {n} numbers, got {x!r}")
    try:
        return tuple(float(v) for v in x)
    except (TypeError, ValueError):
        raise DHTableError(f"{what} must be numbers, got {x!r}") from None


def load_dh_table(path: str | Path) -> Robot:
    path = Path(path)
    text = path.read_text()
    try:
        data = tomllib.loads(text) if path.suffix.lower() == ".toml" else yaml.safe_load(text)
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as e:
        raise DHTableError(f"{path}: {e}") from None
    if not isinstance(data, dict):
        raise DHTableError(f"{path}: expected a table at the top level")
    unknown = set(data) - TOP_KEYS
    if unknown:
        raise DHTableError(f"{path}: unknown keys {sorted(unknown)}")
    conv = data.get("convention", "dh")
    if conv not in ("dh", "mdh"):
        raise DHTableError(f"{path}: convention must be 'dh' or 'mdh', got {conv!r}")
    rows = data.get("joint")
    if not isinstance(rows, list) or not rows:
        raise DHTableError(f"{path}: needs at least one [[joint]] entry")
    joints, links = [], []
    for k, row in enumerate(rows, start=1):
        bad = set(row) - JOINT_KEYS
        if bad:
            raise DHTableError(f"{path}: joint {k}: unknown keys {sorted(bad)}")
        jtype = row.get("type", "revolute")
        if jtype not in ("revolute", "prismatic"):
            raise DHTableError(f"{path}: joint {k}: type must be revolute or prismatic, got {jtype!r}")
        fr = row.get("friction", {})
        try:
            friction = Friction(**{kk: float(v) for kk, v in fr.items()})
        except TypeError as e:
            raise DHTableError(f"{path}: joint {k}: friction: {e}") from None
        joints.append(Joint(
            type=jtype, frame=conv, a=float(row.get("a", 0.0)), alpha=float(row.get("alpha", 0.0)),
            d=float(row.get("d", 0.0)), theta=float(row.get("theta", 0.0)),
            armature=float(row.get("armature", 0.0)), friction=friction, name=str(row.get("name", f"joint{k}")),
        ))  # fmt: skip
        links.append(Link(
            mass=float(row.get("mass", 1.0)), com=_vec(row.get("com", [0, 0, 0]), 3, f"joint {k} com"),
            inertia=_vec(row.get("inertia", [0] * 6), 6, f"joint {k} inertia"),  # type: ignore[arg-type]
        ))  # fmt: skip
    tool = data.get("tool", {})
    n = len(joints)
    return Robot(
        name=str(data.get("name", path.stem)),
        joints=tuple(joints),
        links=tuple(links),
        gravity=_vec(data.get("gravity", [0, 0, -9.81]), 3, "gravity"),  # type: ignore[arg-type]
        tool_xyz=_vec(tool.get("xyz", [0, 0, 0]), 3, "tool.xyz"),  # type: ignore[arg-type]
        tool_rpy=_vec(tool.get("rpy", [0, 0, 0]), 3, "tool.rpy"),  # type: ignore[arg-type]
        payload_mass=float(data.get("payload_mass", 0.0)),
        payload_com=_vec(data.get("payload_com", [0, 0, 0]), 3, "payload_com"),  # type: ignore[arg-type]
        q0=_vec(data["q0"], n, "q0") if "q0" in data else (),
        source=str(data.get("source", str(path))),
    )
