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
limit = { lower = -2.9, upper = 2.9, restitution = 0.0, effort = 87.0 }   # optional: hard stops, |tau| clip
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import yaml

from .robot import MAX_JOINTS, Friction, Joint, Link, Robot

FRICTION_KEYS = {"viscous", "coulomb", "static", "stribeck_velocity", "smooth_velocity"}
JOINT_KEYS = {"type", "a", "alpha", "d", "theta", "armature", "friction", "mass", "com", "inertia", "name", "limit"}
LIMIT_KEYS = {"lower", "upper", "restitution", "effort"}
TOP_KEYS = {"name", "convention", "gravity", "tool", "q0", "joint", "payload_mass", "payload_com", "source"}


class DHTableError(ValueError):
    pass


MAX_TABLE_BYTES = 1 << 20  # a 256-joint table is 100 kB


def _short(x: Any) -> str:
    text = repr(x)
    return text if len(text) <= 60 else text[:57] + "..."


def _num(x: Any, what: str) -> float:
    """A finite number (TOML and YAML give int or float; a bool or a string is refused)."""
    if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
        raise DHTableError(f"{what} must be a finite number, got {_short(x)}")
    return float(x)


def _vec(x: Any, n: int, what: str) -> tuple[float, ...]:
    if not isinstance(x, list | tuple) or len(x) != n:
        raise DHTableError(f"{what} must be a list of {n} numbers, got {_short(x)}")
    return tuple(_num(v, what) for v in x)


def _table(x: Any, what: str) -> dict[str, Any]:
    if not isinstance(x, dict):
        raise DHTableError(f"{what} must be a table, got {_short(x)}")
    return x


def load_dh_table(path: str | Path) -> Robot:
    path = Path(path)
    size = path.stat().st_size
    if size > MAX_TABLE_BYTES:
        raise DHTableError(f"{path}: {size} bytes: a DH table larger than {MAX_TABLE_BYTES >> 20} MB is refused")
    text = path.read_text(errors="replace")
    try:
        data = tomllib.loads(text) if path.suffix.lower() == ".toml" else yaml.safe_load(text)
    except (tomllib.TOMLDecodeError, yaml.YAMLError) as e:
        raise DHTableError(f"{path}: {str(e).splitlines()[0]}") from None
    except RecursionError:
        raise DHTableError(f"{path}: nested too deeply") from None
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
    if len(rows) > MAX_JOINTS:
        raise DHTableError(f"{path}: {len(rows)} joints: the model takes at most {MAX_JOINTS}")
    joints, links = [], []
    for k, entry in enumerate(rows, start=1):
        row = _table(entry, f"{path}: joint {k}")
        bad = set(row) - JOINT_KEYS
        if bad:
            raise DHTableError(f"{path}: joint {k}: unknown keys {sorted(map(str, bad))[:10]}")
        jtype = row.get("type", "revolute")
        if jtype not in ("revolute", "prismatic"):
            raise DHTableError(f"{path}: joint {k}: type must be revolute or prismatic, got {_short(jtype)}")
        fr = _table(row.get("friction", {}), f"{path}: joint {k}: friction")
        unknown = set(fr) - FRICTION_KEYS
        if unknown:
            raise DHTableError(f"{path}: joint {k}: friction: unknown keys {sorted(map(str, unknown))[:10]}")
        friction = Friction(**{kk: _num(v, f"{path}: joint {k}: friction.{kk}") for kk, v in fr.items()})
        lim = _table(row.get("limit", {}), f"{path}: joint {k}: limit")
        unknown = set(lim) - LIMIT_KEYS
        if unknown:
            raise DHTableError(f"{path}: joint {k}: limit: unknown keys {sorted(map(str, unknown))[:10]}")
        limits = {key: _num(lim[src], f"{path}: joint {k}: limit.{src}") for key, src in
                  (("lower", "lower"), ("upper", "upper"), ("restitution", "restitution"), ("effort_limit", "effort"))
                  if src in lim}  # fmt: skip
        num = {key: _num(row.get(key, dflt), f"{path}: joint {k}: {key}") for key, dflt in
               (("a", 0.0), ("alpha", 0.0), ("d", 0.0), ("theta", 0.0), ("armature", 0.0), ("mass", 1.0))}
        joints.append(Joint(
            type=jtype, frame=conv, a=num["a"], alpha=num["alpha"], d=num["d"], theta=num["theta"],
            armature=num["armature"], friction=friction, name=str(row.get("name", f"joint{k}"))[:64], **limits,
        ))  # fmt: skip
        links.append(Link(
            mass=num["mass"], com=_vec(row.get("com", [0, 0, 0]), 3, f"{path}: joint {k} com"),
            inertia=_vec(row.get("inertia", [0] * 6), 6, f"{path}: joint {k} inertia"),  # type: ignore[arg-type]
        ))  # fmt: skip
    tool = _table(data.get("tool", {}), f"{path}: tool")
    n = len(joints)
    try:
        return Robot(
            name=str(data.get("name", path.stem))[:64],
            joints=tuple(joints),
            links=tuple(links),
            gravity=_vec(data.get("gravity", [0, 0, -9.81]), 3, "gravity"),  # type: ignore[arg-type]
            tool_xyz=_vec(tool.get("xyz", [0, 0, 0]), 3, "tool.xyz"),  # type: ignore[arg-type]
            tool_rpy=_vec(tool.get("rpy", [0, 0, 0]), 3, "tool.rpy"),  # type: ignore[arg-type]
            payload_mass=_num(data.get("payload_mass", 0.0), "payload_mass"),
            payload_com=_vec(data.get("payload_com", [0, 0, 0]), 3, "payload_com"),  # type: ignore[arg-type]
            q0=_vec(data["q0"], n, "q0") if "q0" in data else (),
            source=str(data.get("source", str(path)))[:200],
        )
    except ValueError as e:
        raise DHTableError(f"{path}: {e}") from None
