"""``staterep-record``: record scripted demonstrations of a task as a LeRobot v3 dataset.

    staterep-record --task=toy --num_episodes=3 --root=outputs/toy --repo_id=local/staterep_toy
"""

from __future__ import annotations

import os
import shlex
from dataclasses import asdict, dataclass
from pathlib import Path

from lerobot_staterep.cli import parse_config
from lerobot_staterep.demos.demonstrator import PATTERNS
from lerobot_staterep.demos.toy import record_toy_dataset

RECORDERS = {"toy": record_toy_dataset}


@dataclass
class RecordConfig:
    root: str
    task: str = "toy"
    repo_id: str = "local/staterep_toy"
    num_episodes: int = 3  # the paper's Table I count for the toy task
    seed: int = 0
    pattern: str = "random"
    image_size: int = 64
    video: bool = True  # images as MP4 (LeRobot's default); false stores PNG image features
    overwrite: bool = False  # replace a dataset at root; a root holding anything else is always refused

    def __post_init__(self):
        if self.task not in RECORDERS:
            raise ValueError(f"unknown --task={self.task!r}; valid tasks: {', '.join(RECORDERS)}")
        if self.pattern not in PATTERNS:
            raise ValueError(f"unknown --pattern={self.pattern!r}; valid patterns: {', '.join(PATTERNS)}")
        for name in ("num_episodes", "image_size"):
            if not getattr(self, name) > 0:
                raise ValueError(f"--{name} must be positive, got {getattr(self, name)!r}")

    def command(self) -> str:
        """The exact command line that reproduces this recording (written into the dataset card)."""
        args = [f"--{k}={str(v).lower() if isinstance(v, bool) else v}" for k, v in asdict(self).items()]
        return shlex.join(["staterep-record", *args])


def record(config: RecordConfig) -> Path:
    writer = RECORDERS[config.task](
        root=config.root,
        repo_id=config.repo_id,
        num_episodes=config.num_episodes,
        seed=config.seed,
        pattern=config.pattern,
        image_size=config.image_size,
        use_videos=config.video,
        overwrite=config.overwrite,
        command=config.command(),
    )
    return writer.root


def main(argv: list[str] | None = None) -> None:
    os.environ.setdefault("SVT_LOG", "1")  # the AV1 encoder prints its whole configuration per episode otherwise
    config = parse_config(RecordConfig, argv)
    root = record(config)
    print(f"recorded {config.num_episodes} {config.task} episodes into {root} (repo_id {config.repo_id})")


if __name__ == "__main__":
    main()
