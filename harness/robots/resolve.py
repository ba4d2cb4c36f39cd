"""Resolve a ROBOT argument: a preset name, a URDF file or a DH-table file (TOML/YAML)."""

from __future__ import annotations

from pathlib import Path

from .dh_table import load_dh_table
from .presets import PRESETS, preset
from .robot import Robot
from .urdf import load_urdf


def resolve(spec: str, tip: str | None = None, lock: dict[str, float] | None = None) -> Robot:
    if spec in PRESETS:
        if tip or lock:
            raise ValueError("--tip and --lock apply to URDF files, not to presets")
        return preset(spec)
    path = Path(spec)
    suffix = path.suffix.lower()
    if suffix in (".urdf", ".toml", ".yaml", ".yml"):
        if not path.exists():
            raise FileNotFoundError(f"robot file {spec!r} does not exist")
        if suffix == ".urdf":
            return load_urdf(path, tip=tip, lock=lock)
        return load_dh_table(path)
    raise ValueError(
        f"ROBOT must be a preset ({', '.join(sorted(PRESETS))}), a .urdf file or a DH table (.toml/.yaml), got {spec!r}"
    )
