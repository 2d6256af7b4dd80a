"""The toy task's numbers, free of MuJoCo: the LeRobot config and the Gymnasium registration import them, so
LeRobot's plugin discovery does not load MuJoCo (or Mesa) in every LeRobot process. ``lerobot_staterep.envs.toy``
re-exports all of it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CAMERA = "top"
TOY_TASK_TEXT = "Move the blue tool marker onto the red target marker."
FPS = 10
MAX_EPISODE_STEPS = 100


@dataclass(frozen=True)
class ToyTaskSpec:
    """Geometry and limits of the toy task; one place for the numbers the env, sweep and demonstrator share."""

    image_size: int = 64
    half_width: float = 0.1
    target: tuple[float, float] = (0.04, -0.03)
    max_step: float = 0.01
    success_tolerance: float = 0.01
    tool_radius: float = 0.012
    target_radius: float = 0.015

    def __post_init__(self):
        require_positive("image_size", self.image_size)
        for name in ("half_width", "max_step", "success_tolerance"):
            require_positive(name, getattr(self, name))
        if any(abs(c) > self.half_width for c in self.target):
            raise ValueError(
                f"target {self.target} must lie in the task space [-{self.half_width}, {self.half_width}]^2"
            )

    @property
    def low(self) -> np.ndarray:
        return np.full(2, -self.half_width)

    @property
    def high(self) -> np.ndarray:
        return np.full(2, self.half_width)


def sample_start_state(spec: ToyTaskSpec, rng: np.random.Generator) -> np.ndarray:
    """A start state drawn uniformly from the task space, at least 3 tolerances from the target."""
    target = np.asarray(spec.target)
    while True:
        start = rng.uniform(spec.low, spec.high)
        if np.linalg.norm(start - target) > 3 * spec.success_tolerance:
            return start


def require_positive(name: str, value) -> None:
    if not value > 0:
        raise ValueError(f"{name} must be positive, got {value!r}")
