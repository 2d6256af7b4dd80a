"""Task-space maps (paper Fig. 5): the latent z^v of every state of the toy task, and three numbers on it.

The paper renders all 580 x 580 = 336,400 states of the 2-DOF toy task, encodes each image and draws each
time-varying factor over the task space, the target marked by a red diamond. Its "Why is it difficult?" section
reads two properties off those maps: z^v changes *smoothly* over the task space, and the map is *global* (no two
states share a z^v) or not. A latent-space servo needs both, plus a latent error |z - z*| that descends to the
target from everywhere. :func:`task_space_metrics` turns the three into numbers:

- :func:`smoothness`: the typical change of z between neighbouring grid cells relative to the range of z;
- :func:`aliasing`: the share of states that some far-away state imitates in latent space (non-global map);
- :func:`basins`: the number of local minima of the latent error |z - z*| (one: descent reaches the target).

Maps are ``values`` arrays of shape (n, n, k) laid out as :func:`~lerobot_staterep.envs.toy.task_space_grid`
lays out states: row i is y = ys[i], column j is x = xs[j], both ``linspace(-half_width, half_width, n)``.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from scipy import ndimage
from tqdm.auto import tqdm

from lerobot_staterep.analysis.latents import check_image_shape
from lerobot_staterep.encoders import StateEncoder
from lerobot_staterep.envs.toy import ToyScene, ToyTaskSpec, task_space_sweep

LOW_PERCENTILE, HIGH_PERCENTILE = 1.0, 99.0
NEIGHBOUR_SHIFTS = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0)]


@dataclass
class TaskSpaceMap:
    """z of every state of an n x n task-space grid (Fig. 5): ``values[i, j]`` is z at (x=xs[j], y=ys[i])."""

    values: np.ndarray  # (n, n, k) float32
    target_value: np.ndarray  # (k,) float32, z of the image rendered at exactly the target
    n: int
    half_width: float
    target: tuple[float, float]  # (x, y)
    units: list[int]  # latent indices of the k columns

    @property
    def latent_error(self) -> np.ndarray:
        """(n, n) Euclidean latent error |z - z*| over the selected units."""
        return np.linalg.norm(self.values - self.target_value, axis=-1)

    def metadata(self) -> dict:
        """Everything but the arrays, JSON-serialisable."""
        return {"n": self.n, "half_width": self.half_width, "target": list(self.target), "units": self.units}


# ---- encoding the task space ------------------------------------------------------------------------------------


def encode_task_space(
    encoder: StateEncoder,
    n: int = 580,
    units: Sequence[int] | None = None,
    spec: ToyTaskSpec | None = None,
    chunk_size: int = 4096,
    batch_size: int = 256,
) -> TaskSpaceMap:
    """Render and encode every state of the n x n grid, a chunk at a time, keeping the ``units`` (default all).

    One image chunk is alive at a time (chunk_size x 12 KB at 64x64), never the 4.1 GB of the full 580 x 580
    sweep; the map itself is n^2 k float32 (13 MB for k = 10 at n = 580).
    """
    spec = spec or ToyTaskSpec()
    check_image_shape(encoder, (3, spec.image_size, spec.image_size), "the toy task-space sweep")
    units = list(range(encoder.config.dim_z)) if units is None else [int(u) for u in units]
    if not units or not all(0 <= u < encoder.config.dim_z for u in units):
        raise ValueError(f"units must be latent indices in [0, {encoder.config.dim_z}), got {units}")
    chunks = task_space_sweep(n=n, chunk_size=chunk_size, spec=spec)
    values = np.empty((n * n, len(units)), np.float32)
    start = 0
    for _, images in tqdm(chunks, total=-(-n * n // chunk_size), desc="task-space map", unit="chunk"):
        values[start : start + len(images)] = _encode(encoder, images, units, batch_size)
        start += len(images)
    return TaskSpaceMap(
        values=values.reshape(n, n, len(units)),
        target_value=encode_target(encoder, spec, units),
        n=n,
        half_width=spec.half_width,
        target=(float(spec.target[0]), float(spec.target[1])),
        units=units,
    )


def encode_target(encoder: StateEncoder, spec: ToyTaskSpec, units: Sequence[int]) -> np.ndarray:
    """z* of the image rendered with the tool exactly on the target (the grid need not contain the target)."""
    scene = ToyScene(spec)
    try:
        image = scene.render_at(np.array(spec.target, dtype=np.float64))
    finally:
        scene.close()
    return _encode(encoder, image[None], list(units), batch_size=1)[0]


def _encode(encoder: StateEncoder, images: np.ndarray, units: list[int], batch_size: int) -> np.ndarray:
    """(k, H, W, 3) uint8 -> (k, len(units)) float32."""
    z = encoder.encode_batches(torch.from_numpy(images).permute(0, 3, 1, 2), batch_size=batch_size)
    return z[:, units].numpy().astype(np.float32, copy=False)


# ---- metrics ----------------------------------------------------------------------------------------------------


def neighbour_distances(values: np.ndarray, step: int = 1) -> np.ndarray:
    """Euclidean |z(i, j) - z(i', j')| over the k units for every pair of cells ``step`` apart along x or y
    (4-neighbours for step 1; each pair once): n (n - step) along x then n (n - step) along y."""
    values = np.asarray(values, dtype=np.float64)
    along_x = np.linalg.norm(values[:, step:] - values[:, :-step], axis=-1)
    along_y = np.linalg.norm(values[step:] - values[:-step], axis=-1)
    return np.concatenate([along_x.ravel(), along_y.ravel()])


def latent_diameter(values: np.ndarray) -> float:
    """The range of z: the Euclidean norm over units of each unit's 1st-to-99th percentile spread."""
    flat = np.asarray(values, dtype=np.float64).reshape(-1, values.shape[-1])
    low, high = np.percentile(flat, [LOW_PERCENTILE, HIGH_PERCENTILE], axis=0)
    return float(np.linalg.norm(high - low))


def smoothness(values: np.ndarray) -> float:
    """Typical latent step between neighbouring cells relative to the latent range (Fig. 5: "both methods report
    smoothness"). Small = smooth.

        smoothness = median over 4-neighbour pairs of |z(c) - z(c')|  /  || P99(z) - P1(z) ||

    with |.| Euclidean over the k units and P1, P99 the per-unit percentiles over all cells. A map that changes
    evenly over the grid scores about 1 / (sqrt(2) (n - 1)) (the identity map: between that and
    1 / (0.98 sqrt(2) (n - 1))), so compare maps of the same n; noise between neighbours raises it towards 1. A
    constant map scores 0.
    """
    diameter = latent_diameter(values)
    if diameter == 0:
        return 0.0
    return float(np.median(neighbour_distances(values)) / diameter)


def aliasing(
    values: np.ndarray, far_fraction: float = 0.25, num_states: int = 2000, seed: int = 0, neighbour_cells: int = 1
) -> float:
    """Share of states that a far-away state imitates in latent space: the paper's "non-convex" map, where
    "different points in the 2D task space may correspond to the same z^v" ("Why is it difficult?").

        aliasing = share of ``num_states`` grid states s, drawn without replacement (seeded), for which some grid
                   state s' with |s - s'| > far_fraction * (task-space side) has |z(s) - z(s')| <= delta,
        delta    = median latent distance between cells ``neighbour_cells`` apart along x or y (1: the
                   4-neighbours of :func:`smoothness`; :func:`task_space_metrics` uses one action step, so delta
                   does not shrink as the grid gets finer: at n = 580 neighbouring cells often render the same
                   image and the 1-cell delta is near 0, which hides aliasing).

    Task-space distances are in grid cells (side = n - 1 cells). A global map (the identity) scores 0; a map
    that folds the plane onto itself scores about the share of the plane with a far-away twin (z = (|x|, y):
    0.75 for far_fraction 0.25); a constant map scores 1. Each sampled state is compared with all n^2 states, not
    with one random partner: a random far pair lands within delta with probability ~1/n^2 even on a folded map
    (1 of 200,000 pairs for z = (|x|, y) at n = 580).
    """
    n = values.shape[0]
    z = np.asarray(values, dtype=np.float64).reshape(n * n, -1)
    z = z - z.mean(axis=0)  # centred, so the expanded |a - b|^2 = |a|^2 + |b|^2 - 2 a.b below stays accurate
    squared_norms = np.einsum("ij,ij->i", z, z)
    minus_twice_z_t = -2 * z.T
    # float64 rounding of the expansion is ~1e-16 |z|^2: the slack keeps exact twins close when delta is 0
    threshold = np.median(neighbour_distances(values, neighbour_cells)) ** 2 + 1e-12 * squared_norms.max()
    far = _far_template(n, far_fraction * (n - 1))
    sampled = np.random.default_rng(seed).choice(n * n, size=min(num_states, n * n), replace=False)
    aliased = 0
    for batch in np.array_split(sampled, -(-len(sampled) // 32)):
        partial = z[batch] @ minus_twice_z_t  # (B, n^2), then |z_s - z_s'|^2 - |z_s|^2 in place
        partial += squared_norms
        close = (partial <= (threshold - squared_norms[batch])[:, None]).reshape(-1, n, n)
        for s, close_to_s in zip(batch, close):
            i, j = divmod(int(s), n)
            aliased += bool(np.any(close_to_s & far[n - 1 - i : 2 * n - 1 - i, n - 1 - j : 2 * n - 1 - j]))
    return aliased / len(sampled)


def _far_template(n: int, radius: float) -> np.ndarray:
    """(2n - 1, 2n - 1) mask of grid offsets (di, dj) longer than ``radius``, centred at [n - 1, n - 1]: the
    far cells of cell (i, j) are its window ``[n - 1 - i : 2n - 1 - i, n - 1 - j : 2n - 1 - j]``."""
    offsets = np.arange(-(n - 1), n)
    return offsets[:, None] ** 2 + offsets[None, :] ** 2 > radius**2


def basins(values: np.ndarray, target_value: np.ndarray) -> int:
    """Number of local minima of the latent error e = |z - z*| over the grid (8-neighbourhood). One basin: a
    servo that descends e reaches the target from anywhere ("Spatial autoencoder show both smoothness and
    monotonous properties which enable easier control").

    A cell is a candidate when e there is <= e at each of its (up to 8) neighbours. Two neighbouring candidates
    are then equal, so 8-connected groups of candidates are plateaus; a plateau counts as one minimum, unless a
    neighbouring cell of the same e is not a candidate (the plateau then spills towards lower ground and is not a
    minimum).
    """
    error = np.linalg.norm(np.asarray(values, dtype=np.float64) - np.asarray(target_value, np.float64), axis=-1)
    padded = np.pad(error, 1, constant_values=np.inf)
    neighbours = [_shifted(padded, di, dj) for di, dj in NEIGHBOUR_SHIFTS]
    candidate = np.all([error <= other for other in neighbours], axis=0)
    labels, count = ndimage.label(candidate, structure=np.ones((3, 3)))
    padded_candidate = np.pad(candidate, 1, constant_values=False)
    padded_labels = np.pad(labels, 1)
    spilling = set()
    for (di, dj), other in zip(NEIGHBOUR_SHIFTS, neighbours):
        leak = ~candidate & (error == other) & _shifted(padded_candidate, di, dj)
        spilling.update(np.unique(_shifted(padded_labels, di, dj)[leak]).tolist())
    return count - len(spilling)


def basins_at_radius(values: np.ndarray, target_value: np.ndarray, radius: int) -> int:
    """Local minima of e = |z - z*| that are the lowest cell within ``radius`` cells (a (2r+1)^2 window), counted
    once per 8-connected group. With ``radius`` = the cells one action step spans, this is what a servo moving by
    whole steps can get trapped in; sub-step ripples (a 64x64 camera renders about 9 neighbouring cells of the
    580 x 580 grid alike) do not count. radius 1 is :func:`basins` without its plateau rule."""
    if radius < 1:
        raise ValueError(f"radius must be at least 1 cell, got {radius}")
    error = np.linalg.norm(np.asarray(values, dtype=np.float64) - np.asarray(target_value, np.float64), axis=-1)
    lowest = ndimage.minimum_filter(error, size=2 * radius + 1, mode="constant", cval=np.inf)
    _, count = ndimage.label(error <= lowest, structure=np.ones((3, 3)))
    return int(count)


def _shifted(padded: np.ndarray, di: int, dj: int) -> np.ndarray:
    """The neighbour at offset (di, dj) of every cell, from an array padded by one cell on each side."""
    rows, cols = padded.shape[0] - 2, padded.shape[1] - 2
    return padded[1 + di : 1 + di + rows, 1 + dj : 1 + dj + cols]


def task_space_metrics(task_map: TaskSpaceMap, action_step: float = 0.01) -> dict:
    """The Fig. 5 numbers of a map, JSON-serialisable; ``basins_at_step`` uses the radius one action step of
    ``action_step`` (the toy task's max_step) spans on the grid."""
    cell = 2 * task_map.half_width / (task_map.n - 1)
    radius = max(1, int(round(action_step / cell)))
    return {
        "smoothness": smoothness(task_map.values),
        "aliasing": aliasing(task_map.values, neighbour_cells=radius),
        "basins": basins(task_map.values, task_map.target_value),
        "basins_at_step": basins_at_radius(task_map.values, task_map.target_value, radius),
        "step_radius_cells": radius,
    }


# ---- figure -----------------------------------------------------------------------------------------------------


def plot_task_space_map(task_map: TaskSpaceMap, png_path: str | Path, title: str = "task-space map") -> dict:
    """Fig. 5: one heat map per selected unit over the task space plus the latent error |z - z*|, the target a
    red diamond. Writes the PNG and, beside it (same stem, ``.json``), the metrics and the map's metadata;
    returns that JSON's content."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    png_path = Path(png_path)
    png_path.parent.mkdir(parents=True, exist_ok=True)
    h = task_map.half_width
    panels = [(task_map.values[..., c], f"z[{u}]") for c, u in enumerate(task_map.units)]
    panels.append((task_map.latent_error, "|z - z*|"))
    columns = min(4, len(panels))
    rows = -(-len(panels) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 3.0 * rows), squeeze=False)
    for ax, (image, label) in zip(axes.flat, panels):
        shown = ax.imshow(image, origin="lower", extent=(-h, h, -h, h), cmap="viridis")
        ax.plot(*task_map.target, marker="D", color="red", markersize=7, markeredgecolor="white")
        ax.set(title=label, xlabel="x (m)", ylabel="y (m)")
        fig.colorbar(shown, ax=ax, fraction=0.046, pad=0.04)
    for ax in axes.flat[len(panels) :]:
        ax.axis("off")
    metrics = task_space_metrics(task_map)
    fig.suptitle(f"{title}  (smoothness {metrics['smoothness']:.3g}, aliasing {metrics['aliasing']:.3g}, "
                 f"basins {metrics['basins']})")  # fmt: skip
    fig.tight_layout()
    fig.savefig(png_path, dpi=100)
    plt.close(fig)
    summary = {"title": title, **task_map.metadata(), "target_value": task_map.target_value.tolist(), **metrics}
    png_path.with_suffix(".json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary
