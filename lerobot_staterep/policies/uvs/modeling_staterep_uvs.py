"""``staterep_uvs``: a LeRobot policy that servos the time-varying factors z^v of an encoder (or the true state)
to the target z^v* with Broyden UVS, one controller per env of the vectorised batch."""

from __future__ import annotations

import numpy as np
import torch

from lerobot.policies.pretrained import PreTrainedPolicy

from lerobot_staterep.control.uvs import UVSController
from lerobot_staterep.policies.common import ControlFeatures, action_feature
from lerobot_staterep.policies.uvs.configuration_staterep_uvs import StateRepUVSConfig


class StateRepUVSPolicy(PreTrainedPolicy):
    config_class = StateRepUVSConfig
    name = "staterep_uvs"

    def __init__(self, config: StateRepUVSConfig, **kwargs):
        super().__init__(config)
        config.validate_features()
        self.features = ControlFeatures(config)
        self.action_dim = action_feature(config).shape[0]
        self.controllers: list[UVSController] = []

    def get_optim_params(self) -> dict:
        return {}

    def reset(self) -> None:
        """A new episode: every controller re-estimates its Jacobian."""
        self.controllers = []

    @torch.no_grad()
    def select_action(self, batch: dict[str, torch.Tensor], **kwargs) -> torch.Tensor:
        z = self.features(batch).cpu().double().numpy()
        if len(self.controllers) != len(z):
            limit = np.full(self.action_dim, self.config.action_limit)
            self.controllers = [UVSController(self.config.uvs(), limit) for _ in range(len(z))]
        target = self.features.z_target.cpu().double().numpy()
        actions = np.stack([c.act(z_b, target) for c, z_b in zip(self.controllers, z, strict=True)])
        return torch.as_tensor(actions, dtype=torch.float32)

    def predict_action_chunk(self, batch: dict[str, torch.Tensor], **kwargs) -> torch.Tensor:
        return self.select_action(batch).unsqueeze(1)

    def forward(self, batch: dict[str, torch.Tensor]):
        raise NotImplementedError("staterep_uvs has nothing to train: build it with `staterep-policy` and evaluate it")
