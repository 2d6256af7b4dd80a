"""The one offscreen renderer every task uses.

MuJoCo's defaults are tuned for large interactive views: a 4096 px shadow map, 4x multisampling and a 640x480
offscreen buffer. For 64x64 observations of the toy scene rendered by Mesa's llvmpipe on a CPU those cost about
6.5x in throughput (about 570 frames/s with defaults against about 3,700 tuned, measured on 2 cores in
``benchmarks/render.py``, ``benchmarks/results/render.json``; DESIGN.md's 45 frames/s with defaults was another
scene), so :func:`tune_model_for_small_images` switches them off and sizes the buffer to the camera.

Importing this module also sets ``LP_NUM_THREADS=0`` when the user has not set it: Mesa's llvmpipe then
rasterises in the calling thread. For the 64x64 images used here its worker threads cost more than they save
(measured on 2 cores: about 2,500 frames/s with threads, 3,700 without, ``benchmarks/render.py``). It only
affects Mesa's software rasteriser, never a GPU driver, and only takes effect if Mesa is not loaded yet (Mesa
reads it once, when it loads).
"""

from __future__ import annotations

import os

import numpy as np

os.environ.setdefault("LP_NUM_THREADS", "0")

import mujoco  # noqa: E402  (after LP_NUM_THREADS)


def tune_model_for_small_images(model: mujoco.MjModel, width: int, height: int) -> None:
    """Shadows off, no multisampling, offscreen buffer exactly the image size (in place)."""
    model.vis.quality.shadowsize = 0
    model.vis.quality.offsamples = 0
    model.vis.global_.offwidth = width
    model.vis.global_.offheight = height


class FastRenderer:
    """Renders RGB images of ``camera`` from an ``MjData`` into preallocated uint8 buffers.

    ``tuned=False`` keeps MuJoCo's default quality settings; it exists so the benchmark can measure what the
    tuning buys, and tasks never use it.
    """

    def __init__(self, model: mujoco.MjModel, camera: str, width: int, height: int, tuned: bool = True):
        if width <= 0 or height <= 0:
            raise ValueError(f"image size must be positive, got width={width} height={height}")
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            raise ValueError(f"camera {camera!r} is not in the model")
        if tuned:
            tune_model_for_small_images(model, width, height)
        else:
            model.vis.global_.offwidth = max(width, model.vis.global_.offwidth)
            model.vis.global_.offheight = max(height, model.vis.global_.offheight)
        self.camera = camera
        self.width, self.height = width, height
        self._renderer = mujoco.Renderer(model, height=height, width=width)
        if tuned:
            flags = self._renderer.scene.flags
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
            flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
            flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0

    def render(self, data: mujoco.MjData, out: np.ndarray | None = None) -> np.ndarray:
        """One (H, W, 3) uint8 image of the current ``data``; written into ``out`` when given."""
        self._renderer.update_scene(data, camera=self.camera)
        return self._renderer.render(out=out)

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> FastRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
