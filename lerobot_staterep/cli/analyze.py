"""``staterep-analyze``: the paper's representation analyses for one or more encoders on a dataset.

    staterep-analyze --encoders=[outputs/train/sae/checkpoints/last/pretrained_model] \\
        --dataset.root=outputs/toy --dataset.repo_id=local/staterep_toy \\
        --analyses=[psi,task_map,patterns,task_space,gt_metrics] --output_dir=outputs/analysis
    staterep-analyze --analyses=[alpha] --alpha.values=[0.001,0.01,0.1] --dataset.root=outputs/toy ...

Analyses (each writes PNG + JSON under ``output_dir``):
  psi          time-varying factors of each encoder (paper eq. 3), saved beside local encoders for controllers
  task_map     Fig. 2: every latent unit against time, per encoder, and a methods x latent sizes grid
  patterns     Fig. 3: time-varying factors of each demonstration against time
  task_space   Fig. 5: time-varying factors over the toy task's whole n x n task space (--grid_size, 580 default)
  gt_metrics   GTC, KNN-MSE, MIG, DCI, linear-probe R^2 against the dataset's ground truth (--gt_key)
  alpha        Fig. 4: train beta-VAE over --alpha.values and pick the alpha whose variance is smoothest
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_staterep.cli import parse_config
from lerobot_staterep.encoders.training import DatasetConfig

ANALYSES = ("psi", "task_map", "patterns", "task_space", "gt_metrics", "alpha")
NEEDS_ENCODERS = ("psi", "task_map", "patterns", "task_space", "gt_metrics")


@dataclass
class AlphaConfig:
    values: list[float] = field(default_factory=lambda: [0.001, 0.003, 0.01, 0.03, 0.1])
    dim_z: int = 10
    steps: int = 1000
    batch_size: int = 64
    seed: int = 0


@dataclass
class AnalyzeConfig:
    encoders: list[str] = field(default_factory=list)  # local folders or hub repo ids
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    analyses: list[str] = field(default_factory=lambda: ["psi", "task_map"])
    output_dir: str = "outputs/analysis"
    k: int | None = None  # psi: the k best unit groups instead of the automatic threshold
    save_psi: bool = True  # write psi beside each local encoder (time_varying_factors.json)
    episode: int | None = None  # task map: which episode (default: the first selected)
    grid_size: int = 580  # task-space map: n x n states (the paper's 580)
    gt_key: str = "observation.environment_state"
    alpha: AlphaConfig = field(default_factory=AlphaConfig)

    def __post_init__(self):
        unknown = [a for a in self.analyses if a not in ANALYSES]
        if unknown or not self.analyses:
            raise ValueError(f"unknown analyses {unknown or self.analyses}; choose from {', '.join(ANALYSES)}")
        if any(a in NEEDS_ENCODERS for a in self.analyses) and not self.encoders:
            raise ValueError(f"analyses {[a for a in self.analyses if a in NEEDS_ENCODERS]} need --encoders=[path,...]")
        if not self.grid_size > 0:
            raise ValueError(f"--grid_size must be positive, got {self.grid_size}")


def analyze(config: AnalyzeConfig) -> dict:
    """Run the requested analyses; returns the summary also written as ``<output_dir>/summary.json``."""
    from lerobot_staterep.analysis.run import run_analyses

    alpha = config.alpha
    summary = run_analyses(
        analyses=config.analyses, encoders=config.encoders, dataset=config.dataset, output_dir=config.output_dir,
        k=config.k, save_psi_beside_encoders=config.save_psi, episode=config.episode, grid_size=config.grid_size,
        gt_key=config.gt_key, alpha_values=alpha.values,
        alpha_training={"dim_z": alpha.dim_z, "steps": alpha.steps, "batch_size": alpha.batch_size, "seed": alpha.seed},
    )  # fmt: skip
    out = Path(config.output_dir)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def main(argv: list[str] | None = None) -> None:
    config = parse_config(AnalyzeConfig, argv)
    summary = analyze(config)
    for line in summary["written"]:
        print(line)


if __name__ == "__main__":
    main()
