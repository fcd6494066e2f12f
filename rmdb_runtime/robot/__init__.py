"""The robot: description (channels, limits, kinematic chain), kinematics and self-collision."""

from .description import DEFAULT_DESCRIPTION, RobotDescription, load_description

__all__ = ["DEFAULT_DESCRIPTION", "RobotDescription", "load_description"]
