"""The controllers as LeRobot policies: built from an encoder and psi, run by stock `lerobot-eval`."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from PIL import Image

from lerobot_staterep.analysis.time_varying import select_time_varying, save_psi
from lerobot_staterep.cli.policy import main as policy_main
from lerobot_staterep.encoders import make_encoder, make_encoder_config
from lerobot_staterep.policies.building import make_control_policy, save_policy
from lerobot_staterep.policies.reinforce.configuration_staterep_reinforce import StateRepReinforceConfig
from lerobot_staterep.policies.uvs.configuration_staterep_uvs import StateRepUVSConfig


@pytest.fixture(scope="module")
def encoder_with_psi(tmp_path_factory):
    """An (untrained) SAE saved with a psi that selects its first pair."""
    folder = tmp_path_factory.mktemp("encoder") / "sae"
    make_encoder(make_encoder_config("sae", dim_z=4)).save_pretrained(folder)
    t = np.linspace(0, 1, 20)[:, None]
    sequences = [np.concatenate([t, -t, np.full((20, 2), 0.3) + 1e-3 * np.random.default_rng(i).normal(size=(20, 2))],
                                axis=1) for i in range(2)]  # fmt: skip
    save_psi(select_time_varying(sequences, paired=True), folder)
    return folder


def lerobot_eval(policy_dir, out_dir, episodes=2):
    command = [sys.executable, "-m", "lerobot.scripts.lerobot_eval", f"--policy.path={policy_dir}",
               "--env.type=staterep_toy", f"--eval.n_episodes={episodes}", "--eval.batch_size=1",
               f"--output_dir={out_dir}"]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=600,
                            env={**os.environ, "HF_HUB_OFFLINE": "1"})  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    return json.loads((out_dir / "eval_info.json").read_text())["overall"]


def test_the_uvs_oracle_runs_through_stock_lerobot_eval_and_succeeds(toy_dataset, tmp_path):
    root, repo_id, _ = toy_dataset
    policy_main(["--policy.type=staterep_uvs", "--policy.features=ground_truth", f"--policy.target_dataset_root={root}",
                 f"--policy.target_dataset_repo_id={repo_id}", f"--output_dir={tmp_path / 'uvs'}"])  # fmt: skip
    overall = lerobot_eval(tmp_path / "uvs", tmp_path / "eval")
    assert overall["n_episodes"] == 2 and overall["pc_success"] == 100.0
    assert len(overall["video_paths"]) == 2


def test_a_latent_uvs_and_a_trained_reinforce_policy_run_through_stock_lerobot_eval(encoder_with_psi, toy_dataset,
                                                                                    tmp_path):  # fmt: skip
    root, repo_id, _ = toy_dataset
    policy_main(["--policy.type=staterep_uvs", f"--policy.encoder_path={encoder_with_psi}",
                 f"--policy.target_dataset_root={root}", f"--policy.target_dataset_repo_id={repo_id}",
                 f"--output_dir={tmp_path / 'uvs'}"])  # fmt: skip
    assert lerobot_eval(tmp_path / "uvs", tmp_path / "eval_uvs")["n_episodes"] == 2
    policy_main(["--policy.type=staterep_reinforce", f"--policy.encoder_path={encoder_with_psi}",
                 f"--policy.target_dataset_root={root}", f"--policy.target_dataset_repo_id={repo_id}",
                 "--policy.episodes=4", "--policy.batch_episodes=2", f"--output_dir={tmp_path / 'reinforce'}"])  # fmt: skip
    assert (tmp_path / "reinforce" / "training_curve.png").is_file()
    assert len(json.loads((tmp_path / "reinforce" / "training_curve.json").read_text())) == 4
    assert lerobot_eval(tmp_path / "reinforce", tmp_path / "eval_reinforce")["n_episodes"] == 2


def test_a_saved_policy_is_self_contained_and_gives_the_same_actions(encoder_with_psi, toy_dataset, tmp_path):
    import shutil

    from lerobot_staterep.policies.uvs.modeling_staterep_uvs import StateRepUVSPolicy

    root, repo_id, _ = toy_dataset
    encoder = shutil.copytree(encoder_with_psi, tmp_path / "encoder")
    config = StateRepUVSConfig(encoder_path=str(encoder), target_dataset_root=str(root),
                               target_dataset_repo_id=repo_id)  # fmt: skip
    policy = make_control_policy(config)
    save_policy(policy, tmp_path / "uvs")
    saved = json.loads((tmp_path / "uvs" / "config.json").read_text())
    assert saved["units"] == [0, 1] and len(saved["z_target"]) == 2 and saved["encoder_config"]["type"] == "sae"
    shutil.rmtree(encoder)  # neither the encoder folder nor the dataset is needed any more
    loaded = StateRepUVSPolicy.from_pretrained(tmp_path / "uvs")
    batch = {"observation.image": torch.rand(1, 3, 64, 64), "observation.state": torch.zeros(1, 2)}
    assert torch.equal(policy.features(batch), loaded.features(batch))


def test_reset_restarts_the_jacobian_estimation(toy_dataset):
    root, repo_id, _ = toy_dataset
    policy = make_control_policy(StateRepUVSConfig(features="ground_truth", target_dataset_root=str(root),
                                                   target_dataset_repo_id=repo_id))  # fmt: skip
    batch = {"observation.state": torch.tensor([[0.05, 0.05]]), "observation.image": torch.zeros(1, 3, 64, 64)}
    first = policy.select_action(batch)
    policy.select_action(batch)
    policy.reset()
    assert torch.equal(policy.select_action(batch), first), "the first action of an episode is an exploration move"


def test_an_encoder_without_psi_is_refused_before_the_episode(toy_dataset, tmp_path):
    root, repo_id, _ = toy_dataset
    make_encoder(make_encoder_config("ae")).save_pretrained(tmp_path / "ae")
    with pytest.raises(FileNotFoundError, match="has no time_varying_factors.json"):
        make_control_policy(StateRepUVSConfig(encoder_path=str(tmp_path / "ae"), target_dataset_root=str(root),
                                              target_dataset_repo_id=repo_id))  # fmt: skip


def test_an_encoder_for_another_image_size_than_the_env_is_refused(toy_dataset, tmp_path):
    root, repo_id, _ = toy_dataset
    folder = tmp_path / "small"
    make_encoder(make_encoder_config("ae", image_shape=(3, 32, 32))).save_pretrained(folder)
    save_psi(select_time_varying([np.stack([np.linspace(0, 1, 10)] * 10, axis=1)]), folder)
    with pytest.raises(ValueError, match=r"\(3, 32, 32\).*the env has images of shape \(3, 64, 64\)"):
        make_control_policy(StateRepUVSConfig(encoder_path=str(folder), target_dataset_root=str(root),
                                              target_dataset_repo_id=repo_id))  # fmt: skip


def test_a_goal_image_of_another_size_is_refused_naming_both(encoder_with_psi, tmp_path):
    Image.fromarray(np.zeros((48, 48, 3), np.uint8)).save(tmp_path / "goal.png")
    with pytest.raises(ValueError, match=r"\(3, 64, 64\).*goal image .*\(3, 48, 48\)"):
        make_control_policy(StateRepUVSConfig(encoder_path=str(encoder_with_psi), goal_image=str(tmp_path / "goal.png")))


def test_a_goal_image_gives_the_target_of_that_image(encoder_with_psi, tmp_path):
    from lerobot_staterep.envs.toy import ToyScene, ToyTaskSpec

    spec = ToyTaskSpec()
    image = ToyScene(spec).render_at(np.array(spec.target))
    Image.fromarray(image).save(tmp_path / "goal.png")
    policy = make_control_policy(StateRepUVSConfig(encoder_path=str(encoder_with_psi),
                                                   goal_image=str(tmp_path / "goal.png")))  # fmt: skip
    expected = policy.features({"observation.image": torch.from_numpy(image).permute(2, 0, 1).unsqueeze(0)})[0]
    assert torch.allclose(policy.features.z_target, expected)


def test_a_diverging_reinforce_run_stops_with_a_message_and_keeps_its_last_good_policy(toy_dataset, tmp_path):
    root, repo_id, _ = toy_dataset
    config = StateRepReinforceConfig(features="ground_truth", target_dataset_root=str(root),
                                     target_dataset_repo_id=repo_id, episodes=4, batch_episodes=2, lr=1e30)  # fmt: skip
    from lerobot_staterep.policies.building import train_reinforce_policy

    with pytest.raises(FloatingPointError, match="diverged.*Last good weights saved"):
        train_reinforce_policy(make_control_policy(config), tmp_path / "reinforce")
    from lerobot_staterep.policies.reinforce.modeling_staterep_reinforce import StateRepReinforcePolicy

    loaded = StateRepReinforcePolicy.from_pretrained(tmp_path / "reinforce")
    assert all(torch.isfinite(p).all() for p in loaded.parameters())


def test_bad_policy_flags_are_refused_naming_the_value():
    with pytest.raises(ValueError, match="unknown --policy.features='pixels'"):
        StateRepUVSConfig(features="pixels")
    with pytest.raises(ValueError, match="gain must be positive"):
        StateRepUVSConfig(gain=-1.0)
    with pytest.raises(ValueError, match="needs --policy.target_dataset_root"):
        make_control_policy(StateRepUVSConfig(features="ground_truth"))


def test_a_target_dataset_of_another_image_size_is_refused_naming_both(encoder_with_psi, tmp_path):
    from lerobot_staterep.demos.toy import record_toy_dataset

    record_toy_dataset(tmp_path / "small", "local/small", num_episodes=1, image_size=32)
    with pytest.raises(ValueError, match=r"\(3, 64, 64\).*target dataset .*\(3, 32, 32\)"):
        make_control_policy(StateRepUVSConfig(encoder_path=str(encoder_with_psi),
                                              target_dataset_root=str(tmp_path / "small"),
                                              target_dataset_repo_id="local/small"))  # fmt: skip
