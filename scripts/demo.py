"""`make demo`: the main job on the embedded default, local folders only (no hub).

1. records the default toy dataset (3 scripted demonstrations, as in the paper's Table I) and draws its frames
   and paths;
2. trains each of the four state encoders (ae, vae, beta_vae, sae; dim_z = 10) briefly on it with the same code
   path as `staterep-train`, and saves them locally;
3. analyses them as `staterep-analyze` does: time-varying factors (saved beside each encoder), task maps, and the
   task-space map on a 100 x 100 grid (the paper's 580 x 580 is `staterep-analyze ... --grid_size=580`);
4. builds a `staterep_uvs` policy on each encoder's time-varying factors (and on the true state, the oracle) and
   evaluates it with stock `lerobot-eval` for a few episodes.

Everything lands in outputs/demo/.
"""

import os
import shutil
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("SVT_LOG", "1")

from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

from lerobot_staterep.analysis.run import run_analyses  # noqa: E402
from lerobot_staterep.cli.record import RecordConfig, record  # noqa: E402
from lerobot_staterep.demos.frames import load_frames  # noqa: E402
from lerobot_staterep.demos.plots import plot_demonstrations  # noqa: E402
from lerobot_staterep.encoders import available_encoders, load_encoder, make_encoder_config  # noqa: E402
from lerobot_staterep.encoders.training import PRETRAINED, DatasetConfig, TrainConfig, train  # noqa: E402
from lerobot_staterep.policies.building import evaluate_with_lerobot, make_control_policy, save_policy  # noqa: E402
from lerobot_staterep.policies.uvs.configuration_staterep_uvs import StateRepUVSConfig  # noqa: E402

OUT = Path("outputs/demo")
DEMO_STEPS = 500
DEMO_GRID = 100
DEMO_EVAL_EPISODES = 5


def main() -> None:
    config = RecordConfig(root=str(OUT / "toy_dataset"), repo_id="local/staterep_toy", overwrite=True)
    root = record(config)
    dataset = LeRobotDataset(config.repo_id, root=root)
    png = OUT / "toy_demonstrations.png"
    plot_demonstrations(dataset, png)

    frames = load_frames(dataset)
    trained = {}
    for encoder_type in available_encoders():
        output_dir = OUT / "encoders" / encoder_type
        shutil.rmtree(output_dir, ignore_errors=True)  # a demo run replaces the previous demo's encoders
        train_config = TrainConfig(
            dataset=DatasetConfig(repo_id=config.repo_id, root=str(root)),
            encoder=make_encoder_config(encoder_type, dim_z=10),
            steps=DEMO_STEPS,
            save_freq=DEMO_STEPS,
            output_dir=str(output_dir),
        )
        checkpoint = train(train_config, frames=frames)
        trained[encoder_type] = load_encoder(checkpoint / PRETRAINED), checkpoint / PRETRAINED

    dataset_flags = DatasetConfig(repo_id=config.repo_id, root=str(root))
    summary = run_analyses(["psi", "task_map", "task_space"], [str(path) for _, path in trained.values()],
                           dataset_flags, OUT / "analysis", grid_size=DEMO_GRID)  # fmt: skip

    evaluations = {}
    for name, encoder in [*((t, str(p)) for t, (_, p) in trained.items()), ("ground_truth", None)]:
        policy_config = StateRepUVSConfig(features="latent" if encoder else "ground_truth", encoder_path=encoder,
                                          target_dataset_root=str(root), target_dataset_repo_id=config.repo_id)  # fmt: skip
        try:
            policy_dir = save_policy(make_control_policy(policy_config), OUT / "policies" / f"uvs_{name}")
        except ValueError as error:  # an encoder whose psi found no time-varying factor
            evaluations[name] = f"not run: {error}"
            continue
        overall = evaluate_with_lerobot(policy_dir, DEMO_EVAL_EPISODES, 1000, OUT / "eval" / f"uvs_{name}")
        evaluations[name] = f"{overall['pc_success']:.0f}% of {overall['n_episodes']} episodes ({policy_dir})"

    print(f"\ndataset:  {root} ({dataset.num_episodes} episodes, {dataset.num_frames} frames)")
    print(f"figure:   {png.absolute()} (numbers in {png.with_suffix('.json').name})")
    print(f"encoders ({DEMO_STEPS} steps each, loss curves beside each checkpoints/ folder):")
    for encoder_type, (encoder, path) in trained.items():
        loss = encoder.training_info["final_losses"]["loss"]
        print(f"  {encoder_type:9s} final loss {loss:9.3f}  {path.absolute()}")
    print(f"analysis ({DEMO_GRID}x{DEMO_GRID} task-space grid) in {(OUT / 'analysis').absolute()}:")
    for line in summary["written"]:
        print(f"  {line}")
    for row in summary["task_space"]:
        numbers = ", ".join(f"{k}={v:.3g}" for k, v in row.items() if isinstance(v, (int, float)) and k != "dim_z")
        print(f"  task space {row['method']}: {numbers or row.get('message', '')}")
    print(f"UVS through lerobot-eval ({DEMO_EVAL_EPISODES} episodes; videos under {(OUT / 'eval').absolute()}):")
    for name, line in evaluations.items():
        print(f"  {name:12s} {line}")


if __name__ == "__main__":
    main()
