"""Types of world._chipmunk_calls (world/_chipmunk_calls.c): the world's chipmunk calls, compiled."""

from typing import Any

class RobotDrive:
    def set_motor(self, force: float, torque: float, /) -> None: ...

class RayCaster:
    def distances(self) -> tuple[float, ...]: ...

class BodyGroup:
    def states(self) -> tuple[tuple[float, float, float, float], ...]: ...
    def set_velocities(self, velocities: Any, /) -> None: ...

def bind(addresses: tuple[int, ...], /) -> None: ...
def drive(
    body: Any, body_address: int, linear_damping: float, angular_damping: float, mass: float, moment: float, /
) -> RobotDrive: ...
def rays(
    space: Any,
    space_address: int,
    body_address: int,
    shape_filter: tuple[int, int, int],
    directions: tuple[tuple[float, float], ...],
    reach: float,
    radius: float,
    ray_range: float,
    clear_margin: float,
    clear: tuple[float, ...],
    /,
) -> RayCaster: ...
def bodies(owners: tuple[Any, ...], addresses: tuple[int, ...], /) -> BodyGroup: ...
