"""The innate modal reward (paper §4.4): signs and shapes."""

import os

import pytest

import world.reward as reward_module
from world import MODAL_REWARD, MODALITIES, obstacle_reward, predator_reward, prey_reward, total_reward
from world.reward import OBSTACLE_SAFE_DISTANCE

# CI sets this (.ci/run): there the compiled rewards must have been built, not skipped.
REQUIRE_COMPILED = os.environ.get("SCHEMABOT_REQUIRE_COMPILED", "") not in ("", "0")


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


def test_modalities_are_the_three_names_and_each_has_a_reward():
    assert MODALITIES == ("obstacles", "prey", "predator")
    assert tuple(MODAL_REWARD) == MODALITIES


def test_obstacle_reward_is_zero_far_from_walls():
    far = OBSTACLE_SAFE_DISTANCE
    assert obstacle_reward(far, far, 10.0, 5.0) == 0.0


def test_obstacle_reward_is_negative_and_grows_steeper_towards_contact():
    distances = [0.0, 0.1, 0.3, 0.5, 0.7, 0.9]
    rewards = [obstacle_reward(d, 10.0, 10.0, 10.0) for d in distances]
    assert all(r < 0.0 for r in rewards)
    assert rewards == sorted(rewards)  # closer is worse
    steps = [b - a for a, b in zip(rewards, rewards[1:])]
    assert steps[0] > steps[-1] > 0.0  # the penalty rises faster near contact


def test_obstacle_reward_counts_each_close_direction():
    one = obstacle_reward(0.2, 10.0, 10.0, 10.0)
    for percept in [(10.0, 0.2, 10.0, 10.0), (10.0, 10.0, 0.2, 10.0), (10.0, 10.0, 10.0, 0.2)]:
        assert obstacle_reward(*percept) == pytest.approx(one)
    assert obstacle_reward(0.2, 0.2, 10.0, 10.0) == pytest.approx(2.0 * one)


def test_prey_reward_is_positive_and_better_closer():
    distances = [0.0, 0.5, 1.0, 2.0, 4.0, 6.0]
    rewards = [prey_reward(d, 0.0, 0.0, 0.0) for d in distances]
    assert all(r > 0.0 for r in rewards)
    assert rewards == sorted(rewards, reverse=True) and len(set(rewards)) == len(rewards)
    assert prey_reward(6.0, 0.0, 0.0, 0.0) > 0.01  # one action away still tells apart
    assert prey_reward(20.0, 0.0, 0.0, 0.0) < 1e-3  # near zero far away


def test_predator_reward_is_negative_and_worse_closer():
    distances = [0.0, 0.5, 1.0, 2.0, 4.0, 6.0]
    rewards = [predator_reward(0.0, d, 0.0, 0.0) for d in distances]
    assert all(r < 0.0 for r in rewards)
    assert rewards == sorted(rewards) and len(set(rewards)) == len(rewards)
    assert predator_reward(20.0, 0.0, 0.0, 0.0) > -1e-3


def test_creature_rewards_depend_on_distance_only():
    assert prey_reward(3.0, 4.0, 1.0, -2.0) == pytest.approx(prey_reward(-5.0, 0.0, 0.0, 0.0))
    assert predator_reward(0.0, -5.0, 3.0, 3.0) == pytest.approx(predator_reward(4.0, 3.0, 0.0, 0.0))


def test_total_reward_is_the_sum_of_the_three():
    obstacles, prey, predator = (0.5, 3.0, 3.0, 0.2), (1.0, 1.0, 0.0, 0.0), (2.0, -3.0, 1.0, 0.0)
    expected = obstacle_reward(*obstacles) + prey_reward(*prey) + predator_reward(*predator)
    assert total_reward(obstacles, prey, predator) == pytest.approx(expected)


@pytest.mark.parametrize("modality", MODALITIES)
def test_the_fused_affine_reward_equals_the_reward_of_the_affine_prediction(modality, compiled):
    import numpy as np

    from world.reward import affine_reward

    rng = np.random.default_rng(5)
    for _ in range(200):
        linear = rng.normal(0.0, 1.0, (4, 4))
        offset = rng.normal(0.0, 2.0, 4)
        m = rng.uniform(-3.0, 3.0, 4)
        fused = affine_reward(modality, linear.tolist(), offset.tolist(), compiled=compiled)(tuple(m.tolist()))
        prediction = (linear @ m + offset).tolist()
        assert fused == pytest.approx(MODAL_REWARD[modality](*prediction), rel=1e-12, abs=1e-12)


def test_the_fused_affine_reward_refuses_an_unknown_modality(compiled):
    from world.reward import affine_reward

    with pytest.raises(ValueError, match="unknown modality 'sound'"):
        affine_reward("sound", [[0.0] * 4] * 4, [0.0] * 4, compiled=compiled)


@pytest.mark.parametrize("modality", MODALITIES)
def test_the_fused_local_pass_is_bitwise_the_models_prediction_valued_by_the_reward(modality, compiled):
    # Bitwise, not approximately: the fused local pass replaced predict_from_base + reward in
    # the schemas, and the episodes (and their traces) must not change by a single bit.
    import numpy as np

    from actors.schema_model import LinearSchemaModel
    from world.reward import affine_action_gains

    rng = np.random.default_rng(6)
    for _ in range(100):
        model = LinearSchemaModel(rng.normal(0.0, 1.0, (4, 7)))
        m = tuple(rng.uniform(0.0, 2.0, 4).tolist())  # near walls and clear of them
        candidates = [tuple(q) for q in rng.uniform(-1.0, 1.0, (7, 2)).tolist()]
        now = float(rng.normal())
        base = model.base(m)
        expected = [MODAL_REWARD[modality](*model.predict_from_base(base, q1, q2)) - now for q1, q2 in candidates]
        assert affine_action_gains(modality, *model.affine_parts(), compiled=compiled)(m, candidates, now) == expected


def test_the_fused_local_pass_refuses_an_unknown_modality(compiled):
    from world.reward import affine_action_gains

    with pytest.raises(ValueError, match="unknown modality 'sound'"):
        affine_action_gains("sound", [[0.0] * 4] * 4, [0.0] * 4, [[0.0] * 2] * 4, compiled=compiled)


@pytest.mark.parametrize("modality", MODALITIES)
def test_the_fused_rewards_stay_bitwise_the_reward_with_constants_other_than_one(monkeypatch, modality, compiled):
    # The fused sources leave out multiplications by the bundled unit constants; with any others
    # they must multiply, in the reward's order, and still give the reward's bits.
    import numpy as np

    import world.reward as reward
    from actors.schema_model import LinearSchemaModel

    for name, value in (("OBSTACLE_WEIGHT", 0.7), ("_INVERSE_SAFE_DISTANCE", 1.0 / 1.3), ("PREY_WEIGHT", 2.5),
                        ("_INVERSE_PREY_LENGTH", 1.0 / 3.1), ("PREDATOR_WEIGHT", 0.3),
                        ("_INVERSE_PREDATOR_LENGTH", 1.0 / 1.7)):
        monkeypatch.setattr(reward, name, value)
    rng = np.random.default_rng(7)
    for _ in range(100):
        model = LinearSchemaModel(rng.normal(0.0, 1.0, (4, 7)))
        m = tuple(rng.uniform(0.0, 2.0, 4).tolist())
        candidates = [tuple(q) for q in rng.uniform(-1.0, 1.0, (5, 2)).tolist()]
        now = float(rng.normal())
        value = reward.MODAL_REWARD[modality]
        gains = reward.affine_action_gains(modality, *model.affine_parts(), compiled=compiled)(m, candidates, now)
        assert gains == [value(*model.predict_from_base(model.base(m), q1, q2)) - now for q1, q2 in candidates]
        linear, offset = model.affine_at(0.3, -0.4)
        prediction = [row[0] * m[0] + row[1] * m[1] + row[2] * m[2] + row[3] * m[3] + o
                      for row, o in zip(linear, offset)]
        assert reward.affine_reward(modality, linear, offset, compiled=compiled)(m) == value(*prediction)



@pytest.mark.parametrize("modality", MODALITIES)
def test_the_compiled_rewards_give_the_python_ones_bits_at_the_edges(modality):
    # Where the reward bends or saturates (contact, the safe distance, far away, zero), with
    # a percept of ints or a list, and candidates as lists: every result bitwise the Python one.
    import numpy as np

    _compiled_available()
    rng = np.random.default_rng(8)
    percepts = [(0.0, 0.0, 0.0, 0.0), (-0.0, 1.0, 1e-300, 20.0), (1, 2, 3, 4), [0.5, 0.99999999, 1.0, 1.0000001],
                (1e6, -1e6, 3.0, -3.0), (20.0, 20.0, 20.0, 20.0)]
    percepts += [tuple(v) for v in rng.uniform(-2.0, 21.0, (300, 4)).tolist()]
    for _ in range(20):
        linear = rng.normal(0.0, 1.0, (4, 4)).tolist()
        offset = rng.normal(0.0, 1.5, 4).tolist()
        action = rng.normal(0.0, 2.0, (4, 2)).tolist()
        centres = [reward_module.affine_reward(modality, linear, offset, compiled=c) for c in (False, True)]
        gains = [reward_module.affine_action_gains(modality, linear, offset, action, compiled=c) for c in (False, True)]
        candidates = [tuple(q) for q in rng.uniform(-1.0, 1.0, (6, 2)).tolist()] + [[0.25, -0.5], (0, 1)]
        for m in percepts:
            python, compiled = centres[0](m), centres[1](m)
            assert type(compiled) is float
            assert python.hex() == compiled.hex(), (m, python, compiled)  # hex: -0.0 and 0.0 differ too
            python, compiled = gains[0](m, candidates, 0.125), gains[1](m, candidates, 0.125)
            assert [g.hex() for g in python] == [g.hex() for g in compiled]
        assert gains[1](percepts[0], [], 0.0) == []


@pytest.mark.parametrize("bad, error", [((1.0, 2.0, 3.0), ValueError), ((1.0, 2.0, 3.0, 4.0, 5.0), ValueError),
                                        ((1.0, "x", 3.0, 4.0), TypeError), (None, TypeError)])
def test_the_compiled_rewards_refuse_what_the_python_ones_refuse(bad, error):
    _compiled_available()
    for compiled in (False, True):
        centre = reward_module.affine_reward("prey", [[1.0] * 4] * 4, [0.0] * 4, compiled=compiled)
        with pytest.raises(error):
            centre(bad)
        gains = reward_module.affine_action_gains("obstacles", [[1.0] * 4] * 4, [0.0] * 4, [[0.5] * 2] * 4,
                                                  compiled=compiled)
        with pytest.raises(error):
            gains(bad, [(0.0, 0.0)], 0.0)
        with pytest.raises((TypeError, ValueError)):
            gains((1.0, 2.0, 3.0, 4.0), [(0.0, 0.0, 1.0)], 0.0)
        with pytest.raises(TypeError):
            centre()


def test_the_compiled_rewards_refuse_coefficients_that_are_not_finite_or_the_wrong_shape():
    _compiled_available()
    with pytest.raises(ValueError, match="finite"):
        reward_module.affine_reward("obstacles", [[float("nan")] * 4] * 4, [0.0] * 4, compiled=True)
    with pytest.raises(ValueError, match="4 rows of 4"):
        reward_module.affine_reward("obstacles", [[1.0] * 3] * 4, [0.0] * 4, compiled=True)
    with pytest.raises(ValueError, match="4 rows of 2"):
        reward_module.affine_action_gains("prey", [[1.0] * 4] * 4, [0.0] * 4, [[1.0] * 2] * 3, compiled=True)


def test_the_implementation_is_compiled_when_built_and_python_when_asked_or_not_built(monkeypatch):
    monkeypatch.delenv(reward_module.PURE_PYTHON_VARIABLE, raising=False)
    built = reward_module._fused is not None
    assert reward_module.fused_implementation() == ("compiled" if built else "python")
    assert ("compiled" in repr(reward_module.affine_reward("prey", [[0.0] * 4] * 4, [0.0] * 4))) == built
    monkeypatch.setenv(reward_module.PURE_PYTHON_VARIABLE, "1")
    assert reward_module.fused_implementation() == "python"
    assert "compiled" not in repr(reward_module.affine_reward("prey", [[0.0] * 4] * 4, [0.0] * 4))
    monkeypatch.setattr(reward_module, "_fused", None)
    monkeypatch.delenv(reward_module.PURE_PYTHON_VARIABLE)
    assert reward_module.fused_implementation() == "python"
    with pytest.raises(RuntimeError, match="not built"):
        reward_module.affine_reward("prey", [[0.0] * 4] * 4, [0.0] * 4, compiled=True)
