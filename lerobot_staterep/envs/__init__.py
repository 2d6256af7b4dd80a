"""Simulation layer: MuJoCo scenes, Gymnasium envs and their LeRobot configs.

Gymnasium ids live in the ``lerobot_staterep`` namespace: ``gym.make("lerobot_staterep/ToyHandEye-v0")``.
Importing this package (or its LeRobot configs) does not import MuJoCo; only making an env does.
"""

import gymnasium as gym

from lerobot_staterep.envs.toy_spec import MAX_EPISODE_STEPS

GYM_NAMESPACE = "lerobot_staterep"
TOY_GYM_ID = f"{GYM_NAMESPACE}/ToyHandEye-v0"

if TOY_GYM_ID not in gym.registry:
    gym.register(
        id=TOY_GYM_ID, entry_point="lerobot_staterep.envs.toy:ToyHandEyeEnv", max_episode_steps=MAX_EPISODE_STEPS
    )
