"""The innate modal reward (paper §4.4): signs, shapes, the [reward] section, and the fused forms."""

import itertools
import math
import os

import pytest

import world.reward as reward_module
from actors.registry import modal_reward, modality_names
from world import RewardParams
from world.reward import (
    OBSTACLE_SHAPES,
    predator_proximity,
    prey_proximity,
    wall_band,
    wall_contact,
    wall_proximity,
)

# CI sets this (.ci/run): there the compiled rewards must have been built, not skipped.
REQUIRE_COMPILED = os.environ.get("SCHEMABOT_REQUIRE_COMPILED", "") not in ("", "0")
DEFAULT = RewardParams()
CONTACT = modal_reward(RewardParams(obstacles="contact"))
PROXIMITY = modal_reward(RewardParams(obstacles="proximity"))
# Constants other than the bundled ones (not unit, not powers of two), for every shape.
ODD = RewardParams(
    contact_reach=0.37,
    safe_distance=1.3,
    obstacle_weight=0.7,
    prey_weight=2.5,
    prey_length=3.1,
    predator_weight=0.3,
    predator_length=1.7,
)
REWARDS = {
    "contact": CONTACT,
    "proximity": PROXIMITY,
    "odd contact": modal_reward(ODD),
    "odd proximity": modal_reward(RewardParams(**{**ODD.to_dict(), "obstacles": "proximity"})),
}


def _compiled_available():
    """Skip (or, with SCHEMABOT_REQUIRE_COMPILED, fail) a test of the compiled rewards when they are not built."""
    if reward_module._fused is None:
        if REQUIRE_COMPILED:
            pytest.fail("world._fused is not built, and SCHEMABOT_REQUIRE_COMPILED is set")
        pytest.skip("world._fused is not built (installed without a C compiler)")


@pytest.fixture(params=["python", "compiled"])
def compiled(request):
    """Each fused-reward test runs on both implementations (``compiled=`` of affine_reward)."""
    if request.param == "compiled":
        _compiled_available()
    return request.param == "compiled"


def obstacle_reward(*d):
    return PROXIMITY["obstacles"](*d)


def test_every_modality_has_a_reward_and_the_papers_three_are_bundled():
    assert tuple(CONTACT.functions) == tuple(CONTACT.shapes) == modality_names()
    assert modality_names()[:3] == ("obstacles", "prey", "predator")  # paper §4.2, summed in this order


def test_the_default_wall_reward_is_contact_with_a_short_reach():
    assert DEFAULT.obstacles == "contact" and 0.0 < DEFAULT.contact_reach < DEFAULT.safe_distance


def test_contact_is_zero_beyond_its_reach_and_graded_inside_it():
    reach = DEFAULT.contact_reach
    contact = CONTACT["obstacles"]
    assert contact(reach, reach, 2.0, 2.0) == 0.0
    assert contact(0.5, 0.6, 1.0, 2.0) == 0.0  # near but not touching: no penalty (proximity would)
    assert PROXIMITY["obstacles"](0.5, 0.6, 1.0, 2.0) < 0.0
    assert contact(0.0, 2.0, 2.0, 2.0) == -DEFAULT.obstacle_weight  # touching one wall: the full weight
    inside = [contact(d, 2.0, 2.0, 2.0) for d in (0.0, 0.25 * reach, 0.5 * reach, 0.75 * reach, 0.99 * reach)]
    assert inside == sorted(inside) and len(set(inside)) == len(inside)  # graded: predictions can rank actions


def test_a_prediction_nearer_contact_ranks_below_one_further_away():
    # Two predicted percepts of two actions: the one that ends nearer a wall is worth less, even
    # when neither prediction reaches contact (linear models never predict exact contact).
    contact = CONTACT["obstacles"]
    reach = DEFAULT.contact_reach
    nearer, further = (0.4 * reach, 2.0, 2.0, 2.0), (0.8 * reach, 2.0, 2.0, 2.0)
    assert contact(*nearer) < contact(*further) < 0.0


def test_the_contact_and_proximity_shapes_are_the_same_band_with_their_own_reach():
    d = (0.05, 0.2, 0.7, 1.5)
    assert wall_contact(*d, contact_reach=0.3, obstacle_weight=2.0) == wall_band(*d, 0.3, 2.0)
    assert wall_proximity(*d, safe_distance=1.0, obstacle_weight=2.0) == wall_band(*d, 1.0, 2.0)
    assert wall_band(0.15, 9.0, 9.0, 9.0, 0.3, 1.0) == pytest.approx(-0.25)


def test_obstacle_reward_is_zero_far_from_walls():
    far = DEFAULT.safe_distance
    assert obstacle_reward(far, far, 10.0, 5.0) == 0.0


def test_obstacle_reward_is_negative_and_grows_steeper_towards_contact():
    distances = [0.0, 0.1, 0.3, 0.5, 0.7, 0.9]
    rewards = [obstacle_reward(d, 10.0, 10.0, 10.0) for d in distances]
    assert all(r < 0.0 for r in rewards)
    assert rewards == sorted(rewards)  # closer is worse
    steps = [b - a for a, b in itertools.pairwise(rewards)]
    assert steps[0] > steps[-1] > 0.0  # the penalty rises faster near contact


def test_obstacle_reward_counts_each_close_direction():
    one = obstacle_reward(0.2, 10.0, 10.0, 10.0)
    for percept in [(10.0, 0.2, 10.0, 10.0), (10.0, 10.0, 0.2, 10.0), (10.0, 10.0, 10.0, 0.2)]:
        assert obstacle_reward(*percept) == pytest.approx(one)
    assert obstacle_reward(0.2, 0.2, 10.0, 10.0) == pytest.approx(2.0 * one)


def prey_reward(*m):
    return DEFAULT_REWARD["prey"](*m)


def predator_reward(*m):
    return DEFAULT_REWARD["predator"](*m)


DEFAULT_REWARD = modal_reward()  # every modality's, the default [reward]


def test_prey_reward_is_positive_and_better_closer():
    length = DEFAULT.prey_length  # [m] the decay length of the default [reward]
    distances = [0.0, 0.25 * length, 0.5 * length, length, 2.0 * length, 3.0 * length]
    rewards = [prey_reward(d, 0.0, 0.0, 0.0) for d in distances]
    assert all(r > 0.0 for r in rewards)
    assert rewards == sorted(rewards, reverse=True) and len(set(rewards)) == len(rewards)
    assert prey_reward(3.0 * length, 0.0, 0.0, 0.0) > 0.01  # a few decay lengths away still tells apart
    assert prey_reward(20.0 * length, 0.0, 0.0, 0.0) < 1e-3  # near zero far away


def test_predator_reward_is_negative_and_worse_closer():
    distances = [0.0, 0.5, 1.0, 2.0, 4.0, 6.0]
    rewards = [predator_reward(0.0, d, 0.0, 0.0) for d in distances]
    assert all(r < 0.0 for r in rewards)
    assert rewards == sorted(rewards) and len(set(rewards)) == len(rewards)
    assert predator_reward(20.0, 0.0, 0.0, 0.0) > -1e-3


def test_creature_rewards_depend_on_distance_only():
    assert prey_reward(3.0, 4.0, 1.0, -2.0) == pytest.approx(prey_reward(-5.0, 0.0, 0.0, 0.0))
    assert predator_reward(0.0, -5.0, 3.0, 3.0) == pytest.approx(predator_reward(4.0, 3.0, 0.0, 0.0))


def test_the_sections_constants_reach_the_functions_by_name():
    reward = modal_reward(ODD)
    assert reward["prey"](3.1, 0.0, 0.0, 0.0) == pytest.approx(2.5 / math.e)
    assert reward["predator"](0.0, 1.7, 0.0, 0.0) == pytest.approx(-0.3 / math.e)
    assert reward["obstacles"](0.0, 5.0, 5.0, 5.0) == pytest.approx(-0.7)
    assert prey_proximity(1.0, 0.0, 0.0, 0.0, prey_weight=1.0, prey_length=1.0) == pytest.approx(1 / math.e)
    assert predator_proximity(1.0, 0.0, 0.0, 0.0, predator_weight=2.0, predator_length=1.0) == pytest.approx(
        -2 / math.e
    )


def test_the_yardsticks_are_every_obstacle_shape_with_the_scenarios_constants():
    yardsticks = modal_reward(ODD).yardsticks()
    assert set(yardsticks) == set(OBSTACLE_SHAPES)
    assert {modality for modality, _ in yardsticks.values()} == {"obstacles"}  # the one modality with a choice
    assert yardsticks["contact"][1](0.0, 9.0, 9.0, 9.0) == pytest.approx(-0.7)
    assert yardsticks["proximity"][1](0.65, 9.0, 9.0, 9.0) == pytest.approx(-0.7 * 0.25)


def test_the_description_names_the_shape_and_its_constants():
    assert f"contact (reach {DEFAULT.contact_reach:g} m)" in CONTACT.describe()
    assert "proximity (band 1 m)" in PROXIMITY.describe()


@pytest.mark.parametrize("name", REWARDS)
@pytest.mark.parametrize("modality", modality_names())
def test_the_fused_affine_reward_is_bitwise_the_reward_of_the_affine_prediction(modality, name, compiled):
    # Bitwise: the fused forms replace "predict, then call the reward" in the schemas, and the
    # episodes (and their traces) must not change by a single bit.  Every shape, odd constants too.
    import numpy as np

    from actors.schema_model import LinearSchemaModel
    from world.reward import affine_reward

    reward = REWARDS[name]
    if compiled and reward.kernels[modality] is None:
        pytest.skip(f"{modality}'s {reward.shapes[modality]} shape has no compiled kernel")
    rng = np.random.default_rng(5)
    for _ in range(100):
        model = LinearSchemaModel(rng.normal(0.0, 1.0, (4, 7)))
        m = tuple(rng.uniform(0.0, 2.0, 4).tolist())  # near walls and clear of them
        linear, offset = model.affine_at(0.3, -0.4)
        prediction = [
            row[0] * m[0] + row[1] * m[1] + row[2] * m[2] + row[3] * m[3] + o
            for row, o in zip(linear, offset, strict=True)
        ]
        fused = affine_reward(modality, linear, offset, reward=reward, compiled=compiled)
        assert fused(m) == reward[modality](*prediction)


def test_the_fused_affine_reward_refuses_an_unknown_modality(compiled):
    from world.reward import affine_reward

    with pytest.raises(ValueError, match="unknown modality 'sound'"):
        affine_reward("sound", [[0.0] * 4] * 4, [0.0] * 4, reward=CONTACT, compiled=compiled)


@pytest.mark.parametrize("name", REWARDS)
@pytest.mark.parametrize("modality", modality_names())
def test_the_fused_local_pass_is_bitwise_the_models_prediction_valued_by_the_reward(modality, name, compiled):
    import numpy as np

    from actors.schema_model import LinearSchemaModel
    from world.reward import affine_action_gains

    reward = REWARDS[name]
    if compiled and reward.kernels[modality] is None:
        pytest.skip(f"{modality}'s {reward.shapes[modality]} shape has no compiled kernel")
    rng = np.random.default_rng(6)
    for _ in range(100):
        model = LinearSchemaModel(rng.normal(0.0, 1.0, (4, 7)))
        m = tuple(rng.uniform(0.0, 2.0, 4).tolist())
        candidates = [tuple(q) for q in rng.uniform(-1.0, 1.0, (7, 2)).tolist()]
        now = float(rng.normal())
        base = model.base(m)
        expected = [reward[modality](*model.predict_from_base(base, q1, q2)) - now for q1, q2 in candidates]
        gains = affine_action_gains(modality, *model.affine_parts(), reward=reward, compiled=compiled)
        assert gains(m, candidates, now) == expected


def test_the_fused_local_pass_refuses_an_unknown_modality(compiled):
    from world.reward import affine_action_gains

    with pytest.raises(ValueError, match="unknown modality 'sound'"):
        affine_action_gains("sound", [[0.0] * 4] * 4, [0.0] * 4, [[0.0] * 2] * 4, reward=CONTACT, compiled=compiled)


def test_a_shape_without_a_compiled_kernel_runs_its_python_definition(monkeypatch):
    # A researcher's new shape: one function, no C.  The valuation runs it and says so.
    def wall_dread(d_n, d_e, d_s, d_w, *, contact_reach, obstacle_weight):
        return -obstacle_weight * (min(d_n, d_e, d_s, d_w) < contact_reach)

    monkeypatch.setitem(OBSTACLE_SHAPES, "dread", wall_dread)
    reward = modal_reward(RewardParams(obstacles="dread"))
    fused = reward_module.affine_reward(
        "obstacles", [[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]], [0.0] * 4, reward=reward
    )
    assert fused((0.1, 1.0, 1.0, 1.0)) == -DEFAULT.obstacle_weight and fused((0.5, 1.0, 1.0, 1.0)) == 0.0
    expected = "python" if reward_module._fused is None else "compiled+python"
    assert reward_module.fused_implementation(reward) == expected
    if reward_module._fused is not None:
        with pytest.raises(RuntimeError, match="no compiled kernel"):
            reward_module.affine_reward("obstacles", [[0.0] * 4] * 4, [0.0] * 4, reward=reward, compiled=True)


@pytest.mark.parametrize("name", REWARDS)
@pytest.mark.parametrize("modality", [m for m in modality_names() if CONTACT.kernels[m] is not None])
def test_the_compiled_rewards_give_the_python_ones_bits_at_the_edges(modality, name):
    # Where the reward bends or saturates (contact, the reach, far away, zero), with
    # a percept of ints or a list, and candidates as lists: every result bitwise the Python one.
    import numpy as np

    _compiled_available()
    rng = np.random.default_rng(8)
    percepts = [
        (0.0, 0.0, 0.0, 0.0),
        (-0.0, 1.0, 1e-300, 20.0),
        (1, 2, 3, 4),
        [0.5, 0.99999999, 1.0, 1.0000001],
        (1e6, -1e6, 3.0, -3.0),
        (20.0, 20.0, 20.0, 20.0),
    ]
    percepts += [tuple(v) for v in rng.uniform(-2.0, 21.0, (300, 4)).tolist()]
    for _ in range(20):
        linear = rng.normal(0.0, 1.0, (4, 4)).tolist()
        offset = rng.normal(0.0, 1.5, 4).tolist()
        action = rng.normal(0.0, 2.0, (4, 2)).tolist()
        reward = REWARDS[name]
        centres = [
            reward_module.affine_reward(modality, linear, offset, reward=reward, compiled=c) for c in (False, True)
        ]
        gains = [
            reward_module.affine_action_gains(modality, linear, offset, action, reward=reward, compiled=c)
            for c in (False, True)
        ]
        candidates = [tuple(q) for q in rng.uniform(-1.0, 1.0, (6, 2)).tolist()] + [[0.25, -0.5], (0, 1)]
        for m in percepts:
            python, compiled = centres[0](m), centres[1](m)
            assert type(compiled) is float
            assert python.hex() == compiled.hex(), (m, python, compiled)  # hex: -0.0 and 0.0 differ too
            python, compiled = gains[0](m, candidates, 0.125), gains[1](m, candidates, 0.125)
            assert [g.hex() for g in python] == [g.hex() for g in compiled]
        assert gains[1](percepts[0], [], 0.0) == []


@pytest.mark.parametrize(
    "bad, error",
    [
        ((1.0, 2.0, 3.0), ValueError),
        ((1.0, 2.0, 3.0, 4.0, 5.0), ValueError),
        ((1.0, "x", 3.0, 4.0), TypeError),
        (None, TypeError),
    ],
)
def test_the_compiled_rewards_refuse_what_the_python_ones_refuse(bad, error):
    _compiled_available()
    for compiled in (False, True):
        centre = reward_module.affine_reward("prey", [[1.0] * 4] * 4, [0.0] * 4, reward=CONTACT, compiled=compiled)
        with pytest.raises(error):
            centre(bad)
        gains = reward_module.affine_action_gains(
            "obstacles", [[1.0] * 4] * 4, [0.0] * 4, [[0.5] * 2] * 4, reward=CONTACT, compiled=compiled
        )
        with pytest.raises(error):
            gains(bad, [(0.0, 0.0)], 0.0)
        with pytest.raises((TypeError, ValueError)):
            gains((1.0, 2.0, 3.0, 4.0), [(0.0, 0.0, 1.0)], 0.0)
        with pytest.raises(TypeError):
            centre()


def test_the_compiled_rewards_refuse_coefficients_that_are_not_finite_or_the_wrong_shape():
    _compiled_available()
    with pytest.raises(ValueError, match="finite"):
        reward_module.affine_reward("obstacles", [[float("nan")] * 4] * 4, [0.0] * 4, reward=CONTACT, compiled=True)
    with pytest.raises(ValueError, match="4 rows of 4"):
        reward_module.affine_reward("obstacles", [[1.0] * 3] * 4, [0.0] * 4, reward=CONTACT, compiled=True)
    with pytest.raises(ValueError, match="4 rows of 2"):
        reward_module.affine_action_gains(
            "prey", [[1.0] * 4] * 4, [0.0] * 4, [[1.0] * 2] * 3, reward=CONTACT, compiled=True
        )


def test_the_implementation_is_compiled_when_built_and_python_when_asked_or_not_built(monkeypatch):
    monkeypatch.delenv(reward_module.PURE_PYTHON_VARIABLE, raising=False)
    built = reward_module._fused is not None
    assert reward_module.fused_implementation(CONTACT) == ("compiled" if built else "python")
    assert (
        "compiled" in repr(reward_module.affine_reward("prey", [[0.0] * 4] * 4, [0.0] * 4, reward=CONTACT))
    ) == built
    monkeypatch.setenv(reward_module.PURE_PYTHON_VARIABLE, "1")
    assert reward_module.fused_implementation(CONTACT) == "python"
    assert "compiled" not in repr(reward_module.affine_reward("prey", [[0.0] * 4] * 4, [0.0] * 4, reward=CONTACT))
    monkeypatch.setattr(reward_module, "_fused", None)
    monkeypatch.delenv(reward_module.PURE_PYTHON_VARIABLE)
    assert reward_module.fused_implementation(CONTACT) == "python"
    with pytest.raises(RuntimeError, match="not built"):
        reward_module.affine_reward("prey", [[0.0] * 4] * 4, [0.0] * 4, reward=CONTACT, compiled=True)


@pytest.mark.parametrize(
    "setting, expected",
    [
        ('reward.obstacles="walls"', "[reward] obstacles = string 'walls': expected one of 'contact', 'proximity'"),
        ("reward.contact_reach=-0.1", "[reward] contact_reach = -0.1: expected > 0 and <= 2 [m]"),
        ("reward.prey_lenght=1.0", "[reward]: unknown key 'prey_lenght' (did you mean 'prey_length'?)"),
    ],
)
def test_a_bad_reward_section_is_one_line_and_exit_status_2(capsys, setting, expected):
    from runtime.cli import main

    assert main(["run", "random", "--duration", "1", "--set", setting]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and expected in err, err


def test_the_run_says_which_reward_scored_it_and_scores_it_by_every_yardstick():
    from runtime import load_scenario, run_scenario
    from runtime.runner import RunOptions

    summaries = {}
    for shape in OBSTACLE_SHAPES:
        scenario = load_scenario("random", {"scenario.duration": 20.0, "reward.obstacles": shape})
        summaries[shape] = run_scenario(scenario, RunOptions(handle_sigint=False)).summary
    for shape, summary in summaries.items():
        assert summary["reward"] == modal_reward(RewardParams(obstacles=shape)).describe()
        assert summary["accumulated_reward"] == summary[f"accumulated_reward_{shape}"]
    # random actions value nothing: the same episode, scored by the two yardsticks either way
    assert summaries["contact"]["accumulated_reward_proximity"] == summaries["proximity"]["accumulated_reward"]
    assert summaries["contact"]["wall_contact_seconds"] == summaries["proximity"]["wall_contact_seconds"]
