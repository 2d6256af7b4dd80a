"""Task-space maps (paper Fig. 5, "Why is it difficult?"): smooth, global maps with one basin are easy to servo on;
folded maps alias far-apart states and split the latent error into several basins."""

import json

import numpy as np
import pytest
import torch

from lerobot_staterep.analysis import task_space
from lerobot_staterep.analysis.task_space import (
    TaskSpaceMap,
    aliasing,
    basins,
    encode_task_space,
    plot_task_space_map,
    smoothness,
    task_space_metrics,
)
from lerobot_staterep.encoders import make_encoder, make_encoder_config
from lerobot_staterep.envs.toy import ToyScene, ToyTaskSpec

HALF_WIDTH = ToyTaskSpec().half_width
TARGET = np.array(ToyTaskSpec().target)


def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of every cell, laid out as the task-space sweep lays out states (y along rows)."""
    axis = np.linspace(-HALF_WIDTH, HALF_WIDTH, n)
    y, x = np.meshgrid(axis, axis, indexing="ij")
    return x, y


def identity_map(n: int = 61) -> np.ndarray:
    x, y = grid(n)
    return np.stack([x, y], axis=-1)


def test_an_identity_map_has_one_basin_and_no_aliasing():
    values = identity_map(61)
    assert basins(values, TARGET) == 1
    assert aliasing(values) == 0.0
    assert 1 / (np.sqrt(2) * 60) - 1e-12 <= smoothness(values) <= 1 / (0.98 * np.sqrt(2) * 60)


@pytest.mark.parametrize(
    "fold, expected_basins",
    [
        (lambda x, y: (np.abs(x), y), 2),  # folded along x = 0: (x, y) and (-x, y) look alike
        (lambda x, y: (x**2, y**2), 4),  # folded along both axes
        (lambda x, y: (np.cos(30 * x), y), 2),  # cos(30 x) folds at x = 0 too (monotonic on each side)
    ],
    ids=["abs_x", "squares", "cos_30x"],
)
def test_a_map_that_folds_the_plane_aliases_far_states_and_has_several_basins(fold, expected_basins):
    x, y = grid(61)
    values = np.stack(fold(x, y), axis=-1)
    target_value = np.array(fold(*TARGET))  # the target (0.04, -0.03) lies away from the folds
    assert basins(values, target_value) == expected_basins
    assert aliasing(values) > 0.5


def test_a_fold_aliases_about_the_share_of_states_with_a_far_mirror_image():
    x, y = grid(81)
    # (x, y) and (-x, y) share z; they are more than a quarter side apart when |x| > side / 8 = 0.025: 75 %
    assert aliasing(np.stack([np.abs(x), y], axis=-1)) == pytest.approx(0.75, abs=0.04)


def test_a_noisy_map_is_less_smooth_than_the_identity_map_and_has_many_basins():
    clean = identity_map(61)
    noisy = clean + np.random.default_rng(0).normal(0.0, 0.01, clean.shape)
    assert smoothness(noisy) > 3 * smoothness(clean)
    assert basins(noisy, TARGET) > 10


def test_a_constant_map_aliases_everything_and_is_one_plateau():
    values = np.zeros((21, 21, 3))
    assert aliasing(values) == 1.0
    assert basins(values, np.ones(3)) == 1
    assert smoothness(values) == 0.0


def test_a_plateau_that_spills_to_lower_ground_is_no_basin():
    error = np.array([[3, 3, 3, 3], [3, 2, 2, 3], [3, 2, 2, 1], [3, 3, 3, 3]], dtype=float)
    assert basins(error[..., None], np.zeros(1)) == 1  # only the 1; the plateau of 2s drains into it
    error[2, 3] = 2
    assert basins(error[..., None], np.zeros(1)) == 1  # now the plateau of 2s is the one minimum


def test_aliasing_is_deterministic_for_a_seed():
    x, y = grid(41)
    values = np.stack([np.abs(x), y], axis=-1)
    assert aliasing(values, num_states=300, seed=3) == aliasing(values, num_states=300, seed=3)


@pytest.fixture(scope="module")
def untrained_sae():
    torch.manual_seed(0)
    return make_encoder(make_encoder_config("sae", dim_z=10))


@pytest.fixture(scope="module")
def small_map(untrained_sae):
    return encode_task_space(untrained_sae, n=12, units=[0, 1, 4], chunk_size=50)


def test_the_task_space_map_holds_the_selected_units_of_every_grid_state(small_map, untrained_sae):
    assert small_map.values.shape == (12, 12, 3) and small_map.values.dtype == np.float32
    assert small_map.target_value.shape == (3,)
    assert small_map.units == [0, 1, 4] and small_map.target == tuple(TARGET)
    x, y = grid(12)
    scene = ToyScene(ToyTaskSpec())
    states = [(3, 8), (11, 0)]
    images = np.stack([scene.render_at(np.array([x[i, j], y[i, j]])) for i, j in states])
    target_image = scene.render_at(TARGET)[None]
    scene.close()
    z = untrained_sae.encode_batches(torch.from_numpy(np.concatenate([images, target_image])).permute(0, 3, 1, 2))
    z = z[:, [0, 1, 4]].numpy()
    np.testing.assert_allclose([small_map.values[i, j] for i, j in states], z[:2], atol=1e-5)
    np.testing.assert_allclose(small_map.target_value, z[2], atol=1e-5)


def test_all_units_are_kept_by_default(untrained_sae):
    assert encode_task_space(untrained_sae, n=3).values.shape == (3, 3, 10)


def test_the_plot_writes_a_png_and_its_metrics_beside_it(small_map, tmp_path):
    png = tmp_path / "maps" / "sae.png"
    plot_task_space_map(small_map, png, title="untrained sae")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads(png.with_suffix(".json").read_text())
    assert summary["n"] == 12 and summary["units"] == [0, 1, 4] and summary["title"] == "untrained sae"
    assert summary.items() >= task_space_metrics(small_map).items()
    assert "values" not in summary


def test_an_encoder_for_another_image_size_is_refused_before_rendering(monkeypatch):
    def no_rendering(*args, **kwargs):
        raise AssertionError("rendered before checking the encoder")

    monkeypatch.setattr("lerobot_staterep.envs.toy.ToyScene", no_rendering)
    monkeypatch.setattr(task_space, "ToyScene", no_rendering)
    encoder = make_encoder(make_encoder_config("sae", dim_z=10, image_shape=(3, 32, 32)))
    with pytest.raises(ValueError, match=r"\(3, 32, 32\).*\(3, 64, 64\)"):
        encode_task_space(encoder, n=4)


def test_units_outside_the_latent_are_refused(untrained_sae):
    with pytest.raises(ValueError, match=r"latent indices in \[0, 10\)"):
        encode_task_space(untrained_sae, n=4, units=[3, 10])


def test_the_metrics_of_a_map_are_json_serialisable():
    values = identity_map(21).astype(np.float32)
    task_map = TaskSpaceMap(values, TARGET.astype(np.float32), 21, HALF_WIDTH, tuple(TARGET), [0, 1])
    metrics = task_space_metrics(task_map)
    assert json.loads(json.dumps(metrics)) == metrics
    assert metrics["basins"] == 1 and metrics["aliasing"] == 0.0


def test_ripples_finer_than_one_action_step_are_not_basins_at_step_scale():
    from lerobot_staterep.analysis.task_space import basins, basins_at_radius

    axis = np.linspace(-0.1, 0.1, 401)  # 0.5 mm cells; one 10 mm action step spans 20
    ys, xs = np.meshgrid(axis, axis, indexing="ij")
    r = np.hypot(xs, ys) + 1e-12
    rippled_radius = r + 0.001 * np.sin(2 * np.pi * r / 0.004)  # rings of 4 mm: not monotone, but only finely
    rippled = np.stack([xs / r * rippled_radius, ys / r * rippled_radius], axis=-1)
    assert basins(rippled, np.zeros(2)) > 100
    assert basins_at_radius(rippled, np.zeros(2), radius=20) == 1
    folded = np.stack([np.abs(xs - 0.03), ys], axis=-1)  # far-apart states share every latent
    assert basins_at_radius(folded, np.array([0.05, 0.0]), radius=20) == 2
