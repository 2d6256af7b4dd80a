"""LeRobot adapters: ``staterep_uvs`` and ``staterep_reinforce`` policies (PreTrainedPolicy plugins)."""

from lerobot_staterep.policies.reinforce import configuration_staterep_reinforce  # noqa: F401
from lerobot_staterep.policies.uvs import configuration_staterep_uvs  # noqa: F401
