"""lerobot-staterep: state representations for hand-eye coordination learned from demonstrations.

Importing the package sets ``MUJOCO_GL=egl`` (headless offscreen rendering, no display needed) when the user has
not set it, before MuJoCo loads (import this package before ``mujoco`` for it to apply). The renderer's own
default, ``LP_NUM_THREADS``, is set in :mod:`lerobot_staterep.envs.render`, so that only processes that render
get it.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
