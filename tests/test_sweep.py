"""The task-space sweep renders every grid state, in row-major order, a bounded chunk at a time."""

import numpy as np
import pytest

from lerobot_staterep.envs.toy import ToyHandEyeEnv, ToyTaskSpec, task_space_grid, task_space_sweep


def test_grid_is_row_major_with_y_along_rows():
    half = ToyTaskSpec().half_width
    states = task_space_grid(3, half)
    assert states.shape == (9, 2)
    assert np.allclose(states[:3], [[-half, -half], [0, -half], [half, -half]])
    assert np.allclose(states[3], [-half, 0])
    assert np.allclose(states.reshape(3, 3, 2)[2, 1], [0, half])


def test_sweep_streams_chunks_covering_the_grid_in_order():
    chunks = [(s.copy(), im.copy()) for s, im in task_space_sweep(n=7, chunk_size=10)]
    assert [len(s) for s, _ in chunks] == [10, 10, 10, 10, 9]
    states = np.concatenate([s for s, _ in chunks])
    assert np.array_equal(states, task_space_grid(7, ToyTaskSpec().half_width))
    assert all(im.shape == (len(s), 64, 64, 3) and im.dtype == np.uint8 for s, im in chunks)


def test_sweep_images_equal_the_env_rendering_at_the_same_states():
    states, images = next(task_space_sweep(n=5, chunk_size=25))
    env = ToyHandEyeEnv()
    for k in (0, 7, 24):
        obs, _ = env.reset(options={"start": states[k]})
        assert np.array_equal(obs["pixels"], images[k])
    env.close()


def test_sweep_holds_one_chunk_buffer_at_a_time():
    buffers = {im.__array_interface__["data"][0] for _, im in task_space_sweep(n=6, chunk_size=8)}
    assert len(buffers) == 1


@pytest.mark.parametrize("kwargs, message", [({"n": 0}, "grid size n"), ({"chunk_size": -1}, "chunk_size")])
def test_non_positive_grid_or_chunk_is_refused(kwargs, message):
    with pytest.raises(ValueError, match=f"{message} must be positive"):
        next(task_space_sweep(**kwargs))
