"""Representation layer: the four state encoders of the paper, one registry, one hub format.

    config = make_encoder_config("beta_vae", dim_z=10, alpha=0.01)
    encoder = make_encoder(config)
    encoder = load_encoder("outputs/train/beta_vae/checkpoints/last/pretrained_model")   # or a hub repo id
"""

from __future__ import annotations

from pathlib import Path

from lerobot_staterep.encoders.ae import AEConfig, AutoEncoder
from lerobot_staterep.encoders.base import (
    CheckpointError,
    EncoderConfig,
    HubUnreachableError,
    StateEncoder,
    load_weights,
    read_config,
    resolve_checkpoint_folder,
)
from lerobot_staterep.encoders.sae import SAEConfig, SpatialAutoencoder
from lerobot_staterep.encoders.vae import VAE, BetaVAE, BetaVAEConfig, VAEConfig

ENCODER_CLASSES: dict[str, type[StateEncoder]] = {
    EncoderConfig.get_choice_name(model.config_class): model
    for model in (AutoEncoder, VAE, BetaVAE, SpatialAutoencoder)
}  # keyed by the --encoder.type each model's config is registered under

__all__ = [
    "AEConfig", "BetaVAEConfig", "CheckpointError", "EncoderConfig", "HubUnreachableError", "SAEConfig",
    "StateEncoder", "VAEConfig", "available_encoders", "load_encoder", "make_encoder", "make_encoder_config",
]  # fmt: skip


def available_encoders() -> list[str]:
    """The ``--encoder.type`` choices."""
    return list(ENCODER_CLASSES)


def make_encoder_config(encoder_type: str, **kwargs) -> EncoderConfig:
    if encoder_type not in ENCODER_CLASSES:
        raise ValueError(f"unknown encoder type {encoder_type!r}; available: {', '.join(available_encoders())}")
    return EncoderConfig.get_choice_class(encoder_type)(**kwargs)


def make_encoder(config: EncoderConfig) -> StateEncoder:
    """A freshly initialised encoder of ``config.type``."""
    return ENCODER_CLASSES[config.type](config)


def load_encoder(path_or_repo_id: str | Path, **hub_kwargs) -> StateEncoder:
    """The encoder saved at a local folder or hub repo, of the class its ``config.json`` names, in eval mode."""
    folder = resolve_checkpoint_folder(path_or_repo_id, **hub_kwargs)
    config = read_config(folder)
    return load_weights(make_encoder(config), folder)
