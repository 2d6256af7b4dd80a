"""Scripted toy demonstrations: smooth, bounded paths that end on the target, in any pattern."""

import numpy as np
import pytest

from lerobot_staterep.demos.demonstrator import PATTERNS, demonstration_path
from lerobot_staterep.envs.toy import ToyTaskSpec

SPEC = ToyTaskSpec()


@pytest.mark.parametrize("pattern", PATTERNS)
def test_every_pattern_ends_exactly_on_the_target_within_the_speed_bound(pattern):
    path = demonstration_path(SPEC, np.random.default_rng(0), pattern)
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert np.array_equal(path[-1], SPEC.target)
    assert steps.max() <= 0.3 * SPEC.max_step + 1e-12
    assert np.all(np.abs(path) <= SPEC.half_width)


def test_paths_start_and_end_at_rest_and_change_speed_smoothly():
    path = demonstration_path(SPEC, np.random.default_rng(1))
    speed = np.linalg.norm(np.diff(path, axis=0), axis=1)
    assert speed[0] < 0.05 * speed.max() and speed[-1] < 0.05 * speed.max()
    assert np.abs(np.diff(speed)).max() < 0.1 * speed.max()


def test_same_pattern_demonstrations_share_their_shape():
    a, b = (demonstration_path(SPEC, np.random.default_rng(s), "arc") for s in (0, 1))
    assert np.linalg.norm(a[0] - b[0]) < 0.3 * SPEC.half_width  # jittered around one start


def test_unknown_pattern_is_refused_listing_the_valid_ones():
    with pytest.raises(ValueError, match="unknown pattern 'zigzag'; expected one of random, straight"):
        demonstration_path(SPEC, np.random.default_rng(0), "zigzag")
