"""The paper's noise-free 2-DOF toy hand-eye task, in MuJoCo.

A tool marker (the "hand", a blue disc) slides in a plane over a plain grey background towards a fixed red target
marker, seen from above by a fixed camera. The task state is the tool position s = (x, y) in the square
[-half_width, half_width]^2 (metres); an action is a planar displacement (dx, dy) per step, clipped to
``max_step`` on each axis; the episode succeeds when |s - s*| < ``success_tolerance`` and is truncated after
``max_episode_steps`` (Gymnasium's TimeLimit, set at registration).

Nothing is random but the start state, drawn from the env's seeded generator, so the same seed gives the same
images bit for bit. The whole task space can be rendered with :func:`task_space_sweep` (the paper's Fig. 5 renders
580 x 580 = 336,400 states).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import gymnasium as gym
import mujoco
import numpy as np

from lerobot_staterep.envs.render import FastRenderer
from lerobot_staterep.envs.toy_spec import (  # noqa: F401  (re-exported: the task's public names live here too)
    CAMERA,
    FPS,
    MAX_EPISODE_STEPS,
    TOY_TASK_TEXT,
    ToyTaskSpec,
    require_positive,
    sample_start_state,
)


def toy_scene_xml(spec: ToyTaskSpec) -> str:
    """MJCF of the toy scene: background plane, target disc, tool disc on two slide joints, top camera.

    The camera's field of view covers the task space plus one tool radius of margin, so the tool is fully
    visible at every state.
    """
    height = 0.5
    view_half = spec.half_width + 2 * spec.tool_radius
    fovy = math.degrees(2 * math.atan(view_half / height))
    tx, ty = spec.target
    return f"""
<mujoco model="staterep_toy">
  <option timestep="0.01"/>
  <visual>
    <headlight ambient="0.6 0.6 0.6" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
  </visual>
  <worldbody>
    <!-- a thin box, not a plane: MuJoCo draws planes as a grid of quads, ~1.4x slower on llvmpipe -->
    <geom name="background" type="box" pos="0 0 -0.001" size="{2 * view_half} {2 * view_half} 0.001"
          rgba="0.55 0.55 0.55 1" contype="0" conaffinity="0"/>
    <geom name="target" type="cylinder" pos="{tx} {ty} 0.001" size="{spec.target_radius} 0.001"
          rgba="0.85 0.1 0.1 1" contype="0" conaffinity="0"/>
    <body name="tool" pos="0 0 0.004">
      <joint name="tool_x" type="slide" axis="1 0 0"/>
      <joint name="tool_y" type="slide" axis="0 1 0"/>
      <geom name="tool" type="cylinder" size="{spec.tool_radius} 0.002" rgba="0.1 0.3 0.9 1"
            contype="0" conaffinity="0"/>
    </body>
    <camera name="{CAMERA}" pos="0 0 {height}" xyaxes="1 0 0 0 1 0" fovy="{fovy}"/>
  </worldbody>
</mujoco>
"""


class ToyScene:
    """The toy scene with its renderer: put the tool at a state, get the image. Shared by env and sweep.

    ``tuned=False`` renders with MuJoCo's default quality settings (for the benchmark only).
    """

    def __init__(self, spec: ToyTaskSpec, tuned: bool = True):
        self.spec = spec
        self.model = mujoco.MjModel.from_xml_string(toy_scene_xml(spec))
        self.data = mujoco.MjData(self.model)
        self.renderer = FastRenderer(self.model, CAMERA, spec.image_size, spec.image_size, tuned=tuned)

    def render_at(self, state: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Image of the scene with the tool at ``state`` (positions only: the task is kinematic)."""
        self.data.qpos[:2] = state
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)  # camera and light poses: mj_kinematics leaves them unset
        return self.renderer.render(self.data, out=out)

    def close(self) -> None:
        self.renderer.close()


class ToyHandEyeEnv(gym.Env):
    """Gymnasium env of the toy task.

    Observation (dict, LeRobot's keys): ``pixels`` (H, W, 3) uint8, ``agent_pos`` = tool (x, y),
    ``environment_state`` = (tool x, tool y, target x, target y). ``info`` carries the ground truth:
    ``state``, ``target`` and ``is_success``. Reward is the negative distance to the target.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(self, render_mode: str = "rgb_array", **spec_kwargs):
        if render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}")
        if "target" in spec_kwargs:
            spec_kwargs["target"] = tuple(float(c) for c in spec_kwargs["target"])
        self._task = ToyTaskSpec(**spec_kwargs)
        self.render_mode = render_mode
        self.task = "ToyHandEye-v0"  # LeRobot's eval reads `task` and `task_description` from every env
        self.task_description = TOY_TASK_TEXT
        self._scene = ToyScene(self._task)
        size, hw = self._task.image_size, self._task.half_width
        self.observation_space = gym.spaces.Dict(
            {
                "pixels": gym.spaces.Box(0, 255, (size, size, 3), np.uint8),
                "agent_pos": gym.spaces.Box(-hw, hw, (2,), np.float64),
                "environment_state": gym.spaces.Box(-hw, hw, (4,), np.float64),
            }
        )
        ms = self._task.max_step
        self.action_space = gym.spaces.Box(-ms, ms, (2,), np.float32)
        self._target = np.asarray(self._task.target, dtype=np.float64)
        self._state = np.zeros(2)
        self._image = np.empty((size, size, 3), np.uint8)

    @property
    def task_spec(self) -> ToyTaskSpec:
        return self._task

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        start = None if options is None else options.get("start")
        if start is None:
            self._state = sample_start_state(self._task, self.np_random)
        else:
            self._state = self._checked_state(start)
        return self._observe(), self._info()

    def step(self, action):
        action = np.asarray(action, dtype=np.float64).reshape(-1)
        if action.shape != (2,) or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be 2 finite numbers (dx, dy), got {action!r}")
        step = np.clip(action, -self._task.max_step, self._task.max_step)
        self._state = np.clip(self._state + step, self._task.low, self._task.high)
        info = self._info()
        reward = -float(np.linalg.norm(self._state - self._target))
        return self._observe(), reward, info["is_success"], False, info

    def render(self) -> np.ndarray:
        return self._image.copy()

    def close(self) -> None:
        self._scene.close()

    def _checked_state(self, state) -> np.ndarray:
        state = np.asarray(state, dtype=np.float64).reshape(-1)
        if state.shape != (2,) or np.any(np.abs(state) > self._task.half_width):
            raise ValueError(
                f"start state must be (x, y) in [-{self._task.half_width}, {self._task.half_width}]^2, got {state!r}"
            )
        return state

    def _observe(self) -> dict:
        self._scene.render_at(self._state, out=self._image)
        return {
            "pixels": self._image.copy(),
            "agent_pos": self._state.copy(),
            "environment_state": np.concatenate([self._state, self._target]),
        }

    def _info(self) -> dict:
        success = bool(np.linalg.norm(self._state - self._target) < self._task.success_tolerance)
        return {"is_success": success, "state": self._state.copy(), "target": self._target.copy()}


def task_space_grid(n: int, half_width: float) -> np.ndarray:
    """The (n*n, 2) states of an n x n grid over the task space in row-major order.

    Row i holds y = ys[i] and column j holds x = xs[j], both ``linspace(-half_width, half_width, n)``;
    flat index k = i * n + j, so ``values.reshape(n, n)`` is a map with y along rows (``origin="lower"``).
    """
    require_positive("grid size n", n)
    axis = np.linspace(-half_width, half_width, n)
    ys, xs = np.meshgrid(axis, axis, indexing="ij")
    return np.stack([xs.ravel(), ys.ravel()], axis=1)


def task_space_sweep(
    n: int = 580, chunk_size: int = 4096, spec: ToyTaskSpec | None = None
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Render every state of the n x n task-space grid, yielding ``(states, images)`` chunks in row-major order.

    Chunks are (k, 2) float64 states and (k, H, W, 3) uint8 images, k <= ``chunk_size``; only one chunk is alive
    at a time (the full 580 x 580 sweep at 64x64 would be 4.1 GB). The image buffer is reused between chunks:
    copy a chunk if you keep it past the next iteration.
    """
    require_positive("chunk_size", chunk_size)
    spec = spec or ToyTaskSpec()
    states = task_space_grid(n, spec.half_width)
    scene = ToyScene(spec)
    buffer = np.empty((min(chunk_size, len(states)), spec.image_size, spec.image_size, 3), np.uint8)
    try:
        for start in range(0, len(states), chunk_size):
            chunk = states[start : start + chunk_size]
            images = buffer[: len(chunk)]
            for i, state in enumerate(chunk):
                scene.render_at(state, out=images[i])
            yield chunk, images
    finally:
        scene.close()
