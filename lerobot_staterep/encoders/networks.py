"""Convolutional building blocks shared by the methods.

The image encoder is the 4-layer strided convolution stack of the beta-VAE papers (Higgins et al. 2017;
Burgess et al. 2018: 32-32-64-64 channels, 4x4 kernels, stride 2, then a 256-unit layer), which at 64x64 maps
the image to 4x4 before the dense layers. It is small enough to encode thousands of 64x64 images per second on two
CPU cores in channels_last layout (``benchmarks/encoders.py``); the decoder mirrors it with transposed
convolutions.
"""

from __future__ import annotations

import torch
from torch import nn

CHANNELS = (32, 32, 64, 64)
HIDDEN = 256


def _downsampled(size: int, times: int) -> int:
    for _ in range(times):
        size = (size + 2 - 4) // 2 + 1
    return size


class ConvTrunk(nn.Module):
    """(B, C, H, W) float in [0, 1] -> (B, HIDDEN) features."""

    def __init__(self, image_shape: tuple[int, int, int]):
        super().__init__()
        c, h, w = image_shape
        if min(h, w) < 16:
            raise ValueError(f"images must be at least 16x16 for the conv encoder, got {h}x{w}")
        layers, previous = [], c
        for channels in CHANNELS:
            layers += [nn.Conv2d(previous, channels, 4, stride=2, padding=1), nn.ReLU(inplace=True)]
            previous = channels
        self.convs = nn.Sequential(*layers)
        self.feature_hw = (_downsampled(h, len(CHANNELS)), _downsampled(w, len(CHANNELS)))
        self.dense = nn.Sequential(nn.Flatten(), nn.Linear(previous * self.feature_hw[0] * self.feature_hw[1], HIDDEN),
                                   nn.ReLU(inplace=True))  # fmt: skip

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.dense(self.convs(images))


class ConvDecoder(nn.Module):
    """(B, dim_z) -> (B, C, H, W) logits of the image, mirroring :class:`ConvTrunk`."""

    def __init__(self, dim_z: int, image_shape: tuple[int, int, int], feature_hw: tuple[int, int]):
        super().__init__()
        self.image_shape, self.feature_hw = image_shape, feature_hw
        self.dense = nn.Sequential(
            nn.Linear(dim_z, HIDDEN), nn.ReLU(inplace=True),
            nn.Linear(HIDDEN, CHANNELS[-1] * feature_hw[0] * feature_hw[1]), nn.ReLU(inplace=True),
        )  # fmt: skip
        layers = []
        reversed_channels = [*CHANNELS[::-1], image_shape[0]]
        for i, (inp, out) in enumerate(zip(reversed_channels[:-1], reversed_channels[1:], strict=True)):
            layers.append(nn.ConvTranspose2d(inp, out, 4, stride=2, padding=1))
            if i < len(CHANNELS) - 1:
                layers.append(nn.ReLU(inplace=True))
        self.deconvs = nn.Sequential(*layers)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        features = self.dense(z).view(-1, CHANNELS[-1], *self.feature_hw)
        logits = self.deconvs(features)
        if tuple(logits.shape[-2:]) != tuple(self.image_shape[1:]):  # sizes that are not a multiple of 16
            logits = nn.functional.interpolate(logits, size=self.image_shape[1:], mode="bilinear")
        return logits


def sum_squared_error(reconstruction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-image sum of squared errors, averaged over the batch: the Gaussian negative log-likelihood up to
    constants (unit variance / 2), the reconstruction term all methods share."""
    return (reconstruction - target).pow(2).flatten(1).sum(1).mean()
