"""Training any state encoder on any LeRobot dataset, the way ``lerobot-train`` trains a policy.

Why not ``lerobot-train`` itself: an encoder is not a policy (no actions, no ``select_action``), it reads frames
from the in-memory cache of :mod:`lerobot_staterep.demos.frames` (stock random video access is ~10x slower), and
it filters episodes by embodiment. The loop follows ``lerobot.scripts.lerobot_train`` instead: accelerate
(``accelerate launch -m lerobot_staterep.cli.train ...`` runs it on several GPUs, each process drawing its own
batches; process i seeds Python, numpy and torch with ``seed + i``, as accelerate's
``set_seed(device_specific=True)`` does), a tqdm bar with the loss, checkpoints under
``output_dir/checkpoints/<step>/`` with a ``last`` link, and ``--resume=true`` restoring model, optimiser, step,
loss history and every process's RNGs, so a killed and resumed run ends with the same weights as an uninterrupted
one.

Resuming: ``--resume=true --output_dir=DIR`` continues from ``DIR/checkpoints/last``. It takes exactly these
flags from the command line: ``--steps`` (the new total, counted from step 0), ``--save_freq``, ``--log_freq``,
``--push_to_hub`` and ``--hub_repo_id``; everything else (``--dataset.*``, ``--encoder.*``, ``--batch_size``,
``--seed``) comes from the checkpoint's ``train_config.json``, and other flags given with ``--resume=true`` are
ignored. The dataset must still give the frames the checkpoint was trained on (same number of frames and
episodes), else resuming stops with a ``ValueError``; a missing or corrupt checkpoint file raises
``CheckpointError`` naming it.

Checkpoint folder ``checkpoints/<step>/``: ``pretrained_model/`` (the hub format of
:mod:`lerobot_staterep.encoders.base`) and ``training_state/`` holding ``training_state.pt`` (optimiser and step),
``rng_state_<process>.pt`` (each process's Python, numpy, torch and batch-sampler RNG states),
``train_config.json`` and ``loss_history.json`` (the history up to that step; ``output_dir/loss_history.json``
is a copy of the latest). The main process writes the model and optimiser, every process its own RNG file, into a
staging folder that is renamed into place once all are written, so a crash never leaves a partial checkpoint
behind the ``last`` link. A checkpoint is only written when every parameter is finite.
"""

from __future__ import annotations

import json
import os
import random
import shutil
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import draccus
import numpy as np
import torch
from tqdm import tqdm

from lerobot_staterep.demos.frames import FrameCache, load_frames
from lerobot_staterep.encoders import ENCODER_CLASSES, make_encoder
from lerobot_staterep.encoders.ae import AEConfig
from lerobot_staterep.encoders.base import (
    TRAINING_INFO_NAME,
    CheckpointError,
    EncoderConfig,
    StateEncoder,
    load_weights,
    replace_directory,
    write_json,
)

CHECKPOINTS = "checkpoints"
LAST = "last"
PRETRAINED = "pretrained_model"
TRAINING_STATE = "training_state"
TRAINING_STATE_FILE = "training_state.pt"
TRAIN_CONFIG_FILE = "train_config.json"
LOSS_HISTORY_FILE = "loss_history.json"


class TrainingDivergedError(RuntimeError):
    """The loss or a parameter became NaN or infinite; the last good checkpoint is kept."""


@dataclass
class DatasetConfig:
    """Which frames to train on: LeRobot's ``--dataset.repo_id`` / ``--dataset.root`` plus filters."""

    repo_id: str = "local/staterep_toy"
    root: str | None = None  # a local dataset folder (kept absolute); None reads the hub repo repo_id
    image_key: str | None = None  # None: the dataset's only camera
    episodes: list[int] | None = None  # None: all episodes
    embodiment: str | None = None  # human | robot; None: both (embodiment-tagged datasets only)
    video_backend: str | None = None  # torchcodec | pyav; None: LeRobot's default

    def __post_init__(self):
        if self.root is not None:  # absolute, so a resume from another working directory finds the same dataset
            self.root = str(Path(self.root).expanduser().absolute())


@dataclass
class TrainConfig:
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    encoder: EncoderConfig = field(default_factory=AEConfig)
    output_dir: str = "outputs/train/encoder"
    steps: int = 2000
    batch_size: int = 64
    seed: int = 0
    save_freq: int = 500
    log_freq: int = 50
    resume: bool = False
    push_to_hub: bool = False
    hub_repo_id: str | None = None  # where --push_to_hub=true pushes the final encoder

    def __post_init__(self):
        if self.encoder.type not in ENCODER_CLASSES:
            raise ValueError(f"unknown --encoder.type={self.encoder.type!r}; available: {', '.join(ENCODER_CLASSES)}")
        for name in ("steps", "batch_size", "save_freq", "log_freq"):
            if not getattr(self, name) > 0:
                raise ValueError(f"--{name} must be positive, got {getattr(self, name)!r}")
        if self.push_to_hub and not self.hub_repo_id:
            raise ValueError("--push_to_hub=true needs --hub_repo_id=<user>/<name>")


def train_config_to_dict(config: TrainConfig) -> dict:
    raw = asdict(config)
    raw["encoder"] = config.encoder.to_dict()
    return raw


def train_config_from_dict(raw: dict) -> TrainConfig:
    return draccus.decode(TrainConfig, raw)


# ---- data ---------------------------------------------------------------------------------------------------------


def open_dataset(config: DatasetConfig):
    """The LeRobot dataset named by ``config`` (local root, or the hub when root is None)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    if config.root is not None and not (Path(config.root) / "meta" / "info.json").is_file():
        raise FileNotFoundError(f"--dataset.root={config.root} is not a LeRobot dataset (no meta/info.json)")
    return LeRobotDataset(config.repo_id, root=config.root, video_backend=config.video_backend)


class BatchSampler:
    """Uniform random frames (with their episode neighbours when the method needs them), from a seeded generator
    whose state is checkpointed."""

    def __init__(self, frames: FrameCache, batch_size: int, seed: int, with_neighbours: bool):
        self.frames, self.batch_size, self.with_neighbours = frames, batch_size, with_neighbours
        self.generator = torch.Generator().manual_seed(seed)
        if with_neighbours:
            same_prev = torch.zeros(len(frames), dtype=torch.bool)
            same_prev[1:] = frames.episode_index[1:] == frames.episode_index[:-1]
            same_next = torch.zeros(len(frames), dtype=torch.bool)
            same_next[:-1] = frames.episode_index[:-1] == frames.episode_index[1:]
            self.candidates = torch.nonzero(same_prev & same_next).squeeze(1)
            if len(self.candidates) == 0:
                raise ValueError("the smoothness penalty needs episodes of at least 3 frames")
        else:
            self.candidates = torch.arange(len(frames))

    def sample(self, device: torch.device) -> dict[str, torch.Tensor]:
        pick = torch.randint(len(self.candidates), (self.batch_size,), generator=self.generator)
        index = self.candidates[pick]
        batch = {"images": self.frames.images[index]}
        if self.with_neighbours:
            batch["prev_images"] = self.frames.images[index - 1]
            batch["next_images"] = self.frames.images[index + 1]
        return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


# ---- checkpoints --------------------------------------------------------------------------------------------------


def seed_everything(seed: int) -> None:
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def rng_state(sampler: BatchSampler) -> dict:
    state = {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
        "sampler": sampler.generator.get_state(),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict, sampler: BatchSampler) -> None:
    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    sampler.generator.set_state(state["sampler"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def rng_state_file(process_index: int) -> str:
    return f"rng_state_{process_index}.pt"


def save_checkpoint(accelerator, output_dir: Path, step: int, encoder: StateEncoder, optimizer, sampler,
                    config: TrainConfig, history: list[dict]) -> Path:  # fmt: skip
    """Write ``checkpoints/<step>/`` atomically, then point ``checkpoints/last`` at it (see module docstring).

    Every process calls it: the main process writes model, optimiser, config and loss history into the staging
    folder, each process then its own RNG state, and once all have written the main process renames the folder
    into place.
    """
    checkpoints = output_dir / CHECKPOINTS
    final = checkpoints / f"{step:06d}"
    staging = checkpoints / f".{step:06d}.partial"
    state_dir = staging / TRAINING_STATE
    if accelerator.is_main_process:
        shutil.rmtree(staging, ignore_errors=True)
        (staging / PRETRAINED).mkdir(parents=True)
        state_dir.mkdir()
        encoder.save_files(staging / PRETRAINED)
        torch.save({"step": step, "optimizer": optimizer.state_dict()}, state_dir / TRAINING_STATE_FILE)
        write_json(state_dir / TRAIN_CONFIG_FILE, train_config_to_dict(config))
        write_json(state_dir / LOSS_HISTORY_FILE, history)
    accelerator.wait_for_everyone()  # the staging folder exists
    torch.save(rng_state(sampler), state_dir / rng_state_file(accelerator.process_index))
    accelerator.wait_for_everyone()  # every process's RNG state is in it
    if accelerator.is_main_process:
        replace_directory(staging, final)
        link = checkpoints / f".{LAST}.tmp"
        link.unlink(missing_ok=True)
        link.symlink_to(final.name)
        os.replace(link, checkpoints / LAST)
        write_json(output_dir / LOSS_HISTORY_FILE, history)
    accelerator.wait_for_everyone()  # ``last`` points at the new checkpoint for every process
    return final


def last_checkpoint(output_dir: str | Path) -> Path | None:
    link = Path(output_dir) / CHECKPOINTS / LAST
    return link.resolve() if link.exists() else None


def read_checkpoint_file(path: Path, read):
    """``read(path)``, with a missing or unreadable file raised as ``CheckpointError`` naming it."""
    if not path.is_file():
        raise CheckpointError(f"checkpoint file {path} is missing (partial or not a checkpoint); cannot resume")
    try:
        return read(path)
    except Exception as error:
        message = f"checkpoint file {path} is corrupt ({type(error).__name__}: {error}); cannot resume"
        raise CheckpointError(message) from error


def read_json(path: Path):
    return json.loads(path.read_text())


def torch_load(path: Path):
    # weights_only=False: the RNG states hold numpy arrays and Python tuples, which the safe loader refuses.
    # Checkpoints are local files this command wrote itself, trusted like the code that reads them.
    return torch.load(path, map_location="cpu", weights_only=False)


def load_training_state(checkpoint: Path, process_index: int) -> dict:
    """Step, optimiser state, loss history and process ``process_index``'s RNG states saved in ``checkpoint``."""
    state_dir = checkpoint / TRAINING_STATE
    state = read_checkpoint_file(state_dir / TRAINING_STATE_FILE, torch_load)
    state["rng"] = read_checkpoint_file(state_dir / rng_state_file(process_index), torch_load)
    state["history"] = read_checkpoint_file(state_dir / LOSS_HISTORY_FILE, read_json)
    return state


def resumed_config(config: TrainConfig) -> TrainConfig:
    """The saved config of the run being resumed, with the flags a resume takes from ``config`` (module docstring)."""
    checkpoint = last_checkpoint(config.output_dir)
    if checkpoint is None:
        raise FileNotFoundError(f"--resume=true but {config.output_dir} has no checkpoint ({CHECKPOINTS}/{LAST})")
    saved = read_checkpoint_file(checkpoint / TRAINING_STATE / TRAIN_CONFIG_FILE,
                                 lambda path: train_config_from_dict(read_json(path)))  # fmt: skip
    return replace(saved, steps=config.steps, save_freq=config.save_freq, log_freq=config.log_freq, resume=True,
                   push_to_hub=config.push_to_hub, hub_repo_id=config.hub_repo_id)  # fmt: skip


def check_same_frames(checkpoint: Path, frames: FrameCache) -> None:
    """Refuse to resume on frames other than those the checkpoint was trained on."""
    info = read_checkpoint_file(checkpoint / PRETRAINED / TRAINING_INFO_NAME, read_json)
    if (info["num_frames"], info["episodes"]) != (len(frames), frames.episodes):
        raise ValueError(
            f"the dataset changed since checkpoint {checkpoint}: it was trained on {info['num_frames']} frames of "
            f"episodes {info['episodes']}, the dataset now gives {len(frames)} frames of episodes {frames.episodes}. "
            "Resume on the same data, or train into a new --output_dir."
        )


def diverged(what: str, output_dir: Path) -> TrainingDivergedError:
    last = last_checkpoint(output_dir)
    return TrainingDivergedError(
        f"{what}; stopped without saving. Last good checkpoint: {last if last is not None else 'none yet'}. "
        "Lower --encoder.lr or check the data."
    )


# ---- the loop -----------------------------------------------------------------------------------------------------


def train(config: TrainConfig, frames: FrameCache | None = None, dataset=None) -> Path:
    """Train ``config.encoder`` and return the last checkpoint folder (``.../checkpoints/<step>``)."""
    from accelerate import Accelerator

    output_dir = Path(config.output_dir)
    if config.resume:
        config = resumed_config(config)
    elif output_dir.exists() and any(output_dir.iterdir()):
        raise FileExistsError(
            f"--output_dir={output_dir} already holds files; pass --resume=true to continue it or choose another folder"
        )
    accelerator = Accelerator()
    if frames is None:
        dataset = dataset if dataset is not None else open_dataset(config.dataset)
        frames = load_frames(dataset, config.dataset.image_key, config.dataset.episodes,
                             config.dataset.embodiment, config.dataset.video_backend)  # fmt: skip
    encoder_config = replace(config.encoder, image_shape=frames.image_shape)
    config = replace(config, encoder=encoder_config)

    process_seed = config.seed + accelerator.process_index
    seed_everything(process_seed)
    encoder = make_encoder(encoder_config)  # inits differ by process; DistributedDataParallel broadcasts rank 0's
    optimizer = torch.optim.Adam(encoder.parameters(), lr=encoder_config.lr)
    sampler = BatchSampler(frames, config.batch_size, process_seed, encoder.needs_neighbours)
    step, history = 0, []
    if config.resume:
        checkpoint = last_checkpoint(output_dir)
        check_same_frames(checkpoint, frames)
        state = load_training_state(checkpoint, accelerator.process_index)
        load_weights(encoder, checkpoint / PRETRAINED)
        optimizer.load_state_dict(state["optimizer"])
        set_rng_state(state["rng"], sampler)
        step, history = state["step"], state["history"]
    model, optimizer = accelerator.prepare(encoder, optimizer)
    unwrapped = accelerator.unwrap_model(model)
    unwrapped.training_info = {
        "dataset_repo_id": config.dataset.repo_id,
        "dataset_root": config.dataset.root,
        "image_key": frames.image_key,
        "episodes": frames.episodes,
        "embodiment": config.dataset.embodiment or "all",
        "num_frames": len(frames),
        "batch_size": config.batch_size,  # per process
        "num_processes": accelerator.num_processes,
        "seed": config.seed,
    }
    window: list[dict] = []
    model.train()
    progress = tqdm(total=config.steps, initial=step, desc=f"training {encoder_config.type}", unit="step",
                    disable=not accelerator.is_main_process)  # fmt: skip
    while step < config.steps:
        loss, logs = model(sampler.sample(accelerator.device))
        if not torch.isfinite(loss):
            raise diverged(f"loss became {loss.item()} at step {step + 1}", output_dir)
        optimizer.zero_grad(set_to_none=True)
        accelerator.backward(loss)
        optimizer.step()
        step += 1
        window.append(logs)
        progress.update(1)
        if step % config.log_freq == 0 or step == config.steps:
            mean = {k: float(np.mean([w[k] for w in window])) for k in window[0]}
            history.append({"step": step, **mean})
            progress.set_postfix(loss=f"{mean['loss']:.4g}")
            window = []
        if step % config.save_freq == 0 or step == config.steps:
            if not all(torch.isfinite(p).all() for p in unwrapped.parameters()):
                raise diverged(f"a parameter became NaN or infinite at step {step}", output_dir)
            unwrapped.training_info.update(steps=step, final_losses=history[-1] if history else None)
            save_checkpoint(accelerator, output_dir, step, unwrapped, optimizer, sampler, config, history)
    progress.close()
    final = last_checkpoint(output_dir)
    if accelerator.is_main_process:
        title = f"{encoder_config.type}, dim_z={encoder_config.dim_z}"
        write_loss_curve(history, output_dir / "loss_curve.png", title=title)
        if config.push_to_hub:
            unwrapped.push_to_hub(config.hub_repo_id)
    return final


def write_loss_curve(history: list[dict], png: Path, title: str) -> None:
    """Training losses against step (PNG); the numbers are ``loss_history.json`` beside it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axis = plt.subplots(figsize=(6, 3.5))
    steps = [h["step"] for h in history]
    for key in history[0] if history else []:
        if key != "step":
            axis.plot(steps, [h[key] for h in history], label=key)
    axis.set_yscale("log")
    axis.set_xlabel("step")
    axis.set_ylabel("loss (per image)")
    axis.set_title(title)
    axis.legend()
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
