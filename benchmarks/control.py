"""Latency of one UVS ``select_action`` on CPU: encode one 64x64 frame, take psi's units, Broyden update and
damped least-squares command, through the LeRobot policy (``staterep_uvs``) exactly as ``lerobot-eval`` calls it.
Median over many calls after a warm-up, several repeats; target under 5 ms (200 Hz), well above a 30 Hz camera.
Prints and writes benchmarks/results/control.json.

    python benchmarks/control.py [--calls 500] [--repeats 5]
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

import numpy as np  # noqa: E402
import torch  # noqa: E402

from lerobot_staterep.analysis.time_varying import save_psi, select_time_varying  # noqa: E402
from lerobot_staterep.demos.toy import record_toy_dataset  # noqa: E402
from lerobot_staterep.encoders import available_encoders, make_encoder, make_encoder_config  # noqa: E402
from lerobot_staterep.envs.toy import ToyScene, ToyTaskSpec  # noqa: E402
from lerobot_staterep.policies.building import make_control_policy  # noqa: E402
from lerobot_staterep.policies.uvs.configuration_staterep_uvs import StateRepUVSConfig  # noqa: E402

RESULTS = Path(__file__).parent / "results" / "control.json"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--calls", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    spec = ToyTaskSpec()
    scene = ToyScene(spec)
    rng = np.random.default_rng(0)
    frames = [torch.from_numpy(scene.render_at(s)).permute(2, 0, 1).unsqueeze(0).float() / 255
              for s in rng.uniform(-0.1, 0.1, (64, 2))]  # fmt: skip
    results = {"benchmark": "one staterep_uvs select_action (batch 1, 64x64 frame) on CPU",
               "machine": {"cpus": os.cpu_count(), "torch_threads": torch.get_num_threads(),
                           "platform": platform.platform()},
               "calls_per_repeat": args.calls, "repeats": args.repeats, "encoders": {}}  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        record_toy_dataset(Path(tmp) / "toy", "local/bench", num_episodes=2)
        for encoder_type in available_encoders():
            folder = Path(tmp) / encoder_type
            make_encoder(make_encoder_config(encoder_type, dim_z=10)).save_pretrained(folder)
            t = np.linspace(0, 1, 30)[:, None]
            save_psi(select_time_varying([np.concatenate([t, -t, np.zeros((30, 8))], axis=1)], k=1,
                                         paired=encoder_type == "sae"), folder)  # fmt: skip
            policy = make_control_policy(StateRepUVSConfig(encoder_path=str(folder),
                                                           target_dataset_root=str(Path(tmp) / "toy"),
                                                           target_dataset_repo_id="local/bench"))  # fmt: skip
            policy.eval()

            def calls():
                for i in range(args.calls):
                    policy.select_action({"observation.image": frames[i % len(frames)]})

            calls()  # warm-up, and past the exploration moves
            per_call_ms = []
            for _ in range(args.repeats):
                start = time.perf_counter()
                calls()
                per_call_ms.append((time.perf_counter() - start) / args.calls * 1000)
            median = statistics.median(per_call_ms)
            results["encoders"][encoder_type] = {"median_ms_per_select_action": round(median, 3),
                                                 "repeats_ms": [round(v, 3) for v in per_call_ms],
                                                 "hz": round(1000 / median, 1)}  # fmt: skip
            print(f"{encoder_type:9s} {median:6.3f} ms per select_action ({1000 / median:.0f} Hz)")
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2) + "\n")
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
