"""Processors of ``staterep_uvs`` (LeRobot resolves ``make_<type>_pre_post_processors`` here by name)."""

from lerobot_staterep.policies.common import make_control_pre_post_processors


def make_staterep_uvs_pre_post_processors(config, dataset_stats=None):
    return make_control_pre_post_processors(config, dataset_stats)
