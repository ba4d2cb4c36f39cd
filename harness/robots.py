"""Resolve a ROBOT argument: a preset name, a URDF file."""

from __future__ import annotations

from pathlib import Path

from .presets import PRESETS, preset
from .robot import Robot
from .urdf import load_urdf


def resolve(spec: str, tip: str | None = None, lock: dict[str, float] | None = None) -> Robot:
    if spec in PRESETS:
        return preset(spec)
    path = Path(spec)
    if path.suffix.lower() == ".urdf":
        if not path.exists():
            raise FileNotFoundError(f"URDF file {spec!r} does not exist")
        return load_urdf(path, tip=tip, lock=lock)
    raise ValueError(f"ROBOT must be a preset ({', '.join(sorted(PRESETS))}) or a .urdf file, got {spec!r}")
