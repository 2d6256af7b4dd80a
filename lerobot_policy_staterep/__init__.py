"""Entry module LeRobot's plugin discovery imports (it matches this distribution's name exactly).

Importing it registers the package's LeRobot types: env configs ``staterep_*`` (and, in later layers,
policies and encoders) become choices of ``--env.type`` / ``--policy.type`` in LeRobot's own CLIs. LeRobot imports
it in every process, so it stays light: MuJoCo (and Mesa) load only when an env is made.
"""

import lerobot_staterep.envs.configs  # noqa: F401  (registers EnvConfig subclasses)
import lerobot_staterep.policies  # noqa: F401  (registers PreTrainedConfig subclasses staterep_uvs, staterep_reinforce)
