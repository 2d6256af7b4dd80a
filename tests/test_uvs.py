"""Uncalibrated visual servoing: Broyden finds the Jacobian, the servo reaches targets, nothing blows up."""

import numpy as np
import pytest

from lerobot_staterep.control.uvs import UVSConfig, UVSController, broyden_update, clip_to_limit
from lerobot_staterep.envs.toy import ToyHandEyeEnv

LIMIT = np.array([0.01, 0.01])


def servo(features, start, target, steps=200, config=None, tolerance=1e-3):
    controller = UVSController(config or UVSConfig(), LIMIT)
    state = np.asarray(start, dtype=float)
    for t in range(steps):
        action = controller.act(features(state), features(np.asarray(target)))
        assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= LIMIT + 1e-12)
        state = state + action
        if np.linalg.norm(state - target) < tolerance:
            return t, controller
    return None, controller


def test_broyden_recovers_a_known_linear_jacobian_from_a_few_moves():
    true = np.array([[1.5, -0.4], [0.3, 2.0], [0.7, 0.1]])
    estimate = np.eye(3, 2)
    for da in (np.array([0.01, 0.0]), np.array([0.0, 0.01])):  # one move per action axis, as UVS explores
        estimate = broyden_update(estimate, true @ da, da)
    assert np.allclose(estimate, true, atol=1e-12)
    drifted = np.eye(3, 2)
    for da in np.random.default_rng(0).normal(size=(25, 2)):  # arbitrary moves converge too
        drifted = broyden_update(drifted, true @ da, da)
    assert np.allclose(drifted, true, atol=1e-6)
    assert np.allclose(broyden_update(true, true @ [1.0, 2.0], np.array([1.0, 2.0])), true), "exact J is a fixed point"


def test_exploration_measures_the_jacobian_of_a_linear_system_exactly():
    a = np.array([[2.0, 0.5], [-0.3, 1.5]])
    _, controller = servo(lambda s: a @ s, [0.05, 0.05], [0.0, 0.0], steps=3)
    assert np.allclose(controller.jacobian, a, atol=1e-9)


def test_uvs_drives_a_linear_system_to_its_target():
    a = np.array([[2.0, 0.5], [-0.3, 1.5], [1.0, 1.0]])
    steps, _ = servo(lambda s: a @ s, [0.08, -0.07], [0.01, 0.02])
    assert steps is not None and steps < 60


def test_uvs_drives_a_mildly_non_linear_system_to_its_target():
    def features(s):
        return np.array([np.sin(8 * s[0]) + 0.2 * s[1], s[1] + 3 * s[0] * s[1], np.tanh(5 * s[1])])

    steps, _ = servo(features, [0.09, -0.08], [-0.02, 0.03])
    assert steps is not None


def test_uvs_on_the_true_toy_state_succeeds_from_random_starts():
    env = ToyHandEyeEnv()
    successes = 0
    for seed in range(20):
        observation, info = env.reset(seed=seed)
        controller = UVSController(UVSConfig(), env.action_space.high)
        for _ in range(100):
            action = controller.act(observation["agent_pos"], info["target"])
            observation, _, terminated, _, info = env.step(action)
            if terminated:
                successes += info["is_success"]
                break
    env.close()
    assert successes == 20


@pytest.mark.parametrize("jacobian", [np.zeros((2, 2)), np.array([[1.0, 1.0], [1.0, 1.0]]),
                                      np.array([[1e-12, 0.0], [0.0, 1e12]])])  # fmt: skip
def test_a_singular_or_ill_conditioned_jacobian_never_gives_nan_or_an_action_beyond_the_limits(jacobian):
    controller = UVSController(UVSConfig(), LIMIT)
    controller.jacobian = jacobian
    controller._last_z, controller._last_action = np.zeros(2), np.zeros(2)
    for z in (np.array([1.0, -2.0]), np.array([1e9, 1e-9]), np.zeros(2)):
        action = controller.act(z, np.zeros(2))
        assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= LIMIT + 1e-15)


def test_features_that_do_not_react_to_actions_restart_exploration_without_nan():
    controller = UVSController(UVSConfig(), LIMIT)
    for _ in range(10):
        action = controller.act(np.ones(2), np.zeros(2))  # a frozen camera
        assert np.all(np.isfinite(action)) and np.all(np.abs(action) <= LIMIT)
    assert controller.act(np.array([np.nan, 0.0]), np.zeros(2)).tolist() == [0.0, 0.0]
    assert controller.exploring


def test_clipping_keeps_the_direction_of_the_command():
    clipped = clip_to_limit(np.array([0.04, -0.01]), LIMIT)
    assert np.allclose(clipped, [0.01, -0.0025])


def test_bad_gains_are_refused_naming_them():
    with pytest.raises(ValueError, match="gain must be positive, got 0"):
        UVSConfig(gain=0)


def test_the_wilson_interval_matches_its_textbook_values():
    from lerobot_staterep.analysis.success import wilson_interval

    low, high = wilson_interval(3, 10)
    assert low == pytest.approx(0.1078, abs=1e-4) and high == pytest.approx(0.6032, abs=1e-4)
    assert wilson_interval(50, 50)[1] == pytest.approx(1.0) and wilson_interval(50, 50)[0] == pytest.approx(0.9287, abs=1e-4)
    with pytest.raises(ValueError, match="successes must be in 0..n=5"):
        wilson_interval(6, 5)
