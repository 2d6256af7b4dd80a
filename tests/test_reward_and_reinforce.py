"""The task function learned from demonstrations rewards progress, and guided REINFORCE improves on it."""

import numpy as np
import pytest
import torch

from lerobot_staterep.control.reinforce import (
    Episode,
    GuidedGaussianPolicy,
    ReinforceConfig,
    discounted_returns,
    fit_guidance_map,
    train_guided_reinforce,
)
from lerobot_staterep.control.reward import fit_task_function
from lerobot_staterep.demos.demonstrator import demonstration_path
from lerobot_staterep.envs.toy import ToyTaskSpec

SPEC = ToyTaskSpec()


def demonstrations(seeds):
    return [demonstration_path(SPEC, np.random.default_rng([s, 0])) for s in seeds]


def test_the_learned_reward_increases_along_held_out_demonstrations():
    task = fit_task_function(demonstrations(range(6)), SPEC.target)
    for path in demonstrations(range(100, 104)):
        progress = task(path)
        rewards = np.diff(progress)
        assert rewards.sum() > 0.6
        assert np.corrcoef(progress, np.arange(len(path)))[0, 1] > 0.9
        assert (rewards > -1e-3).mean() > 0.95


def test_the_guidance_map_recovers_how_features_respond_to_actions():
    rotation = np.array([[0.0, -2.0], [1.0, 0.0]])  # features are a rotated, scaled copy of the state
    paths = demonstrations(range(4))
    m = fit_guidance_map([p @ rotation.T for p in paths], [np.diff(p, axis=0, append=p[-1:]) for p in paths])
    assert np.allclose(m @ rotation, np.eye(2), atol=1e-6)


def test_discounted_returns_follow_the_definition():
    assert np.allclose(discounted_returns([1.0, 0.0, 2.0], 0.5), [1.5, 1.0, 2.0])


def toy_rollout(task, horizon=40):
    """Roll the policy on the noise-free toy state (the features are the true position)."""

    def rollout(policy, index):
        rng = np.random.default_rng(index)
        state = rng.uniform(SPEC.low, SPEC.high)
        generator = torch.Generator().manual_seed(index)
        episode = Episode()
        for _ in range(horizon):
            action = policy.act(state, generator=generator)
            after = np.clip(state + action, SPEC.low, SPEC.high)
            episode.features.append(state)
            episode.actions.append(action)
            episode.rewards.append(task.reward(state, after))
            state = after
            if np.linalg.norm(state - SPEC.target) < SPEC.success_tolerance:
                episode.success = True
                break
        return episode

    return rollout


def test_a_short_reinforce_run_raises_the_mean_episode_reward():
    paths = demonstrations(range(6))
    task = fit_task_function(paths, SPEC.target)
    # no guidance: the improvement must come from the policy gradient alone
    config = ReinforceConfig(episodes=240, batch_episodes=16, lr=3e-3, guidance_gain=0.0, init_std=0.5, seed=0)
    stacked = np.concatenate(paths)
    policy = GuidedGaussianPolicy(np.eye(2), SPEC.target, stacked.mean(0), stacked.std(0), [SPEC.max_step] * 2, config)
    history = train_guided_reinforce(policy, toy_rollout(task), config)
    rewards = np.array([h["reward"] for h in history])
    successes = np.array([h["success"] for h in history])
    assert rewards[-48:].mean() > rewards[:48].mean() + 0.5
    assert successes[-48:].mean() > successes[:48].mean() + 0.2


def test_guidance_alone_already_reaches_the_target():
    config = ReinforceConfig(init_std=1e-3)
    policy = GuidedGaussianPolicy(np.eye(2) * 50, SPEC.target, np.zeros(2), np.ones(2), [SPEC.max_step] * 2, config)
    episode = toy_rollout(fit_task_function(demonstrations(range(3)), SPEC.target), horizon=60)(policy, 0)
    assert episode.success


def test_a_diverging_run_stops_with_a_message_and_keeps_finite_weights():
    paths = demonstrations(range(3))
    task = fit_task_function(paths, SPEC.target)
    config = ReinforceConfig(episodes=8, batch_episodes=4, lr=1e30)
    policy = GuidedGaussianPolicy(np.eye(2), SPEC.target, np.zeros(2), np.ones(2), [SPEC.max_step] * 2, config)
    with pytest.raises(FloatingPointError, match="diverged"):
        train_guided_reinforce(policy, toy_rollout(task), config)
    assert all(torch.isfinite(p).all() for p in policy.parameters())
