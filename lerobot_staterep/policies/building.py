"""Building, training and saving the controller policies as LeRobot policy folders.

A saved folder (``config.json``, ``model.safetensors``, the processors' JSON and, for REINFORCE, the training
curve) runs under stock ``lerobot-eval --policy.path=<folder> --env.type=staterep_toy``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from lerobot_staterep.control.reinforce import Episode, train_guided_reinforce
from lerobot_staterep.encoders.base import replace_directory
from lerobot_staterep.envs.configs import StateRepToyEnv
from lerobot_staterep.envs.toy import ToyHandEyeEnv
from lerobot_staterep.policies.common import ControlPolicyConfig, make_control_pre_post_processors


def make_control_policy(config: ControlPolicyConfig, env_config: StateRepToyEnv | None = None):
    """A policy of ``config.type`` with the env's features (as ``lerobot.policies.factory.make_policy`` sets them)."""
    from lerobot.envs.utils import env_to_policy_features
    from lerobot.configs import FeatureType
    from lerobot.policies.factory import get_policy_class

    features = env_to_policy_features(env_config or StateRepToyEnv())
    config.output_features = {k: f for k, f in features.items() if f.type is FeatureType.ACTION}
    config.input_features = {k: f for k, f in features.items() if k not in config.output_features}
    return get_policy_class(config.type)(config)


def save_policy(policy, output_dir: str | Path) -> Path:
    """Policy + processors into ``output_dir``, written to a staging folder and renamed (never half-written)."""
    target = Path(output_dir).absolute()
    staging = target.with_name(f".{target.name}.partial")
    shutil.rmtree(staging, ignore_errors=True)
    policy.save_pretrained(staging)
    pre, post = make_control_pre_post_processors(policy.config)
    pre.save_pretrained(staging)
    post.save_pretrained(staging)
    replace_directory(staging, target)
    return target


def evaluate_with_lerobot(policy_dir: str | Path, n_episodes: int, seed: int, out_dir: str | Path) -> dict:
    """Run stock ``lerobot-eval`` on a saved policy folder (subprocess, offline) and return its ``overall`` block
    (``pc_success``, ``n_episodes``, ``video_paths``, ...)."""
    command = [sys.executable, "-m", "lerobot.scripts.lerobot_eval", f"--policy.path={policy_dir}",
               "--env.type=staterep_toy", f"--eval.n_episodes={n_episodes}", f"--eval.batch_size={min(10, n_episodes)}",
               f"--seed={seed}", f"--output_dir={out_dir}"]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "HF_HUB_OFFLINE": "1"})
    if result.returncode != 0:
        raise RuntimeError(f"lerobot-eval failed for {policy_dir}:\n{result.stderr[-3000:]}")
    return json.loads((Path(out_dir) / "eval_info.json").read_text())["overall"]


def features_of_observation(policy, observation: dict) -> np.ndarray:
    """z^v of one raw toy-env observation, converted by LeRobot's own ``preprocess_observation`` as in
    ``lerobot-eval``."""
    from lerobot.envs.utils import preprocess_observation

    return policy.features(preprocess_observation(observation))[0].cpu().double().numpy()


def train_reinforce_policy(policy, output_dir: str | Path, max_steps: int = 100) -> dict:
    """Guided REINFORCE on the toy env; writes the policy folder, ``training_curve.png`` and ``.json`` (Fig. 6).

    A run that diverges keeps the weights of its last good batch, saves them and raises."""
    config = policy.config
    env = ToyHandEyeEnv()
    gaussian, task = policy.gaussian, policy.task_function
    progress = tqdm(total=config.episodes, desc="guided REINFORCE", unit="episode")

    def rollout(_, index: int) -> Episode:
        observation, info = env.reset(seed=config.seed * 100_003 + index)
        generator = torch.Generator().manual_seed(config.seed * 100_003 + index)
        episode, z = Episode(), features_of_observation(policy, observation)
        for _ in range(max_steps):
            action = gaussian.act(z, deterministic=False, generator=generator)
            observation, _, terminated, _, info = env.step(action)
            z_next = features_of_observation(policy, observation)
            episode.features.append(z)
            episode.actions.append(action)
            episode.rewards.append(task.reward(z, z_next))
            z = z_next
            if terminated:
                episode.success = bool(info["is_success"])
                break
        progress.update(1)
        return episode

    try:
        history = train_guided_reinforce(gaussian, rollout, config.reinforce())
        error = None
    except FloatingPointError as diverged:
        history, error = [], diverged
    finally:
        progress.close()
        env.close()
    out = save_policy(policy, output_dir)
    write_training_curve(history, out)
    if error is not None:
        raise FloatingPointError(f"{error} Last good weights saved in {out}.") from error
    return {"policy": str(out), "episodes": len(history),
            "success_rate_last_20": float(np.mean([h["success"] for h in history[-20:]])) if history else None}


def write_training_curve(history: list[dict], out: Path) -> None:
    """Paper Fig. 6: episode reward over training, with a moving average."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (out / "training_curve.json").write_text(json.dumps(history, indent=1))
    fig, axis = plt.subplots(figsize=(6, 3.5))
    if history:
        rewards = np.array([h["reward"] for h in history])
        axis.plot(rewards, color="0.7", linewidth=0.8, label="episode reward")
        window = max(1, len(rewards) // 20)
        axis.plot(np.convolve(rewards, np.ones(window) / window, mode="valid"), label=f"mean of {window}")
        axis.legend()
    axis.set_xlabel("episode")
    axis.set_ylabel("reward (task-function progress)")
    axis.set_title("guided REINFORCE training" + ("" if history else ": diverged in its first batch"))
    fig.tight_layout()
    fig.savefig(out / "training_curve.png", dpi=110)
    plt.close(fig)
