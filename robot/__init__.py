"""The robot system: what a scenario's sections mean, which actors they build, what its summary says.

Registered with the runtime by the ``schemabot.systems`` entry point ``robot`` (pyproject.toml).
"""

from robot.wiring import ROBOT_SYSTEM, RobotSystem

__all__ = ["ROBOT_SYSTEM", "RobotSystem"]
