"""Latents of demonstration datasets: what every analysis starts from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch

if TYPE_CHECKING:  # type hints only: importing demos.frames loads lerobot.datasets (~1 s), and the policy plugin
    # imports this module in every LeRobot process
    from lerobot_staterep.demos.frames import FrameCache
    from lerobot_staterep.encoders import StateEncoder


@dataclass
class EpisodeLatents:
    """Posterior means (and log-variances, for the VAEs) of every frame, with the episode each belongs to."""

    z: np.ndarray  # (N, dim_z)
    logvar: np.ndarray | None  # (N, dim_z) or None
    episode_index: np.ndarray  # (N,)
    episodes: list[int]

    def sequences(self, values: np.ndarray | None = None) -> list[np.ndarray]:
        """Per-episode (T_i, dim) slices of ``values`` (default ``z``), in episode order."""
        values = self.z if values is None else values
        return [values[self.episode_index == e] for e in self.episodes]


def check_image_shape(encoder: StateEncoder, image_shape: tuple[int, ...], what: str) -> None:
    """A clear error when an encoder meets images of another size than it was trained on."""
    if tuple(encoder.config.image_shape) != tuple(image_shape):
        raise ValueError(
            f"encoder {encoder.config.type} (dim_z={encoder.config.dim_z}) was trained on images of shape "
            f"{tuple(encoder.config.image_shape)} (C, H, W), but {what} has images of shape {tuple(image_shape)}"
        )


@torch.inference_mode()
def encode_frames(encoder: StateEncoder, frames: FrameCache, batch_size: int = 256) -> EpisodeLatents:
    check_image_shape(encoder, frames.image_shape, f"dataset key {frames.image_key}")
    encoder.eval()
    z, logvar = [], []
    for start in range(0, len(frames), batch_size):
        batch = frames.images[start : start + batch_size]
        distribution = encoder.encode_distribution(batch)
        if distribution is None:
            z.append(encoder.encode(batch).cpu())
        else:
            z.append(distribution[0].cpu())
            logvar.append(distribution[1].cpu())
    return EpisodeLatents(
        z=torch.cat(z).numpy(),
        logvar=torch.cat(logvar).numpy() if logvar else None,
        episode_index=frames.episode_index.numpy(),
        episodes=list(frames.episodes),
    )


def ground_truth_factors(dataset, frames: FrameCache, key: str = "observation.environment_state") -> np.ndarray:
    """The true task factors of the cached frames: the non-constant columns of feature ``key``.

    Columns that never change (the fixed target of the toy task) carry no information about the state and are
    dropped.
    """
    if key not in dataset.meta.features:
        numeric = [k for k, v in dataset.meta.features.items() if v["dtype"] in ("float32", "float64")]
        raise ValueError(
            f"dataset {dataset.repo_id} has no ground-truth feature {key!r}; ground-truth metrics need one "
            f"(numeric features: {numeric})"
        )
    values = np.asarray(dataset.hf_dataset[key], dtype=np.float64).reshape(dataset.num_frames, -1)
    episode_index = np.asarray(dataset.hf_dataset["episode_index"])
    values = values[np.isin(episode_index, frames.episodes)]
    varying = values.std(axis=0) > 1e-9
    return values[:, varying]
