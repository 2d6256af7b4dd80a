"""The analyses behind ``staterep-analyze``, as one function a test can call."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from lerobot_staterep.analysis.latents import encode_frames, ground_truth_factors
from lerobot_staterep.analysis.task_maps import AnalysedEncoder, write_task_maps, write_trajectory_patterns
from lerobot_staterep.analysis.time_varying import encoder_noise_floor, save_psi, select_time_varying
from lerobot_staterep.demos.frames import load_frames
from lerobot_staterep.encoders import load_encoder, make_encoder_config
from lerobot_staterep.encoders.training import DatasetConfig, TrainConfig, open_dataset


def analyse_encoders(paths: Sequence[str], frames, k: int | None, save: bool) -> list[tuple[AnalysedEncoder, object]]:
    """Encode the frames with each encoder and select its time-varying factors (saved beside local encoders)."""
    analysed = []
    for path in paths:
        encoder = load_encoder(path)
        latents = encode_frames(encoder, frames)
        psi = select_time_varying(latents.sequences(), paired=encoder.config.type == "sae", k=k,
                                  noise_floor=encoder_noise_floor(latents.logvar))  # fmt: skip
        if save and Path(path).is_dir():
            save_psi(psi, path)
        analysed.append((AnalysedEncoder(encoder.config.type, encoder.config.dim_z, latents, psi), encoder))
    return analysed


def run_analyses(
    analyses: Sequence[str],
    encoders: Sequence[str],
    dataset: DatasetConfig,
    output_dir: str | Path,
    k: int | None = None,
    save_psi_beside_encoders: bool = True,
    episode: int | None = None,
    grid_size: int = 580,
    gt_key: str = "observation.environment_state",
    alpha_values: Sequence[float] = (),
    alpha_training: dict | None = None,
) -> dict:
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    lerobot_dataset = open_dataset(dataset)
    frames = load_frames(lerobot_dataset, dataset.image_key, dataset.episodes, dataset.embodiment,
                         dataset.video_backend)  # fmt: skip
    summary: dict = {"dataset": dataset.repo_id, "episodes": frames.episodes, "written": []}
    analysed = analyse_encoders(encoders, frames, k, save_psi_beside_encoders) if encoders else []
    entries = [entry for entry, _ in analysed]

    if "psi" in analyses:
        counts = [{"method": e.method, "dim_z": e.dim_z, "dataset": dataset.repo_id, "time_varying_count": e.psi.count,
                   "units": e.psi.units, "message": e.psi.message} for e in entries]  # fmt: skip
        (out / "psi.json").write_text(json.dumps(counts, indent=2))
        _plot_counts(counts, out / "psi.png")
        summary["psi"] = counts
        summary["written"] += [f"time-varying factor counts: {out / 'psi.png'} (+ psi.json)"]
        summary["written"] += [f"  {c['method']} dim_z={c['dim_z']}: {c['time_varying_count']} {c['units']}"
                               + (f" ({c['message']})" if c["message"] else "") for c in counts]  # fmt: skip
    if "task_map" in analyses:
        summary["task_map"] = write_task_maps(entries, out / "task_map", episode)
        summary["written"].append(f"task maps: {out / 'task_map'}/ (task_map_grid.png, task_map.json)")
    if "patterns" in analyses:
        summary["patterns"] = [write_trajectory_patterns(e, out / "patterns") for e in entries]
        summary["written"].append(f"trajectory patterns: {out / 'patterns'}/")
    if "gt_metrics" in analyses:
        from lerobot_staterep.analysis.ground_truth import write_ground_truth_metrics

        factors = ground_truth_factors(lerobot_dataset, frames, gt_key)
        summary["gt_metrics"] = write_ground_truth_metrics(entries, factors, out / "gt_metrics")
        summary["written"].append(f"ground-truth metrics: {out / 'gt_metrics'}/ (gt_metrics.png, gt_metrics.json)")
    if "task_space" in analyses:
        from lerobot_staterep.analysis.task_space import encode_task_space, plot_task_space_map, task_space_metrics

        summary["task_space"] = []
        for entry, encoder in analysed:
            if not entry.psi.units:
                summary["task_space"].append({"method": entry.method, "dim_z": entry.dim_z, "message": entry.psi.message})
                continue
            task_map = encode_task_space(encoder, n=grid_size, units=entry.psi.units)
            png = out / "task_space" / f"task_space_{entry.method}_z{entry.dim_z}.png"
            png.parent.mkdir(parents=True, exist_ok=True)
            plot_task_space_map(task_map, png, title=f"{entry.label}, {grid_size}x{grid_size} states")
            summary["task_space"].append({"method": entry.method, "dim_z": entry.dim_z, **task_space_metrics(task_map)})
        summary["written"].append(f"task-space maps: {out / 'task_space'}/")
    if "alpha" in analyses:
        from lerobot_staterep.analysis.alpha import select_alpha

        training = dict(alpha_training or {})
        dim_z = training.pop("dim_z", 10)
        base = TrainConfig(dataset=dataset, encoder=make_encoder_config("beta_vae", dim_z=dim_z), save_freq=10**9,
                           output_dir=str(out / "alpha"), **training)  # fmt: skip
        summary["alpha"] = select_alpha(frames, base, alpha_values, out / "alpha")
        summary["written"].append(f"alpha selection: {out / 'alpha' / 'alpha.png'} (best alpha "
                                  f"{summary['alpha']['best_alpha']})")  # fmt: skip
    return summary


def _plot_counts(counts: list[dict], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axis = plt.subplots(figsize=(max(4, 1.2 * len(counts)), 3))
    labels = [f"{c['method']}\nz={c['dim_z']}" for c in counts]
    axis.bar(labels, [c["time_varying_count"] for c in counts], color="tab:blue")
    axis.set_ylabel("time-varying units")
    axis.set_title("time-varying factors per method and latent size", fontsize=9)
    axis.tick_params(labelsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    plt.close(fig)
