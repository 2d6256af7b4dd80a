"""Scripted demonstrator of the toy task: smooth, velocity-bounded paths from a start to the target.

A path is a quadratic Bezier curve from start to target whose control point sets its shape (the named
``PATTERNS``), followed in time with a minimum-jerk profile along its arc length (Flash & Hogan 1985:
u(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5), so it starts and ends at rest. The number of steps is the smallest that
keeps the peak step length within ``peak_step`` (default 0.3 ``max_step``: a demonstrator slower than the
controller's limit, as a careful human is, which also gives the encoders more frames per path).
"""

from __future__ import annotations

import math

import numpy as np

from lerobot_staterep.envs.toy_spec import ToyTaskSpec, sample_start_state

PATTERNS = ("random", "straight", "arc", "corner")
"""``random``: uniform start, random bend. The others start near the corner opposite the target (jittered by the
seed) and keep one shape, for the paper's Fig. 3: ``straight`` line, ``arc`` bent to the left, ``corner`` first
along x then along y (rounded)."""

DEMO_SPEED_FRACTION = 0.3
_PATTERN_START_JITTER = 0.1  # of half_width


def minimum_jerk(tau: np.ndarray) -> np.ndarray:
    """Minimum-jerk progress u(tau) in [0, 1] for tau in [0, 1]; peak speed is 1.875 times the average."""
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def bezier(start: np.ndarray, control: np.ndarray, end: np.ndarray, u: np.ndarray) -> np.ndarray:
    u = u[:, None]
    return (1 - u) ** 2 * start + 2 * u * (1 - u) * control + u**2 * end


def pattern_start(pattern: str, spec: ToyTaskSpec, rng: np.random.Generator) -> np.ndarray:
    """Start state of a demonstration of ``pattern``."""
    _check_pattern(pattern)
    if pattern == "random":
        return sample_start_state(spec, rng)
    corner = -np.sign(np.asarray(spec.target) + 1e-12) * 0.8 * spec.half_width
    jitter = rng.uniform(-1, 1, 2) * _PATTERN_START_JITTER * spec.half_width
    return np.clip(corner + jitter, spec.low, spec.high)


def control_point(pattern: str, start: np.ndarray, target: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The Bezier control point that gives ``pattern`` its shape."""
    _check_pattern(pattern)
    mid = (start + target) / 2
    chord = target - start
    left = np.array([-chord[1], chord[0]])  # chord turned by +90 degrees, same length
    if pattern == "straight":
        return mid
    if pattern == "arc":
        return mid + 0.5 * left
    if pattern == "corner":
        return np.array([target[0], start[1]])
    return mid + rng.uniform(-0.5, 0.5) * left


def demonstration_path(
    spec: ToyTaskSpec,
    rng: np.random.Generator,
    pattern: str = "random",
    start: np.ndarray | None = None,
    peak_step: float | None = None,
) -> np.ndarray:
    """The (T + 1, 2) states of one demonstration, from its start to exactly the target.

    Consecutive states differ by at most ``peak_step`` (<= ``spec.max_step``), so replaying their differences as
    actions in the env reproduces the path (actions are never clipped).
    """
    peak_step = DEMO_SPEED_FRACTION * spec.max_step if peak_step is None else peak_step
    if not 0 < peak_step <= spec.max_step:
        raise ValueError(f"peak_step must be in (0, max_step={spec.max_step}], got {peak_step!r}")
    target = np.asarray(spec.target, dtype=np.float64)
    start = pattern_start(pattern, spec, rng) if start is None else np.asarray(start, dtype=np.float64)
    control = np.clip(control_point(pattern, start, target, rng), spec.low, spec.high)
    # Dense polyline of the curve, then min-jerk progress along its arc length.
    dense = bezier(start, control, target, np.linspace(0, 1, 2001))
    arclength = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    steps = max(2, math.ceil(1.875 * arclength[-1] / peak_step))
    while True:
        s = minimum_jerk(np.linspace(0, 1, steps + 1)) * arclength[-1]
        path = np.stack([np.interp(s, arclength, dense[:, k]) for k in range(2)], axis=1)
        path[-1] = target
        if np.linalg.norm(np.diff(path, axis=0), axis=1).max() <= peak_step:
            return path
        steps += 1


def _check_pattern(pattern: str) -> None:
    if pattern not in PATTERNS:
        raise ValueError(f"unknown pattern {pattern!r}; expected one of {', '.join(PATTERNS)}")
