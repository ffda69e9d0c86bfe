"""The innate modal reward (paper §4.4): signs and shapes."""

import pytest

from world import MODAL_REWARD, MODALITIES, obstacle_reward, predator_reward, prey_reward, total_reward
from world.reward import OBSTACLE_SAFE_DISTANCE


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
def test_the_fused_affine_reward_equals_the_reward_of_the_affine_prediction(modality):
    import numpy as np

    from world.reward import affine_reward

    rng = np.random.default_rng(5)
    for _ in range(200):
        linear = rng.normal(0.0, 1.0, (4, 4))
        offset = rng.normal(0.0, 2.0, 4)
        m = rng.uniform(-3.0, 3.0, 4)
        fused = affine_reward(modality, linear.tolist(), offset.tolist())(tuple(m.tolist()))
        prediction = (linear @ m + offset).tolist()
        assert fused == pytest.approx(MODAL_REWARD[modality](*prediction), rel=1e-12, abs=1e-12)


def test_the_fused_affine_reward_refuses_an_unknown_modality():
    from world.reward import affine_reward

    with pytest.raises(ValueError, match="unknown modality 'sound'"):
        affine_reward("sound", [[0.0] * 4] * 4, [0.0] * 4)


@pytest.mark.parametrize("modality", MODALITIES)
def test_the_fused_local_pass_is_bitwise_the_models_prediction_valued_by_the_reward(modality):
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
        assert affine_action_gains(modality, *model.affine_parts())(m, candidates, now) == expected


def test_the_fused_local_pass_refuses_an_unknown_modality():
    from world.reward import affine_action_gains

    with pytest.raises(ValueError, match="unknown modality 'sound'"):
        affine_action_gains("sound", [[0.0] * 4] * 4, [0.0] * 4, [[0.0] * 2] * 4)


@pytest.mark.parametrize("modality", MODALITIES)
def test_the_fused_rewards_stay_bitwise_the_reward_with_constants_other_than_one(monkeypatch, modality):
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
        gains = reward.affine_action_gains(modality, *model.affine_parts())(m, candidates, now)
        assert gains == [value(*model.predict_from_base(model.base(m), q1, q2)) - now for q1, q2 in candidates]
        linear, offset = model.affine_at(0.3, -0.4)
        prediction = [row[0] * m[0] + row[1] * m[1] + row[2] * m[2] + row[3] * m[3] + o
                      for row, o in zip(linear, offset)]
        assert reward.affine_reward(modality, linear, offset)(m) == value(*prediction)
