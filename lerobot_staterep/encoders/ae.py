"""Convolutional autoencoder: z = f(I), trained to minimise the reconstruction error (Hinton & Salakhutdinov
2006), here the per-image sum of squared errors of a sigmoid decoder."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from lerobot_staterep.encoders.base import EncoderConfig, StateEncoder
from lerobot_staterep.encoders.networks import HIDDEN, ConvDecoder, ConvTrunk, sum_squared_error


@EncoderConfig.register_subclass("ae")
@dataclass
class AEConfig(EncoderConfig):
    pass


class AutoEncoder(StateEncoder):
    config_class = AEConfig

    def __init__(self, config: AEConfig):
        super().__init__(config)
        self.trunk = ConvTrunk(config.image_shape)
        self.to_latent = nn.Linear(HIDDEN, config.dim_z)
        self.decoder = ConvDecoder(config.dim_z, config.image_shape, self.trunk.feature_hw)
        self.to(memory_format=torch.channels_last)

    def encode(self, images: torch.Tensor) -> torch.Tensor:
        return self.to_latent(self.trunk(self.normalise(images)))

    def decode(self, z: torch.Tensor) -> torch.Tensor:
        return torch.sigmoid(self.decoder(z))

    def loss(self, batch):
        images = self.normalise(batch["images"])
        reconstruction = self.decode(self.to_latent(self.trunk(images)))
        loss = sum_squared_error(reconstruction, images)
        return loss, {"loss": loss.item(), "reconstruction": loss.item()}
