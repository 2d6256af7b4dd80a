"""Choosing beta-VAE's alpha (paper Fig. 4): train over a grid of alpha, score how smoothly the posterior
variance of the time-varying units changes along the demonstrations, keep the best.

The paper scores "how smooth the variance changes along time; the more smooth one returns a higher score". Its
figure also shows why the score is taken over the time-varying units only: a too-large alpha collapses every unit
to the prior (variance 1, perfectly smooth, and useless). So, with sigma^2_iu(t) = exp(logvar_iu(t)) the
posterior variance of unit u at frame t of demonstration i and V = psi's units (time_varying.py):

    roughness_u = mean_i [ mean_t |sigma^2_iu(t+1) - sigma^2_iu(t)| / mean_t sigma^2_iu(t) ]
    score       = -mean_{u in V} roughness_u            (higher is better; -inf when V is empty)

i.e. the mean relative change of the variance per frame, which does not depend on the variance's scale.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from lerobot_staterep.analysis.latents import EpisodeLatents, encode_frames  # noqa: E402
from lerobot_staterep.analysis.time_varying import encoder_noise_floor, select_time_varying  # noqa: E402
from lerobot_staterep.demos.frames import FrameCache  # noqa: E402
from lerobot_staterep.encoders import load_encoder, make_encoder_config  # noqa: E402
from lerobot_staterep.encoders.training import PRETRAINED, TrainConfig, train  # noqa: E402


def variance_roughness(logvar_sequences: Sequence[np.ndarray]) -> np.ndarray:
    """Per-unit roughness of the posterior variance (module docstring), over [(T_i, dim_z)] log-variances."""
    per_episode = []
    for logvar in logvar_sequences:
        variance = np.exp(np.asarray(logvar, dtype=np.float64))
        if len(variance) < 2:
            raise ValueError(f"the alpha score needs episodes of at least 2 frames, got {len(variance)}")
        per_episode.append(np.abs(np.diff(variance, axis=0)).mean(0) / variance.mean(0))
    return np.mean(per_episode, axis=0)


def alpha_score(logvar_sequences: Sequence[np.ndarray], units: Sequence[int]) -> float:
    """The score of the module docstring: minus the mean variance roughness of the time-varying ``units``."""
    if len(units) == 0:
        return -math.inf
    return -float(variance_roughness(logvar_sequences)[list(units)].mean())


def select_alpha(
    frames: FrameCache,
    base: TrainConfig,
    alphas: Sequence[float],
    out_dir: Path,
) -> dict:
    """Train ``base.encoder`` (a beta_vae config) once per alpha into ``out_dir/alpha_<a>/``, score each, and
    draw Fig. 4 for the smallest, the best and the largest alpha. Returns (and writes as ``alpha.json``) the
    scores, time-varying counts and the best alpha."""
    if base.encoder.type != "beta_vae":
        raise ValueError(f"alpha selection trains beta_vae encoders, got --encoder.type={base.encoder.type}")
    if len(alphas) < 2 or any(not a > 0 for a in alphas):
        raise ValueError(f"alpha selection needs at least two positive alphas, got {list(alphas)}")
    out_dir.mkdir(parents=True, exist_ok=True)
    results, latents = [], {}
    for alpha in sorted(alphas):
        encoder_config = make_encoder_config("beta_vae", dim_z=base.encoder.dim_z, alpha=alpha, lr=base.encoder.lr)
        run = replace(base, encoder=encoder_config, output_dir=str(out_dir / f"alpha_{alpha:g}"), resume=False)
        encoder = load_encoder(train(run, frames=frames) / PRETRAINED)
        encoded = encode_frames(encoder, frames)
        psi = select_time_varying(encoded.sequences(), noise_floor=encoder_noise_floor(encoded.logvar))
        score = alpha_score(encoded.sequences(encoded.logvar), psi.units)
        latents[alpha] = (encoded, psi.units)
        results.append({"alpha": alpha, "beta": encoder.config.beta, "score": score, "time_varying_units": psi.units,
                        "encoder": str(Path(run.output_dir) / "checkpoints" / "last" / PRETRAINED)})  # fmt: skip
    best = max(results, key=lambda r: r["score"])
    for result in results:  # JSON has no infinity: an alpha without time-varying units scores null
        result["score"] = result["score"] if math.isfinite(result["score"]) else None
    shown = sorted({results[0]["alpha"], best["alpha"], results[-1]["alpha"]})
    draw_alpha_figure({a: latents[a] for a in shown}, best["alpha"], out_dir / "alpha.png")
    summary = {"formula": __doc__.split("\n\n")[1].strip(), "results": results, "best_alpha": best["alpha"],
               "shown_alphas": shown}  # fmt: skip
    (out_dir / "alpha.json").write_text(json.dumps(summary, indent=2))
    return summary


def draw_alpha_figure(latents: dict[float, tuple[EpisodeLatents, list[int]]], best: float, png: Path) -> None:
    """Fig. 4's three rows per alpha: latent means vs time (episode 0), each unit's distribution over all frames,
    posterior variance vs time (episode 0); time-varying units coloured, the others grey."""
    fig, axes = plt.subplots(3, len(latents), figsize=(3.6 * len(latents), 7.5), squeeze=False)
    for column, (alpha, (encoded, units)) in enumerate(sorted(latents.items())):
        z0 = encoded.sequences()[0]
        variance0 = np.exp(encoded.sequences(encoded.logvar)[0])
        for unit in range(z0.shape[1]):
            style = {"linewidth": 1.6} if unit in units else {"color": "0.7", "linewidth": 0.6}
            axes[0, column].plot(z0[:, unit], **style)
            axes[2, column].plot(variance0[:, unit], **style)
        axes[1, column].violinplot([encoded.z[:, u] for u in range(encoded.z.shape[1])], showextrema=False)
        tag = " (best)" if alpha == best else ""
        axes[0, column].set_title(f"alpha={alpha:g}{tag}: {len(units)} time-varying", fontsize=8)
        axes[0, column].set_ylabel("latent mean", fontsize=7)
        axes[1, column].set_ylabel("distribution per unit", fontsize=7)
        axes[2, column].set_ylabel("posterior variance", fontsize=7)
        axes[2, column].set_xlabel("t (frames)", fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
