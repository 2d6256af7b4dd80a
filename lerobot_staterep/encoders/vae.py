"""Variational autoencoders.

``vae`` (Kingma & Welling 2013): Gaussian posterior q(z|I) = N(mu(I), diag(exp(logvar(I)))), prior N(0, I),
minimising the negative ELBO = reconstruction + KL(q(z|I) || N(0, I)), with the reparameterisation trick. The
decoder is Gaussian with a fixed pixel standard deviation ``reconstruction_std`` (default 0.1), so the
reconstruction term is the per-image sum of squared errors / (2 std^2) (constants dropped). With std^2 = 1/2
(plain SSE) the small tool marker of the toy task costs less than its KL and the posterior collapsed in every
run we tried; 0.1 (about one grey level in ten) keeps it.

``beta_vae`` (Higgins et al. 2017): the same with the KL term weighted by beta. Following the paper (eq. 2),
beta is set from a normalised alpha: beta = alpha * dim_input / dim_z with dim_input = width * height * channels;
``beta`` is derived, never set by hand, and saved in the config.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from lerobot_staterep.encoders.base import EncoderConfig, StateEncoder
from lerobot_staterep.encoders.networks import HIDDEN, ConvDecoder, ConvTrunk, sum_squared_error


@EncoderConfig.register_subclass("vae")
@dataclass
class VAEConfig(EncoderConfig):
    reconstruction_std: float = 0.1

    def __post_init__(self):
        super().__post_init__()
        if not self.reconstruction_std > 0:
            raise ValueError(f"reconstruction_std must be positive, got {self.reconstruction_std!r}")

    @property
    def kl_weight(self) -> float:
        return 1.0


@EncoderConfig.register_subclass("beta_vae")
@dataclass
class BetaVAEConfig(VAEConfig):
    alpha: float = 0.002  # beta = 2.46 at 64x64x3, dim_z=10: kept 3 time-varying units on the toy task (0.01 kept 1)
    beta: float = field(init=False, default=0.0)  # derived from alpha by eq. 2; reported in config.json

    def __post_init__(self):
        super().__post_init__()
        if not self.alpha > 0:
            raise ValueError(f"alpha must be positive, got {self.alpha!r}")
        self.beta = beta_from_alpha(self.alpha, self.dim_input, self.dim_z)

    @property
    def kl_weight(self) -> float:
        return self.beta


def beta_from_alpha(alpha: float, dim_input: int, dim_z: int) -> float:
    """Paper eq. 2: beta = alpha * dim_input / dim_z."""
    return alpha * dim_input / dim_z


def gaussian_kl(mean: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(mean, exp(logvar)) || N(0, I)) per image, summed over units, averaged over the batch."""
    return (0.5 * (mean.pow(2) + logvar.exp() - 1 - logvar)).sum(1).mean()


class VAE(StateEncoder):
    config_class = VAEConfig

    def __init__(self, config: VAEConfig):
        super().__init__(config)
        self.trunk = ConvTrunk(config.image_shape)
        self.to_mean = nn.Linear(HIDDEN, config.dim_z)
        self.to_logvar = nn.Linear(HIDDEN, config.dim_z)
        self.decoder = ConvDecoder(config.dim_z, config.image_shape, self.trunk.feature_hw)
        self.to(memory_format=torch.channels_last)

    def _posterior(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        features = self.trunk(images)
        return self.to_mean(features), self.to_logvar(features).clamp(-30.0, 20.0)

    def encode(self, images):
        return self._posterior(self.normalise(images))[0]

    def encode_distribution(self, images):
        return self._posterior(self.normalise(images))

    def decode(self, z):
        return torch.sigmoid(self.decoder(z))

    def loss(self, batch):
        images = self.normalise(batch["images"])
        mean, logvar = self._posterior(images)
        z = mean + torch.randn_like(mean) * (0.5 * logvar).exp()
        reconstruction = sum_squared_error(self.decode(z), images) / (2 * self.config.reconstruction_std**2)
        kl = gaussian_kl(mean, logvar)
        loss = reconstruction + self.config.kl_weight * kl
        return loss, {"loss": loss.item(), "reconstruction": reconstruction.item(), "kl": kl.item()}


class BetaVAE(VAE):
    config_class = BetaVAEConfig
