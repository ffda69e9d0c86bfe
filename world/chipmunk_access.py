"""Direct calls into the chipmunk library behind pymunk, for the world's per-tick hot paths.

Why: pymunk's public accessors build Python objects on every call. Measured here (pymunk 7.4):
``Space.segment_query_first`` costs ~6.8 µs per ray that hits (two ``Vec2d``, a
``SegmentQueryInfo``, a fresh ``cpSegmentQueryInfo``), ``Body.position`` ~1.5 µs and setting
``Body.velocity`` ~1.3 µs. The same C functions called through pymunk's own cffi handle, with one
reused query record, cost ~1.8 µs, ~0.5 µs and ~0.5 µs. At 12 rays and 10 bodies per tick, 60 times
per simulated second, that is most of a tick.

This leans on two pymunk internals: the ``pymunk._chipmunk_cffi`` module and the ``_space`` /
``_body`` handles of ``Space`` and ``Body``. pymunk is pinned to 7.x in pyproject.toml, and
tests/world/test_chipmunk_access.py checks every function here against the public API, so a pymunk
that changes them fails loudly rather than silently.

Compiled (optional): ``world._chipmunk_calls`` (world/_chipmunk_calls.c) runs the robot's velocity
update, the rays and the body groups in C, calling the same chipmunk functions through the
addresses ``compiled_calls`` hands it from pymunk's cffi module, with the Python reference's
arithmetic in the same order (tests/test_world_compiled.py compares them by ``float.hex``).
"""

import os
from types import ModuleType

import pymunk
from pymunk._chipmunk_cffi import ffi, lib

_chipmunk_calls: ModuleType | None
try:
    from world import _chipmunk_calls
except ImportError:  # not built: no C compiler when the package was installed
    _chipmunk_calls = None

# SCHEMABOT_PURE_PYTHON=1 runs the Python reference everywhere (world/reward.py reads it too).
PURE_PYTHON_VARIABLE = "SCHEMABOT_PURE_PYTHON"
# The chipmunk functions world/_chipmunk_calls.c calls, in the order its bind() takes them.
BOUND_FUNCTIONS = (
    "cpBodyGetAngle",
    "cpBodyGetPosition",
    "cpBodyGetVelocity",
    "cpBodyGetAngularVelocity",
    "cpBodySetVelocity",
    "cpBodySetAngularVelocity",
    "cpBodySetVelocityUpdateFunc",
    "cpBodyUpdateVelocity",
    "cpSpaceSegmentQueryFirst",
    "cpSpacePointQueryNearest",
)
_bound = False

_get_position = lib.cpBodyGetPosition
_get_velocity = lib.cpBodyGetVelocity
_set_velocity = lib.cpBodySetVelocity


def address(handle) -> int:
    """The address of a chipmunk handle (``body_handle(b)``, ``space._space``) as an int."""
    return int(ffi.cast("uintptr_t", handle))


def compiled_calls():
    """The compiled per-tick calls (``world._chipmunk_calls``, bound to pymunk's chipmunk), or
    None: not built, or ``SCHEMABOT_PURE_PYTHON=1``.  Either gives the same bits (tested)."""
    global _bound
    if _chipmunk_calls is None or os.environ.get(PURE_PYTHON_VARIABLE, "") not in ("", "0"):
        return None
    if not _bound:
        _chipmunk_calls.bind(tuple(address(ffi.addressof(lib, name)) for name in BOUND_FUNCTIONS))
        _bound = True
    return _chipmunk_calls


def world_implementation() -> str:
    """What runs the robot's velocity update and the rays: "compiled" or "python"."""
    return "python" if compiled_calls() is None else "compiled"


def body_handle(body: pymunk.Body):
    """Return the chipmunk handle of ``body`` (valid while ``body`` is alive)."""
    return body._body


def body_states(handles) -> tuple[tuple[float, float, float, float], ...]:
    """Return (x, y, vx, vy) [m, m, m/s, m/s] of each body handle, world frame, in order."""
    states = []
    for handle in handles:
        position = _get_position(handle)
        velocity = _get_velocity(handle)
        states.append((position.x, position.y, velocity.x, velocity.y))
    return tuple(states)


def set_body_velocities(handles, velocities) -> None:
    """Set the velocity (vx, vy) [m/s] of each body handle, pairwise."""
    for handle, velocity in zip(handles, velocities, strict=True):
        _set_velocity(handle, velocity)


class BodyGroup:
    """Bodies read and set together, in order: ``states()`` is ``body_states`` of their handles,
    ``set_velocities(v)`` is ``set_body_velocities``.  The Python reference of
    ``world._chipmunk_calls.BodyGroup``, which ``body_group`` returns when it is built."""

    __slots__ = ("_bodies", "_handles")

    def __init__(self, bodies) -> None:
        self._bodies = tuple(bodies)  # keeps the chipmunk bodies alive
        self._handles = tuple(body_handle(b) for b in self._bodies)

    def states(self) -> tuple[tuple[float, float, float, float], ...]:
        return body_states(self._handles)

    def set_velocities(self, velocities) -> None:
        set_body_velocities(self._handles, velocities)


def body_group(bodies):
    """A group of pymunk bodies to read (``states()``) and set (``set_velocities``) together:
    compiled when ``compiled_calls()`` is, else :class:`BodyGroup`; the same numbers either way."""
    calls = compiled_calls()
    if calls is None:
        return BodyGroup(bodies)
    bodies = tuple(bodies)
    return calls.bodies(bodies, tuple(address(body_handle(b)) for b in bodies))


class SegmentCaster:
    """Casts zero-radius segments through one space and returns the first hit's fraction.

    ``first_hit_fractions(start, ends)`` is ``Space.segment_query_first(start, end, 0, filter)``
    for each end, reduced to the hit's ``alpha`` in [0, 1], or None where nothing is hit.
    ``any_within(point, distance)`` is ``Space.point_query_nearest(point, distance, filter)
    is not None``: whether some shape the filter admits lies within ``distance`` of ``point``
    (one query that can rule out every cast from that point).
    """

    __slots__ = ("_space", "_space_handle", "_shape_filter", "_info", "_point_info")

    def __init__(self, space: pymunk.Space, shape_filter: pymunk.ShapeFilter) -> None:
        self._space = space  # keeps the C space alive as long as this caster
        self._space_handle = space._space
        self._shape_filter = shape_filter
        self._info = ffi.new("cpSegmentQueryInfo *")
        self._point_info = ffi.new("cpPointQueryInfo *")

    def any_within(self, point: tuple[float, float], distance: float) -> bool:
        """Whether a shape the filter admits lies within ``distance`` [m] of ``point``."""
        return (
            lib.cpSpacePointQueryNearest(self._space_handle, point, distance, self._shape_filter, self._point_info)
            != ffi.NULL
        )

    def first_hit_fractions(self, start: tuple[float, float], ends) -> list[float | None]:
        """Return, per end point [m], the fraction of start→end at the first hit, or None."""
        query = lib.cpSpaceSegmentQueryFirst
        space_handle, shape_filter, info = self._space_handle, self._shape_filter, self._info
        fractions: list[float | None] = []
        for end in ends:
            if query(space_handle, start, end, 0.0, shape_filter, info):
                fractions.append(info.alpha)
            else:
                fractions.append(None)
        return fractions


def rigid_state(handle) -> tuple[float, float, float, float]:
    """Return (heading [rad], vx [m/s], vy [m/s], omega [rad/s]) of a body handle."""
    velocity = _get_velocity(handle)
    return lib.cpBodyGetAngle(handle), velocity.x, velocity.y, lib.cpBodyGetAngularVelocity(handle)


def set_rigid_velocity(handle, vx: float, vy: float, omega: float) -> None:
    """Set the linear (vx, vy) [m/s] and angular omega [rad/s] velocity of a body handle."""
    _set_velocity(handle, (vx, vy))
    lib.cpBodySetAngularVelocity(handle, omega)
