"""WorldParams: metadata complete for the scenario validator, checks, dict round trip."""

import json
import math
from dataclasses import fields

import pytest

from world import DEFAULT_WALLS, WorldParams, field_error


def test_every_field_has_unit_doc_and_source():
    for spec in fields(WorldParams):
        meta = spec.metadata
        for key in ("unit", "doc", "source"):
            assert isinstance(meta.get(key), str) and meta[key], f"{spec.name} lacks {key}"
        assert meta["source"].startswith(("paper §", "ours:")), f"{spec.name}: source {meta['source']!r}"


def test_field_types_are_the_declared_kinds():
    allowed = {float, int, bool, str, tuple[tuple[float, float, float, float], ...]}
    for spec in fields(WorldParams):
        assert spec.type in allowed, f"{spec.name}: {spec.type}"


def test_defaults_satisfy_their_own_checks():
    params = WorldParams()
    for spec in fields(WorldParams):
        assert field_error(spec.name, getattr(params, spec.name)) is None, spec.name


def test_round_trip_through_json():
    params = WorldParams(ray_count=20, walls=((0.0, 0.0, 1.0, 1.0),), prey_speed=1.25)
    data = json.loads(json.dumps(params.to_dict()))
    assert data["walls"] == [[0.0, 0.0, 1.0, 1.0]]
    assert WorldParams.from_dict(data) == params


def test_from_dict_takes_defaults_for_missing_keys_and_coerces_ints_and_lists():
    params = WorldParams.from_dict({"ray_range": 5, "walls": [[0, 0, 2, 0]]})
    assert params.ray_range == 5.0 and isinstance(params.ray_range, float)
    assert params.walls == ((0.0, 0.0, 2.0, 0.0),)
    assert params.prey_count == WorldParams().prey_count


def test_from_dict_rejects_unknown_keys():
    with pytest.raises(ValueError, match="ray_cuont"):
        WorldParams.from_dict({"ray_cuont": 12})


@pytest.mark.parametrize("count", [8, 16, 0, 2, 13])
def test_ray_count_must_be_four_times_an_odd_number(count):
    assert field_error("ray_count", count) is not None
    with pytest.raises(ValueError, match="ray_count"):
        WorldParams(ray_count=count)


@pytest.mark.parametrize("count", [4, 12, 20, 36])
def test_valid_ray_counts_are_accepted(count):
    assert WorldParams(ray_count=count).ray_count == count


@pytest.mark.parametrize(
    "name, value",
    [
        ("robot_radius", 0.0),
        ("robot_mass", -1.0),
        ("predator_chase_probability", 1.5),
        ("noise_fraction", -0.1),
        ("predator_count", 0),
        ("walls", ((0.0, 0.0, 0.0, 0.0),)),
        ("walls", ((0.0, 0.0, 1.0),)),
        ("walls", ((0.0, math.nan, 1.0, 1.0),)),
        ("ray_range", "far"),
        ("prey_count", True),
        ("ray_range", math.inf),
    ],
)
def test_bad_values_are_rejected_naming_the_field(name, value):
    with pytest.raises(ValueError, match=name):
        WorldParams(**{name: value})


def test_cross_field_invariants_are_checked():
    with pytest.raises(ValueError, match="creature_mode_max_duration"):
        WorldParams(creature_mode_min_duration=3.0, creature_mode_max_duration=2.0)
    with pytest.raises(ValueError, match="predator_respawn_min_distance"):
        WorldParams(region_half_size=5.0)


def test_max_force_moves_six_metres_per_unit_impulse_and_torque_turns_half_a_turn():
    params = WorldParams()
    # Total displacement of a linearly damped body = impulse / (m c); the biggest action's ∫y dt = 1 s.
    assert params.robot_max_force * 1.0 / (params.robot_mass * params.robot_linear_damping) == pytest.approx(6.0)
    moment = 0.5 * params.robot_mass * params.robot_radius**2
    assert params.robot_max_torque * 1.0 / (moment * params.robot_angular_damping) == pytest.approx(math.pi)


def test_default_walls_keep_the_centre_free():
    for x1, y1, x2, y2 in DEFAULT_WALLS:
        # distance from the origin to the segment
        ex, ey = x2 - x1, y2 - y1
        t = max(0.0, min(1.0, -(x1 * ex + y1 * ey) / (ex * ex + ey * ey)))
        assert math.hypot(x1 + t * ex, y1 + t * ey) >= 2.0
        assert max(abs(x1), abs(y1), abs(x2), abs(y2)) < WorldParams().region_half_size
