"""Reading demonstration frames fast: each episode's video is decoded once into one uint8 tensor in memory.

Stock ``LeRobotDataset.__getitem__`` seeks in the video for every frame (about 540 frames/s at 64x64 here with
torchcodec). Training reads every frame many times, so :func:`load_frames` decodes each episode sequentially
with LeRobot's own ``decode_video_frames`` (one call per episode) and keeps the frames as a (N, C, H, W) uint8
tensor; batches are then plain tensor indexing. Image features (datasets recorded without video) are read from
the dataset's table, which LeRobot's transform already yields as float (C, H, W) in [0, 1]; they are stored as
the same uint8 values. The dataset on disk stays a standard LeRobot dataset.

Episodes can be selected by index and by embodiment. An embodiment-tagged dataset carries the per-frame int64
feature ``embodiment`` whose value indexes ``EMBODIMENTS``; untagged datasets (the toy task) have no
embodiment and refuse an embodiment filter.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.datasets.video_utils import decode_video_frames
from tqdm import tqdm

EMBODIMENTS = ("human", "robot")
EMBODIMENT_KEY = "embodiment"


@dataclass
class FrameCache:
    """Frames of the selected episodes, in dataset order."""

    images: torch.Tensor  # (N, C, H, W) uint8
    episode_index: torch.Tensor  # (N,) int64
    episodes: list[int]
    image_key: str

    def __len__(self) -> int:
        return len(self.images)

    @property
    def image_shape(self) -> tuple[int, int, int]:
        return tuple(self.images.shape[1:])


def image_keys(dataset: LeRobotDataset) -> list[str]:
    return list(dataset.meta.camera_keys)


def resolve_image_key(dataset: LeRobotDataset, image_key: str | None) -> str:
    """``image_key`` if the dataset has it, else its only camera; errors list the dataset's image keys."""
    keys = image_keys(dataset)
    if not keys:
        raise ValueError(
            f"dataset {dataset.repo_id} has no image feature (features: {', '.join(dataset.meta.features)})"
        )
    if image_key is None:
        if len(keys) > 1:
            raise ValueError(f"dataset {dataset.repo_id} has several image keys; choose one of {keys}")
        return keys[0]
    if image_key not in keys:
        raise ValueError(f"image key {image_key!r} is not in dataset {dataset.repo_id}; its image keys: {keys}")
    return image_key


def episode_embodiments(dataset: LeRobotDataset) -> dict[int, str] | None:
    """Embodiment of each episode, or None when the dataset is not embodiment-tagged."""
    if EMBODIMENT_KEY not in dataset.meta.features:
        return None
    tags = np.asarray(dataset.hf_dataset[EMBODIMENT_KEY]).reshape(-1)
    episode_index = np.asarray(dataset.hf_dataset["episode_index"])
    return {int(ep): EMBODIMENTS[int(tags[episode_index == ep][0])] for ep in np.unique(episode_index)}


def select_episodes(
    dataset: LeRobotDataset, episodes: Sequence[int] | None = None, embodiment: str | None = None
) -> list[int]:
    """Episode indices kept by an index list and an embodiment filter (both optional)."""
    available = list(range(dataset.meta.total_episodes))
    chosen = available if episodes is None else sorted(set(int(e) for e in episodes))
    missing = [e for e in chosen if e not in available]
    if missing:
        raise ValueError(f"episodes {missing} are not in dataset {dataset.repo_id} (it has 0..{len(available) - 1})")
    if embodiment is not None:
        if embodiment not in EMBODIMENTS:
            raise ValueError(f"unknown embodiment {embodiment!r}; expected one of {', '.join(EMBODIMENTS)}")
        tags = episode_embodiments(dataset)
        if tags is None:
            raise ValueError(
                f"dataset {dataset.repo_id} has no {EMBODIMENT_KEY!r} feature, so it cannot be filtered by embodiment"
            )
        chosen = [e for e in chosen if tags[e] == embodiment]
    if not chosen:
        raise ValueError(f"no episode of dataset {dataset.repo_id} matches episodes={episodes} embodiment={embodiment}")
    return chosen


def load_frames(
    dataset: LeRobotDataset,
    image_key: str | None = None,
    episodes: Sequence[int] | None = None,
    embodiment: str | None = None,
    video_backend: str | None = None,
) -> FrameCache:
    """Decode the frames of the selected episodes once (see module docstring)."""
    key = resolve_image_key(dataset, image_key)
    chosen = select_episodes(dataset, episodes, embodiment)
    images, episode_index = [], []
    for episode in tqdm(chosen, desc=f"decoding {key}", unit="episode", leave=False):
        meta = dataset.meta.episodes[episode]
        length = meta["length"]
        if key in dataset.meta.video_keys:
            start = meta[f"videos/{key}/from_timestamp"]
            timestamps = [start + i / dataset.fps for i in range(length)]
            path = dataset.root / dataset.meta.get_video_file_path(episode, key)
            frames = decode_video_frames(
                path, timestamps, dataset.tolerance_s, video_backend or dataset._video_backend, return_uint8=True
            )
        else:
            rows = dataset.hf_dataset.select_columns(key)[meta["dataset_from_index"] : meta["dataset_to_index"]][key]
            frames = (torch.stack(rows) * 255).round().to(torch.uint8)  # float (C, H, W) in [0, 1], see docstring
        images.append(frames)
        episode_index.append(torch.full((length,), episode, dtype=torch.int64))
    return FrameCache(
        images=torch.cat(images).contiguous(),
        episode_index=torch.cat(episode_index),
        episodes=chosen,
        image_key=key,
    )
