"""Time-varying factors psi (paper eq. 3) and the alpha score (Fig. 4) on latents whose answer is known."""

import numpy as np
import pytest

from lerobot_staterep.analysis.alpha import alpha_score, variance_roughness
from lerobot_staterep.analysis.time_varying import load_psi, save_psi, select_time_varying


def constructed_latents(seed=0, episodes=3, length=80, dim_z=8, varying=(1, 4)):
    """Units in ``varying`` follow smooth trajectories; the others are a constant plus white noise."""
    rng = np.random.default_rng(seed)
    sequences = []
    for _ in range(episodes):
        t = np.linspace(0, 1, length)
        z = rng.normal(0, 1, dim_z) + rng.normal(0, 0.05, (length, dim_z))
        for k, unit in enumerate(varying):
            z[:, unit] = rng.uniform(-2, 2) * (1 - t) + np.sin((k + 1) * 3 * t)
        sequences.append(z)
    return sequences


def test_psi_picks_the_units_driven_by_time_and_drops_constant_plus_noise_units():
    psi = select_time_varying(constructed_latents())
    assert psi.units == [1, 4]
    assert psi.count == 2
    z = np.zeros((5, 8))
    z[:, 4] = 7
    assert psi(z).shape == (5, 2) and np.all(psi(z)[:, 1] == 7)


def test_psi_keeps_spatial_autoencoder_pairs_together():
    psi = select_time_varying(constructed_latents(varying=(2, 7)), paired=True)
    assert psi.units == [2, 3, 6, 7]  # unit 2 brings its y partner 3, unit 7 its x partner 6
    assert psi.groups[:2] == [[0, 1], [2, 3]]


def test_psi_keeps_one_pair_among_identical_duplicates_as_the_paper_did():
    sequences = constructed_latents(varying=(0, 1))
    for z in sequences:
        z[:, 2:4] = z[:, 0:2]  # two more pairs with the same value
        z[:, 4:6] = z[:, 0:2]
    psi = select_time_varying(sequences, paired=True)
    assert psi.units == [0, 1]
    assert sorted(map(sorted, psi.duplicates_dropped)) == [[2, 3], [4, 5]]


def test_k_takes_the_best_scoring_groups():
    psi = select_time_varying(constructed_latents(varying=(1, 4, 6)), k=2)
    assert psi.count == 2 and set(psi.units) <= {1, 4, 6}
    with pytest.raises(ValueError, match="k must be in 1..8"):
        select_time_varying(constructed_latents(), k=9)


def test_a_posterior_wider_than_the_motion_makes_a_unit_time_fixed():
    sequences = constructed_latents(varying=(1, 4))
    floor = np.full(8, 1e-9)
    floor[4] = 100.0  # unit 4 moves by ~1, its posterior spread is 10
    assert select_time_varying(sequences, noise_floor=floor).units == [1]


def test_a_latent_with_no_time_varying_unit_gives_a_message_not_a_crash():
    rng = np.random.default_rng(0)
    psi = select_time_varying([rng.normal(0, 1, (50, 4)) for _ in range(2)])
    assert psi.units == [] and "no latent unit varies in time" in psi.message
    with pytest.raises(ValueError, match="no time-varying factors"):
        psi(np.zeros((1, 4)))


def test_an_episode_shorter_than_the_rule_needs_is_refused_clearly():
    with pytest.raises(ValueError, match="needs .* T >= 3 frames"):
        select_time_varying([np.zeros((2, 4))])


def test_psi_is_saved_beside_the_encoder_and_read_back(tmp_path):
    psi = select_time_varying(constructed_latents())
    save_psi(psi, tmp_path)
    assert load_psi(tmp_path) == psi
    with pytest.raises(FileNotFoundError, match="has no time_varying_factors.json"):
        load_psi(tmp_path / "elsewhere")


def test_the_alpha_score_ranks_a_smooth_variance_above_a_jumpy_one():
    t = np.linspace(0, 1, 100)[:, None]
    smooth = np.log(0.2 + 0.1 * np.sin(2 * np.pi * t)) * np.ones((1, 3))
    jumpy = np.log(np.random.default_rng(0).uniform(0.05, 0.5, (100, 3)))
    assert alpha_score([smooth], units=[0, 1]) > alpha_score([jumpy], units=[0, 1])
    assert variance_roughness([smooth]).max() < 0.1 < variance_roughness([jumpy]).min()


def test_an_alpha_without_time_varying_units_scores_worst():
    flat = np.zeros((50, 3))
    assert alpha_score([flat], units=[]) == -np.inf
