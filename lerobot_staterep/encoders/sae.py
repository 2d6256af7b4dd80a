"""Deep spatial autoencoder (Finn et al. 2016, "Deep spatial autoencoders for visuomotor learning").

Convolutions produce K = dim_z / 2 feature maps; a spatial softmax turns each map into a distribution over pixel
positions, s_kij = exp(a_kij / temperature) / sum_ij exp(a_kij / temperature), and the latent is the expected
image position of each map, (x_k, y_k) = sum_ij s_kij (x_j, y_i), with x along the width and y along the height
(downwards), both in [-1, 1]. So latent units come in (x, y) pairs: z = (x_1, y_1, x_2, y_2, ...). A linear
decoder reconstructs a downsampled grayscale image from the points (Finn et al. use 60x60 from 240x240; here the
input size / ``reconstruction_downsample``). Optionally Finn et al.'s smoothness penalty
g_slow = ||(z_{t+1} - z_t) - (z_t - z_{t-1})||^2 on consecutive frames, weighted by ``smoothness_weight``.

The convolutions are slimmer than Finn et al.'s (7x7/5x5/5x5 at full resolution, 64/32/16 channels, about
1,100-1,500 images/s on two CPU cores): 5x5 stride 2 and 3x3 stride 2 then a 3x3 layer give 16x16 keypoint maps
for 64x64 images, which keeps encoding above 3,000 images/s (``benchmarks/encoders.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from lerobot_staterep.encoders.base import EncoderConfig, StateEncoder
from lerobot_staterep.encoders.networks import sum_squared_error

GRAY = (0.299, 0.587, 0.114)  # ITU-R BT.601 luma


@EncoderConfig.register_subclass("sae")
@dataclass
class SAEConfig(EncoderConfig):
    dim_z: int = 32
    reconstruction_downsample: int = 2
    smoothness_weight: float = 0.0

    def __post_init__(self):
        super().__post_init__()
        if self.dim_z % 2:
            raise ValueError(f"the spatial autoencoder's dim_z counts (x, y) pairs and must be even, got {self.dim_z}")
        if self.reconstruction_downsample < 1 or self.image_shape[1] % self.reconstruction_downsample:
            raise ValueError(
                f"reconstruction_downsample must be >= 1 and divide the image height {self.image_shape[1]}, "
                f"got {self.reconstruction_downsample}"
            )
        if self.smoothness_weight < 0:
            raise ValueError(f"smoothness_weight must be >= 0, got {self.smoothness_weight}")

    @property
    def num_keypoints(self) -> int:
        return self.dim_z // 2

    @property
    def reconstruction_hw(self) -> tuple[int, int]:
        return self.image_shape[1] // self.reconstruction_downsample, self.image_shape[2] // self.reconstruction_downsample


class SpatialSoftmax(nn.Module):
    """(B, K, H, W) maps -> (B, 2K) expected (x, y) positions in [-1, 1], pairs interleaved; learned temperature."""

    def __init__(self, height: int, width: int):
        super().__init__()
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, height), torch.linspace(-1, 1, width), indexing="ij")
        self.register_buffer("grid", torch.stack([xs.reshape(-1), ys.reshape(-1)], dim=1), persistent=False)
        self.log_temperature = nn.Parameter(torch.zeros(()))

    def forward(self, maps: torch.Tensor) -> torch.Tensor:
        b, k = maps.shape[:2]
        attention = torch.softmax(maps.reshape(b, k, -1) / self.log_temperature.exp(), dim=-1)
        return (attention @ self.grid).reshape(b, 2 * k)


class SpatialAutoencoder(StateEncoder):
    config_class = SAEConfig

    def __init__(self, config: SAEConfig):
        super().__init__(config)
        c, h, w = config.image_shape
        self.convs = nn.Sequential(
            nn.Conv2d(c, 32, 5, stride=2, padding=2), nn.ReLU(inplace=True),
            nn.Conv2d(32, 32, 3, stride=2, padding=1), nn.ReLU(inplace=True),
            nn.Conv2d(32, config.num_keypoints, 3, padding=1),
        )  # fmt: skip
        map_h, map_w = (h + 3) // 4, (w + 3) // 4
        self.softmax = SpatialSoftmax(map_h, map_w)
        rh, rw = config.reconstruction_hw
        self.decoder = nn.Linear(config.dim_z, rh * rw)
        self.register_buffer("gray", torch.tensor(GRAY[:c] if c == 3 else [1.0 / c] * c).view(1, c, 1, 1),
                             persistent=False)  # fmt: skip
        self.to(memory_format=torch.channels_last)

    @property
    def needs_neighbours(self) -> bool:
        return self.config.smoothness_weight > 0

    def _points(self, images: torch.Tensor) -> torch.Tensor:
        return self.softmax(self.convs(images))

    def encode(self, images):
        return self._points(self.normalise(images))

    def decode(self, z):
        rh, rw = self.config.reconstruction_hw
        return torch.sigmoid(self.decoder(z)).view(-1, 1, rh, rw)

    def reconstruction_target(self, images: torch.Tensor) -> torch.Tensor:
        """The downsampled grayscale image the decoder reconstructs."""
        gray = (images * self.gray).sum(1, keepdim=True)
        return nn.functional.avg_pool2d(gray, self.config.reconstruction_downsample)

    def loss(self, batch):
        images = self.normalise(batch["images"])
        z = self._points(images)
        reconstruction = sum_squared_error(self.decode(z), self.reconstruction_target(images))
        logs = {"reconstruction": reconstruction.item()}
        loss = reconstruction
        if self.needs_neighbours:
            z_prev = self._points(self.normalise(batch["prev_images"]))
            z_next = self._points(self.normalise(batch["next_images"]))
            smoothness = ((z_next - z) - (z - z_prev)).pow(2).sum(1).mean()
            loss = loss + self.config.smoothness_weight * smoothness
            logs["smoothness"] = smoothness.item()
        logs["loss"] = loss.item()
        return loss, logs
