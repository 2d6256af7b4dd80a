"""Simulation layer: MuJoCo scenes, Gymnasium envs and their LeRobot configs.

Gymnasium ids live in the ``lerobot_staterep`` namespace: ``gym.make("lerobot_staterep/ToyHandEye-v0")``.
"""

import gymnasium as gym

import lerobot_staterep  # noqa: F401  (rendering defaults before MuJoCo loads)
from lerobot_staterep.envs.toy import MAX_EPISODE_STEPS

GYM_NAMESPACE = "lerobot_staterep"
TOY_GYM_ID = f"{GYM_NAMESPACE}/ToyHandEye-v0"

if TOY_GYM_ID not in gym.registry:
    gym.register(
        id=TOY_GYM_ID, entry_point="lerobot_staterep.envs.toy:ToyHandEyeEnv", max_episode_steps=MAX_EPISODE_STEPS
    )
