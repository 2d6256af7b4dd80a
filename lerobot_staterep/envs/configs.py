"""LeRobot ``EnvConfig``s of the tasks, so ``lerobot-eval --env.type=staterep_toy`` builds them.

Features follow LeRobot's conventions (see ``lerobot.envs.configs.PushtEnv``): the env's ``pixels`` become
``observation.image``, ``agent_pos`` becomes ``observation.state`` and ``environment_state`` becomes
``observation.environment_state``; these are also the keys of the recorded datasets, so a policy trained on a
dataset runs on the env unchanged.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGE, OBS_STATE

from lerobot_staterep.envs import GYM_NAMESPACE, TOY_GYM_ID
from lerobot_staterep.envs.toy_spec import FPS, MAX_EPISODE_STEPS, ToyTaskSpec

_TOY_DEFAULTS = ToyTaskSpec()
TOY_TASKS = (TOY_GYM_ID.split("/")[1],)  # the ``--env.task`` choices of ``staterep_toy``


@EnvConfig.register_subclass("staterep_toy")
@dataclass
class StateRepToyEnv(EnvConfig):
    """The paper's noise-free 2-DOF toy hand-eye task (``lerobot_staterep.envs.toy``)."""

    task: str | None = TOY_TASKS[0]
    fps: int = FPS
    episode_length: int = MAX_EPISODE_STEPS
    image_size: int = _TOY_DEFAULTS.image_size
    half_width: float = _TOY_DEFAULTS.half_width
    target: tuple[float, float] = _TOY_DEFAULTS.target
    max_step: float = _TOY_DEFAULTS.max_step
    success_tolerance: float = _TOY_DEFAULTS.success_tolerance
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(
        default_factory=lambda: {
            ACTION: ACTION,
            "agent_pos": OBS_STATE,
            "environment_state": OBS_ENV_STATE,
            "pixels": OBS_IMAGE,
        }
    )

    def __post_init__(self):
        if self.task not in TOY_TASKS:
            raise ValueError(f"unknown --env.task={self.task!r} for staterep_toy; valid tasks: {', '.join(TOY_TASKS)}")
        if not self.episode_length > 0:
            raise ValueError(f"episode_length must be positive, got {self.episode_length!r}")
        self.task_spec()  # validates image size, bounds, target
        size = self.image_size
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(2,)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(2,)),
            "environment_state": PolicyFeature(type=FeatureType.ENV, shape=(4,)),
            "pixels": PolicyFeature(type=FeatureType.VISUAL, shape=(size, size, 3)),
        }

    def task_spec(self) -> ToyTaskSpec:
        return ToyTaskSpec(
            image_size=self.image_size,
            half_width=self.half_width,
            target=tuple(self.target),
            max_step=self.max_step,
            success_tolerance=self.success_tolerance,
        )

    @property
    def package_name(self) -> str:
        return "lerobot_staterep.envs"

    @property
    def gym_id(self) -> str:
        return f"{GYM_NAMESPACE}/{self.task}"

    @property
    def gym_kwargs(self) -> dict:
        return {**asdict(self.task_spec()), "max_episode_steps": self.episode_length}
