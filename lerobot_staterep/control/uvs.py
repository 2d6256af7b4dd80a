"""Uncalibrated visual servoing (UVS) on latent features, after Jagersand et al. (1997) and the procedure of
Ramirez et al. (2016) that the paper follows, with the image error replaced by z^v - z^v*.

1. Exploration: at the start of an episode, one small move of ``exploration_step`` along each action axis j;
   the observed feature change gives the Jacobian column J[:, j] = dz / da_j.
2. Control: a = -gain * J^+ (z - z*), with damped least squares J^+ = J^T (J J^T + mu^2 I)^-1 (Wampler 1986;
   mu = ``damping`` * the largest singular value of J, so it scales with J), then scaled (direction kept) into
   the action limit.
3. Refinement: after every executed action, Broyden's rank-one update (Broyden 1965; Jagersand 1997)
   J <- J + rate * ((dz - J da) da^T) / (da^T da), skipped for tiny moves.

Never returns NaN or an action outside the limits: a non-finite Jacobian or feature restarts the exploration, and
a non-finite command becomes a zero action.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class UVSConfig:
    gain: float = 0.5
    exploration_step: float = 0.5  # fraction of the action limit for the exploratory moves
    broyden_rate: float = 1.0
    damping: float = 0.05
    min_update_norm: float = 1e-9  # Broyden updates are skipped for moves smaller than this

    def __post_init__(self):
        for name in ("gain", "exploration_step", "broyden_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"UVS {name} must be positive, got {getattr(self, name)!r}")
        if self.damping < 0:
            raise ValueError(f"UVS damping must be >= 0, got {self.damping!r}")


def damped_pseudo_inverse(jacobian: np.ndarray, damping: float) -> np.ndarray:
    """J^T (J J^T + mu^2 I)^-1 with mu = damping * sigma_max(J): the damped least-squares inverse."""
    mu = damping * (np.linalg.norm(jacobian, 2) if jacobian.size else 0.0)
    m = jacobian.shape[0]
    return jacobian.T @ np.linalg.inv(jacobian @ jacobian.T + (mu**2 + 1e-12) * np.eye(m))


def broyden_update(jacobian: np.ndarray, dz: np.ndarray, da: np.ndarray, rate: float = 1.0) -> np.ndarray:
    """Broyden's rank-one secant update: the smallest change of J that explains the last move dz = J da."""
    return jacobian + rate * np.outer(dz - jacobian @ da, da) / (da @ da)


def clip_to_limit(action: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Scale ``action`` down (keeping its direction) so every |a_j| <= limit_j."""
    ratio = np.max(np.abs(action) / limit)
    return action / ratio if ratio > 1 else action


class UVSController:
    """Stateful UVS: call :meth:`act` once per frame with the current features; :meth:`reset` per episode."""

    def __init__(self, config: UVSConfig, action_limit):
        self.config = config
        self.limit = np.asarray(action_limit, dtype=np.float64).reshape(-1)
        if np.any(self.limit <= 0) or not np.all(np.isfinite(self.limit)):
            raise ValueError(f"action limits must be positive and finite, got {self.limit}")
        self.reset()

    @property
    def action_dim(self) -> int:
        return self.limit.shape[0]

    def reset(self) -> None:
        self.jacobian: np.ndarray | None = None
        self._columns: list[np.ndarray] = []
        self._last_z: np.ndarray | None = None
        self._last_action: np.ndarray | None = None

    @property
    def exploring(self) -> bool:
        return self.jacobian is None

    def act(self, z: np.ndarray, z_target: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=np.float64).reshape(-1)
        z_target = np.asarray(z_target, dtype=np.float64).reshape(-1)
        if z.shape != z_target.shape:
            raise ValueError(f"features {z.shape} and target {z_target.shape} differ in size")
        if not np.all(np.isfinite(z)):
            self.reset()
            return np.zeros(self.action_dim)
        if self.exploring:
            action = self._explore(z, z_target)
        else:
            self._refine(z)
            action = self._command(z, z_target)
        self._last_z, self._last_action = z, action
        return action

    def _explore(self, z: np.ndarray, z_target: np.ndarray) -> np.ndarray:
        step = self.config.exploration_step * self.limit
        if self._last_z is not None:  # the change caused by the previous exploratory move
            axis = len(self._columns)
            self._columns.append((z - self._last_z) / step[axis])
        if len(self._columns) == self.action_dim:
            self.jacobian = np.stack(self._columns, axis=1)
            if not np.all(np.isfinite(self.jacobian)):
                self.reset()
                return np.zeros(self.action_dim)
            return self._command(z, z_target)
        move = np.zeros(self.action_dim)
        move[len(self._columns)] = step[len(self._columns)]
        return move

    def _refine(self, z: np.ndarray) -> None:
        da, dz = self._last_action, z - self._last_z
        if np.linalg.norm(da) > self.config.min_update_norm:
            updated = broyden_update(self.jacobian, dz, da, self.config.broyden_rate)
            if np.all(np.isfinite(updated)):
                self.jacobian = updated

    def _command(self, z: np.ndarray, z_target: np.ndarray) -> np.ndarray:
        action = -self.config.gain * damped_pseudo_inverse(self.jacobian, self.config.damping) @ (z - z_target)
        if not np.all(np.isfinite(action)):
            return np.zeros(self.action_dim)
        return clip_to_limit(action, self.limit)
