"""``staterep_reinforce``: a LeRobot policy acting with the guided Gaussian policy of paper eq. 5 on z^v.

Building it fits, on the target dataset's demonstrations, the guidance map M (eq. 6), the task function whose
change is the reward (``control.reward``) and the feature statistics; ``staterep-policy`` then trains it with
guided REINFORCE on the toy env (``lerobot_staterep.policies.training``)."""

from __future__ import annotations

import numpy as np
import torch

from lerobot.policies.pretrained import PreTrainedPolicy

from lerobot_staterep.control.reinforce import GuidedGaussianPolicy, fit_guidance_map
from lerobot_staterep.control.reward import TaskFunction, fit_task_function
from lerobot_staterep.policies.common import ControlFeatures, action_feature, demonstration_features
from lerobot_staterep.policies.reinforce.configuration_staterep_reinforce import StateRepReinforceConfig


class StateRepReinforcePolicy(PreTrainedPolicy):
    config_class = StateRepReinforceConfig
    name = "staterep_reinforce"

    def __init__(self, config: StateRepReinforceConfig, **kwargs):
        super().__init__(config)
        config.validate_features()
        self.features = ControlFeatures(config)
        if config.guidance_map is None:
            fit_on_demonstrations(self.features, config)
        limit = np.full(action_feature(config).shape[0], config.action_limit)
        self.gaussian = GuidedGaussianPolicy(np.asarray(config.guidance_map), config.z_target, config.feature_mean,
                                             config.feature_std, limit, config.reinforce())  # fmt: skip
        self.task_function = TaskFunction.from_dict(config.task_function)
        self._generator = torch.Generator().manual_seed(config.seed)

    def get_optim_params(self) -> dict:
        return self.gaussian.parameters()

    def reset(self) -> None:
        pass

    @torch.no_grad()
    def select_action(self, batch: dict[str, torch.Tensor], **kwargs) -> torch.Tensor:
        z = self.features(batch).cpu().double().numpy()
        actions = [self.gaussian.act(z_b, self.config.deterministic, self._generator) for z_b in z]
        return torch.as_tensor(np.stack(actions), dtype=torch.float32)

    def predict_action_chunk(self, batch: dict[str, torch.Tensor], **kwargs) -> torch.Tensor:
        return self.select_action(batch).unsqueeze(1)

    def forward(self, batch: dict[str, torch.Tensor]):
        raise NotImplementedError("staterep_reinforce trains on an env with `staterep-policy`, not on a dataset")


def fit_on_demonstrations(features: ControlFeatures, config: StateRepReinforceConfig) -> None:
    """Fill the config's fitted fields from the target dataset's demonstrations."""
    z_sequences, action_sequences = demonstration_features(features, config)
    stacked = np.concatenate(z_sequences)
    config.guidance_map = fit_guidance_map(z_sequences, action_sequences).tolist()
    config.task_function = fit_task_function(z_sequences, np.asarray(config.z_target)).to_dict()
    config.feature_mean = stacked.mean(0).tolist()
    config.feature_std = np.maximum(stacked.std(0), 1e-8).tolist()
