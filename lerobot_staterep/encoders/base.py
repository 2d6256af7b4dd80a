"""What every state encoder s_t = phi(I_t) (paper eq. 1) shares: its config registry, input normalisation, the
common interface, and the hub format.

Hub format (one folder, or a hub repo): ``config.json`` (the config, with ``type``), ``model.safetensors`` (the
weights), ``README.md`` (a model card) and, after training, ``training_info.json`` (dataset, episodes,
embodiment, steps, final losses). ``save_pretrained`` / ``from_pretrained`` / ``push_to_hub`` come from
huggingface_hub's ``ModelHubMixin``, as LeRobot's ``PreTrainedPolicy`` does; saving writes to a staging folder
beside the target and renames it, so a failed save never leaves a half-written checkpoint. Whatever goes wrong
reading a checkpoint or reaching the hub surfaces as ``CheckpointError`` or ``HubUnreachableError``.
"""

from __future__ import annotations

import abc
import json
import os
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path

import draccus
import httpx
import torch
from huggingface_hub import ModelHubMixin, snapshot_download
from huggingface_hub.errors import HfHubHTTPError, LocalEntryNotFoundError, OfflineModeIsEnabled
from safetensors.torch import load_file, save_file
from torch import nn

CONFIG_NAME = "config.json"
WEIGHTS_NAME = "model.safetensors"
TRAINING_INFO_NAME = "training_info.json"
CARD_NAME = "README.md"


class CheckpointError(RuntimeError):
    """A checkpoint folder that is missing, partial or corrupt."""


class HubUnreachableError(ConnectionError):
    """The Hugging Face Hub could not be reached (offline, no network, or refused)."""


@dataclass
class EncoderConfig(draccus.ChoiceRegistry, abc.ABC):
    """Fields every method has. ``--encoder.type=ae|vae|beta_vae|sae`` picks the subclass."""

    dim_z: int = 10
    image_shape: tuple[int, int, int] = (3, 64, 64)  # (C, H, W) the encoder takes; set from the dataset
    lr: float = 1e-3

    def __post_init__(self):
        if not self.dim_z > 0:
            raise ValueError(f"dim_z must be positive, got {self.dim_z!r}")
        self.image_shape = tuple(int(s) for s in self.image_shape)
        if len(self.image_shape) != 3 or min(self.image_shape) <= 0:
            raise ValueError(f"image_shape must be positive (C, H, W), got {self.image_shape!r}")

    @property
    def type(self) -> str:
        return self.get_choice_name(self.__class__)

    @property
    def dim_input(self) -> int:
        """width * height * channels, as in paper eq. 2."""
        c, h, w = self.image_shape
        return c * h * w

    def to_dict(self) -> dict:
        return {"type": self.type, **asdict(self)}


def to_float_images(images: torch.Tensor, image_shape: tuple[int, int, int]) -> torch.Tensor:
    """The one place images are normalised: uint8 in [0, 255] or float in [0, 1], (B, C, H, W) -> float [0, 1].

    Raises when the (C, H, W) the encoder was trained on differs from the images', naming both.
    """
    if images.ndim == 3:
        images = images.unsqueeze(0)
    if images.ndim != 4 or tuple(images.shape[1:]) != tuple(image_shape):
        raise ValueError(
            f"this encoder takes images of shape (B, {', '.join(map(str, image_shape))}) (B, C, H, W); "
            f"got {tuple(images.shape)}"
        )
    if images.dtype == torch.uint8:
        return images.float().div_(255.0)
    return images.float()


class StateEncoder(nn.Module, ModelHubMixin, abc.ABC):
    """One interface for all four methods.

    - ``encode(images) -> (B, dim_z)``: the state s_t, deterministic (the posterior mean for the VAEs);
    - ``encode_distribution(images) -> (mean, logvar)`` for methods with a posterior, else ``None``;
    - ``decode(z)``: the reconstruction the method is trained on;
    - ``loss(batch) -> (loss, logs)`` on ``batch["images"]`` (plus ``prev_images`` / ``next_images`` for methods
      whose ``needs_neighbours`` is true).
    """

    config_class: type[EncoderConfig]
    needs_neighbours: bool = False

    def __init__(self, config: EncoderConfig):
        super().__init__()
        self.config = config
        self.training_info: dict | None = None

    def normalise(self, images: torch.Tensor) -> torch.Tensor:
        return to_float_images(images, self.config.image_shape).to(self.device, memory_format=torch.channels_last)

    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    @abc.abstractmethod
    def encode(self, images: torch.Tensor) -> torch.Tensor: ...

    def encode_distribution(self, images: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor] | None:
        return None

    @abc.abstractmethod
    def decode(self, z: torch.Tensor) -> torch.Tensor: ...

    @abc.abstractmethod
    def loss(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]: ...

    def forward(self, batch: dict[str, torch.Tensor]) -> tuple[torch.Tensor, dict[str, float]]:
        """The training loss: ``forward`` so that accelerate's DistributedDataParallel wrapper syncs gradients."""
        return self.loss(batch)

    @torch.inference_mode()
    def encode_batches(self, images: torch.Tensor, batch_size: int = 256) -> torch.Tensor:
        """``encode`` over many images in batches, in eval mode, returned on the CPU. Batch 256 encoded faster
        than 1024 on 2 CPU cores (``benchmarks/encoders.py``)."""
        was_training = self.training
        self.eval()
        try:
            return torch.cat([self.encode(images[i : i + batch_size]).cpu() for i in range(0, len(images), batch_size)])
        finally:
            self.train(was_training)

    # ---- hub format -------------------------------------------------------------------------------------------

    def save_pretrained(self, save_directory: str | Path, *, push_to_hub: bool = False, repo_id: str | None = None,
                        **mixin_kwargs) -> None:  # fmt: skip
        """Write the checkpoint atomically: into the staging folder ``.<name>.partial-<pid>`` beside
        ``save_directory``, then renamed over it. (``mixin_kwargs``: the ``config`` and ``model_card_kwargs`` the
        mixin's ``push_to_hub`` passes; the config and card written are always the encoder's own.)"""
        target = Path(save_directory).absolute()
        staging = target.with_name(f".{target.name}.partial-{os.getpid()}")
        shutil.rmtree(staging, ignore_errors=True)
        staging.mkdir(parents=True)  # a plain mkdir, so permissions follow the umask like any folder the user makes
        try:
            self.save_files(staging)
            replace_directory(staging, target)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        if push_to_hub:
            self.push_to_hub(repo_id or target.name)

    def save_files(self, save_directory: Path) -> None:
        """Write the hub-format files into the existing folder ``save_directory``, not atomically: for callers
        that stage the folder themselves (``save_pretrained``, the training checkpoint)."""
        (save_directory / CONFIG_NAME).write_text(json.dumps(self.config.to_dict(), indent=2) + "\n")
        state = {k: v.detach().contiguous().cpu() for k, v in self.state_dict().items()}
        save_file(state, save_directory / WEIGHTS_NAME, metadata={"format": "pt"})
        if self.training_info is not None:
            (save_directory / TRAINING_INFO_NAME).write_text(json.dumps(self.training_info, indent=2) + "\n")
        (save_directory / CARD_NAME).write_text(model_card(self.config, self.training_info))

    def push_to_hub(self, repo_id: str, **kwargs):
        """Push through huggingface_hub; a hub that cannot be reached or refuses the push raises
        ``HubUnreachableError`` and changes nothing on disk (the mixin uploads from a temporary copy)."""
        try:
            return super().push_to_hub(repo_id, **kwargs)
        # httpx.HTTPError: HfHubHTTPError (the hub answered with an error) and transport errors such as
        # httpx.ConnectError (no network); OSError: OfflineModeIsEnabled (HF_HUB_OFFLINE=1), a missing token.
        except (httpx.HTTPError, OSError) as error:
            if isinstance(error, HfHubHTTPError) and error.response.status_code in (401, 403):
                reason = (f"authentication failed (HTTP {error.response.status_code}); log in with `hf auth login` "
                          "or pass a token with write access to this repo")  # fmt: skip
            else:
                reason = f"the Hugging Face Hub could not be reached ({type(error).__name__}: {error})"
            raise HubUnreachableError(
                f"could not push encoder to hub repo {repo_id!r}: {reason}. Local checkpoints are untouched."
            ) from error

    @classmethod
    def from_pretrained(cls, pretrained_model_name_or_path: str | Path, **hub_kwargs) -> StateEncoder:
        """The ``cls`` encoder saved in a local folder or hub repo, in eval mode; a folder or repo that cannot be
        read (missing, partial, corrupt, offline) raises ``CheckpointError``. ``hub_kwargs`` (``revision``,
        ``cache_dir``, ``local_files_only``, ``token``, ...) go to ``huggingface_hub.snapshot_download``."""
        folder = resolve_checkpoint_folder(pretrained_model_name_or_path, **hub_kwargs)
        config = read_config(folder)
        if not isinstance(config, cls.config_class):
            raise CheckpointError(
                f"{pretrained_model_name_or_path} holds a {config.type!r} encoder, not {cls.__name__}; "
                "use load_encoder() to get any type"
            )
        return load_weights(cls(config), folder)


def write_json(path: Path, data) -> None:
    """Write ``data`` as JSON atomically: to a temporary file beside ``path``, then renamed over it."""
    temporary = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    temporary.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(temporary, path)


def replace_directory(source: Path, target: Path) -> None:
    """Move ``source`` to ``target``, replacing an existing ``target`` only once ``source`` is complete."""
    if target.exists():
        old = target.with_name(f".{target.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        os.rename(target, old)
        os.rename(source, target)
        shutil.rmtree(old)
    else:
        os.rename(source, target)


def resolve_checkpoint_folder(model_id: str | Path, **hub_kwargs) -> Path:
    """A local checkpoint folder, or the snapshot of hub repo ``model_id``; clear errors for anything else."""
    path = Path(model_id)
    if path.exists():
        if not path.is_dir():
            raise CheckpointError(f"encoder checkpoint {path} is a file; expected a folder holding {CONFIG_NAME}")
        return path
    if str(model_id).startswith((".", "/", "~")) or str(model_id).count("/") > 1:
        raise CheckpointError(f"encoder checkpoint folder {path} does not exist")
    try:
        return Path(snapshot_download(str(model_id), **{k: v for k, v in hub_kwargs.items() if v is not None}))
    except (LocalEntryNotFoundError, OfflineModeIsEnabled, httpx.HTTPError, OSError, ValueError) as error:
        raise CheckpointError(
            f"{model_id!r} is neither a local encoder folder nor a reachable hub repo ({type(error).__name__}: {error})"
        ) from error


def read_config(folder: Path) -> EncoderConfig:
    path = folder / CONFIG_NAME
    if not path.is_file():
        raise CheckpointError(f"encoder checkpoint {folder} has no {CONFIG_NAME} (partial or not a checkpoint)")
    try:
        raw = json.loads(path.read_text())
        kind = raw.pop("type")
        config_class = EncoderConfig.get_choice_class(kind)
    except (json.JSONDecodeError, KeyError) as error:
        raise CheckpointError(f"{path} is corrupt or has no known encoder 'type': {error}") from error
    try:
        return draccus.decode(config_class, raw)
    except Exception as error:
        raise CheckpointError(f"{path} does not describe a valid {kind!r} encoder: {error}") from error


def load_weights(model: StateEncoder, folder: Path) -> StateEncoder:
    path = folder / WEIGHTS_NAME
    if not path.is_file():
        raise CheckpointError(f"encoder checkpoint {folder} has no {WEIGHTS_NAME} (partial checkpoint)")
    try:
        state = load_file(path)
        model.load_state_dict(state, strict=True)
    except Exception as error:
        raise CheckpointError(f"weights {path} are corrupt or do not match the config: {error}") from error
    info = folder / TRAINING_INFO_NAME
    model.training_info = json.loads(info.read_text()) if info.is_file() else None
    return model.eval()


def model_card(config: EncoderConfig, training_info: dict | None) -> str:
    """Hugging Face model card: YAML header, then method, latent size, alpha/beta and training provenance."""
    info = training_info or {}
    dataset = info.get("dataset_repo_id")
    lines = [
        "---",
        "library_name: lerobot",
        "tags:",
        "- lerobot",
        "- lerobot-staterep",
        "- state-representation",
        f"- {config.type}",
        *([f"datasets:\n- {dataset}"] if dataset else []),
        "---",
        "",
        f"# {config.type} state encoder (dim_z = {config.dim_z})",
        "",
        f"A `{config.type}` state encoder s_t = phi(I_t) from lerobot-staterep, for images of shape "
        f"{tuple(config.image_shape)} (C, H, W). Load it with "
        "`lerobot_staterep.encoders.load_encoder(path_or_repo_id)`.",
        "",
        "| field | value |",
        "| --- | --- |",
        f"| method | `{config.type}` |",
        f"| latent size dim_z | {config.dim_z} |",
    ]
    for name in ("alpha", "beta", "smoothness_weight"):
        if hasattr(config, name):
            lines.append(f"| {name} | {getattr(config, name)} |")
    for key, label in [
        ("dataset_repo_id", "dataset"),
        ("episodes", "episodes"),
        ("embodiment", "embodiment"),
        ("steps", "training steps"),
        ("batch_size", "batch size"),
        ("seed", "seed"),
        ("final_losses", "final losses"),
    ]:
        if key in info:
            lines.append(f"| {label} | {info[key]} |")
    lines += ["", "Config (`config.json`):", "", "```json", json.dumps(config.to_dict(), indent=2), "```", ""]
    return "\n".join(lines)

