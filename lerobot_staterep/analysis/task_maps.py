"""Task maps (paper Fig. 2) and trajectory patterns (Fig. 3): latent units against time.

A task map draws, for one demonstration, every latent unit's value against time; time-varying units (psi) are
drawn bold and coloured, time-fixed ones thin and grey. The grid compares methods (rows) x latent sizes (columns).
Trajectory patterns draw only the time-varying factors, one line per demonstration of the same pattern, one
panel per factor.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lerobot_staterep.analysis.latents import EpisodeLatents  # noqa: E402
from lerobot_staterep.analysis.time_varying import TimeVaryingFactors  # noqa: E402


@dataclass
class AnalysedEncoder:
    """One encoder's latents on a dataset with its time-varying factors."""

    method: str
    dim_z: int
    latents: EpisodeLatents
    psi: TimeVaryingFactors

    @property
    def label(self) -> str:
        return f"{self.method}, dim_z={self.dim_z}"


def draw_task_map(axis, entry: AnalysedEncoder, episode: int) -> None:
    sequence = entry.latents.sequences()[entry.latents.episodes.index(episode)]
    time = np.arange(len(sequence))
    varying = set(entry.psi.units)
    for unit in range(sequence.shape[1]):
        if unit in varying:
            axis.plot(time, sequence[:, unit], linewidth=1.8, label=f"z{unit}")
        else:
            axis.plot(time, sequence[:, unit], color="0.65", linewidth=0.6)
    axis.set_title(f"{entry.label}: {entry.psi.count} time-varying", fontsize=8)
    axis.set_xlabel("t (frames)", fontsize=7)
    axis.tick_params(labelsize=6)
    if varying and len(varying) <= 8:
        axis.legend(fontsize=5, loc="best")


def task_map_summary(entry: AnalysedEncoder) -> dict:
    return {
        "method": entry.method,
        "dim_z": entry.dim_z,
        "time_varying_units": entry.psi.units,
        "time_varying_count": entry.psi.count,
        "scores": entry.psi.scores,
        "signal": entry.psi.signal,
        "message": entry.psi.message,
    }


def write_task_maps(entries: list[AnalysedEncoder], out_dir: Path, episode: int | None = None) -> dict:
    """One task-map PNG per encoder plus the methods x latent sizes grid, with ``task_map.json`` beside them."""
    out_dir.mkdir(parents=True, exist_ok=True)
    episode = entries[0].latents.episodes[0] if episode is None else episode
    for entry in entries:
        if episode not in entry.latents.episodes:
            raise ValueError(f"episode {episode} was not encoded (episodes: {entry.latents.episodes})")
        fig, axis = plt.subplots(figsize=(6, 3.2))
        draw_task_map(axis, entry, episode)
        axis.set_ylabel("latent value")
        fig.tight_layout()
        fig.savefig(out_dir / f"task_map_{entry.method}_z{entry.dim_z}.png", dpi=120)
        plt.close(fig)
    methods = list(dict.fromkeys(e.method for e in entries))
    sizes = sorted({e.dim_z for e in entries})
    fig, axes = plt.subplots(len(methods), len(sizes), figsize=(3.6 * len(sizes), 2.6 * len(methods)),
                             squeeze=False)  # fmt: skip
    for row, method in enumerate(methods):
        for column, size in enumerate(sizes):
            match = [e for e in entries if e.method == method and e.dim_z == size]
            if match:
                draw_task_map(axes[row, column], match[0], episode)
            else:
                axes[row, column].axis("off")
    fig.suptitle(f"task maps, episode {episode} (bold: time-varying factors)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out_dir / "task_map_grid.png", dpi=120)
    plt.close(fig)
    summary = {
        "episode": episode,
        "encoders": [task_map_summary(e) for e in entries],
        "time_varying_count": {f"{e.method}/z{e.dim_z}": e.psi.count for e in entries},
    }
    (out_dir / "task_map.json").write_text(json.dumps(summary, indent=2))
    return summary


def write_trajectory_patterns(entry: AnalysedEncoder, out_dir: Path) -> dict:
    """Fig. 3: the time-varying factors against time, one line per demonstration, one panel per factor."""
    out_dir.mkdir(parents=True, exist_ok=True)
    stem = f"trajectory_patterns_{entry.method}_z{entry.dim_z}"
    summary = {"method": entry.method, "dim_z": entry.dim_z, "units": entry.psi.units, "episodes": {}}
    if not entry.psi.units:
        summary["message"] = entry.psi.message
        fig, axis = plt.subplots(figsize=(5, 2))
        axis.text(0.5, 0.5, f"no time-varying factors\n{entry.psi.message}", ha="center", va="center", fontsize=7,
                  wrap=True)  # fmt: skip
        axis.axis("off")
    else:
        fig, axes = plt.subplots(1, len(entry.psi.units), figsize=(3.2 * len(entry.psi.units), 2.8), squeeze=False)
        for episode, sequence in zip(entry.latents.episodes, entry.latents.sequences(), strict=True):
            factors = sequence[:, entry.psi.units]
            summary["episodes"][episode] = factors.tolist()
            for axis, unit, values in zip(axes[0], entry.psi.units, factors.T, strict=True):
                axis.plot(values, label=f"episode {episode}")
                axis.set_title(f"z{unit}", fontsize=8)
                axis.set_xlabel("t (frames)", fontsize=7)
        axes[0, 0].legend(fontsize=6)
        fig.suptitle(f"{entry.label}: time-varying factors of each demonstration", fontsize=9)
    fig.tight_layout()
    fig.savefig(out_dir / f"{stem}.png", dpi=120)
    plt.close(fig)
    (out_dir / f"{stem}.json").write_text(json.dumps(summary))
    return summary
