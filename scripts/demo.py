"""`make demo`: the main job on the embedded default, local folders only (no hub).

Records the default toy dataset (3 scripted demonstrations, as in the paper's Table I) and draws its frames and
paths. Outputs land in outputs/demo/.
"""

import os
from pathlib import Path

from lerobot_staterep.cli.record import RecordConfig, record

os.environ.setdefault("HF_HUB_OFFLINE", "1")

from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

from lerobot_staterep.demos.plots import plot_demonstrations  # noqa: E402

OUT = Path("outputs/demo")


def main() -> None:
    config = RecordConfig(root=str(OUT / "toy_dataset"), repo_id="local/staterep_toy", overwrite=True)
    os.environ.setdefault("SVT_LOG", "1")
    root = record(config)
    dataset = LeRobotDataset(config.repo_id, root=root)
    png = OUT / "toy_demonstrations.png"
    plot_demonstrations(dataset, png)
    print(f"dataset: {root} ({dataset.num_episodes} episodes, {dataset.num_frames} frames)")
    print(f"figure:  {png.absolute()} (numbers in {png.with_suffix('.json').name})")


if __name__ == "__main__":
    main()
