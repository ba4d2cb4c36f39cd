"""harness: the manipulator-dynamics FMU's Python side.

Subpackages: ``robots`` (the robot description: presets, URDF, DH tables), ``fmu`` (building
and running the FMU), ``log`` (MCAP run logs: writing, reading). Modules at the top: ``core``
(ctypes access to the C core), ``simulate``, ``profiles``, ``batch``, ``replay``, ``plot``, ``cli``.

The names below are imported on first use, so that `import harness` (and `manip info`) stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

_EXPORTS = {
    "CoreError": "harness.core",
    "Dynamics": "harness.core",
    "Friction": "harness.robots.robot",
    "Joint": "harness.robots.robot",
    "Link": "harness.robots.robot",
    "Robot": "harness.robots.robot",
    "LogError": "harness.log.read",
    "Run": "harness.log.load",
    "load": "harness.log.load",
    "iter_blocks": "harness.log.load",
}
__all__ = [  # noqa: RUF022 - as in _EXPORTS
    "CoreError", "Dynamics", "Friction", "Joint", "Link", "Robot", "LogError", "Run", "load", "iter_blocks",
]

if TYPE_CHECKING:
    from .core import CoreError, Dynamics
    from .log.load import Run, iter_blocks, load
    from .log.read import LogError
    from .robots.robot import Friction, Joint, Link, Robot


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'harness' has no attribute {name!r}")
