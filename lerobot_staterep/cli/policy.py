"""``staterep-policy``: build (UVS) or train (guided REINFORCE) a controller policy and save it as a LeRobot
policy folder for ``lerobot-eval --policy.path=<output_dir>``.

    staterep-policy --policy.type=staterep_uvs --policy.encoder_path=outputs/train/sae/checkpoints/last/pretrained_model \\
        --policy.target_dataset_root=outputs/toy --output_dir=outputs/policies/uvs_sae
    staterep-policy --policy.type=staterep_reinforce --policy.features=ground_truth \\
        --policy.target_dataset_root=outputs/toy --policy.episodes=200 --output_dir=outputs/policies/reinforce_oracle
    lerobot-eval --policy.path=outputs/policies/uvs_sae --env.type=staterep_toy --eval.n_episodes=10 --eval.batch_size=1
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig

import lerobot_staterep.policies  # noqa: F401  (registers the policy types)
from lerobot_staterep.cli import parse_config
from lerobot_staterep.policies.uvs.configuration_staterep_uvs import StateRepUVSConfig


@dataclass
class PolicyBuildConfig:
    policy: PreTrainedConfig = field(default_factory=StateRepUVSConfig)
    output_dir: str = "outputs/policies/staterep"


def build(config: PolicyBuildConfig) -> dict:
    from lerobot_staterep.policies.building import make_control_policy, save_policy, train_reinforce_policy

    if config.policy.type not in ("staterep_uvs", "staterep_reinforce"):
        raise ValueError(f"--policy.type must be staterep_uvs or staterep_reinforce, got {config.policy.type}")
    policy = make_control_policy(config.policy)
    if config.policy.type == "staterep_reinforce":
        return train_reinforce_policy(policy, config.output_dir)
    return {"policy": str(save_policy(policy, config.output_dir))}


def main(argv: list[str] | None = None) -> None:
    result = build(parse_config(PolicyBuildConfig, argv))
    print(f"policy saved to {result['policy']}; evaluate it with lerobot-eval --policy.path={result['policy']} "
          "--env.type=staterep_toy --eval.n_episodes=10 --eval.batch_size=1")  # fmt: skip


if __name__ == "__main__":
    main()
