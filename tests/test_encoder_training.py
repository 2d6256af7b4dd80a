"""`staterep-train`: any encoder on any LeRobot dataset, filtered, checkpointed atomically, resumable exactly."""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_staterep.cli.train import main
from lerobot_staterep.demos.dataset_writer import EpisodeWriter
from lerobot_staterep.demos.frames import FrameCache, load_frames, select_episodes
from lerobot_staterep.demos.toy import record_toy_dataset
from lerobot_staterep.encoders import CheckpointError, load_encoder, make_encoder, make_encoder_config
from lerobot_staterep.encoders.ae import AutoEncoder
from lerobot_staterep.encoders.training import (
    BatchSampler,
    DatasetConfig,
    TrainConfig,
    TrainingDivergedError,
    last_checkpoint,
    train,
)

CPU = torch.device("cpu")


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


def test_frame_cache_of_an_image_feature_dataset_equals_lerobot_items(tmp_path):
    record_toy_dataset(tmp_path / "img", "local/img", num_episodes=1, seed=3, use_videos=False)
    dataset = LeRobotDataset("local/img", root=tmp_path / "img")
    frames = load_frames(dataset)
    assert len(frames) == dataset.num_frames and frames.images.dtype == torch.uint8
    for index in (0, 9, len(dataset) - 1):
        stock = (dataset[index]["observation.image"] * 255).round().to(torch.uint8)
        assert torch.equal(frames.images[index], stock)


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


def test_killing_training_and_resuming_gives_the_weights_of_an_uninterrupted_run(tmp_path, toy, frames,
                                                                               monkeypatch):  # fmt: skip
    killed = tmp_path / "killed"
    command = [sys.executable, "-m", "lerobot_staterep.cli.train", f"--dataset.root={toy.root}",
               f"--dataset.repo_id={toy.repo_id}", "--encoder.type=vae", "--encoder.dim_z=4", "--steps=100000",
               "--batch_size=16", "--save_freq=5", "--log_freq=1", f"--output_dir={killed}"]  # fmt: skip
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
    # A kill between a checkpoint and the history file beside it: resume reads the checkpoint's own history.
    (killed / "loss_history.json").write_text("[]")
    sampled = []
    real_sample = BatchSampler.sample
    monkeypatch.setattr(BatchSampler, "sample", lambda self, device: sampled.append(1) or real_sample(self, device))
    train(TrainConfig(output_dir=str(killed), resume=True, steps=target, save_freq=5, log_freq=1), frames=frames)
    monkeypatch.undo()
    assert len(sampled) == target - resumed_from, "resume continues from its checkpoint's step"
    straight = TrainConfig(dataset=toy, encoder=make_encoder_config("vae", dim_z=4), steps=target, batch_size=16,
                           save_freq=5, log_freq=1, output_dir=str(tmp_path / "straight"))  # fmt: skip
    train(straight, frames=frames)
    a = load_encoder(killed / "checkpoints" / "last" / "pretrained_model").state_dict()
    b = load_encoder(tmp_path / "straight" / "checkpoints" / "last" / "pretrained_model").state_dict()
    assert a.keys() == b.keys()
    for key in a:
        assert torch.allclose(a[key], b[key], atol=1e-6), key
    history = json.loads((killed / "loss_history.json").read_text())
    straight_history = json.loads((tmp_path / "straight" / "loss_history.json").read_text())
    assert [h["step"] for h in history] == list(range(1, target + 1))
    assert np.allclose([h["loss"] for h in history], [h["loss"] for h in straight_history], rtol=1e-5)


def train_in_one_process(frames, process_seeds, steps):
    """What DistributedDataParallel computes for `ae` on one process per seed: rank 0's init, every process's
    batch, gradients averaged (the mean loss over all the batches at once)."""
    torch.manual_seed(0)
    encoder = make_encoder(make_encoder_config("ae", image_shape=frames.image_shape))
    optimizer = torch.optim.Adam(encoder.parameters(), lr=encoder.config.lr)
    samplers = [BatchSampler(frames, 8, seed, with_neighbours=False) for seed in process_seeds]
    for _ in range(steps):
        loss, _ = encoder.loss({"images": torch.cat([s.sample(CPU)["images"] for s in samplers])})
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return encoder.state_dict()


def test_distributed_launch_trains_on_several_processes_with_no_code_change(tmp_path, toy, frames):
    # `accelerate launch --multi_gpu` starts GPU processes through torch.distributed.run; on this CPU machine the
    # same launcher with accelerate's ACCELERATE_USE_CPU runs the identical DistributedDataParallel path (gloo).
    command = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "-m",
               "lerobot_staterep.cli.train", f"--dataset.root={toy.root}", f"--dataset.repo_id={toy.repo_id}",
               "--encoder.type=ae", "--steps=2", "--batch_size=8", "--save_freq=2",
               f"--output_dir={tmp_path / 'ddp'}"]  # fmt: skip
    env = {**os.environ, "ACCELERATE_USE_CPU": "true"}
    result = subprocess.run(command, capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stderr[-3000:]
    checkpoint = last_checkpoint(tmp_path / "ddp")
    encoder = load_encoder(checkpoint / "pretrained_model")
    assert encoder.training_info["num_processes"] == 2 and encoder.training_info["steps"] == 2
    trained = encoder.state_dict()
    synced, alone = train_in_one_process(frames, [0, 1], 2), train_in_one_process(frames, [0], 2)
    assert all(torch.allclose(trained[k], synced[k], atol=1e-5) for k in trained), "gradients of both processes"
    assert not all(torch.allclose(trained[k], alone[k], atol=1e-5) for k in trained)
    rng = [torch.load(checkpoint / "training_state" / f"rng_state_{rank}.pt", weights_only=False) for rank in (0, 1)]
    assert not torch.equal(rng[0]["torch"], rng[1]["torch"]), "each process saves its own, differently seeded RNG"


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


def test_a_checkpoint_is_never_written_with_non_finite_weights(tmp_path, toy, frames, monkeypatch):
    calls = {"n": 0}
    real_step = torch.optim.Adam.step

    def step_that_diverges(self, *args, **kwargs):
        result = real_step(self, *args, **kwargs)
        calls["n"] += 1
        if calls["n"] == 10:  # a save step whose loss was still finite
            with torch.no_grad():
                self.param_groups[0]["params"][0].fill_(float("inf"))
        return result

    monkeypatch.setattr(torch.optim.Adam, "step", step_that_diverges)
    config = TrainConfig(dataset=toy, steps=20, batch_size=8, save_freq=5, output_dir=str(tmp_path / "run"))
    with pytest.raises(TrainingDivergedError, match="a parameter became NaN or infinite at step 10.*000005"):
        train(config, frames=frames)
    assert sorted(p.name for p in (tmp_path / "run" / "checkpoints").iterdir()) == ["000005", "last"]
    assert last_checkpoint(tmp_path / "run").name == "000005"


def test_resuming_refuses_a_corrupt_checkpoint_or_a_changed_dataset_naming_it(tmp_path, toy, frames, monkeypatch):
    root = Path(toy.root)
    monkeypatch.chdir(root.parent)
    run = tmp_path / "run"
    config = TrainConfig(dataset=DatasetConfig(repo_id=toy.repo_id, root=root.name), steps=2, batch_size=4,
                         save_freq=2, output_dir=str(run))  # fmt: skip
    train(config, frames=frames)
    state = run / "checkpoints" / "000002" / "training_state"
    assert json.loads((state / "train_config.json").read_text())["dataset"]["root"] == str(root), "saved absolute"
    resume = TrainConfig(output_dir=str(run), resume=True, steps=4)
    one_episode = load_frames(LeRobotDataset(toy.repo_id, root=toy.root), episodes=[0])
    with pytest.raises(ValueError, match=rf"dataset changed since checkpoint .*000002: it was trained on {len(frames)} "
                                         r"frames of episodes \[0, 1\].* now gives \d+ frames of episodes \[0\]"):
        train(resume, frames=one_episode)  # fmt: skip
    (state / "training_state.pt").write_bytes(b"truncated")
    with pytest.raises(CheckpointError, match=re.escape(f"{state / 'training_state.pt'} is corrupt")):
        train(resume, frames=frames)
    (state / "train_config.json").unlink()
    with pytest.raises(CheckpointError, match=re.escape(f"{state / 'train_config.json'} is missing")):
        train(resume, frames=frames)


def test_the_smoothness_penalty_trains_on_neighbours_from_the_same_episode_only(tmp_path, toy, frames):
    tiny = FrameCache(images=torch.arange(7, dtype=torch.uint8).view(7, 1, 1, 1).expand(7, 3, 16, 16).clone(),
                      episode_index=torch.tensor([0, 0, 0, 1, 1, 1, 1]), episodes=[0, 1], image_key="k")  # fmt: skip
    sampler = BatchSampler(tiny, 64, seed=0, with_neighbours=True)
    assert sampler.candidates.tolist() == [1, 4, 5], "first and last frame of each episode have no two neighbours"
    batch = sampler.sample(CPU)
    centre = batch["images"][:, 0, 0, 0].long()  # each image holds its frame number
    assert set(centre.tolist()) == {1, 4, 5}
    assert torch.equal(batch["prev_images"][:, 0, 0, 0].long(), centre - 1)
    assert torch.equal(batch["next_images"][:, 0, 0, 0].long(), centre + 1)
    encoder = make_encoder_config("sae", dim_z=8, smoothness_weight=1.0)
    checkpoint = train(TrainConfig(dataset=toy, encoder=encoder, steps=3, batch_size=8, log_freq=1,
                                   output_dir=str(tmp_path / "run")), frames=frames)  # fmt: skip
    assert load_encoder(checkpoint / "pretrained_model").config.smoothness_weight == 1.0
    history = json.loads((tmp_path / "run" / "loss_history.json").read_text())
    assert len(history) == 3 and all(h["smoothness"] >= 0 and np.isfinite(h["loss"]) for h in history)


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
