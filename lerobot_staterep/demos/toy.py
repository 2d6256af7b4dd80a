"""Toy-task demonstrations recorded as a LeRobot dataset.

Each demonstration is a :func:`~lerobot_staterep.demos.demonstrator.demonstration_path` replayed as actions in
the toy env, so every image is the env's own MuJoCo render. Frame t holds the observation at s_t and the action
s_{t+1} - s_t; the last frame shows the tool on the target with a zero action, so the final frames of an episode
are goal images.
"""

from __future__ import annotations

from collections.abc import Iterator
from importlib import resources

import numpy as np
from tqdm import tqdm

from lerobot_staterep.demos.dataset_writer import EpisodeWriter
from lerobot_staterep.demos.demonstrator import demonstration_path
from lerobot_staterep.envs.toy import FPS, TOY_TASK_TEXT, ToyHandEyeEnv, ToyTaskSpec

TOY_ROBOT_TYPE = "staterep_toy_marker"


def toy_features(image_size: int, use_videos: bool = True) -> dict:
    """LeRobot feature spec of a toy dataset (keys match ``StateRepToyEnv.features_map``)."""
    return {
        "observation.image": {
            "dtype": "video" if use_videos else "image",
            "shape": (image_size, image_size, 3),
            "names": ["height", "width", "channels"],
        },
        "observation.state": {"dtype": "float32", "shape": (2,), "names": ["tool_x", "tool_y"]},
        "observation.environment_state": {
            "dtype": "float32",
            "shape": (4,),
            "names": ["tool_x", "tool_y", "target_x", "target_y"],
        },
        "action": {"dtype": "float32", "shape": (2,), "names": ["dx", "dy"]},
    }


def toy_episode_frames(env: ToyHandEyeEnv, path: np.ndarray) -> Iterator[dict]:
    """LeRobot frames of ``path`` replayed in ``env`` (actions are the path's differences)."""
    observation, _ = env.reset(options={"start": path[0]})
    actions = np.concatenate([np.diff(path, axis=0), np.zeros((1, 2))])
    for t, action in enumerate(actions):
        yield {
            "observation.image": observation["pixels"],
            "observation.state": observation["agent_pos"].astype(np.float32),
            "observation.environment_state": observation["environment_state"].astype(np.float32),
            "action": action.astype(np.float32),
            "task": TOY_TASK_TEXT,
        }
        if t < len(actions) - 1:
            observation, *_ = env.step(action)


def dataset_card(name: str, **fields) -> str:
    """The card template ``datasets_cards/<name>.md`` with ``{field}`` placeholders filled."""
    template = resources.files("lerobot_staterep").joinpath("cards", f"{name}.md").read_text()
    return template.format(**fields)


def record_toy_dataset(
    root,
    repo_id: str,
    num_episodes: int = 3,
    seed: int = 0,
    pattern: str = "random",
    image_size: int = 64,
    use_videos: bool = True,
    overwrite: bool = False,
    command: str = "",
) -> EpisodeWriter:
    """Record ``num_episodes`` scripted toy demonstrations into a LeRobot dataset at ``root``.

    Episode i's path is drawn from ``np.random.default_rng([seed, i])``, so any episode can be regenerated alone.
    """
    if not num_episodes > 0:
        raise ValueError(f"num_episodes must be positive, got {num_episodes!r}")
    spec = ToyTaskSpec(image_size=image_size)
    card = dataset_card(
        "toy",
        repo_id=repo_id,
        num_episodes=num_episodes,
        seed=seed,
        pattern=pattern,
        image_size=image_size,
        fps=FPS,
        half_width=spec.half_width,
        target=list(spec.target),
        max_step=spec.max_step,
        success_tolerance=spec.success_tolerance,
        command=command,
    )
    writer = EpisodeWriter(
        root,
        repo_id,
        fps=FPS,
        features=toy_features(image_size, use_videos),
        robot_type=TOY_ROBOT_TYPE,
        use_videos=use_videos,
        overwrite=overwrite,
        card=card,
    )
    env = ToyHandEyeEnv(image_size=image_size)
    try:
        for episode in tqdm(range(num_episodes), desc="recording toy demonstrations", unit="episode"):
            path = demonstration_path(spec, np.random.default_rng([seed, episode]), pattern)
            writer.write_episode(toy_episode_frames(env, path))
    finally:
        env.close()
    return writer
