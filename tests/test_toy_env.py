"""The toy hand-eye task: deterministic, exact, clipped, and driveable through Gymnasium and LeRobot."""

import gymnasium as gym
import numpy as np
import pytest

from lerobot_staterep.envs import TOY_GYM_ID
from lerobot_staterep.envs.toy import ToyHandEyeEnv, ToyTaskSpec


@pytest.fixture
def env():
    env = ToyHandEyeEnv()
    yield env
    env.close()


def rollout_images(seed, steps=5):
    env = ToyHandEyeEnv()
    obs, _ = env.reset(seed=seed)
    images = [obs["pixels"]]
    for _ in range(steps):
        obs, *_ = env.step(np.array([0.004, -0.003]))
        images.append(obs["pixels"])
    env.close()
    return np.stack(images)


def test_same_seed_gives_the_same_images_bit_for_bit():
    assert np.array_equal(rollout_images(3), rollout_images(3))


def test_different_seeds_start_in_different_states():
    assert not np.array_equal(rollout_images(3, steps=0), rollout_images(4, steps=0))


def test_the_image_shows_the_tool_where_the_state_says(env):
    far_left, _ = env.reset(options={"start": [-0.08, 0.0]})
    far_right, _ = env.reset(options={"start": [0.08, 0.0]})
    blue = lambda img: (img[..., 2] > 150) & (img[..., 0] < 100)  # noqa: E731
    cols_left = np.nonzero(blue(far_left["pixels"]))[1]
    cols_right = np.nonzero(blue(far_right["pixels"]))[1]
    assert cols_left.size and cols_right.size
    assert cols_left.mean() < 20 and cols_right.mean() > 44


def test_info_exposes_ground_truth_state_and_target(env):
    obs, info = env.reset(seed=0)
    assert np.allclose(info["state"], obs["agent_pos"])
    assert np.allclose(info["target"], ToyTaskSpec().target)
    assert np.allclose(obs["environment_state"], np.concatenate([info["state"], info["target"]]))
    assert obs["pixels"].shape == (64, 64, 3) and obs["pixels"].dtype == np.uint8


def test_reaching_the_target_is_a_success_and_ends_the_episode(env):
    target = np.array(ToyTaskSpec().target)
    env.reset(options={"start": target + [0.015, 0.0]})
    _, _, terminated, _, info = env.step(np.array([-0.005, 0.0]))
    assert not terminated and not info["is_success"]
    _, reward, terminated, _, info = env.step(np.array([-0.005, 0.0]))
    assert terminated and info["is_success"]
    assert reward == pytest.approx(-0.005)


def test_actions_are_clipped_to_the_maximum_step_on_each_axis(env):
    env.reset(options={"start": [0.0, 0.0]})
    _, _, _, _, info = env.step(np.array([1.0, -0.002]))
    assert np.allclose(info["state"], [ToyTaskSpec().max_step, -0.002])


def test_the_tool_stays_inside_the_task_space(env):
    half = ToyTaskSpec().half_width
    env.reset(options={"start": [half - 0.001, -half + 0.001]})
    _, _, _, _, info = env.step(np.array([0.01, -0.01]))
    assert np.allclose(info["state"], [half, -half])


def test_bad_actions_and_starts_are_refused_with_the_value(env):
    env.reset(seed=0)
    with pytest.raises(ValueError, match="nan"):
        env.step(np.array([np.nan, 0.0]))
    with pytest.raises(ValueError, match="start state"):
        env.reset(options={"start": [5.0, 0.0]})


@pytest.mark.parametrize("field, value", [("image_size", 0), ("image_size", -64), ("max_step", 0.0)])
def test_non_positive_sizes_are_refused_naming_the_value(field, value):
    with pytest.raises(ValueError, match=f"{field} must be positive, got {value}"):
        ToyTaskSpec(**{field: value})


def test_image_size_is_configurable():
    env = ToyHandEyeEnv(image_size=32)
    obs, _ = env.reset(seed=0)
    env.close()
    assert obs["pixels"].shape == (32, 32, 3)


def test_gymnasium_make_in_the_package_namespace_applies_the_step_limit():
    env = gym.make(TOY_GYM_ID, max_episode_steps=3)
    env.reset(seed=0)
    truncated = [env.step(np.zeros(2))[3] for _ in range(3)]
    env.close()
    assert truncated == [False, False, True]
