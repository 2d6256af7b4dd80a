"""lerobot-staterep: state representations for hand-eye coordination learned from demonstrations.

Importing the package chooses two rendering defaults, each only when the user has not set it, and before MuJoCo
or Mesa load (import this package before ``mujoco`` for them to apply):

- ``MUJOCO_GL=egl``: headless offscreen rendering, no display needed.
- ``LP_NUM_THREADS=0``: Mesa's llvmpipe rasterises in the calling thread. For the 64x64 images used here its
  worker threads cost more than they save (measured on 2 cores: about 2,000 frames/s with threads, 3,200 without,
  ``benchmarks/render.py``). It only affects Mesa's software rasteriser, never a GPU driver.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("LP_NUM_THREADS", "0")

__version__ = "0.1.0"
