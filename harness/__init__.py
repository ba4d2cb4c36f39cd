"""harness: the manipulator-dynamics FMU's Python side (core access, robots, simulation, logs)."""

from .core import CoreError, Dynamics
from .mcap_log import LogError, Run, iter_blocks, load
from .robot import Friction, Joint, Link, Robot

__all__ = ["CoreError", "Dynamics", "Friction", "Joint", "Link", "LogError", "Robot", "Run", "iter_blocks", "load"]
__version__ = "0.1.0"
