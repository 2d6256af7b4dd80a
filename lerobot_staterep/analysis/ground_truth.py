"""Ground-truth metrics of each encoder's latents (all units, and the time-varying factors z^v alone) against the
true task factors the simulation recorded; one bar chart and one JSON."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lerobot_staterep.analysis.metrics import ground_truth_metrics  # noqa: E402
from lerobot_staterep.analysis.task_maps import AnalysedEncoder  # noqa: E402

SHOWN = ("gtc", "linear_r2", "mig", "dci_disentanglement", "dci_completeness", "dci_informativeness")


def _flat(metrics: dict) -> dict[str, float]:
    """The headline numbers of ``ground_truth_metrics`` as one flat dict."""
    return {
        "gtc": metrics["gtc"]["mean"],
        "knn_mse": metrics["knn_mse"],
        "mig": metrics["mig"],
        "dci_disentanglement": metrics["dci"]["disentanglement"],
        "dci_completeness": metrics["dci"]["completeness"],
        "dci_informativeness": metrics["dci"]["informativeness"],
        "linear_r2": metrics["linear_probe_r2"]["mean"],
    }


def write_ground_truth_metrics(entries: list[AnalysedEncoder], factors: np.ndarray, out_dir: Path) -> list[dict]:
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for entry in entries:
        row = {"method": entry.method, "dim_z": entry.dim_z, "all_units": ground_truth_metrics(entry.latents.z, factors)}
        if entry.psi.units:
            row["time_varying"] = ground_truth_metrics(entry.latents.z[:, entry.psi.units], factors)
        rows.append(row)
    (out_dir / "gt_metrics.json").write_text(json.dumps(rows, indent=2))
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), sharey=True)
    width = 0.8 / max(len(rows), 1)
    for axis, part in zip(axes, ("all_units", "time_varying"), strict=True):
        for i, row in enumerate(rows):
            if part in row:
                values = _flat(row[part])
                axis.bar(np.arange(len(SHOWN)) + i * width, [values[m] for m in SHOWN], width,
                         label=f"{row['method']} z={row['dim_z']}")  # fmt: skip
        axis.set_xticks(np.arange(len(SHOWN)) + 0.4 - width / 2, SHOWN, rotation=30, fontsize=7)
        axis.set_title("all latent units" if part == "all_units" else "time-varying factors z^v", fontsize=9)
    axes[0].set_ylabel("score (1 = perfect)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_dir / "gt_metrics.png", dpi=120)
    plt.close(fig)
    return rows
