"""`staterep-analyze` runs every analysis on a small real run and writes a PNG and a JSON for each."""

import json
from pathlib import Path

import pytest
import torch

from lerobot_staterep.analysis.latents import encode_frames, ground_truth_factors
from lerobot_staterep.cli.analyze import main
from lerobot_staterep.demos.frames import load_frames
from lerobot_staterep.encoders import make_encoder, make_encoder_config
from lerobot_staterep.encoders.training import DatasetConfig, TrainConfig, open_dataset, train


@pytest.fixture(scope="module")
def trained(toy_dataset, tmp_path_factory):
    """A briefly trained SAE and beta-VAE on the toy test dataset: (dataset flags, encoder folders)."""
    root, repo_id, _ = toy_dataset
    dataset = DatasetConfig(repo_id=repo_id, root=str(root))
    frames = load_frames(open_dataset(dataset))
    folders = []
    for encoder_type, steps in (("sae", 150), ("beta_vae", 60)):
        out = tmp_path_factory.mktemp(encoder_type)
        config = TrainConfig(dataset=dataset, encoder=make_encoder_config(encoder_type, dim_z=6), steps=steps,
                             batch_size=32, save_freq=steps, output_dir=str(out / "run"))  # fmt: skip
        folders.append(str(train(config, frames=frames) / "pretrained_model"))
    return dataset, folders


def test_every_analysis_writes_its_png_and_json(trained, tmp_path):
    dataset, folders = trained
    out = tmp_path / "analysis"
    main([f"--encoders=[{','.join(folders)}]", f"--dataset.root={dataset.root}", f"--dataset.repo_id={dataset.repo_id}",
          "--analyses=[psi,task_map,patterns,gt_metrics,task_space]", "--grid_size=10", f"--output_dir={out}"])  # fmt: skip
    expected = ["psi.png", "psi.json", "task_map/task_map_grid.png", "task_map/task_map.json",
                "task_map/task_map_sae_z6.png", "patterns/trajectory_patterns_sae_z6.png",
                "patterns/trajectory_patterns_sae_z6.json", "gt_metrics/gt_metrics.png", "gt_metrics/gt_metrics.json",
                "summary.json"]  # fmt: skip
    missing = [name for name in expected if not (out / name).is_file()]
    assert not missing
    summary = json.loads((out / "summary.json").read_text())
    assert [c["method"] for c in summary["psi"]] == ["sae", "beta_vae"]
    assert all(len(c["units"]) == c["time_varying_count"] for c in summary["psi"])
    for row in summary["task_space"]:
        if "message" not in row:
            assert (out / "task_space" / f"task_space_{row['method']}_z{row['dim_z']}.png").is_file()
    for folder in folders:  # psi saved beside each encoder for the controllers
        assert Path(folder, "time_varying_factors.json").is_file()


def test_alpha_selection_trains_a_grid_and_draws_small_best_and_large(trained, tmp_path):
    dataset, _ = trained
    out = tmp_path / "alpha"
    main(["--analyses=[alpha]", "--alpha.values=[0.001,0.01,0.1]", "--alpha.steps=15", "--alpha.dim_z=4",
          f"--dataset.root={dataset.root}", f"--dataset.repo_id={dataset.repo_id}", f"--output_dir={out}"])  # fmt: skip
    result = json.loads((out / "alpha" / "alpha.json").read_text())
    assert [r["alpha"] for r in result["results"]] == [0.001, 0.01, 0.1]
    scored = [r for r in result["results"] if r["score"] is not None]
    if scored:
        assert result["best_alpha"] == max(scored, key=lambda r: r["score"])["alpha"]
    assert (out / "alpha" / "alpha.png").is_file()
    assert result["shown_alphas"][0] == 0.001 and result["shown_alphas"][-1] == 0.1


def test_an_encoder_trained_on_another_image_size_is_refused(trained, tmp_path):
    dataset, _ = trained
    small = make_encoder(make_encoder_config("ae", image_shape=(3, 32, 32)))
    small.save_pretrained(tmp_path / "small")
    with pytest.raises(ValueError, match=r"trained on images of shape \(3, 32, 32\).*\(3, 64, 64\)"):
        main([f"--encoders=[{tmp_path / 'small'}]", f"--dataset.root={dataset.root}",
              f"--dataset.repo_id={dataset.repo_id}", f"--output_dir={tmp_path / 'out'}"])  # fmt: skip


def test_ground_truth_metrics_need_a_ground_truth_feature(trained):
    dataset, folders = trained
    lerobot_dataset = open_dataset(dataset)
    frames = load_frames(lerobot_dataset)
    assert ground_truth_factors(lerobot_dataset, frames).shape == (len(frames), 2)  # the fixed target is dropped
    with pytest.raises(ValueError, match="no ground-truth feature 'observation.joint_angles'"):
        ground_truth_factors(lerobot_dataset, frames, key="observation.joint_angles")


def test_unknown_analyses_and_missing_encoders_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown analyses \\['fig9'\\]"):
        main(["--analyses=[fig9]", "--encoders=[x]"])
    with pytest.raises(ValueError, match="need --encoders"):
        main(["--analyses=[task_map]"])


def test_encoded_latents_follow_dataset_order(trained):
    dataset, folders = trained
    frames = load_frames(open_dataset(dataset))
    from lerobot_staterep.encoders import load_encoder

    encoder = load_encoder(folders[1])
    latents = encode_frames(encoder, frames)
    assert latents.logvar is not None and latents.z.shape == (len(frames), 6)
    assert torch.allclose(torch.from_numpy(latents.z[:3]), encoder.encode(frames.images[:3]), atol=1e-5)
