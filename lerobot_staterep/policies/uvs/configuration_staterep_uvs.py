"""Config of the ``staterep_uvs`` policy: uncalibrated visual servoing on z^v (``control.uvs``)."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs.policies import PreTrainedConfig

from lerobot_staterep.control.uvs import UVSConfig
from lerobot_staterep.policies.common import ControlPolicyConfig


@PreTrainedConfig.register_subclass("staterep_uvs")
@dataclass
class StateRepUVSConfig(ControlPolicyConfig):
    gain: float = 0.5
    exploration_step: float = 0.5
    broyden_rate: float = 1.0
    damping: float = 0.05

    def uvs(self) -> UVSConfig:
        return UVSConfig(gain=self.gain, exploration_step=self.exploration_step, broyden_rate=self.broyden_rate,
                         damping=self.damping)  # fmt: skip

    def __post_init__(self):
        super().__post_init__()
        self.uvs()  # validates the gains
