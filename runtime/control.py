"""The run's control: the actors it acts through, and the instant it can no longer act.

Domain-free.  A system declares (:meth:`runtime.system.ActorSystem.declare_control`) which
actors the run acts through: *units* (a robot's regions), each a group of member actors (its
schemas), and the actors every unit needs (``required``: the robot's world, sensors and motor).
A unit is lost when **all** its members are gone, or when **any** one is (``lost_when``: what the
system does with a unit that lost a member decides which); the control is lost when a required
actor is gone or no unit is left.  "Gone" is dropped by the supervisor past its restart intensity,
or lesioned (``[faults]``).  It is OTP's ``auto_shutdown = all_significant``: a supervisor whose
significant children are the units, which ends when the last of them has.

:class:`Control` is the pure record the system keeps: which units are left, the curve of units
and members over simulated time, and when and why the control was lost.  What the run does then
is ``[supervision] control_lost``: ``"continue"`` to its end (the summary says from when) or
``"stop-run"`` (the run stops there, failed, with one line saying why).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

UNIT_LOST_WHEN = ("all", "any")  # a unit is lost when all its members are gone, or when any one is
CONTROL_LOST_POLICIES = ("continue", "stop-run")


@dataclass
class ControlDeclaration:
    """What a system fills while it builds the actors, to declare its control (see the module).

    ``units`` maps a unit's name (``"region 12"``) to its members' actor names; ``noun`` names a
    unit in the lines a person reads ("region"); ``lost_when`` is ``"all"`` or ``"any"``.
    """

    units: dict[str, list[str]] = field(default_factory=dict)
    lost_when: str = "all"
    noun: str = "unit"


class Control:
    """Which units are left as actors are dropped, from simulated instant ``t`` [s] on.

    ``curve`` holds ``(t, units left, members left)`` at the start and at every instant either
    changed (several drops at one instant leave one point: the state after them).
    """

    __slots__ = (
        "units",
        "required",
        "lost_when",
        "noun",
        "_units_of",
        "_alive",
        "_gone",
        "units_left",
        "members_left",
        "curve",
        "lost_at",
        "reason",
    )

    def __init__(
        self,
        units: Mapping[str, Sequence[str]],
        *,
        required: Sequence[str] = (),
        lost_when: str = "all",
        noun: str = "unit",
        t: float = 0.0,
    ) -> None:
        if lost_when not in UNIT_LOST_WHEN:
            raise ValueError(f"lost_when must be one of {UNIT_LOST_WHEN}, got {lost_when!r}")
        self.units = {name: tuple(members) for name, members in units.items()}
        self.required = tuple(required)
        self.lost_when = lost_when
        self.noun = noun
        self._units_of: dict[str, list[str]] = {}  # member -> the units it belongs to
        for name, members in self.units.items():
            if not members:
                raise ValueError(f"unit {name!r} has no member")
            for member in members:
                self._units_of.setdefault(member, []).append(name)
        self._alive = {name: len(set(members)) for name, members in self.units.items()}  # members left per unit
        self._gone: set[str] = set()
        self.units_left = len(self.units)
        self.members_left = len(self._units_of)
        self.curve: list[tuple[float, int, int]] = [(t, self.units_left, self.members_left)]
        self.lost_at: float | None = None
        self.reason = ""

    @property
    def lost(self) -> bool:
        return self.lost_at is not None

    def unit_left(self, name: str) -> bool:
        """Whether unit ``name`` can still act."""
        return self._alive[name] == len(set(self.units[name])) if self.lost_when == "any" else self._alive[name] > 0

    def dropped(self, actor: str, t: float) -> bool:
        """Actor ``actor`` is gone for good at ``t`` [s]; True if this lost the control (once)."""
        if actor in self._gone:
            return False
        self._gone.add(actor)
        was_lost = self.lost_at is not None
        if actor in self.required and not was_lost:
            self._lose(t, f"{actor} is gone and every {self.noun} needs it")
        units = self._units_of.get(actor)
        if units is not None:
            for unit in units:
                was_left = self.unit_left(unit)
                self._alive[unit] -= 1
                if was_left and not self.unit_left(unit):
                    self.units_left -= 1
                    if self.units_left == 0 and self.lost_at is None:
                        self._lose(t, f"no {self.noun} can act any more: the last, {unit}, lost {actor}")
            self.members_left -= 1
            self._note(t)
        return not was_lost and self.lost_at is not None

    def _lose(self, t: float, reason: str) -> None:
        self.lost_at = t
        self.reason = reason

    def _note(self, t: float) -> None:
        point = (t, self.units_left, self.members_left)
        if self.curve[-1][0] == t:
            self.curve[-1] = point
        else:
            self.curve.append(point)
