"""Processors of ``staterep_reinforce`` (LeRobot resolves ``make_<type>_pre_post_processors`` here by name)."""

from lerobot_staterep.policies.common import make_control_pre_post_processors


def make_staterep_reinforce_pre_post_processors(config, dataset_stats=None):
    return make_control_pre_post_processors(config, dataset_stats)
