"""Ground-truth metrics give the known answers on latents built from the factors: a copy, a rotation, noise."""

import json

import numpy as np
import pytest

from lerobot_staterep.analysis.metrics import (
    dci,
    ground_truth_correlation,
    ground_truth_metrics,
    knn_mse,
    linear_probe_r2,
    mutual_information_gap,
)

N = 2000
HALF_WIDTH = 0.1  # the toy task's square [-0.1, 0.1]^2


@pytest.fixture(scope="module")
def factors():
    return np.random.default_rng(0).uniform(-HALF_WIDTH, HALF_WIDTH, size=(N, 2))


@pytest.fixture(scope="module")
def copy_metrics(factors):
    """The factors themselves plus a constant unit and a faint pure-noise unit."""
    rng = np.random.default_rng(1)
    z = np.column_stack([factors, np.full(N, 3.0), 0.01 * HALF_WIDTH * rng.standard_normal(N)])
    return ground_truth_metrics(z, factors)


@pytest.fixture(scope="module")
def rotation_metrics(factors):
    """The factors rotated by 45 degrees: every unit mixes x and y equally."""
    c = s = np.sqrt(0.5)
    return ground_truth_metrics(factors @ np.array([[c, -s], [s, c]]).T, factors)


@pytest.fixture(scope="module")
def noise_metrics(factors):
    """Four units of Gaussian noise, independent of the factors."""
    return ground_truth_metrics(np.random.default_rng(2).standard_normal((N, 4)), factors)


def independent_knn_mse(factors):
    """E||f_n - f_m||^2 for independent samples n, m: 2 * sum_j Var(f_j)."""
    return 2 * factors.var(axis=0).sum()


def test_a_perfect_copy_of_the_factors_scores_perfectly(copy_metrics, factors):
    m = copy_metrics
    assert m["gtc"]["mean"] > 0.999
    assert m["linear_probe_r2"]["mean"] > 0.999
    assert m["knn_mse"] < 0.01 * independent_knn_mse(factors)
    assert m["mig"] > 0.5
    assert m["dci"]["disentanglement"] > 0.8
    assert m["dci"]["completeness"] > 0.8
    assert m["dci"]["informativeness"] > 0.9


def test_a_rotated_copy_is_linearly_decodable_but_entangled(rotation_metrics, copy_metrics, factors):
    m = rotation_metrics
    assert m["linear_probe_r2"]["mean"] > 0.999
    assert m["gtc"]["per_factor"] == pytest.approx([np.sqrt(0.5)] * 2, abs=0.03)
    assert m["mig"] < copy_metrics["mig"] - 0.5
    assert m["dci"]["disentanglement"] < copy_metrics["dci"]["disentanglement"] - 0.5
    assert m["knn_mse"] < 0.01 * independent_knn_mse(factors)  # a rotation keeps every distance


def test_pure_noise_scores_nothing(noise_metrics, factors):
    m = noise_metrics
    assert m["gtc"]["mean"] < 0.1
    assert m["linear_probe_r2"]["mean"] < 0.05
    assert m["mig"] < 0.05
    assert m["knn_mse"] == pytest.approx(independent_knn_mse(factors), rel=0.05)


def test_knn_mse_averages_squared_factor_distances_to_latent_neighbours():
    z = np.array([[0.0], [1.0], [10.0], [11.0]])
    factors = np.array([[0.0], [1.0], [5.0], [7.0]])
    assert knn_mse(z, factors, k=1) == pytest.approx((1 + 1 + 4 + 4) / 4)


def test_knn_mse_never_counts_a_sample_as_its_own_neighbour_even_among_duplicates():
    z = np.array([[0.0], [0.0], [5.0], [5.0]])
    factors = np.array([[0.0], [2.0], [0.0], [4.0]])
    assert knn_mse(z, factors, k=1) == pytest.approx((4 + 4 + 16 + 16) / 4)


def test_constant_latent_units_correlate_zero_instead_of_nan(factors):
    gtc = ground_truth_correlation(np.ones((N, 3)), factors)
    assert gtc == {"per_factor": [0.0, 0.0], "mean": 0.0}


def test_a_single_unit_copying_one_of_two_factors_has_mig_one_half(factors):
    assert mutual_information_gap(factors[:, :1], factors) == pytest.approx(0.5, abs=0.05)


def test_dci_is_deterministic_for_a_seed(factors):
    z = factors[:500] + 0.01 * np.random.default_rng(3).standard_normal((500, 2))
    assert dci(z, factors[:500], seed=4) == dci(z, factors[:500], seed=4)


def test_all_metrics_come_as_plain_json(copy_metrics):
    assert json.loads(json.dumps(copy_metrics)) == copy_metrics
    assert set(copy_metrics) == {"gtc", "knn_mse", "mig", "dci", "linear_probe_r2"}


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda z, f: ground_truth_correlation(z[:-1], f), "same number of samples"),
        (lambda z, f: knn_mse(z[:, 0], f), r"2-D array of shape \(N, d\).*got shape \(2000,\)"),
        (lambda z, f: linear_probe_r2(np.where(z == z[5, 1], np.nan, z), f), r"finite; got nan at \[5, 1\]"),
        (lambda z, f: knn_mse(z[:5], f[:5], k=5), "at least 6 samples; got N = 5"),
        (lambda z, f: mutual_information_gap(z, np.column_stack([f, np.zeros(len(f))])), r"column\(s\) \[2\]"),
    ],
    ids=["mismatched-N", "1-D", "NaN", "too-few-for-knn", "constant-factor"],
)
def test_bad_input_raises_a_value_error_naming_the_problem(factors, call, message):
    with pytest.raises(ValueError, match=message):
        call(factors.copy(), factors)
