"""Reward from demonstrations: a task function of z^v that increases along the demonstrations, after Jin et al.
(2018), "Robot eye-hand coordination learning by watching human demonstrations: a task function approximation
approach", with the image state replaced by z^v as the paper does.

Jin et al. learn a task function whose value measures progress through the demonstrated task; the reward is its
change between steps. What we fit (closed form, deterministic), with e = (z^v - z^v*) / scale (scale: the
per-unit standard deviation over the demonstrations):

- the value of demonstration frame t is minus the distance still to go along its demonstration,
  y_t = -sum_{s >= t} |e_{s+1} - e_s|, so 0 at the goal and the same for equally far states of different
  demonstrations (time itself, t / T, is not a function of the state: a demonstration that starts near the goal
  starts at t = 0 too);
- y is regressed by ridge least squares on phi(e) = [1, e_i, e_i e_j (i <= j), |e|]: a quadratic form plus a cone,
  which can represent "closer to the goal is further along" for any metric, and little else, so the reward stays
  smooth and hard to exploit. Then

    f(z) = w . phi(e(z)),        r_t = f(z_{t+1}) - f(z_t).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


def task_features(e: np.ndarray) -> np.ndarray:
    """phi(e) = [1, e_i, e_i e_j for i <= j, |e|] of every row of ``e`` (N, k)."""
    e = np.atleast_2d(e)
    i, j = np.triu_indices(e.shape[1])
    norm = np.linalg.norm(e, axis=1, keepdims=True)
    return np.concatenate([np.ones((len(e), 1)), e, e[:, i] * e[:, j], norm], axis=1)


@dataclass
class TaskFunction:
    weights: np.ndarray
    target: np.ndarray
    scale: np.ndarray

    def __call__(self, z: np.ndarray) -> np.ndarray:
        """Estimated task value of latent(s) ``z`` (..., k): minus the (scaled) distance still to go, 0 at the goal."""
        z = np.asarray(z, dtype=np.float64)
        flat = z.reshape(-1, z.shape[-1])
        values = task_features((flat - self.target) / self.scale) @ self.weights
        return values.reshape(z.shape[:-1])

    def reward(self, z_before: np.ndarray, z_after: np.ndarray) -> float:
        """r_t = f(z_{t+1}) - f(z_t)."""
        return float(self(z_after) - self(z_before))

    def to_dict(self) -> dict:
        return {"weights": self.weights.tolist(), "target": self.target.tolist(), "scale": self.scale.tolist()}

    @classmethod
    def from_dict(cls, raw: dict) -> TaskFunction:
        return cls(**{k: np.asarray(v, dtype=np.float64) for k, v in raw.items()})


def fit_task_function(sequences: Sequence[np.ndarray], target: np.ndarray, ridge: float = 1e-3) -> TaskFunction:
    """Fit f on demonstration z^v sequences [(T_i, k)] ending at (or near) ``target`` (module docstring)."""
    if not sequences or any(len(s) < 2 for s in sequences):
        raise ValueError("the task function needs demonstrations of at least 2 frames each")
    target = np.asarray(target, dtype=np.float64).reshape(-1)
    stacked = np.concatenate(sequences)
    if stacked.shape[1] != target.shape[0]:
        raise ValueError(f"demonstrations have {stacked.shape[1]} features but the target has {target.shape[0]}")
    scale = stacked.std(axis=0)
    scale[scale < 1e-12] = 1.0
    features = task_features((stacked - target) / scale)
    to_go = []
    for sequence in sequences:
        steps = np.linalg.norm(np.diff(sequence / scale, axis=0), axis=1)
        to_go.append(-np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]]))
    gram = features.T @ features + ridge * len(features) * np.eye(features.shape[1])
    weights = np.linalg.solve(gram, features.T @ np.concatenate(to_go))
    return TaskFunction(weights=weights, target=target, scale=scale)
