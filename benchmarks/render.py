"""Toy-task render throughput at 64x64: the project's tuned renderer against MuJoCo's default settings.

Each configuration runs in its own subprocess (Mesa reads LP_NUM_THREADS once, when it loads), all in one run of
this script; each reports the median of several repeats. Also times the streaming task-space sweep and
extrapolates the paper's full 580 x 580 grid. Prints and writes benchmarks/results/render.json.

    python benchmarks/render.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).parent / "results" / "render.json"

# name: (tuned renderer, LP_NUM_THREADS, frames per repeat)
CONFIGS = {
    "mujoco_defaults": (False, str(os.cpu_count()), 150),
    "tuned_quality_with_mesa_threads": (True, str(os.cpu_count()), 2000),
    "tuned": (True, "0", 4000),
}


def measure_in_this_process(tuned: bool, frames: int, repeats: int) -> list[float]:
    import numpy as np

    import lerobot_staterep  # noqa: F401
    from lerobot_staterep.envs.toy import ToyScene, ToyTaskSpec

    scene = ToyScene(ToyTaskSpec(), tuned=tuned)
    states = np.random.default_rng(0).uniform(-0.1, 0.1, (frames, 2))
    out = np.empty((64, 64, 3), np.uint8)
    for state in states[:20]:  # warm-up: shader compilation, first allocations
        scene.render_at(state, out=out)
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        for state in states:
            scene.render_at(state, out=out)
        rates.append(frames / (time.perf_counter() - start))
    return rates


def measure_sweep(n: int, repeats: int) -> list[float]:
    import lerobot_staterep  # noqa: F401
    from lerobot_staterep.envs.toy import task_space_sweep

    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        count = sum(len(states) for states, _ in task_space_sweep(n=n))
        rates.append(count / (time.perf_counter() - start))
    return rates


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--worker", choices=[*CONFIGS, "sweep"], help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker == "sweep":
        print(json.dumps(measure_sweep(200, args.repeats)))
        return
    if args.worker:
        tuned, _, frames = CONFIGS[args.worker]
        print(json.dumps(measure_in_this_process(tuned, frames, args.repeats)))
        return

    results = {
        "benchmark": "toy task render throughput, 64x64 RGB, MUJOCO_GL=egl (Mesa llvmpipe on CPU)",
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
        "repeats": args.repeats,
        "configs": {},
    }
    for name, (tuned, threads, frames) in [*CONFIGS.items(), ("sweep", (True, "0", 200 * 200))]:
        env = {**os.environ, "LP_NUM_THREADS": threads, "MUJOCO_GL": "egl"}
        command = [sys.executable, __file__, "--worker", name, "--repeats", str(args.repeats)]
        output = subprocess.run(command, env=env, capture_output=True, text=True, check=True).stdout
        rates = json.loads(output.strip().splitlines()[-1])
        results["configs"][name] = {
            "tuned_renderer": tuned,
            "LP_NUM_THREADS": threads,
            "frames_per_repeat": frames,
            "median_frames_per_s": round(statistics.median(rates), 1),
            "repeats_frames_per_s": [round(r, 1) for r in rates],
        }
        print(f"{name:34s} {statistics.median(rates):8.0f} frames/s  (LP_NUM_THREADS={threads})")
    sweep_rate = results["configs"]["sweep"]["median_frames_per_s"]
    results["full_580x580_sweep_estimate_s"] = round(580 * 580 / sweep_rate, 1)
    results["speedup_tuned_over_defaults"] = round(
        results["configs"]["tuned"]["median_frames_per_s"] / results["configs"]["mujoco_defaults"]["median_frames_per_s"],
        1,
    )
    print(f"full 580x580 sweep (render only): about {results['full_580x580_sweep_estimate_s']} s")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
