"""harness: the manipulator-dynamics FMU's Python side (core access, robots, simulation)."""

from .core import CoreError, Dynamics
from .robot import Friction, Joint, Link, Robot

__all__ = ["CoreError", "Dynamics", "Friction", "Joint", "Link", "Robot"]
__version__ = "0.1.0"
