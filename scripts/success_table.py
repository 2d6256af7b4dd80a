"""The paper's Table II for your encoders: success rates of UVS and guided REINFORCE on the toy task.

Rows: one per encoder (trained with `staterep-train`, psi selected with `staterep-analyze --analyses=[psi]`) plus
the ground-truth oracle (the true tool position); columns: UVS and REINFORCE. Every policy is built or trained with
the code behind `staterep-policy` and evaluated by stock `lerobot-eval` on N episodes from its seeded random
starts (the same starts for every cell), with a 95% Wilson interval. Writes <output>.md and <output>.json.

    python scripts/success_table.py --encoders ae=outputs/table/encoders/ae/checkpoints/last/pretrained_model ... \\
        --dataset_root outputs/table/toy_dataset --dataset_repo_id local/staterep_toy_table --n_episodes 50
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path

from lerobot_staterep.analysis.success import PAPER_RUNS, PAPER_TABLE_II, success_markdown, wilson_interval
from lerobot_staterep.policies.building import (
    evaluate_with_lerobot,
    make_control_policy,
    save_policy,
    train_reinforce_policy,
)
from lerobot_staterep.policies.reinforce.configuration_staterep_reinforce import StateRepReinforceConfig
from lerobot_staterep.policies.uvs.configuration_staterep_uvs import StateRepUVSConfig


def build_policies(row: str, encoder: str | None, args, work: Path) -> dict[str, Path]:

    common = {"features": "ground_truth" if encoder is None else "latent", "encoder_path": encoder,
              "target_dataset_root": args.dataset_root, "target_dataset_repo_id": args.dataset_repo_id}  # fmt: skip
    uvs = save_policy(make_control_policy(StateRepUVSConfig(**common)), work / f"uvs_{row}")
    reinforce_config = StateRepReinforceConfig(**common, episodes=args.reinforce_episodes, seed=args.seed)
    reinforce = Path(train_reinforce_policy(make_control_policy(reinforce_config), work / f"reinforce_{row}")["policy"])
    return {"uvs": uvs, "reinforce": reinforce}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--encoders", nargs="*", default=[], help="name=folder pairs, e.g. sae=outputs/.../pretrained_model")
    parser.add_argument("--dataset_root", required=True, help="demonstrations: targets, reward and guidance map")
    parser.add_argument("--dataset_repo_id", default="local/staterep_toy")
    parser.add_argument("--n_episodes", type=int, default=50)
    parser.add_argument("--reinforce_episodes", type=int, default=200)
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--output", default="benchmarks/results/success_table")
    args = parser.parse_args()
    if args.n_episodes <= 0:
        parser.error(f"--n_episodes must be positive, got {args.n_episodes}")
    rows_in = [tuple(pair.split("=", 1)) for pair in args.encoders] + [("ground_truth", None)]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for name, encoder in rows_in:
            label = "ground truth (oracle)" if encoder is None else name
            row = {"representation": name, "label": label, "encoder": encoder, "message": ""}
            try:
                policies = build_policies(name, encoder, args, work)
            except ValueError as error:  # e.g. an encoder with no time-varying factor
                row["message"] = f"not run: {error}"
                rows.append(row)
                print(f"{label}: {row['message']}")
                continue
            for column, policy in policies.items():
                overall = evaluate_with_lerobot(policy, args.n_episodes, args.seed, work / f"eval_{column}_{name}")
                successes = round(overall["pc_success"] / 100 * overall["n_episodes"])
                row[column] = {"successes": successes, "n": overall["n_episodes"],
                               "rate": successes / overall["n_episodes"],
                               "wilson_95": wilson_interval(successes, overall["n_episodes"])}  # fmt: skip
                print(f"{label:22s} {column:9s} {successes}/{overall['n_episodes']}")
            rows.append(row)
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    result = {"n_episodes": args.n_episodes, "seed": args.seed, "reinforce_episodes": args.reinforce_episodes,
              "dataset": args.dataset_repo_id, "paper_table_ii": PAPER_TABLE_II, "paper_runs": PAPER_RUNS,
              "rows": rows}  # fmt: skip
    output.with_suffix(".json").write_text(json.dumps(result, indent=2))
    output.with_suffix(".md").write_text(success_markdown(rows, args.n_episodes))
    print(output.with_suffix(".md").read_text())


if __name__ == "__main__":
    main()
