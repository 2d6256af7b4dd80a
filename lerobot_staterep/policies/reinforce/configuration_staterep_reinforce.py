"""Config of the ``staterep_reinforce`` policy: guided REINFORCE on z^v (``control.reinforce``, paper eqs. 4-6)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from lerobot_staterep.control.reinforce import ReinforceConfig
from lerobot_staterep.policies.common import ControlPolicyConfig


@PreTrainedConfig.register_subclass("staterep_reinforce")
@dataclass
class StateRepReinforceConfig(ControlPolicyConfig):
    episodes: int = 200
    batch_episodes: int = 8
    gamma: float = 0.95
    lr: float = 3e-3
    hidden: int = 32
    init_std: float = 0.3
    guidance_gain: float = 1.0
    seed: int = 0
    deterministic: bool = True  # evaluate the mean action (training always samples)
    # fitted on the demonstrations when the policy is built (eq. 6's map M, the task function, feature stats)
    guidance_map: list[list[float]] | None = None
    task_function: dict | None = None
    feature_mean: list[float] | None = None
    feature_std: list[float] | None = None

    def reinforce(self) -> ReinforceConfig:
        return ReinforceConfig(episodes=self.episodes, batch_episodes=self.batch_episodes, gamma=self.gamma,
                               lr=self.lr, hidden=self.hidden, init_std=self.init_std,
                               guidance_gain=self.guidance_gain, seed=self.seed)  # fmt: skip

    def __post_init__(self):
        super().__post_init__()
        self.reinforce()  # validates
