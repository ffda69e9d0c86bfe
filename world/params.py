"""The numbers of the simulated world (paper §4.1–4.2), in one frozen dataclass.

Every field of :class:`WorldParams` has a default and a ``metadata`` mapping read by the scenario
validator::

    {"unit": "m", "doc": "one line", "source": "paper §4.1" | "ours: why",
     "ge"/"gt"/"le"/"lt": bound,            # optional numeric bounds
     "check": callable(value) -> str | None}  # optional, returns an error text

Field types come from the annotations: ``float``, ``int``, ``bool``, ``str`` and, for the walls,
``tuple[tuple[float, float, float, float], ...]``. Units are SI (m, s, rad, N, N·m, kg).
"""

import math
from dataclasses import dataclass, field, fields
from typing import Any

TICK_HZ = 60.0  # [Hz] the sensing and motor rate, paper §4.2–4.3: one tick is 1/60 s
TICK_SECONDS = 1.0 / TICK_HZ  # [s] one sensing/motor tick

WallSegment = tuple[float, float, float, float]  # (x1, y1, x2, y2) [m]

# A loose maze around the centre, inside the central region [-10, 10]² m (ours). The walls leave
# gaps everywhere (no enclosure, paper §4.1): straight exits from the centre towards N, NE, E, SE,
# and passages of at least 1.3 m between neighbouring segments; no wall within 2 m of the centre,
# where the robot starts.
DEFAULT_WALLS: tuple[WallSegment, ...] = (
    (-6.0, 5.0, -1.0, 5.0),  # north-west, horizontal
    (2.5, 8.0, 2.5, 3.5),  # north-east, vertical
    (5.0, 3.0, 8.5, 3.0),  # east, horizontal
    (5.5, -1.5, 5.5, -4.5),  # south-east, vertical
    (-1.0, -4.5, 3.5, -4.5),  # south, horizontal
    (-5.0, -7.5, -5.0, -2.0),  # south-west, vertical
    (-8.0, 1.0, -4.0, 1.0),  # west, horizontal
    (-2.5, 1.8, -2.5, -1.5),  # west of the centre, vertical
)

_ROBOT_RADIUS = 0.3  # [m] ours
_ROBOT_MASS = 1.0  # [kg] ours
_ROBOT_LINEAR_DAMPING = 2.0  # [1/s] ours (paper §4.1: viscous medium)
_ROBOT_ANGULAR_DAMPING = 3.0  # [1/s] ours (paper §4.1: viscous medium)
# Uniform disc: I = m r² / 2 [kg·m²].
_ROBOT_MOMENT = 0.5 * _ROBOT_MASS * _ROBOT_RADIUS**2
# The biggest action y(t) = p (1 + 2t) e^(−2t) with |p| = 1 has ∫y dt = 1 s (paper §4.3). With
# linear drag the total displacement is impulse / (m c), so F_max · 1 s / (m c) = 6 m (paper §6:
# "the agent can only move up to ~6 m in the course of one action") gives F_max = 12 N, and
# τ_max · 1 s / (I k) = π rad (ours: a full action turns the robot round) gives τ_max = π I k.
_ROBOT_MAX_FORCE = 6.0 * _ROBOT_MASS * _ROBOT_LINEAR_DAMPING  # [N]
_ROBOT_MAX_TORQUE = math.pi * _ROBOT_MOMENT * _ROBOT_ANGULAR_DAMPING  # [N·m]


def _ray_count_error(value: int) -> str | None:
    """Return why ``value`` cannot be a ray count (a multiple of 4 with an odd quotient), or None."""
    if value >= 4 and value % 4 == 0 and (value // 4) % 2 == 1:
        return None
    return "a multiple of 4 with an odd quotient (the paper: 12)"


def _walls_error(value: Any) -> str | None:
    """Return why ``value`` is not a list of wall segments [x1, y1, x2, y2] in m, or None."""
    if not isinstance(value, (tuple, list)):
        return "a list of [x1, y1, x2, y2] segments in m"
    for index, segment in enumerate(value):
        if not isinstance(segment, (tuple, list)) or len(segment) != 4:
            return f"wall {index}: a list of 4 numbers [x1, y1, x2, y2] in m"
        for number in segment:
            if isinstance(number, bool) or not isinstance(number, (int, float)):
                return f"wall {index}: a list of 4 numbers [x1, y1, x2, y2] in m"
            if not math.isfinite(number):
                return f"wall {index}: finite numbers"
        x1, y1, x2, y2 = segment
        if math.hypot(x2 - x1, y2 - y1) <= 0.0:
            return f"wall {index}: two distinct end points"
    return None


def _probability_error(value: float) -> str | None:
    """Return why ``value`` is not a probability, or None."""
    return None if 0.0 <= value <= 1.0 else "a probability in [0, 1]"


@dataclass(frozen=True, slots=True)
class WorldParams:
    """Every number of the world: arena, robot, creatures, sensing and physics stepping.

    Frozen so one instance can be shared by the world and the sensors. Construction checks each
    field against its metadata (type, bounds, ``check``) and a few cross-field invariants, and
    raises ``ValueError`` naming the field. Ints are accepted for float fields and lists for the
    walls (as read from TOML/JSON); they are stored as floats and tuples.
    """

    # --- central region (paper §4.1: "a central region populated with objects") ---
    region_half_size: float = field(
        default=10.0,
        metadata={
            "unit": "m",
            "doc": "half the side of the square central region [-s, s]² where walls, prey and predators live",
            "source": "ours: 20 m across is ~3 maximal actions, room for a maze and a chase",
            "gt": 0.0,
            "le": 1000.0,
            "bound": "ours: rays, respawns and float precision are sized for metres to a few hundred",
        },
    )
    walls: tuple[tuple[float, float, float, float], ...] = field(
        default=DEFAULT_WALLS,
        metadata={
            "unit": "m",
            "doc": "wall segments [x1, y1, x2, y2]; they must not enclose the region (paper §4.1)",
            "source": "ours: a loose maze of 8 segments around the centre with gaps everywhere",
            "check": _walls_error,
        },
    )
    wall_radius: float = field(
        default=0.1,
        metadata={
            "unit": "m",
            "doc": "half the thickness of every wall segment",
            "source": "ours: thick enough that nothing tunnels through at 1/60 s steps",
            "gt": 0.0,
            "le": 1.0,
            "bound": "ours: thicker walls close the maze's 1.3 m gaps and cover the robot's start disc",
        },
    )
    # --- robot (paper §4.1, §4.3) ---
    robot_radius: float = field(
        default=_ROBOT_RADIUS,
        metadata={
            "unit": "m",
            "doc": "radius of the robot's disc body",
            "source": "ours: smaller than the maze's gaps",
            "gt": 0.0,
            "le": 2.0,
            "bound": "ours: a bigger robot does not fit between the walls or in its start disc",
        },
    )
    robot_mass: float = field(
        default=_ROBOT_MASS,
        metadata={
            "unit": "kg",
            "doc": "mass of the robot (a uniform disc)",
            "source": "ours: unit mass",
            "gt": 0.0,
            "le": 1000.0,
            "bound": "ours: with the force bounds, the robot still moves",
        },
    )
    robot_linear_damping: float = field(
        default=_ROBOT_LINEAR_DAMPING,
        metadata={
            "unit": "1/s",
            "doc": "linear viscous drag rate c: dv/dt = F/m - c v",
            "source": "paper §4.1 (viscous medium); value ours: stops within ~2 s",
            "gt": 0.0,
            "le": 100.0,
            "bound": "ours: beyond it an action moves the robot a few centimetres",
        },
    )
    robot_angular_damping: float = field(
        default=_ROBOT_ANGULAR_DAMPING,
        metadata={
            "unit": "1/s",
            "doc": "angular viscous drag rate k: dω/dt = τ/I - k ω",
            "source": "paper §4.1 (viscous medium); value ours: stops turning within ~1.5 s",
            "gt": 0.0,
            "le": 100.0,
            "bound": "ours: beyond it an action turns the robot a few degrees",
        },
    )
    robot_max_force: float = field(
        default=_ROBOT_MAX_FORCE,
        metadata={
            "live": True,  # an [[event]] may change it during a run (World.change)
            "unit": "N",
            "doc": "force along the heading for a motor command y1 = 1 (clip of set_motor)",
            "source": "paper §6 (~6 m per action): F_max = 6 m · m · c / 1 s",
            "gt": 0.0,
            "le": 1000.0,
            "bound": "ours: with a light robot, more makes it cross a wall within one physics step",
        },
    )
    robot_max_torque: float = field(
        default=_ROBOT_MAX_TORQUE,
        metadata={
            "live": True,  # an [[event]] may change it during a run (World.change)
            "unit": "N·m",
            "doc": "torque for a motor command y2 = 1 (clip of set_motor)",
            "source": "ours: |p2| = 1 turns ~π rad per action: τ_max = π · I · k / 1 s",
            "gt": 0.0,
            "le": 1000.0,
            "bound": "ours: the same, for turning",
        },
    )
    robot_friction: float = field(
        default=0.0,
        metadata={
            "unit": "1",
            "doc": "Coulomb friction coefficient of robot–wall contacts",
            "source": "ours: frictionless, so the robot slides along walls instead of being spun by them",
            "ge": 0.0,
            "le": 10.0,
            "bound": "ours: no real contact is this sticky",
        },
    )
    robot_start_radius: float = field(
        default=8.0,
        metadata={
            "unit": "m",
            "doc": "reset puts the robot at a uniform random point within this distance of the centre",
            "source": "ours: calibrated on reference policies (docs/reproduction.md): anywhere among the walls; "
            "started at the centre, where the prey paths cross, a robot that never moved outscored every controller",
            "ge": 0.0,
            "le": 1000.0,
            "bound": "ours: inside the region (checked against region_half_size too)",
        },
    )
    # --- predators (paper §4.1) ---
    predator_count: int = field(
        default=3,
        metadata={
            "unit": "1",
            "doc": "number of predators",
            "source": "ours: a few, so the robot is always chased",
            "ge": 1,
            "le": 100,
            "bound": "ours: every creature is stepped and sensed each tick; 100 keeps a run of minutes",
        },
    )
    predator_radius: float = field(
        default=0.4,
        metadata={
            "unit": "m",
            "doc": "radius of a predator's disc",
            "source": "ours: a bit larger than the robot",
            "gt": 0.0,
            "le": 5.0,
            "bound": "ours: bigger creatures cannot move between the walls",
        },
    )
    predator_speed: float = field(
        default=1.0,
        metadata={
            "live": True,  # an [[event]] may change it during a run (World.change)
            "unit": "m/s",
            "doc": "speed of a predator in either mode",
            "source": "ours: calibrated on reference policies (docs/reproduction.md): at 1.5 m/s the "
            "hand-written forager spent a third of every episode fleeing outside the region",
            "ge": 0.0,
            "le": 100.0,
            "bound": "ours: faster, a predator crosses the region between two ticks",
        },
    )
    predator_chase_probability: float = field(
        default=0.5,
        metadata={
            "live": True,  # an [[event]] may change it during a run (World.change)
            "unit": "1",
            "doc": "probability that a new mode is 'chase the robot' rather than 'straight in a random direction'",
            "source": "paper §4.1 (random alternation); value ours",
            "check": _probability_error,
        },
    )
    predator_pursuit_outside: bool = field(
        default=False,
        metadata={
            "unit": "1",
            "doc": "while the robot is outside the central region, every predator chases it, whatever its mode",
            "source": "paper §4.1: 'although it can reach any location in space, the robot is constantly "
            "chased by predators'",
        },
    )
    predator_respawn_min_distance: float = field(
        default=8.0,
        metadata={
            "unit": "m",
            "doc": "a predator that caught the robot reappears on the region's border at least this far from it",
            "source": "ours: so one predator cannot count a catch every tick",
            "ge": 0.0,
            "le": 2000.0,
            "bound": "ours: checked against the region's half-diagonal too",
        },
    )
    # --- prey (paper §4.1) ---
    prey_count: int = field(
        default=3,
        metadata={
            "unit": "1",
            "doc": "number of prey",
            "source": "ours: calibrated on reference policies (docs/reproduction.md): with 6, a robot that "
            "never moved was visited by enough prey to be paid for nothing",
            "ge": 1,
            "le": 100,
            "bound": "ours: every creature is stepped and sensed each tick; 100 keeps a run of minutes",
        },
    )
    prey_radius: float = field(
        default=0.25,
        metadata={
            "unit": "m",
            "doc": "radius of a prey's disc",
            "source": "ours: a bit smaller than the robot",
            "gt": 0.0,
            "le": 5.0,
            "bound": "ours: bigger creatures cannot move between the walls",
        },
    )
    prey_speed: float = field(
        default=0.8,
        metadata={
            "live": True,  # an [[event]] may change it during a run (World.change)
            "unit": "m/s",
            "doc": "speed of a prey in either mode",
            "source": "ours: slow enough to be caught",
            "ge": 0.0,
            "le": 100.0,
            "bound": "ours: faster, a prey crosses the region between two ticks",
        },
    )
    prey_homing_probability: float = field(
        default=0.5,
        metadata={
            "live": True,  # an [[event]] may change it during a run (World.change)
            "unit": "1",
            "doc": "probability that a new mode is 'toward a random point of the central region' "
            "rather than 'random direction'",
            "source": "paper §4.1 (random alternation); value ours",
            "check": _probability_error,
        },
    )
    prey_eaten_on_contact: bool = field(
        default=False,
        metadata={
            "unit": "1",
            "doc": "a prey the robot touches is eaten and reappears elsewhere (else the robot passes over it)",
            "source": "ours: calibrated on reference policies (docs/reproduction.md): the paper's reward is "
            "for proximity (§4.4) and §4.1 never says a prey disappears; eaten on contact, touching a prey "
            "ended its reward",
        },
    )
    prey_respawn_min_distance: float = field(
        default=3.0,
        metadata={
            "unit": "m",
            "doc": "an eaten prey reappears at a random free point of the region at least this far from the robot",
            "source": "ours: the next prey is not a free meal",
            "ge": 0.0,
            "le": 2000.0,
            "bound": "ours: checked against the region's half-diagonal too",
        },
    )
    # --- creature controllers (paper §4.1) ---
    creature_mode_min_duration: float = field(
        default=1.0,
        metadata={
            "unit": "s",
            "doc": "shortest duration of a creature's motion mode (uniform in [min, max])",
            "source": "ours: a few steps of straight motion",
            "gt": 0.0,
            "le": 3600.0,
            "bound": "ours: an hour of one mode is no alternation",
        },
    )
    creature_mode_max_duration: float = field(
        default=4.0,
        metadata={
            "unit": "s",
            "doc": "longest duration of a creature's motion mode (uniform in [min, max])",
            "source": "ours: about one action of the robot (paper §6: 0.5–4 s)",
            "gt": 0.0,
            "le": 3600.0,
            "bound": "ours: an hour of one mode is no alternation",
        },
    )
    # --- sensing (paper §4.2) ---
    ray_count: int = field(
        default=12,
        metadata={
            "unit": "1",
            "doc": "number of distance rays, evenly spaced, ray 0 straight ahead",
            "source": "paper §4.2 (one ray every 30°)",
            "ge": 4,
            "check": _ray_count_error,
            "le": 356,
            "bound": "ours: one ray per degree is far past the paper's 12, and each costs a ray cast per tick",
        },
    )
    ray_range: float = field(
        default=2.0,
        metadata={
            "unit": "m",
            "doc": "longest distance a ray reports, from the robot's rim; also the obstacle modality's max",
            "source": "ours: twice the wall penalty's reach (1 m); a linear model of distances that "
            "saturate far beyond it ranks actions near walls poorly (docs/learning.md)",
            "gt": 0.0,
            "le": 1000.0,
            "bound": "ours: the region's size",
        },
    )
    position_range: float = field(
        default=20.0,
        metadata={
            "unit": "m",
            "doc": "declared range of the prey/predator position components (clip to ±, noise scale)",
            "source": "ours: the region's width; farther creatures read as 20 m away",
            "gt": 0.0,
            "le": 10000.0,
            "bound": "ours: far beyond the region",
        },
    )
    velocity_range: float = field(
        default=3.0,
        metadata={
            "unit": "m/s",
            "doc": "declared range of the prey/predator velocity components (clip to ±, noise scale)",
            "source": "ours: twice the predator speed",
            "gt": 0.0,
            "le": 1000.0,
            "bound": "ours: far beyond any creature's speed",
        },
    )
    noise_fraction: float = field(
        default=0.1,
        metadata={
            "unit": "1",
            "doc": "probability that one percept component is tampered with noise",
            "source": "paper §4.2 (10% of the sensory data)",
            "check": _probability_error,
        },
    )
    noise_magnitude: float = field(
        default=0.1,
        metadata={
            "unit": "1",
            "doc": "noise standard deviation as a fraction of the component's maximal |value|",
            "source": "paper §4.2 (magnitude 10% of the maximal sensory value)",
            "ge": 0.0,
            "le": 10.0,
            "bound": "ours: noise ten times the signal is no percept",
        },
    )
    # --- physics stepping ---
    physics_substeps: int = field(
        default=2,
        metadata={
            "unit": "1",
            "doc": "pymunk steps per World.step call",
            "source": "ours: 1/120 s steps keep robot–wall contacts stiff at the top speed of 6 m/s",
            "ge": 1,
            "le": 100,
            "bound": "ours: each substep is a pymunk step per tick; 100 makes a run crawl",
        },
    )
    physics_iterations: int = field(
        default=10,
        metadata={
            "unit": "1",
            "doc": "contact solver iterations per pymunk step",
            "source": "ours: pymunk's default, enough for a few convex contacts",
            "ge": 1,
            "le": 1000,
            "bound": "ours: solver iterations per step; 1000 is 100x pymunk's default",
        },
    )
    collision_correction: float = field(
        default=0.7,
        metadata={
            "unit": "1",
            "doc": "fraction of an overlap the contact solver removes per tick (1/60 s)",
            "source": "ours: pymunk's default 0.1 lets creatures, whose velocity is imposed, sink ~15 cm into walls",
            "gt": 0.0,
            "lt": 1.0,
        },
    )
    collision_slop: float = field(
        default=0.005,
        metadata={
            "unit": "m",
            "doc": "allowed overlap of touching shapes before the solver pushes them apart",
            "source": "ours: pymunk's default 0.1 is sized for pixels, far too loose in metres",
            "ge": 0.0,
            "le": 1.0,
            "bound": "ours: an overlap of a metre is no contact",
        },
    )

    def __post_init__(self) -> None:
        for spec in fields(self):
            value = _coerced(spec.type, getattr(self, spec.name))
            object.__setattr__(self, spec.name, value)
            error = field_error(spec.name, value)
            if error is not None:
                raise ValueError(f"WorldParams.{spec.name}: {error}")
        for error in _cross_field_errors(self):
            raise ValueError(f"WorldParams: {error}")

    def to_dict(self) -> dict[str, Any]:
        """Return a plain JSON-able dict of every field (the walls as lists of lists)."""
        out: dict[str, Any] = {}
        for spec in fields(self):
            value = getattr(self, spec.name)
            if spec.name == "walls":
                value = [list(segment) for segment in value]
            out[spec.name] = value
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "WorldParams":
        """Build from a dict such as ``to_dict()`` returns; missing keys take their defaults.

        Raises ``ValueError`` for an unknown key or a bad value.
        """
        known = {spec.name for spec in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"WorldParams: unknown field(s) {', '.join(unknown)}")
        return cls(**data)


_FIELD_SPECS = {spec.name: spec for spec in fields(WorldParams)}
# What World.change may change while the world runs (a scenario's [[event]]): the fields marked "live".
LIVE_PARAMS = tuple(spec.name for spec in fields(WorldParams) if spec.metadata.get("live"))


def _coerced(annotation: Any, value: Any) -> Any:
    """Return ``value`` as the annotated type where that is lossless (int → float, lists → tuples)."""
    if annotation is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if annotation is not float and annotation not in (int, bool, str) and isinstance(value, (list, tuple)):
        if all(isinstance(s, (list, tuple)) for s in value):
            return tuple(
                tuple(float(n) if isinstance(n, int) and not isinstance(n, bool) else n for n in s) for s in value
            )
    return value


def field_error(name: str, value: Any) -> str | None:
    """Return why ``value`` is not acceptable for field ``name`` (type, bounds, check), or None."""
    spec = _FIELD_SPECS[name]
    annotation = spec.type
    if annotation in (float, int, bool, str):
        is_number_kind = annotation in (float, int)
        if is_number_kind and isinstance(value, bool):
            return f"a {annotation.__name__}, not a bool"
        accepted = (int, float) if annotation is float else annotation
        if not isinstance(value, accepted):
            return f"a {annotation.__name__}"
        if annotation is float and isinstance(value, float) and not math.isfinite(value):  # an int is finite
            return "a finite number"
    meta = spec.metadata
    unit = meta.get("unit", "")
    unit_text = f" {unit}" if unit and unit != "1" else ""
    if "ge" in meta and not value >= meta["ge"]:
        return f"at least {meta['ge']}{unit_text} (got {value})"
    if "gt" in meta and not value > meta["gt"]:
        return f"greater than {meta['gt']}{unit_text} (got {value})"
    if "le" in meta and not value <= meta["le"]:
        why = f"; {meta['bound']}" if "bound" in meta else ""
        return f"at most {meta['le']}{unit_text} (got {value}{why})"
    if "lt" in meta and not value < meta["lt"]:
        return f"less than {meta['lt']}{unit_text} (got {value})"
    check = meta.get("check")
    if check is not None:
        return check(value)
    return None


def _cross_field_errors(params: WorldParams) -> list[str]:
    """Return the invariants between fields that ``params`` breaks (empty when consistent)."""
    errors = []
    if params.creature_mode_max_duration < params.creature_mode_min_duration:
        errors.append("creature_mode_max_duration must be at least creature_mode_min_duration")
    # The farthest border point from any robot position is at least the half-diagonal away.
    if params.predator_respawn_min_distance >= math.sqrt(2.0) * params.region_half_size:
        errors.append("predator_respawn_min_distance must be less than the region's half-diagonal")
    if params.prey_respawn_min_distance >= math.sqrt(2.0) * params.region_half_size:
        errors.append("prey_respawn_min_distance must be less than the region's half-diagonal")
    if params.robot_start_radius >= params.region_half_size:
        errors.append("robot_start_radius must be less than region_half_size")
    # Terminal speeds under full command: v = F_max / (m c), ω = τ_max / (I k).  Faster, the robot
    # crosses a wall (2 × wall_radius) within one physics step and the simulation is meaningless.
    moment = 0.5 * params.robot_mass * params.robot_radius**2  # [kg·m²] uniform disc
    top_speed = params.robot_max_force / (params.robot_mass * params.robot_linear_damping)  # [m/s]
    top_turn = params.robot_max_torque / (moment * params.robot_angular_damping)  # [rad/s]
    if not top_speed <= MAX_TOP_SPEED:
        errors.append(
            f"robot_max_force / (robot_mass · robot_linear_damping) is the robot's top speed, "
            f"{top_speed:.3g} m/s; expected at most {MAX_TOP_SPEED:g} m/s (ours: faster, it "
            "crosses walls between physics steps)"
        )
    if not top_turn <= MAX_TOP_TURN_RATE:
        errors.append(
            f"robot_max_torque / (moment · robot_angular_damping) is the robot's top turn rate, "
            f"{top_turn:.3g} rad/s; expected at most {MAX_TOP_TURN_RATE:g} rad/s (ours: several "
            "turns per tick are no motion)"
        )
    return errors


MAX_TOP_SPEED = 100.0  # [m/s] ours: 16x the default 6 m/s; 1.7 m per 1/60 s tick
MAX_TOP_TURN_RATE = 100.0  # [rad/s] ours: 32x the default π rad/s
