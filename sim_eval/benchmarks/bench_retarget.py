"""Time each planning stage for one K=10 prediction, and compare planning time to motion time.

    python sim_eval/benchmarks/bench_retarget.py [--prediction FILE] [--robot panda] [--repeats 3]

Uses the official laptop example from ../shared when present, else the built-in scripted
demonstration (K=10). Prints seconds per stage (summed over the K samples, median of the
repeats) and the ratio of total planning time to the planned motions' own duration
(< 1 means planning is faster than executing).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from egoman_robot.egoman.readers import read_predictions
from egoman_robot.compose.planning import PlanningConfig, plan_prediction
from egoman_robot.retarget.calibration import load_calibration
from egoman_robot.robots.model import build_robot_model
from egoman_robot.robots.registry import load_robot
from egoman_robot.scripted.human_demo import scripted_prediction

DEFAULT_PREDICTION = Path(__file__).resolve().parents[3] / "shared" / "egoman_examples" / "close_the_laptop_with_right_hand_result.pkl"
STAGES = ("read", "retarget", "ik", "toppra", "ruckig", "summary")


def run_once(args, calibration, robot) -> tuple[dict, float, int]:
    t0 = time.perf_counter()
    if args.prediction.is_file():
        prediction = read_predictions(args.prediction)[0]
    else:
        prediction = scripted_prediction("open cabinet", calibration, samples=10)
    seconds = {"read": time.perf_counter() - t0}
    ranked = plan_prediction(prediction, robot, calibration, PlanningConfig(), selection="all")
    for planned in ranked:
        for stage, s in planned.stage_seconds.items():
            seconds[stage] = seconds.get(stage, 0.0) + s
    motion = sum(p.plan.feasibility["duration_s"] for p in ranked)
    return seconds, motion, len(ranked)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--prediction", type=Path, default=DEFAULT_PREDICTION)
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    calibration, robot = load_calibration(), load_robot(args.robot)
    build_robot_model(robot)  # model compilation is a one-off cost: keep it out of the figures
    source = args.prediction if args.prediction.is_file() else "built-in scripted demonstration (no ../shared)"
    print(f"prediction: {source}\nrobot: {args.robot}, repeats: {args.repeats}")
    runs = [run_once(args, calibration, robot) for _ in range(args.repeats)]
    k = runs[0][2]
    print(f"{'stage':10s} {'seconds (K=%d)' % k:>16s} {'per sample ms':>14s} {'share':>7s}")
    medians = {s: float(np.median([r[0].get(s, 0.0) for r in runs])) for s in STAGES}
    total = sum(medians.values())
    for stage in STAGES:
        print(f"{stage:10s} {medians[stage]:16.3f} {1000 * medians[stage] / k:14.1f} {medians[stage] / total:7.1%}")
    motion = float(np.median([r[1] for r in runs]))
    print(f"{'total':10s} {total:16.3f} {1000 * total / k:14.1f}")
    print(f"planned motion duration (all {k} plans, incl. moves from/to home): {motion:.2f} s")
    print(f"planning time / motion duration: {total / motion:.3f}")


if __name__ == "__main__":
    main()
