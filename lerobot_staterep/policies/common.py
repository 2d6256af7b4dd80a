"""What both controller policies share: their config fields, the features they servo on (z^v = psi(phi(I)) or
the true task state), the target z^v*, and LeRobot's processors.

A policy is built once from an encoder folder (with its ``time_varying_factors.json``) and a target: the final
frames of a demonstration dataset or a goal image. Building stores the encoder's config, psi's units and z^v* in
the policy config and the encoder weights in the policy's ``model.safetensors``, so a saved policy folder runs
under ``lerobot-eval --policy.path=...`` on its own. ``features="ground_truth"`` servos on
``observation.state`` (the true tool position) instead: the oracle row of the success table.

This adapter layer also reads psi (``analysis.time_varying``) and demonstration frames (``demos.frames``):
the controllers must use exactly the units and frames the analysis selected.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import draccus
import numpy as np
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.configs.policies import PreTrainedConfig
from lerobot.optim.optimizers import AdamConfig
from lerobot.processor import (
    AddBatchDimensionProcessorStep,
    DeviceProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    RenameObservationsProcessorStep,
)
from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action
from lerobot.utils.constants import (
    ACTION,
    OBS_IMAGE,
    OBS_STATE,
    POLICY_POSTPROCESSOR_DEFAULT_NAME,
    POLICY_PREPROCESSOR_DEFAULT_NAME,
)

from lerobot_staterep.analysis.latents import check_image_shape
from lerobot_staterep.analysis.time_varying import load_psi
from lerobot_staterep.encoders import EncoderConfig, StateEncoder, load_encoder, make_encoder

FEATURE_SOURCES = ("latent", "ground_truth")


@dataclass
class ControlPolicyConfig(PreTrainedConfig):
    """Fields of both controller policies (not registered itself)."""

    features: str = "latent"  # latent: z^v of the encoder; ground_truth: observation.state (oracle)
    encoder_path: str | None = None  # encoder folder holding time_varying_factors.json (latent features)
    target_dataset_root: str | None = None  # z^v* from the final frames of this dataset's episodes ...
    target_dataset_repo_id: str = "local/staterep_toy"
    target_episodes: list[int] | None = None
    target_frames: int = 1  # ... averaged over this many last frames per episode
    goal_image: str | None = None  # ... or from one goal image (PNG)
    action_limit: float = 0.01
    # filled when the policy is built, so a saved policy needs neither the encoder folder nor the dataset
    encoder_config: dict | None = None
    units: list[int] | None = None
    z_target: list[float] | None = None
    push_to_hub: bool = False

    def __post_init__(self):
        super().__post_init__()
        if self.features not in FEATURE_SOURCES:
            raise ValueError(f"unknown --policy.features={self.features!r}; expected one of {FEATURE_SOURCES}")
        if not self.action_limit > 0:
            raise ValueError(f"--policy.action_limit must be positive, got {self.action_limit}")
        if not self.target_frames > 0:
            raise ValueError(f"--policy.target_frames must be positive, got {self.target_frames}")

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(lr=3e-3)

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        needed = OBS_IMAGE if self.features == "latent" else OBS_STATE
        if self.input_features and needed not in self.input_features:
            raise ValueError(
                f"a {self.type} policy on {self.features} features needs input feature {needed!r}; "
                f"the env provides {sorted(self.input_features)}"
            )


class ControlFeatures(torch.nn.Module):
    """z^v of a LeRobot batch and the target z^v*, for either feature source."""

    def __init__(self, config: ControlPolicyConfig):
        super().__init__()
        self.config = config
        self.encoder: StateEncoder | None = None
        if config.features == "latent":
            self.encoder = self._make_encoder(config)
            if config.units is None:
                config.units = load_psi(config.encoder_path).units
            if not config.units:
                raise ValueError(f"encoder {config.encoder_path} has no time-varying factors to servo on")
            image = (config.input_features or {}).get(OBS_IMAGE)
            if image is not None:
                check_image_shape(self.encoder, tuple(image.shape), "the env")
        if config.z_target is None:
            config.z_target = self._target().tolist()
        self.register_buffer("z_target", torch.tensor(config.z_target, dtype=torch.float32))

    @staticmethod
    def _make_encoder(config: ControlPolicyConfig) -> StateEncoder:
        if config.encoder_path is not None and Path(config.encoder_path).exists():
            encoder = load_encoder(config.encoder_path)
            config.encoder_config = encoder.config.to_dict()
            return encoder
        if config.encoder_config is None:
            raise ValueError("--policy.encoder_path is required for latent features (an encoder folder with psi)")
        raw = dict(config.encoder_config)
        return make_encoder(draccus.decode(EncoderConfig.get_choice_class(raw.pop("type")), raw)).eval()

    @torch.no_grad()
    def __call__(self, batch: dict[str, Any]) -> torch.Tensor:
        """(B, k) features of a batch."""
        if self.encoder is None:
            return batch[OBS_STATE].float()
        return self.encoder.encode(batch[OBS_IMAGE])[:, self.config.units]

    def _target(self) -> np.ndarray:
        if self.config.goal_image is not None:
            from PIL import Image

            image = torch.from_numpy(np.array(Image.open(self.config.goal_image).convert("RGB"))).permute(2, 0, 1)
            if self.encoder is None:
                raise ValueError("a goal image gives a latent target; ground-truth features need a target dataset")
            check_image_shape(self.encoder, tuple(image.shape), f"goal image {self.config.goal_image}")
            return self({OBS_IMAGE: image.unsqueeze(0)})[0].cpu().numpy()
        if self.config.target_dataset_root is None:
            raise ValueError("the target z^v* needs --policy.target_dataset_root=<dataset> or --policy.goal_image=<png>")
        return final_frame_features(self, self.config)


def demonstration_features(features: ControlFeatures, config: ControlPolicyConfig):
    """Per-episode features [(T_i, k)] and actions [(T_i, action_dim)] of the target dataset's episodes."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_staterep.demos.frames import load_frames, select_episodes

    if config.target_dataset_root is None:
        raise ValueError(f"a {config.type} policy needs demonstrations: --policy.target_dataset_root=<dataset>")
    dataset = LeRobotDataset(config.target_dataset_repo_id, root=config.target_dataset_root)
    episodes = select_episodes(dataset, config.target_episodes)
    index = np.asarray(dataset.hf_dataset["episode_index"])
    actions = np.asarray(dataset.hf_dataset[ACTION], dtype=np.float64)
    if features.encoder is None:
        if OBS_STATE not in dataset.meta.features or tuple(dataset.meta.features[OBS_STATE]["shape"]) != (2,):
            raise ValueError(f"target dataset {config.target_dataset_root} has no 2-D {OBS_STATE} (tool position)")
        states = np.asarray(dataset.hf_dataset[OBS_STATE], dtype=np.float64)
        z = [states[index == e] for e in episodes]
    else:
        frames = load_frames(dataset, episodes=episodes)
        check_image_shape(features.encoder, frames.image_shape, f"target dataset {config.target_dataset_root}")
        z = [features({OBS_IMAGE: frames.images[frames.episode_index == e]}).cpu().double().numpy() for e in episodes]
    return z, [actions[index == e] for e in episodes]


def final_frame_features(features: ControlFeatures, config: ControlPolicyConfig) -> np.ndarray:
    """Mean features of the last ``target_frames`` frames of every selected episode of the target dataset."""
    z, _ = demonstration_features(features, config)
    return np.concatenate([sequence[-config.target_frames :] for sequence in z]).mean(0)


def action_feature(config: ControlPolicyConfig) -> PolicyFeature:
    return (config.output_features or {}).get(ACTION, PolicyFeature(type=FeatureType.ACTION, shape=(2,)))


def make_control_pre_post_processors(config: ControlPolicyConfig, dataset_stats=None):
    """Batch and device steps only: encoders take images in [0, 1] as LeRobot envs give them, and controllers
    act in the env's own action units, so nothing is normalised."""
    pre = PolicyProcessorPipeline[dict[str, Any], dict[str, Any]](
        steps=[RenameObservationsProcessorStep(rename_map={}), AddBatchDimensionProcessorStep(),
               DeviceProcessorStep(device=config.device)],  # fmt: skip
        name=POLICY_PREPROCESSOR_DEFAULT_NAME,
    )
    post = PolicyProcessorPipeline[PolicyAction, PolicyAction](
        steps=[DeviceProcessorStep(device="cpu")],
        name=POLICY_POSTPROCESSOR_DEFAULT_NAME,
        to_transition=policy_action_to_transition,
        to_output=transition_to_policy_action,
    )
    return pre, post
