"""Pictures of a recorded demonstration dataset, read back through stock ``LeRobotDataset``."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402


def plot_demonstrations(dataset: LeRobotDataset, out_png: str | Path, frames_shown: int = 5) -> dict:
    """Draw a few frames of episode 0 and every demonstrated tool path over the task space.

    Writes ``out_png`` and, beside it, a JSON of the numbers drawn (per-episode start, end and length);
    returns that summary.
    """
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    episodes = dataset.meta.episodes
    env_state = np.asarray(dataset.hf_dataset["observation.environment_state"])
    episode_index = np.asarray(dataset.hf_dataset["episode_index"])
    first = episodes[0]
    shown = np.linspace(first["dataset_from_index"], first["dataset_to_index"] - 1, frames_shown).round().astype(int)

    fig = plt.figure(figsize=(2.2 * frames_shown, 5.2))
    grid = fig.add_gridspec(2, frames_shown, height_ratios=[1, 1.6])
    for column, index in enumerate(shown):
        axis = fig.add_subplot(grid[0, column])
        image = dataset[int(index)]["observation.image"].permute(1, 2, 0).numpy()
        axis.imshow(image)
        axis.set_title(f"episode 0, t={index - first['dataset_from_index']}", fontsize=8)
        axis.axis("off")
    paths = fig.add_subplot(grid[1, :])
    summary = {"repo_id": dataset.repo_id, "episodes": []}
    for episode in range(dataset.num_episodes):
        states = env_state[episode_index == episode]
        paths.plot(states[:, 0], states[:, 1], marker=".", markersize=3, label=f"episode {episode}")
        paths.plot(*states[0, :2], "o", color=paths.lines[-1].get_color())
        summary["episodes"].append(
            {"episode": episode, "length": len(states), "start": states[0, :2].tolist(), "end": states[-1, :2].tolist()}
        )
    target = env_state[0, 2:]
    paths.plot(*target, "D", color="red", markersize=9, label="target")
    paths.set_aspect("equal")
    paths.set_xlabel("tool x (m)")
    paths.set_ylabel("tool y (m)")
    paths.set_title("demonstrated tool paths (circles: starts)")
    paths.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(out_png, dpi=120)
    plt.close(fig)
    out_png.with_suffix(".json").write_text(json.dumps(summary, indent=2))
    return summary
