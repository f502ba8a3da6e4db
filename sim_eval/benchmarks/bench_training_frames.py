"""What a vision policy's training step costs with its camera frames read through lerobot (a
video seek and decode per item) against decoded once into memory (policies/memory_windows.py).

    python sim_eval/benchmarks/bench_training_frames.py --dataset out/data_scaling/predicted-snap-front+wrist96/close-laptop/data
        [--policy act] [--episodes 100] [--steps 40] [--out sim_eval/results/bench_training_frames.json]

Both runs train the same policy from the same seed on the same batches, one core, in this
process: seconds per step spent getting the batch and computing the step, the one-time decoding
into memory, and the largest difference between the two runs' losses (the items are equal, so
the losses should be too).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

if __package__ in (None, ""):  # run as a script: make `policies` importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from egoman_robot.atomic_write import atomic_path
from egoman_robot.cli.args import Ranged
from egoman_robot.errors import EgomanError
from egoman_robot.output_paths import check_paths


def main(argv=None) -> int:
    from policies.common import dataset_info
    from policies.train_policy import POLICIES, TrainConfig, train

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dataset", required=True, type=Path, help="an export with cameras")
    p.add_argument("--policy", default="act", choices=POLICIES)
    p.add_argument("--episodes", type=Ranged(int, 1, 10**6), default=None, help="its first N episodes (default all)")
    p.add_argument("--steps", type=Ranged(int, 2, 10**5), default=40)
    p.add_argument("--out", type=Path, default=Path("sim_eval/results/bench_training_frames.json"))
    args = p.parse_args(argv)
    check_paths({"--out": (args.out, "file")})
    if not dataset_info(args.dataset).cameras:  # before two trainings, not after the first
        raise EgomanError(f"dataset {args.dataset} has no cameras: no frames to compare")
    rows, logs = {}, {}
    for source, in_memory in (("lerobot", False), ("memory", True)):
        lines: list[str] = []
        config = TrainConfig(dataset=str(args.dataset), policy=args.policy, steps=args.steps, episodes=args.episodes,
                             frames_in_memory=in_memory, log_every=0, progress=False)
        summary = train(config, log=lines.append)
        if summary["frames_from"] != source:
            raise EgomanError(f"dataset {args.dataset}: its frames came from {summary['frames_from']}, not {source} "
                              f"({'; '.join(lines[:1])}): nothing to compare")
        rows[source] = summary
        logs[source] = lines
        print(f"frames from {source}: {summary['data_s_per_step']:.3f} s/step getting the batch, "
              f"{summary['compute_s_per_step']:.3f} s/step computing ({summary['s_per_step']:.3f} s/step)", flush=True)
    lerobot, memory = rows["lerobot"], rows["memory"]
    decode = next((line for line in logs["memory"] if line.startswith("decoded")), "no frames decoded")
    loss_gap = max(abs(a - b) for a, b in zip(lerobot["losses"], memory["losses"]))
    result = {
        "dataset": lerobot["dataset"], "policy": args.policy, "episodes": lerobot["episodes"], "frames": lerobot["frames"],
        "cameras": lerobot["cameras"], "image_size": lerobot["image_size"], "batch_size": lerobot["batch_size"],
        "steps": args.steps, "decode": decode, "max_loss_difference": loss_gap,
        **{f"{source}_{key}": rows[source][key] for source in rows
           for key in ("s_per_step", "data_s_per_step", "compute_s_per_step")},
        "step_speedup": round(lerobot["s_per_step"] / memory["s_per_step"], 2),
        "data_speedup": round(lerobot["data_s_per_step"] / max(memory["data_s_per_step"], 1e-6), 1),
    }
    print(f"{decode}; a step {result['step_speedup']}x faster from memory (getting the batch "
          f"{result['data_speedup']}x); largest loss difference {loss_gap:.2e}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(args.out) as tmp:
        tmp.write_text(json.dumps(result, indent=1))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    from policies.common import run_script

    sys.exit(run_script(main))
