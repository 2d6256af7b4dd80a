"""``staterep-train``: train a state encoder on a LeRobot dataset (LeRobot's flag vocabulary).

    staterep-train --dataset.root=outputs/toy --dataset.repo_id=local/staterep_toy \\
        --encoder.type=beta_vae --encoder.dim_z=10 --encoder.alpha=0.01 \\
        --steps=2000 --batch_size=64 --seed=0 --output_dir=outputs/train/beta_vae --save_freq=500
    staterep-train --output_dir=outputs/train/beta_vae --resume=true --steps=4000
    accelerate launch -m lerobot_staterep.cli.train ...      # several GPUs, no code change

The trained encoder is ``<output_dir>/checkpoints/last/pretrained_model`` (``load_encoder`` reads it).

``--resume=true`` takes only ``--steps`` (the new total), ``--save_freq``, ``--log_freq``, ``--push_to_hub`` and
``--hub_repo_id`` from the command line; the dataset, encoder, batch size and seed come from the checkpoint
(``lerobot_staterep.encoders.training`` says more).
"""

from __future__ import annotations

import os
import sys

from lerobot_staterep.cli import parse_config
from lerobot_staterep.encoders.base import HubUnreachableError
from lerobot_staterep.encoders.training import PRETRAINED, TrainConfig, train


def main(argv: list[str] | None = None) -> None:
    config = parse_config(TrainConfig, argv)
    try:
        checkpoint = train(config)
    except HubUnreachableError as error:
        sys.exit(f"staterep-train: {error}")
    if os.environ.get("RANK", "0") == "0":  # the main process of a distributed launch
        print(f"encoder saved to {checkpoint / PRETRAINED}")


if __name__ == "__main__":
    os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
    main()
