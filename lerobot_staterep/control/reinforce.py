"""Guided REINFORCE on latent features (paper eqs. 4-6).

Policy (eq. 5): pi_theta(a | z) = N(a_hat(z) + mu_theta(z), Sigma_theta(z)), Sigma diagonal, with the guidance
action (eq. 6) a_hat(z) = norm(M (z* - z)), which pulls the state towards the target. ``norm`` scales the vector
down, keeping its direction, to the action limit (it is left alone when already inside it, so the pull fades
near the goal). M maps feature space to action space: the paper uses psi(z* - z) directly, which assumes every
feature axis is an action axis; a learned latent's axes may be rotated, flipped or more numerous than the
actions, so M is fitted by least squares on the demonstrations, a_t ~ M (z_{t+1} - z_t) (when dim z^v equals the
action dimension and the features are the action coordinates this recovers M = I).

Training (Sutton & Barto 2018, sec. 13.4, REINFORCE with baseline): for a batch of episodes, returns
G_t = sum_k gamma^k r_{t+k}, baseline b_t = the batch mean of G_t at step t, loss
-sum_t log pi(a_t | z_t) (G_t - b_t) / (number of steps), one Adam step per batch; the objective is eq. 4,
max_theta E[sum_t gamma^t r_t]. Rewards come from the task function of :mod:`lerobot_staterep.control.reward`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import nn

from lerobot_staterep.control.uvs import clip_to_limit


@dataclass
class ReinforceConfig:
    episodes: int = 200
    batch_episodes: int = 8
    gamma: float = 0.95
    lr: float = 3e-3
    hidden: int = 32
    init_std: float = 0.3  # initial exploration std, as a fraction of the action limit
    guidance_gain: float = 1.0
    seed: int = 0

    def __post_init__(self):
        for name in ("episodes", "batch_episodes", "lr", "hidden", "init_std"):
            if not getattr(self, name) > 0:
                raise ValueError(f"REINFORCE {name} must be positive, got {getattr(self, name)!r}")
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")


def fit_guidance_map(z_sequences: list[np.ndarray], action_sequences: list[np.ndarray]) -> np.ndarray:
    """M (action_dim, k) minimising sum_t |a_t - M (z_{t+1} - z_t)|^2 over the demonstrations."""
    dz = np.concatenate([np.diff(z, axis=0) for z in z_sequences])
    actions = np.concatenate([a[:-1] for a in action_sequences])
    if len(dz) < dz.shape[1]:
        raise ValueError(f"fitting the guidance map needs at least {dz.shape[1]} demonstrated moves, got {len(dz)}")
    solution, *_ = np.linalg.lstsq(dz, actions, rcond=None)
    return solution.T


class GuidedGaussianPolicy(nn.Module):
    """eq. 5: N(a_hat(z) + mu_theta(z), diag(sigma_theta(z)^2)); mu and log sigma from one small MLP on the
    standardised features (outputs in units of the action limit)."""

    def __init__(self, guidance_map, target, feature_mean, feature_std, action_limit, config: ReinforceConfig):
        super().__init__()
        as_tensor = lambda v: torch.as_tensor(np.asarray(v), dtype=torch.float32)  # noqa: E731
        self.register_buffer("guidance_map", as_tensor(guidance_map))
        self.register_buffer("target", as_tensor(target).reshape(-1))
        self.register_buffer("feature_mean", as_tensor(feature_mean).reshape(-1))
        self.register_buffer("feature_std", as_tensor(feature_std).reshape(-1).clamp_min(1e-8))
        self.register_buffer("action_limit", as_tensor(action_limit).reshape(-1))
        self.guidance_gain = config.guidance_gain
        dim_z, dim_a = self.target.numel(), self.action_limit.numel()
        self.net = nn.Sequential(nn.Linear(dim_z, config.hidden), nn.Tanh(), nn.Linear(config.hidden, 2 * dim_a))
        nn.init.zeros_(self.net[-1].weight)
        with torch.no_grad():
            self.net[-1].bias.copy_(torch.cat([torch.zeros(dim_a), torch.full((dim_a,), float(np.log(config.init_std)))]))

    def guidance(self, z: torch.Tensor) -> torch.Tensor:
        """eq. 6: norm(M (z* - z)) within the action limit."""
        direction = self.guidance_gain * (self.target - z) @ self.guidance_map.T
        ratio = (direction.abs() / self.action_limit).amax(-1, keepdim=True).clamp_min(1.0)
        return direction / ratio

    def distribution(self, z: torch.Tensor) -> torch.distributions.Normal:
        mu, log_std = self.net((z - self.feature_mean) / self.feature_std).chunk(2, dim=-1)
        mean = self.guidance(z) + mu * self.action_limit
        return torch.distributions.Normal(mean, log_std.clamp(-6, 1).exp() * self.action_limit)

    def act(self, z: np.ndarray, deterministic: bool = False, generator: torch.Generator | None = None) -> np.ndarray:
        with torch.no_grad():
            dist = self.distribution(torch.as_tensor(z, dtype=torch.float32).reshape(1, -1))
            sample = dist.mean if deterministic else dist.mean + dist.stddev * torch.randn(
                dist.mean.shape, generator=generator)  # fmt: skip
        return clip_to_limit(sample[0].double().numpy(), self.action_limit.double().numpy())


@dataclass
class Episode:
    features: list[np.ndarray] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)
    success: bool = False


def discounted_returns(rewards: list[float], gamma: float) -> np.ndarray:
    returns, running = np.zeros(len(rewards)), 0.0
    for t in reversed(range(len(rewards))):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns


def reinforce_loss(policy: GuidedGaussianPolicy, episodes: list[Episode], gamma: float) -> torch.Tensor:
    """REINFORCE with a per-step batch-mean baseline (module docstring)."""
    returns = [discounted_returns(e.rewards, gamma) for e in episodes]
    horizon = max(len(g) for g in returns)
    padded = np.full((len(returns), horizon), np.nan)
    for i, g in enumerate(returns):
        padded[i, : len(g)] = g
    baseline = np.nanmean(padded, axis=0)
    features = torch.as_tensor(np.concatenate([np.stack(e.features) for e in episodes]), dtype=torch.float32)
    actions = torch.as_tensor(np.concatenate([np.stack(e.actions) for e in episodes]), dtype=torch.float32)
    advantage = torch.as_tensor(np.concatenate([g - baseline[: len(g)] for g in returns]), dtype=torch.float32)
    log_prob = policy.distribution(features).log_prob(actions).sum(-1)
    return -(log_prob * advantage).mean()


def train_guided_reinforce(
    policy: GuidedGaussianPolicy,
    rollout: Callable[[GuidedGaussianPolicy, int], Episode],
    config: ReinforceConfig,
    on_batch: Callable[[int, list[Episode]], None] | None = None,
) -> list[dict]:
    """Run ``config.episodes`` episodes (``rollout(policy, episode_index)``) in batches, one policy-gradient step
    per batch. Raises FloatingPointError (and leaves ``policy`` at its last finite weights) if training diverges.
    Returns the per-episode history: total reward and success."""
    torch.manual_seed(config.seed)
    optimizer = torch.optim.Adam(policy.parameters(), lr=config.lr)
    history: list[dict] = []
    episode_index = 0
    while episode_index < config.episodes:
        batch = []
        for _ in range(min(config.batch_episodes, config.episodes - episode_index)):
            episode = rollout(policy, episode_index)
            batch.append(episode)
            history.append({"episode": episode_index, "reward": float(np.sum(episode.rewards)),
                            "success": bool(episode.success), "length": len(episode.rewards)})  # fmt: skip
            episode_index += 1
        last_good = {k: v.clone() for k, v in policy.state_dict().items()}
        loss = reinforce_loss(policy, batch, config.gamma)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if not torch.isfinite(loss) or not all(torch.isfinite(p).all() for p in policy.parameters()):
            policy.load_state_dict(last_good)
            raise FloatingPointError(
                f"guided REINFORCE diverged (loss {loss.item()}) after episode {episode_index}; the policy keeps its "
                "last finite weights. Lower the learning rate."
            )
        if on_batch is not None:
            on_batch(episode_index, batch)
    return history
