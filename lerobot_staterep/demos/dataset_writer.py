"""The one dataset writer: appends episodes to a LeRobot v3 dataset so that a crash never loses a saved episode.

LeRobot's own writer (``LeRobotDataset.create`` / ``.resume``, ``add_frame``, ``save_episode``, ``finalize``)
keeps parquet writers open until ``finalize()``: a process killed before then leaves files without footers and
a dataset that does not load. So every episode is committed on its own:

1. the committed dataset at ``root`` is copied to a staging folder beside it (files under ``data/`` and
   ``videos/`` are hard links: a finalized file there is never rewritten, LeRobot's resumed writer always opens
   new ones; everything else is copied);
2. LeRobot's writer resumes in the staging folder, saves the episode and finalizes;
3. the staging folder replaces ``root`` by two renames (``root`` -> backup, staging -> ``root``); the backup is
   then deleted. A kill between the two renames leaves the backup, which the next writer restores
   (:func:`restore_interrupted_commit`, which also deletes a staging folder a kill left behind).

A kill at any point therefore leaves at ``root`` (or its backup) exactly the episodes committed before it, each
loadable by stock ``LeRobotDataset``. Each episode lands in its own data and video file.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable
from pathlib import Path

from lerobot.datasets.lerobot_dataset import LeRobotDataset


class DatasetExistsError(FileExistsError):
    pass


def holds_dataset(root: Path) -> bool:
    return (root / "meta" / "info.json").is_file()


def is_empty_folder(path: Path) -> bool:
    return path.is_dir() and not any(path.iterdir())


class EpisodeWriter:
    """Writes episodes to ``root`` one atomic commit at a time (see module docstring).

    ``root`` must be new, empty or a LeRobot dataset. ``overwrite=False`` refuses a dataset; ``overwrite=True``
    replaces it, but only when the first new episode is committed, so the old dataset is never lost to a crash.
    A ``root`` holding anything else is always refused: it is never deleted.
    ``card`` (Markdown) is written as the dataset's ``README.md`` with every commit.
    """

    def __init__(
        self,
        root: str | Path,
        repo_id: str,
        fps: int,
        features: dict,
        robot_type: str | None = None,
        use_videos: bool = True,
        overwrite: bool = False,
        card: str | None = None,
    ):
        self.root = Path(root).absolute()
        self.repo_id, self.fps, self.features = repo_id, fps, features
        self.robot_type, self.use_videos, self.card = robot_type, use_videos, card
        self._staging = self.root.with_name(f".{self.root.name}.staging")
        self._backup = self.root.with_name(f".{self.root.name}.backup")
        restore_interrupted_commit(self.root)
        if self.root.exists() and not is_empty_folder(self.root):
            if not holds_dataset(self.root):
                raise DatasetExistsError(
                    f"--root={self.root} exists and is not a LeRobot dataset; refusing to replace it "
                    "(choose a new or empty folder)"
                )
            if not overwrite:
                raise DatasetExistsError(
                    f"--root={self.root} already holds a LeRobot dataset; pass --overwrite=true to replace it "
                    "(the old one is kept until the first new episode is saved)"
                )
        self.num_episodes = 0

    def write_episode(self, frames: Iterable[dict]) -> None:
        """Commit one episode given as LeRobot frames (``{feature: value, ..., "task": str}``)."""
        if self._staging.exists():
            shutil.rmtree(self._staging)  # left by a commit that failed: never part of the dataset
        if self.num_episodes == 0:
            dataset = LeRobotDataset.create(
                repo_id=self.repo_id,
                fps=self.fps,
                features=self.features,
                root=self._staging,
                robot_type=self.robot_type,
                use_videos=self.use_videos,
            )
        else:
            shutil.copytree(self.root, self._staging, copy_function=self._link_or_copy)
            dataset = LeRobotDataset.resume(self.repo_id, root=self._staging)
        count = 0
        for frame in frames:
            dataset.add_frame(frame)
            count += 1
        if count == 0:
            raise ValueError("an episode needs at least one frame")
        dataset.save_episode()
        dataset.finalize()
        if self.card is not None:
            (self._staging / "README.md").write_text(self.card)
        self._swap_in_staging()
        self.num_episodes += 1

    def _link_or_copy(self, src: str, dst: str) -> None:
        top = Path(src).relative_to(self.root).parts[0]
        if top in ("data", "videos"):
            os.link(src, dst)
        else:
            shutil.copy2(src, dst)

    def _swap_in_staging(self) -> None:
        if self.root.exists():
            if self._backup.exists():
                shutil.rmtree(self._backup)
            os.rename(self.root, self._backup)
        os.rename(self._staging, self.root)
        if self._backup.exists():
            shutil.rmtree(self._backup)


def restore_interrupted_commit(root: str | Path) -> None:
    """Undo what a killed commit left beside ``root``: put back the dataset left as ``.<root>.backup`` between
    the two renames (or delete that backup when the new dataset was already in place), and delete the staging
    folder ``.<root>.staging`` of an episode that was never committed."""
    root = Path(root).absolute()
    backup = root.with_name(f".{root.name}.backup")
    if backup.exists():
        if root.exists():
            shutil.rmtree(backup)
        else:
            os.rename(backup, root)
    shutil.rmtree(root.with_name(f".{root.name}.staging"), ignore_errors=True)
