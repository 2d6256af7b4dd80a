"""Encoder data path, training and encoding throughput on this machine; prints and writes
benchmarks/results/encoders.json (medians of several repeats, all measured in one run).

- read path: frames/s of stock ``LeRobotDataset`` random access through a DataLoader (batch 64, shuffled, as
  ``lerobot-train`` reads) against the project's path (decode each episode once into a uint8 tensor, then sample
  batches from memory), whose one-time decode is reported separately;
- training: steps/s and images/s of each encoder at batch 64 (forward, backward, Adam step);
- encoding: images/s of ``encode_batches`` at the batch size the sweep uses (256, ``encode_batches``' default:
  the headline figure and the full 580x580 estimate) and at 1024, channels_last layout.

    python benchmarks/encoders.py [--repeats 5] [--episodes 20]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("SVT_LOG", "1")

import torch  # noqa: E402
from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: E402

from lerobot_staterep.demos.frames import load_frames  # noqa: E402
from lerobot_staterep.demos.toy import record_toy_dataset  # noqa: E402
from lerobot_staterep.encoders import available_encoders, make_encoder, make_encoder_config  # noqa: E402
from lerobot_staterep.encoders.training import BatchSampler  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "encoders.json"
SWEEP_BATCH = 256  # StateEncoder.encode_batches' default, which the task-space sweep encodes with


def timed(function, repeats: int) -> list[float]:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return times


def stock_read_rate(dataset: LeRobotDataset, batches: int, repeats: int, num_workers: int) -> list[float]:
    loader = torch.utils.data.DataLoader(dataset, batch_size=64, shuffle=True, num_workers=num_workers,
                                         persistent_workers=num_workers > 0)  # fmt: skip

    def read():
        for i, batch in enumerate(loader):
            batch["observation.image"].sum()
            if i + 1 == batches:
                break

    read()  # warm-up: workers, decoder caches
    return [batches * 64 / t for t in timed(read, repeats)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()
    results = {
        "benchmark": "encoder data path, training and encoding throughput, 64x64 RGB toy frames, CPU",
        "machine": {"cpus": os.cpu_count(), "torch_threads": torch.get_num_threads(), "torch": torch.__version__,
                    "platform": platform.platform()},  # fmt: skip
        "repeats": args.repeats,
    }
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "toy"
        record_toy_dataset(root, "local/bench", num_episodes=args.episodes, seed=0)
        dataset = LeRobotDataset("local/bench", root=root)
        read = {"frames_in_dataset": dataset.num_frames, "video_backend": dataset._video_backend}
        for workers in (0, 2):
            rates = stock_read_rate(dataset, batches=20, repeats=args.repeats, num_workers=workers)
            read[f"stock_lerobot_dataloader_workers{workers}_frames_per_s"] = round(statistics.median(rates), 1)
        decode = timed(lambda: load_frames(dataset), args.repeats)
        frames = load_frames(dataset)
        read["project_decode_once_s"] = round(statistics.median(decode), 3)
        read["project_decode_once_frames_per_s"] = round(len(frames) / statistics.median(decode), 1)
        sampler = BatchSampler(frames, 64, seed=0, with_neighbours=False)
        sample_times = timed(lambda: [sampler.sample(torch.device("cpu")) for _ in range(200)], args.repeats)
        read["project_sampling_frames_per_s"] = round(200 * 64 / statistics.median(sample_times), 1)
        stock = max(v for k, v in read.items() if k.startswith("stock"))
        read["speedup_over_best_stock"] = round(read["project_sampling_frames_per_s"] / stock, 1)
        results["read_path"] = read
        print(json.dumps(read, indent=2))

    results["training_batch64"] = {}
    results["encode"] = {}
    images = frames.images[torch.randint(len(frames), (2048,), generator=torch.Generator().manual_seed(0))]
    for encoder_type in available_encoders():
        torch.manual_seed(0)
        encoder = make_encoder(make_encoder_config(encoder_type, dim_z=10))
        optimizer = torch.optim.Adam(encoder.parameters(), lr=1e-3)
        sampler = BatchSampler(frames, 64, seed=0, with_neighbours=encoder.needs_neighbours)

        def steps(n=20):
            for _ in range(n):
                loss, _ = encoder(sampler.sample(torch.device("cpu")))
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()

        steps(3)
        step_rate = statistics.median(20 / t for t in timed(steps, args.repeats))
        results["training_batch64"][encoder_type] = {"steps_per_s": round(step_rate, 2),
                                                     "images_per_s": round(64 * step_rate, 1)}  # fmt: skip
        encode = {}
        for batch_size in (SWEEP_BATCH, 1024):
            encoder.encode_batches(images[:batch_size], batch_size=batch_size)
            rates = [len(images) / t for t in timed(lambda: encoder.encode_batches(images, batch_size), args.repeats)]
            encode[f"batch{batch_size}_images_per_s"] = round(statistics.median(rates), 1)
        results["encode"][encoder_type] = encode
        print(encoder_type, results["training_batch64"][encoder_type], encode)
    slowest = min(v[f"batch{SWEEP_BATCH}_images_per_s"] for v in results["encode"].values())
    results["sweep_encode_batch"] = SWEEP_BATCH
    results["full_580x580_encode_estimate_s_slowest_encoder"] = round(580 * 580 / slowest, 1)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
