"""Toy demonstrations are a standard LeRobot v3 dataset, written so that no saved episode is ever lost."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_staterep.cli.record import RecordConfig, main
from lerobot_staterep.demos.dataset_writer import DatasetExistsError
from lerobot_staterep.demos.demonstrator import demonstration_path
from lerobot_staterep.demos.toy import TOY_TASK_TEXT, record_toy_dataset
from lerobot_staterep.envs.toy import ToyHandEyeEnv, ToyTaskSpec


@pytest.mark.parametrize("backend", ["torchcodec", "pyav"])
def test_dataset_loads_with_stock_lerobot_and_either_video_backend(toy_dataset, backend):
    root, repo_id, _ = toy_dataset
    dataset = LeRobotDataset(repo_id, root=root, video_backend=backend)
    assert dataset.num_episodes == 2
    item = dataset[0]
    assert item["observation.image"].shape == (3, 64, 64)
    assert item["observation.state"].shape == (2,)
    assert item["observation.environment_state"].shape == (4,)
    assert item["action"].shape == (2,)
    assert item["task"] == TOY_TASK_TEXT
    assert dataset.fps == 10


def test_episodes_replay_the_demonstrated_paths_and_end_on_the_target(toy_dataset):
    root, repo_id, _ = toy_dataset
    dataset = LeRobotDataset(repo_id, root=root)
    spec = ToyTaskSpec()
    states = np.asarray(dataset.hf_dataset["observation.state"])
    actions = np.asarray(dataset.hf_dataset["action"])
    episode_index = np.asarray(dataset.hf_dataset["episode_index"])
    for episode in range(2):
        path = demonstration_path(spec, np.random.default_rng([7, episode]))
        mine = episode_index == episode
        assert np.allclose(states[mine], path, atol=1e-6)
        assert np.allclose(actions[mine][:-1], np.diff(path, axis=0), atol=1e-6)
        assert np.allclose(actions[mine][-1], 0)
    env_state = np.asarray(dataset.hf_dataset["observation.environment_state"])
    assert np.allclose(env_state[:, 2:], spec.target)


def test_decoded_frames_match_the_env_rendering(toy_dataset):
    root, repo_id, _ = toy_dataset
    dataset = LeRobotDataset(repo_id, root=root)
    env = ToyHandEyeEnv()
    for index in (0, len(dataset) - 1):
        item = dataset[index]
        obs, _ = env.reset(options={"start": item["observation.state"].numpy().astype(np.float64)})
        decoded = (item["observation.image"].permute(1, 2, 0).numpy() * 255).astype(np.float64)
        assert np.abs(decoded - obs["pixels"]).mean() < 4.0  # lossy video, same picture
    env.close()


def test_dataset_card_is_written_as_the_readme_with_the_exact_command(tmp_path):
    config = RecordConfig(root=str(tmp_path / "ds"), repo_id="local/card", num_episodes=1, seed=5)
    main([f"--root={config.root}", "--repo_id=local/card", "--num_episodes=1", "--seed=5"])
    card = (tmp_path / "ds" / "README.md").read_text()
    header = card.split("---")[1]
    assert "license: apache-2.0" in header and "- robotics" in header and "- LeRobot" in header
    assert config.command() in card
    assert "staterep-record --root=" in card and "--seed=5" in card


def test_images_can_be_stored_as_image_features(tmp_path):
    record_toy_dataset(tmp_path / "ds", "local/img", num_episodes=1, use_videos=False)
    dataset = LeRobotDataset("local/img", root=tmp_path / "ds")
    assert dataset.meta.features["observation.image"]["dtype"] == "image"
    assert dataset[0]["observation.image"].shape == (3, 64, 64)


def test_a_root_holding_a_dataset_is_refused_unless_overwrite(tmp_path):
    root = tmp_path / "ds"
    record_toy_dataset(root, "local/a", num_episodes=1)
    with pytest.raises(DatasetExistsError, match="already holds a LeRobot dataset; pass --overwrite=true"):
        record_toy_dataset(root, "local/a", num_episodes=1)
    record_toy_dataset(root, "local/a", num_episodes=2, overwrite=True)
    assert LeRobotDataset("local/a", root=root).num_episodes == 2


def test_a_root_holding_anything_but_a_dataset_is_never_replaced_even_with_overwrite(tmp_path):
    root = tmp_path / "mine"
    root.mkdir()
    (root / "notes.txt").write_text("keep me")
    for overwrite in (False, True):
        with pytest.raises(DatasetExistsError, match=f"--root={root} exists and is not a LeRobot dataset"):
            record_toy_dataset(root, "local/a", num_episodes=1, overwrite=overwrite)
    assert [p.name for p in root.iterdir()] == ["notes.txt"] and (root / "notes.txt").read_text() == "keep me"
    (tmp_path / "empty").mkdir()
    record_toy_dataset(tmp_path / "empty", "local/a", num_episodes=1)
    assert LeRobotDataset("local/a", root=tmp_path / "empty").num_episodes == 1, "an empty folder is fine"


def test_a_kill_between_the_two_renames_of_a_commit_is_restored_by_the_next_writer(tmp_path):
    root = tmp_path / "ds"
    record_toy_dataset(root, "local/a", num_episodes=1)
    os.rename(root, tmp_path / ".ds.backup")  # the commit's first rename happened, the second did not
    (tmp_path / ".ds.staging").mkdir()  # and the new episode's staging copy was left half-written
    with pytest.raises(DatasetExistsError, match="already holds a LeRobot dataset"):
        record_toy_dataset(root, "local/a", num_episodes=1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]
    assert LeRobotDataset("local/a", root=root).num_episodes == 1


def test_appending_an_episode_never_rewrites_the_files_of_earlier_ones(tmp_path):
    root = tmp_path / "ds"
    record_toy_dataset(root, "local/a", num_episodes=1)
    before = {p: p.read_bytes() for p in (root / "data").rglob("*.parquet")} | {
        p: p.read_bytes() for p in (root / "videos").rglob("*.mp4")
    }
    from lerobot_staterep.demos.dataset_writer import EpisodeWriter  # resume the same dataset by hand
    from lerobot_staterep.demos.toy import toy_episode_frames, toy_features

    writer = EpisodeWriter(root, "local/a", fps=10, features=toy_features(64), overwrite=True)
    writer.num_episodes = 1  # continue the committed dataset instead of replacing it
    env = ToyHandEyeEnv()
    writer.write_episode(toy_episode_frames(env, demonstration_path(ToyTaskSpec(), np.random.default_rng(9))))
    env.close()
    assert all(path.read_bytes() == content for path, content in before.items())
    assert LeRobotDataset("local/a", root=root).num_episodes == 2


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--task=juggle"], "unknown --task='juggle'; valid tasks: toy"),
        (["--num_episodes=0"], "--num_episodes must be positive, got 0"),
        (["--image_size=-8"], "--image_size must be positive, got -8"),
        (["--pattern=zigzag"], "unknown --pattern='zigzag'; valid patterns: random"),
    ],
)
def test_record_command_refuses_bad_input_naming_the_value(tmp_path, argv, message):
    with pytest.raises(ValueError, match=message):
        main([f"--root={tmp_path / 'ds'}", *argv])
    assert not (tmp_path / "ds").exists()


def test_a_killed_recording_keeps_every_episode_saved_before_it(tmp_path):
    root = tmp_path / "ds"
    command = [sys.executable, "-m", "lerobot_staterep.cli.record", f"--root={root}", "--num_episodes=200"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            if saved_episodes(root) >= 3:
                break
            time.sleep(0.05)
        else:
            pytest.fail("the recording never saved 3 episodes")
        time.sleep(0.2)  # let it be in the middle of the next episode
        process.send_signal(signal.SIGKILL)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == -signal.SIGKILL
    from lerobot_staterep.demos.dataset_writer import restore_interrupted_commit

    restore_interrupted_commit(root)  # what the next writer does first; a no-op unless killed mid-rename
    dataset = LeRobotDataset("local/staterep_toy", root=root)
    assert 3 <= dataset.num_episodes < 200
    spec = ToyTaskSpec()
    for episode in range(dataset.num_episodes):  # every saved episode is whole and decodes
        meta = dataset.meta.episodes[episode]
        expected = len(demonstration_path(spec, np.random.default_rng([0, episode])))
        assert meta["length"] == expected
        last = dataset[meta["dataset_to_index"] - 1]
        assert np.allclose(last["observation.state"].numpy(), spec.target, atol=1e-6)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"], "no staging or backup folder is left"
    assert (root / "meta" / "info.json").is_file() and (root / "data").is_dir(), "the root is the dataset"


def saved_episodes(root) -> int:
    """Episodes committed at ``root`` so far; 0 while the folder is absent or being swapped by a commit."""
    try:
        return json.loads((root / "meta" / "info.json").read_text())["total_episodes"]
    except (FileNotFoundError, json.JSONDecodeError):
        return 0
