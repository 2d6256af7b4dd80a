"""After `pip install`, LeRobot's own discovery and env factory see the staterep types with no extra flag."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from lerobot.utils.feature_utils import dataset_to_policy_features
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.envs.factory import make_env, make_env_config
from lerobot.envs.utils import env_to_policy_features, preprocess_observation

import lerobot_policy_staterep  # noqa: F401


def test_lerobot_discovery_registers_staterep_toy_in_a_fresh_interpreter():
    script = textwrap.dedent(
        """
        from lerobot.envs.configs import EnvConfig
        assert "staterep_toy" not in EnvConfig.get_known_choices(), "registered before discovery ran"
        from lerobot.utils.import_utils import register_third_party_plugins
        register_third_party_plugins()
        assert "staterep_toy" in EnvConfig.get_known_choices()
        print("discovered")
        """
    )
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "discovered" in result.stdout


def test_lerobot_env_factory_builds_vectorised_toy_envs_with_lerobot_keys():
    config = make_env_config("staterep_toy", episode_length=4)
    vec = make_env(config, n_envs=2)["staterep_toy"][0]
    observation, info = vec.reset(seed=[0, 1])
    batch = preprocess_observation(observation)
    assert batch["observation.image"].shape == (2, 3, 64, 64)
    assert batch["observation.state"].shape == (2, 2)
    assert batch["observation.environment_state"].shape == (2, 4)
    assert np.allclose(info["target"], config.target)
    for _ in range(4):
        *_, truncated, _ = vec.step(np.zeros((2, 2), dtype=np.float32))
    assert truncated.all()
    vec.close()


def test_env_features_are_the_recorded_dataset_features(toy_dataset):
    root, repo_id, _ = toy_dataset
    dataset_features = dataset_to_policy_features(LeRobotDataset(repo_id, root=root).meta.features)
    env_features = env_to_policy_features(make_env_config("staterep_toy"))
    assert env_features.keys() <= dataset_features.keys()
    for key, feature in env_features.items():
        assert (feature.type, tuple(feature.shape)) == (dataset_features[key].type, tuple(dataset_features[key].shape))


def test_env_config_refuses_bad_values_naming_them():
    with pytest.raises(ValueError, match="image_size must be positive, got 0"):
        make_env_config("staterep_toy", image_size=0)
    with pytest.raises(ValueError, match="target"):
        make_env_config("staterep_toy", target=(1.0, 0.0))


def test_an_unknown_env_task_is_refused_listing_the_valid_tasks():
    with pytest.raises(ValueError, match="unknown --env.task='Bogus-v0' for staterep_toy; valid tasks: ToyHandEye-v0"):
        make_env(make_env_config("staterep_toy", task="Bogus-v0"))


def test_plugin_discovery_does_not_load_mujoco_in_every_lerobot_process():
    script = textwrap.dedent(
        """
        import os, sys
        import lerobot_policy_staterep
        from lerobot.envs.configs import EnvConfig
        assert "staterep_toy" in EnvConfig.get_known_choices()
        assert "mujoco" not in sys.modules, "importing the plugin imported mujoco"
        assert "LP_NUM_THREADS" not in os.environ, "importing the plugin set a renderer default"
        import lerobot_staterep.envs.render
        assert os.environ["LP_NUM_THREADS"] == "0", "the renderer sets its default before MuJoCo loads"
        print("light")
        """
    )
    env = {k: v for k, v in os.environ.items() if k != "LP_NUM_THREADS"}
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stderr
    assert "light" in result.stdout
