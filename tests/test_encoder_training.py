"""`staterep-train`: any encoder on any LeRobot dataset, filtered, checkpointed atomically, resumable exactly."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_staterep.cli.train import main
from lerobot_staterep.demos.dataset_writer import EpisodeWriter
from lerobot_staterep.demos.frames import load_frames, select_episodes
from lerobot_staterep.encoders import load_encoder, make_encoder, make_encoder_config
from lerobot_staterep.encoders.ae import AutoEncoder
from lerobot_staterep.encoders.training import (
    DatasetConfig,
    TrainConfig,
    TrainingDivergedError,
    last_checkpoint,
    train,
)


@pytest.fixture(scope="module")
def toy(toy_dataset):
    root, repo_id, _ = toy_dataset
    return DatasetConfig(repo_id=repo_id, root=str(root))


@pytest.fixture(scope="module")
def frames(toy):
    return load_frames(LeRobotDataset(toy.repo_id, root=toy.root))


def test_frame_cache_holds_every_frame_exactly_as_lerobot_decodes_it(toy, frames):
    dataset = LeRobotDataset(toy.repo_id, root=toy.root)
    assert len(frames) == dataset.num_frames and frames.images.dtype == torch.uint8
    for index in (0, 17, len(dataset) - 1):
        stock = (dataset[index]["observation.image"] * 255).round().to(torch.uint8)
        assert torch.equal(frames.images[index], stock)
    assert frames.episode_index.tolist() == np.asarray(dataset.hf_dataset["episode_index"]).tolist()


def test_episodes_can_be_selected_and_embodiment_needs_tags(toy):
    dataset = LeRobotDataset(toy.repo_id, root=toy.root)
    assert load_frames(dataset, episodes=[1]).episodes == [1]
    with pytest.raises(ValueError, match=r"episodes \[5\] are not in dataset"):
        select_episodes(dataset, episodes=[5])
    with pytest.raises(ValueError, match="unknown embodiment 'alien'; expected one of human, robot"):
        select_episodes(dataset, embodiment="alien")
    with pytest.raises(ValueError, match="has no 'embodiment' feature"):
        select_episodes(dataset, embodiment="robot")


@pytest.mark.parametrize("encoder_type", ["ae", "vae", "beta_vae", "sae"])
def test_a_short_training_run_lowers_each_encoders_loss_well_below_its_start(tmp_path, toy, frames, encoder_type):
    torch.manual_seed(0)
    batch = {"images": frames.images[torch.randperm(len(frames))[:64]]}
    start = make_encoder(make_encoder_config(encoder_type, dim_z=10)).loss(batch)[0].item()
    steps = 120
    config = TrainConfig(dataset=toy, encoder=make_encoder_config(encoder_type, dim_z=10), steps=steps,
                         batch_size=32, save_freq=steps, output_dir=str(tmp_path / "run"))  # fmt: skip
    checkpoint = train(config, frames=frames)
    encoder = load_encoder(checkpoint / "pretrained_model")
    torch.manual_seed(0)
    with torch.no_grad():
        end = encoder.loss(batch)[0].item()
    assert end < 0.4 * start, f"{encoder_type}: loss {start:.1f} -> {end:.1f}"
    info = encoder.training_info
    assert info["steps"] == steps and info["episodes"] == [0, 1] and info["dataset_repo_id"] == toy.repo_id
    assert (tmp_path / "run" / "loss_curve.png").is_file()
    assert json.loads((tmp_path / "run" / "loss_history.json").read_text())[-1]["step"] == steps


def test_training_command_reads_a_local_dataset_with_lerobot_flags(tmp_path, toy):
    out = tmp_path / "run"
    main([f"--dataset.root={toy.root}", f"--dataset.repo_id={toy.repo_id}", "--dataset.episodes=[0]",
          "--encoder.type=beta_vae", "--encoder.dim_z=6", "--encoder.alpha=0.05", "--steps=4", "--batch_size=8",
          "--save_freq=2", "--seed=3", f"--output_dir={out}"])  # fmt: skip
    encoder = load_encoder(out / "checkpoints" / "last" / "pretrained_model")
    assert encoder.config.dim_z == 6 and encoder.config.beta == pytest.approx(0.05 * 12288 / 6)
    assert encoder.training_info["episodes"] == [0]
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["000002", "000004", "last"]


def test_killing_training_and_resuming_gives_the_weights_of_an_uninterrupted_run(tmp_path, toy, frames):
    killed = tmp_path / "killed"
    command = [sys.executable, "-m", "lerobot_staterep.cli.train", f"--dataset.root={toy.root}",
               f"--dataset.repo_id={toy.repo_id}", "--encoder.type=vae", "--encoder.dim_z=4", "--steps=100000",
               "--batch_size=16", "--save_freq=5", f"--output_dir={killed}"]  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 180
    try:
        while last_checkpoint(killed) is None or int(last_checkpoint(killed).name) < 10:
            assert time.monotonic() < deadline and process.poll() is None, "training never checkpointed step 10"
            time.sleep(0.05)
        process.send_signal(signal.SIGKILL)
    finally:
        process.kill()
        process.wait()
    resumed_from = int(last_checkpoint(killed).name)
    target = resumed_from + 7
    train(TrainConfig(output_dir=str(killed), resume=True, steps=target, save_freq=5), frames=frames)
    straight = TrainConfig(dataset=toy, encoder=make_encoder_config("vae", dim_z=4), steps=target, batch_size=16,
                           save_freq=5, output_dir=str(tmp_path / "straight"))  # fmt: skip
    train(straight, frames=frames)
    a = load_encoder(killed / "checkpoints" / "last" / "pretrained_model").state_dict()
    b = load_encoder(tmp_path / "straight" / "checkpoints" / "last" / "pretrained_model").state_dict()
    assert a.keys() == b.keys()
    for key in a:
        assert torch.allclose(a[key], b[key], atol=1e-6), key


def test_distributed_launch_trains_on_several_processes_with_no_code_change(tmp_path, toy):
    # `accelerate launch --multi_gpu` starts GPU processes through torch.distributed.run; on this CPU machine the
    # same launcher with accelerate's ACCELERATE_USE_CPU runs the identical DistributedDataParallel path (gloo).
    command = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "-m",
               "lerobot_staterep.cli.train", f"--dataset.root={toy.root}", f"--dataset.repo_id={toy.repo_id}",
               "--encoder.type=vae", "--steps=6", "--batch_size=8", "--save_freq=3",
               f"--output_dir={tmp_path / 'ddp'}"]  # fmt: skip
    env = {**os.environ, "ACCELERATE_USE_CPU": "true"}
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    encoder = load_encoder(tmp_path / "ddp" / "checkpoints" / "last" / "pretrained_model")
    assert encoder.training_info["num_processes"] == 2 and encoder.training_info["steps"] == 6


def test_a_nan_loss_stops_training_naming_the_step_and_keeps_the_last_good_checkpoint(tmp_path, toy, frames,
                                                                                      monkeypatch):  # fmt: skip
    calls = {"n": 0}
    real_loss = AutoEncoder.loss

    def loss_that_diverges(self, batch):
        calls["n"] += 1
        loss, logs = real_loss(self, batch)
        return (loss * float("nan"), logs) if calls["n"] == 8 else (loss, logs)

    monkeypatch.setattr(AutoEncoder, "loss", loss_that_diverges)
    config = TrainConfig(dataset=toy, steps=20, batch_size=8, save_freq=5, output_dir=str(tmp_path / "run"))
    with pytest.raises(TrainingDivergedError, match="loss became nan at step 8.*000005"):
        train(config, frames=frames)
    assert last_checkpoint(tmp_path / "run").name == "000005"
    assert torch.isfinite(load_encoder(tmp_path / "run" / "checkpoints" / "last" / "pretrained_model")
                          .encode(frames.images[:2])).all()  # fmt: skip


def test_an_existing_output_dir_is_refused_without_resume(tmp_path, toy, frames):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "keep.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="already holds files; pass --resume=true"):
        train(TrainConfig(dataset=toy, steps=2, output_dir=str(tmp_path / "run")), frames=frames)
    with pytest.raises(FileNotFoundError, match="has no checkpoint"):
        train(TrainConfig(dataset=toy, steps=2, resume=True, output_dir=str(tmp_path / "run")), frames=frames)


def test_a_dataset_without_images_or_with_a_wrong_image_key_is_refused_listing_image_keys(tmp_path, toy):
    with pytest.raises(ValueError, match=r"image key 'observation.images.wrist' is not in .*\['observation.image'\]"):
        main([f"--dataset.root={toy.root}", f"--dataset.repo_id={toy.repo_id}",
              "--dataset.image_key=observation.images.wrist", f"--output_dir={tmp_path / 'a'}"])  # fmt: skip
    features = {"observation.state": {"dtype": "float32", "shape": (2,), "names": ["x", "y"]}}
    writer = EpisodeWriter(tmp_path / "noimg", "local/noimg", fps=10, features=features)
    writer.write_episode({"observation.state": np.zeros(2, np.float32), "task": "t"} for _ in range(3))
    with pytest.raises(ValueError, match="has no image feature"):
        main([f"--dataset.root={tmp_path / 'noimg'}", "--dataset.repo_id=local/noimg",
              f"--output_dir={tmp_path / 'b'}"])  # fmt: skip


@pytest.mark.parametrize("argv, message", [(["--steps=0"], "--steps must be positive, got 0"),
                                           (["--push_to_hub=true"], "needs --hub_repo_id")])  # fmt: skip
def test_bad_training_flags_are_refused_naming_the_value(tmp_path, argv, message):
    with pytest.raises(ValueError, match=message):
        main([f"--output_dir={tmp_path}", *argv])
