"""Time-varying factors z^v_t = psi(s_t) (paper eq. 3): which latent units change along the demonstrations.

The rule, deterministic and scale-free. For each latent unit u and demonstration i with latent sequence
z_iu(1..T_i):

- signal  S_u = mean_i Var_t(z_iu)                  (how much the unit moves during a demonstration)
- noise   N_u = max(mean_i Var_t(z_iu(t+1) - z_iu(t)) / 2,  F_u)
  the unit's spread at a fixed time. The first term estimates it from the data: for a unit that is constant
  plus white noise of variance s^2, Var(diff) = 2 s^2, so it equals s^2 = S_u; for a smooth trajectory the
  differences are tiny. Noise-free simulation renders have almost no such noise, so for the VAEs F_u, the
  encoder's own uncertainty, sets a floor: the mean posterior variance mean_t exp(logvar_u) (a unit that moves
  less than its own posterior spread carries nothing; collapsed units sit at the prior, variance 1). Methods
  without a posterior have F_u = 0 (see :func:`encoder_noise_floor`).
- score   r_u = S_u / (N_u + eps), eps = 1e-12 * max_u S_u  (a time-fixed unit scores about 1 or less, a
  time-varying one far above)

A unit is time-varying when r_u >= ``min_score`` (default 10) and its signal is not negligible next to the
strongest unit's, S_u >= ``min_relative_signal`` * max_u S_u (default 0.05, i.e. a standard deviation at least
22% of the strongest unit's). With ``k`` the k best-scoring groups are taken instead.

The spatial autoencoder's units come in (x, y) pairs: a pair is scored by the larger of its two scores and is
kept or dropped whole. Among kept groups, duplicates (every unit's sequence correlated |rho| >= 0.98 with the
matching unit of another kept group, concatenated over demonstrations) are dropped: groups are visited from the
largest signal down and the first of each set of duplicates stays (for the paper's four identical SAE pairs, the
first pair, as the paper chose).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from lerobot_staterep.encoders.base import write_json

PSI_FILE = "time_varying_factors.json"
MIN_FRAMES = 3


@dataclass
class TimeVaryingFactors:
    """The selection psi: ``units`` index the latent vector, in the order controllers use them."""

    units: list[int]
    groups: list[list[int]]  # every group of units considered (pairs for the SAE)
    scores: list[float]  # per group
    signal: list[float]  # per unit S_u
    noise: list[float]  # per unit N_u
    duplicates_dropped: list[list[int]] = field(default_factory=list)
    rule: str = "auto"  # "auto" (thresholds) or "k=<k>"
    min_score: float = 10.0
    min_relative_signal: float = 0.05
    message: str = ""

    @property
    def count(self) -> int:
        return len(self.units)

    def __call__(self, z):
        """psi(s_t): the time-varying units of latent(s) ``z`` (..., dim_z)."""
        if not self.units:
            raise ValueError(f"no time-varying factors were selected ({self.message or 'empty selection'})")
        return z[..., self.units]


def unit_groups(dim_z: int, paired: bool) -> list[list[int]]:
    if paired:
        if dim_z % 2:
            raise ValueError(f"paired (x, y) units need an even dim_z, got {dim_z}")
        return [[2 * i, 2 * i + 1] for i in range(dim_z // 2)]
    return [[u] for u in range(dim_z)]


def signal_and_noise(
    sequences: Sequence[np.ndarray], noise_floor: np.ndarray | float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Per-unit S_u and N_u of the module docstring, over demonstrations ``sequences`` [(T_i, dim_z)]."""
    if not sequences:
        raise ValueError("time-varying factors need at least one demonstration sequence")
    for i, seq in enumerate(sequences):
        if seq.ndim != 2 or len(seq) < MIN_FRAMES:
            raise ValueError(
                f"demonstration {i} has shape {seq.shape}; the rule needs (T, dim_z) with T >= {MIN_FRAMES} frames"
            )
    signal = np.mean([seq.var(axis=0) for seq in sequences], axis=0)
    noise = np.mean([np.diff(seq, axis=0).var(axis=0) / 2 for seq in sequences], axis=0)
    return signal, np.maximum(noise, noise_floor)


def select_time_varying(
    sequences: Sequence[np.ndarray],
    paired: bool = False,
    k: int | None = None,
    noise_floor: np.ndarray | float = 0.0,
    min_score: float = 10.0,
    min_relative_signal: float = 0.05,
    duplicate_correlation: float = 0.98,
) -> TimeVaryingFactors:
    """psi from demonstration latent sequences [(T_i, dim_z)] by the rule of the module docstring."""
    sequences = [np.asarray(s, dtype=np.float64) for s in sequences]
    signal, noise = signal_and_noise(sequences, noise_floor)
    groups = unit_groups(signal.shape[0], paired)
    eps = 1e-12 * max(signal.max(), 1e-30)
    unit_score = signal / (noise + eps)
    strong = signal >= min_relative_signal * signal.max() if signal.max() > 0 else np.zeros_like(signal, bool)
    group_score = [float(max(unit_score[g])) for g in groups]
    if k is not None:
        if not 0 < k <= len(groups):
            raise ValueError(f"k must be in 1..{len(groups)} (the number of unit groups), got {k}")
        order = sorted(range(len(groups)), key=lambda i: -group_score[i])
        chosen = sorted(order[:k])
    else:
        chosen = [i for i, g in enumerate(groups) if group_score[i] >= min_score and strong[g].any()]
    strongest_first = sorted(chosen, key=lambda i: (-float(signal[groups[i]].max()), i))
    kept, dropped = _drop_duplicates([groups[i] for i in strongest_first], np.concatenate(sequences),
                                     duplicate_correlation)  # fmt: skip
    units = sorted(u for g in kept for u in g)
    message = "" if units else (
        f"no latent unit varies in time: best score {max(group_score):.3g} < min_score {min_score} "
        "(is the encoder trained? are the demonstrations moving?)"
    )
    return TimeVaryingFactors(
        units=units, groups=groups, scores=group_score, signal=signal.tolist(), noise=noise.tolist(),
        duplicates_dropped=dropped, rule="auto" if k is None else f"k={k}", min_score=min_score,
        min_relative_signal=min_relative_signal, message=message,
    )  # fmt: skip


def _drop_duplicates(groups: list[list[int]], z: np.ndarray, threshold: float):
    kept, dropped = [], []
    for group in groups:
        duplicate = any(
            all(abs(_correlation(z[:, a], z[:, b])) >= threshold for a, b in zip(group, other, strict=True))
            for other in kept
            if len(other) == len(group)
        )
        (dropped if duplicate else kept).append(group)
    return kept, dropped


def _correlation(a: np.ndarray, b: np.ndarray) -> float:
    if a.std() == 0 or b.std() == 0:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def encoder_noise_floor(logvar: np.ndarray | None) -> np.ndarray | float:
    """F_u of the module docstring: the posterior spread below which a VAE unit's motion means nothing."""
    return 0.0 if logvar is None else np.exp(logvar).mean(axis=0)


def save_psi(psi: TimeVaryingFactors, encoder_dir: str | Path) -> Path:
    """Write psi beside the encoder (``<encoder_dir>/time_varying_factors.json``), atomically."""
    path = Path(encoder_dir) / PSI_FILE
    write_json(path, asdict(psi))
    return path


def load_psi(encoder_dir: str | Path) -> TimeVaryingFactors:
    """The psi saved beside an encoder; a clear error when there is none."""
    path = Path(encoder_dir) / PSI_FILE
    if not path.is_file():
        raise FileNotFoundError(
            f"encoder {encoder_dir} has no {PSI_FILE}; select its time-varying factors first with "
            f"`staterep-analyze --encoders=[{encoder_dir}] --analyses=[psi] ...`"
        )
    return TimeVaryingFactors(**json.loads(path.read_text()))
