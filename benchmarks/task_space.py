"""Task-space map cost (paper Fig. 5): render and encode every state of the 580 x 580 toy grid, per encoder.

For each of the four demo encoders (``make demo`` trains them into outputs/demo/encoders/<type>/), each repeat
runs ``encode_task_space`` in a fresh subprocess, so the peak resident memory (ru_maxrss) is that encoder's
alone, and records its wall time (render + encode, 336,400 images at n = 580) and the Fig. 5 metrics of the map
(smoothness, aliasing, basins; computed after the timed sweep). Reports the median wall time over repeats and the
largest peak; targets: under 4 minutes and under 3 GB per encoder. Prints and writes
benchmarks/results/task_space.json (or ``--output``).

    python benchmarks/task_space.py                 # full 580 x 580 sweep, 1 repeat per encoder (~10 minutes)
    python benchmarks/task_space.py --repeats 3     # median of 3
    python benchmarks/task_space.py --n 60 --output /tmp/task_space_n60.json   # quick check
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

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).parent / "results" / "task_space.json"
ENCODERS = ["ae", "vae", "beta_vae", "sae"]
TARGET_WALL_S = 240.0
TARGET_PEAK_MB = 3000.0


def checkpoint(encoders_dir: Path, encoder_type: str) -> Path:
    return encoders_dir / encoder_type / "checkpoints" / "last" / "pretrained_model"


def measure_in_this_process(path: Path, n: int) -> dict:
    """One sweep of the encoder at ``path``: wall time, peak resident memory (before and after), metrics."""
    import resource

    import lerobot_staterep  # noqa: F401  (rendering defaults before MuJoCo loads)
    import torch
    from lerobot_staterep.analysis.task_space import encode_task_space, task_space_metrics
    from lerobot_staterep.encoders import load_encoder

    encoder = load_encoder(path)
    peak_before_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    start = time.perf_counter()
    task_map = encode_task_space(encoder, n=n)
    wall_s = time.perf_counter() - start
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    start = time.perf_counter()
    metrics = task_space_metrics(task_map)
    return {
        "wall_s": wall_s,
        "images_per_s": n * n / wall_s,
        "peak_rss_mb": peak_mb,
        "peak_rss_before_sweep_mb": peak_before_mb,
        "metrics": metrics,
        "metrics_s": time.perf_counter() - start,
        "torch_threads": torch.get_num_threads(),
    }


def run_worker(path: Path, n: int) -> dict:
    command = [sys.executable, __file__, "--worker", str(path), "--n", str(n)]
    done = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "HF_HUB_OFFLINE": "1"})
    if done.returncode:
        raise RuntimeError(f"worker for {path} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def summarise(runs: list[dict]) -> dict:
    wall = statistics.median(r["wall_s"] for r in runs)
    peak = max(r["peak_rss_mb"] for r in runs)
    return {
        "median_wall_s": round(wall, 1),
        "median_images_per_s": round(statistics.median(r["images_per_s"] for r in runs), 1),
        "peak_rss_mb": round(peak, 1),
        "peak_rss_before_sweep_mb": round(max(r["peak_rss_before_sweep_mb"] for r in runs), 1),
        "under_4_minutes": wall < TARGET_WALL_S,
        "under_3_gb": peak < TARGET_PEAK_MB,
        "repeats_wall_s": [round(r["wall_s"], 1) for r in runs],
        "metrics": runs[0]["metrics"],
        "metrics_s": round(runs[0]["metrics_s"], 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--n", type=int, default=580, help="grid side (states = n * n); 580 as in Fig. 5")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--encoders_dir", type=Path, default=ROOT / "outputs" / "demo" / "encoders")
    parser.add_argument("--output", type=Path, default=RESULTS)
    parser.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        print(json.dumps(measure_in_this_process(args.worker, args.n)))
        return

    missing = [t for t in ENCODERS if not checkpoint(args.encoders_dir, t).is_dir()]
    if missing:
        sys.exit(f"no trained encoder for {', '.join(missing)} under {args.encoders_dir}; run `make demo` first")
    results = {
        "benchmark": f"task-space map (Fig. 5): render + encode all {args.n} x {args.n} toy states, 64x64, CPU",
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
        "n": args.n,
        "images": args.n * args.n,
        "repeats": args.repeats,
        "targets": {"wall_s": TARGET_WALL_S, "peak_rss_mb": TARGET_PEAK_MB},
        "encoders": {},
    }
    for encoder_type in ENCODERS:
        runs = [run_worker(checkpoint(args.encoders_dir, encoder_type), args.n) for _ in range(args.repeats)]
        summary = results["encoders"][encoder_type] = summarise(runs)
        metrics = summary["metrics"]
        print(
            f"{encoder_type:9s} {summary['median_wall_s']:7.1f} s  {summary['median_images_per_s']:7.0f} images/s  "
            f"peak {summary['peak_rss_mb']:6.0f} MB  | smoothness {metrics['smoothness']:.4f}  "
            f"aliasing {metrics['aliasing']:.3f}  basins {metrics['basins']}",
            flush=True,
        )
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
