"""What a control process is: declared once, found by name (the ``[controller]`` section's ``kind``).

A :class:`ControlProcess` says everything the robot system needs to know about one process:

* ``settings``: a frozen dataclass whose fields (with their ``unit``/``doc``/bounds/``source``
  metadata) are the ``[controller]`` keys of that kind — written once, passed to its actors as is;
* ``build``: a function of a :class:`ControlContext` that spawns the process's actors (after the
  world, the sensors and the motor) and returns the schema models it loaded, if any (the run's
  summary reports them), or None;
* ``accept_while_busy``: the motor policy — may a request replace the executing action?
* ``figures``: optional, a function of the finished run's actor system adding summary figures;
* ``fused_valuation``: whether its actors value predictions with ``world.reward``'s fused forms.

While it builds, a process may declare how it acts in units (``context.control``: the schema-based
ones, one unit per region, lost by their schemas as ``[schemas] missing_schema`` says); one that
declares none acts through the actors it spawned, as one unit (``runtime.control``).

The bundled processes are declared beside their actors (``actors/random_controller.py``,
``actors/schema.py``, ``actors/planner.py``, the reference policies ``actors/still.py``,
``actors/flee.py``, ``actors/forager.py``) and found by :mod:`actors.registry`, which also
finds another package's (``register_control_process`` or the ``schemabot.controllers`` entry
points) and derives the ``[controller]`` section from them; ``docs/extending.md`` walks through one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from actors.learning import SchemaLearner
from actors.modality import Modality
from actors.motor import MotorListener
from actors.region_grid import RegionGrid
from actors.schema_model import SchemaKey, SchemaModels
from runtime import ActorSystem, ControlDeclaration, Scenario
from world import ModalReward, WorldParams

if TYPE_CHECKING:  # actors.schema declares its processes with this module's classes
    from actors.schema import SchemaActor


@dataclass(frozen=True, slots=True)
class NoSettings:
    """A process without ``[controller]`` keys of its own (the random baseline)."""


@dataclass(frozen=True, slots=True)
class ModelSettings:
    """The key of every process that predicts with the schema models."""

    model: str = field(
        default="default",
        metadata={
            "doc": "schema model: a bundled name (scenarios/models/NAME.json, e.g. 'default') or a path",
            "source": "ours",
        },
    )


@dataclass(frozen=True)
class ControlContext:
    """What a process's ``build`` gets: the scenario's pieces, and where to put its actors."""

    scenario: Scenario
    system: ActorSystem  # ``system.spawn(cls, name, *args)``
    # The process's own settings dataclass (``ControlProcess.settings``), read from [controller]:
    # its type is the process's, so a build annotates it (``settings: SchemaSettings = context.settings``).
    settings: Any
    params: WorldParams  # the [world]
    reward: ModalReward  # the scenario's [reward], for the robot's modalities
    modalities: tuple[Modality, ...]  # the robot's modalities, in the order the competition sums them
    grid: RegionGrid  # the scenario's [schemas] region grid: one schema per (modality, region)
    motor_listeners: list[MotorListener]  # append one to hear what the motor runs
    load_models: Callable[[str], SchemaModels]  # a [controller] model value -> its models, checked
    schema_class: Callable[[str], type[SchemaActor]]  # modality -> the schema actor class of its schemas
    missing_schema: str = "zero"  # the scenario's [schemas] missing_schema (actors.competition)
    # the schemas' learners, by (modality, region), filled by a process whose schemas learn
    # (``[learning]``, actors.learning): what the summary and ``--save-model`` read after the run
    learners: dict[SchemaKey, SchemaLearner] = field(default_factory=dict)
    # Fill to declare the units the process acts through (runtime.control); left empty, its actors are one unit.
    control: ControlDeclaration = field(default_factory=ControlDeclaration)

    def models(self) -> SchemaModels:
        """The schema models named by the settings' ``model`` (checked against the world and the grid)."""
        return self.load_models(self.settings.model)


@dataclass(frozen=True)
class ControlProcess:
    """One control process: its name (the ``kind``), settings, actors, motor policy and figures."""

    name: str
    doc: str
    build: Callable[[ControlContext], SchemaModels | None]  # returns the models it loaded, if any
    settings: type = NoSettings
    accept_while_busy: bool = False
    figures: Callable[[ActorSystem], dict[str, Any]] | None = None
    fused_valuation: bool = False

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(self.settings))

    def settings_from(self, section: Any) -> Any:
        """This process's settings, read from the ``[controller]`` section (the derived union)."""
        return self.settings(**{name: getattr(section, name) for name in self.keys})


__all__ = ["ControlContext", "ControlProcess", "ModelSettings", "NoSettings"]
