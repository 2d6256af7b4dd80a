"""Ground-truth metrics: how well latents z (N, d) recover the true task factors (N, k) recorded in simulation.

Every function takes ``z`` and ``factors`` as float arrays of the same length N (one row per image), e.g. the
encoder's latent for each image and the tool position (x, y) it was rendered at, and returns plain Python numbers.

- :func:`ground_truth_correlation` (GTC, S-RL Toolbox): does one latent unit follow each factor linearly?
- :func:`knn_mse` (KNN-MSE, Lesort et al. 2017): are latent neighbours neighbours in the task?
- :func:`mutual_information_gap` (MIG, Chen et al. 2018): is each factor captured by one unit above all others?
- :func:`dci` (Eastwood & Williams 2018): disentanglement, completeness and informativeness.
- :func:`linear_probe_r2`: is the task a linear read-out of the latent?
- :func:`ground_truth_metrics`: all of the above in one JSON-serialisable dict.

Inputs are checked: 2-D, same N, finite, enough samples; metrics that divide by a factor's spread (MIG, DCI,
linear R^2) also reject a constant factor. A ValueError names the bad shape or value and what was expected.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import entropy
from sklearn.ensemble import GradientBoostingRegressor
from sklearn.linear_model import LinearRegression
from sklearn.metrics import mutual_info_score, r2_score
from sklearn.neighbors import NearestNeighbors

DCI_MAX_SAMPLES = 5000
MIN_SPLIT_SAMPLES = 2  # r2_score needs at least two samples on each side of a train/test split


def ground_truth_correlation(z, factors) -> dict:
    """GTC (Raffin et al. 2018, S-RL Toolbox; srl-zoo ``plotCorrelation``).

    GTC_j = max_i |rho(z_i, f_j)|, the largest absolute Pearson correlation of factor j with any latent unit i;
    "mean" is the mean of GTC_j over factors. A constant column (latent or factor) has correlation 0.
    Returns {"per_factor": [GTC_j], "mean": float}.
    """
    z, factors = _check_inputs(z, factors, min_samples=2)
    abs_corr = np.abs(_pearson_matrix(z, factors))
    per_factor = abs_corr.max(axis=0)
    return {"per_factor": per_factor.tolist(), "mean": float(per_factor.mean())}


def knn_mse(z, factors, k: int = 5) -> float:
    """KNN-MSE (Lesort et al. 2017; srl-zoo ``evaluation/knn_images.py``).

    KNN-MSE = mean_n (1/k) sum_{m in KNN_z(n, k)} ||f_n - f_m||^2, where KNN_z(n, k) are the k nearest neighbours
    of sample n in latent space (Euclidean, sample n itself excluded). srl-zoo averages over a few random query
    images; here every sample is a query. For factors independent of z it is about 2 * sum_j Var(f_j).
    """
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
        raise ValueError(f"k must be a positive integer number of neighbours; got {k!r}")
    z, factors = _check_inputs(z, factors, min_samples=k + 1)
    neighbours = NearestNeighbors(n_neighbors=k).fit(z).kneighbors(return_distance=False)  # (N, k), self excluded
    squared_distances = ((factors[neighbours] - factors[:, None, :]) ** 2).sum(axis=-1)
    return float(squared_distances.mean())


def mutual_information_gap(z, factors, num_bins: int = 20) -> float:
    """MIG (Chen et al. 2018), computed as disentanglement_lib's ``discrete_mig`` (Locatello et al. 2019).

    Each latent unit and each (continuous) factor is discretised into ``num_bins`` equal-width histogram bins
    (disentanglement_lib ``_histogram_discretize``); I_ij = mutual_info_score(f_j, z_i) in nats, H_j = I(f_j; f_j).
    MIG = mean_j (I_(1)j - I_(2)j) / H_j with I_(1)j >= I_(2)j the two largest I_ij over units i (for d == 1,
    I_(2)j = 0).
    """
    if isinstance(num_bins, bool) or not isinstance(num_bins, (int, np.integer)) or num_bins < 2:
        raise ValueError(f"num_bins must be an integer >= 2; got {num_bins!r}")
    z, factors = _check_inputs(z, factors, min_samples=2)
    _check_factors_vary(factors, "mutual_information_gap")
    z_bins, factor_bins = _histogram_discretize(z, num_bins), _histogram_discretize(factors, num_bins)
    mutual_information = np.array(
        [[mutual_info_score(f, u) for f in factor_bins.T] for u in z_bins.T]
    )  # (d, k)
    factor_entropy = np.array([mutual_info_score(f, f) for f in factor_bins.T])
    top_two = -np.sort(-mutual_information, axis=0)[:2]
    second = top_two[1] if len(top_two) == 2 else np.zeros(factors.shape[1])
    return float(np.mean((top_two[0] - second) / factor_entropy))


def dci(z, factors, seed: int = 0, test_fraction: float = 0.2) -> dict:
    """DCI (Eastwood & Williams 2018), following disentanglement_lib's ``dci.py`` with regressors.

    At most 5000 samples (``DCI_MAX_SAMPLES``, a seeded random subset) are split into train/test (seeded,
    ``test_fraction`` held out). One GradientBoostingRegressor (50 trees of depth 3, fixed random_state) per
    factor j gives importance column R_.j = feature_importances_ (d x k matrix R). With P_ij = R_ij / sum_j R_ij,
    rho_i = sum_j R_ij / sum R and entropies H_k (base k) and H_d (base d), 1e-11 added as in disentanglement_lib:

    - disentanglement = sum_i rho_i (1 - H_k(P_i.))      (1 for k == 1)
    - completeness    = mean_j (1 - H_d(R_.j / sum_i R_ij))  (1 for d == 1)
    - informativeness = mean_j R^2 of regressor j on the test split (disentanglement_lib reports accuracy).

    Returns {"disentanglement", "completeness", "informativeness", "informativeness_per_factor",
    "importance_matrix"}.
    """
    z, factors = _check_inputs(z, factors, min_samples=2 * MIN_SPLIT_SAMPLES)
    _check_factors_vary(factors, "dci")
    rng = np.random.default_rng(seed)
    if len(z) > DCI_MAX_SAMPLES:
        keep = np.sort(rng.choice(len(z), DCI_MAX_SAMPLES, replace=False))
        z, factors = z[keep], factors[keep]
    train, test = _train_test_split(len(z), test_fraction, rng)
    num_units, num_factors = z.shape[1], factors.shape[1]
    importance = np.zeros((num_units, num_factors))
    r2_per_factor = []
    for j in range(num_factors):
        regressor = GradientBoostingRegressor(n_estimators=50, max_depth=3, random_state=seed)
        regressor.fit(z[train], factors[train, j])
        importance[:, j] = np.abs(regressor.feature_importances_)
        r2_per_factor.append(float(r2_score(factors[test, j], regressor.predict(z[test]))))

    total = importance.sum()
    code_weight = importance.sum(axis=1) / total if total > 0 else np.full(num_units, 1.0 / num_units)
    disentanglement = np.sum(code_weight * (1.0 - _normalised_entropy(importance, axis=1)))
    completeness = np.mean(1.0 - _normalised_entropy(importance, axis=0))
    return {
        "disentanglement": float(disentanglement),
        "completeness": float(completeness),
        "informativeness": float(np.mean(r2_per_factor)),
        "informativeness_per_factor": r2_per_factor,
        "importance_matrix": importance.tolist(),
    }


def linear_probe_r2(z, factors, test_fraction: float = 0.2, seed: int = 0) -> dict:
    """Linear probe: ordinary least squares f ~ A z + b (sklearn LinearRegression) fitted on a seeded random
    train split; R^2 = 1 - SS_res / SS_tot per factor on the held-out ``test_fraction``.

    Returns {"per_factor": [R^2_j], "mean": float}.
    """
    z, factors = _check_inputs(z, factors, min_samples=2 * MIN_SPLIT_SAMPLES)
    _check_factors_vary(factors, "linear_probe_r2")
    train, test = _train_test_split(len(z), test_fraction, np.random.default_rng(seed))
    probe = LinearRegression().fit(z[train], factors[train])
    per_factor = r2_score(factors[test], probe.predict(z[test]), multioutput="raw_values")
    return {"per_factor": per_factor.tolist(), "mean": float(per_factor.mean())}


def ground_truth_metrics(z, factors) -> dict:
    """Every ground-truth metric of this module with its defaults, as plain floats and lists (JSON-ready)."""
    return {
        "gtc": ground_truth_correlation(z, factors),
        "knn_mse": knn_mse(z, factors),
        "mig": mutual_information_gap(z, factors),
        "dci": dci(z, factors),
        "linear_probe_r2": linear_probe_r2(z, factors),
    }


def _check_inputs(z, factors, min_samples: int) -> tuple[np.ndarray, np.ndarray]:
    """``z`` (N, d) and ``factors`` (N, k) as float64 arrays, or a ValueError saying what is wrong."""
    arrays = {}
    for name, value, columns in (("z", z, "d"), ("factors", factors, "k")):
        array = np.asarray(value, dtype=np.float64)
        if array.ndim != 2 or array.shape[1] == 0:
            raise ValueError(f"{name} must be a 2-D array of shape (N, {columns}) with {columns} >= 1; "
                             f"got shape {array.shape}")
        bad = ~np.isfinite(array)
        if bad.any():
            row, column = np.argwhere(bad)[0]
            raise ValueError(f"{name} must be finite; got {array[row, column]} at [{row}, {column}] "
                             f"({int(bad.sum())} non-finite entries)")
        arrays[name] = array
    z, factors = arrays["z"], arrays["factors"]
    if len(z) != len(factors):
        raise ValueError(f"z and factors must have the same number of samples N; "
                         f"got z of shape {z.shape} and factors of shape {factors.shape}")
    if len(z) < min_samples:
        raise ValueError(f"need at least {min_samples} samples; got N = {len(z)}")
    return z, factors


def _check_factors_vary(factors: np.ndarray, metric: str) -> None:
    constant = np.flatnonzero(np.ptp(factors, axis=0) == 0)
    if constant.size:
        raise ValueError(f"{metric} is undefined for a constant factor; factors column(s) {constant.tolist()} "
                         f"never vary (expected every factor to take at least two values)")


def _pearson_matrix(z: np.ndarray, factors: np.ndarray) -> np.ndarray:
    """(d, k) Pearson correlations rho(z_i, f_j); 0 where either column is constant."""
    z_centred, f_centred = z - z.mean(axis=0), factors - factors.mean(axis=0)
    z_norm, f_norm = np.linalg.norm(z_centred, axis=0), np.linalg.norm(f_centred, axis=0)
    z_norm[np.ptp(z, axis=0) == 0] = np.inf
    f_norm[np.ptp(factors, axis=0) == 0] = np.inf
    return (z_centred.T @ f_centred) / np.outer(z_norm, f_norm)


def _histogram_discretize(values: np.ndarray, num_bins: int) -> np.ndarray:
    """Bin labels 1..num_bins per column from num_bins equal-width bins (disentanglement_lib)."""
    return np.stack(
        [np.digitize(column, np.histogram(column, num_bins)[1][:-1]) for column in values.T], axis=1
    )


def _normalised_entropy(importance: np.ndarray, axis: int) -> np.ndarray:
    """Entropy of the importance distribution along ``axis`` in base (its length); 0 when that length is 1."""
    length = importance.shape[axis]
    if length == 1:
        return np.zeros(importance.shape[1 - axis])
    return entropy(importance + 1e-11, base=length, axis=axis)


def _train_test_split(n: int, test_fraction: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Seeded random (train, test) indices with round(n * test_fraction) held out, each side >= 2 samples."""
    if not 0.0 < test_fraction < 1.0:
        raise ValueError(f"test_fraction must be in (0, 1); got {test_fraction}")
    num_test = int(round(n * test_fraction))
    if num_test < MIN_SPLIT_SAMPLES or n - num_test < MIN_SPLIT_SAMPLES:
        raise ValueError(f"test_fraction = {test_fraction} of N = {n} samples leaves {num_test} test and "
                         f"{n - num_test} train samples; expected at least {MIN_SPLIT_SAMPLES} on each side")
    order = rng.permutation(n)
    return order[num_test:], order[:num_test]
