"""Evaluate the bridge in simulation: task x retargeting mode -> success rate, tracking error,
IK failure rate, plan duration.

    python sim_eval/evaluate_tasks.py [--tasks open-cabinet,open-drawer] [--seeds 10] [--modes rigid,anchored]

Predictions come from the scripted human demonstrations (egoman_robot/scripted), rendered in
each scene's egocentric camera frame: the table says so. `anchored` lands the CONTACT waypoint
on the scene's grasp site; `rigid` trusts the predicted positions through the calibration alone.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from egoman_robot.compose.episodes import EpisodeConfig, run_episode
from egoman_robot.errors import EgomanError
from egoman_robot.sim.registry import TASKS, make_task


def evaluate(task_name: str, mode: str, seeds: list[int], samples: int, calib_error: tuple[float, float] = (0.0, 0.0)) -> dict:
    task = make_task(task_name)
    rows = []
    for seed in seeds:
        start = time.perf_counter()
        try:
            episode = run_episode(task, seed, EpisodeConfig(mode=mode, samples=samples, calibration_error_m=calib_error[0],
                                                            calibration_error_deg=calib_error[1]))
        except EgomanError as exc:
            rows.append({"success": False, "error": str(exc)})
            print(f"  {task_name:18s} {mode:8s} seed {seed}: planning failed: {exc}", flush=True)
            continue
        f = episode.planned.plan.feasibility
        rows.append({"success": episode.rollout.success, "tracking_mm": 1000 * episode.rollout.tracking_error()["mean_m"],
                     "ik_fail": 1.0 - f["ik_within_tolerance_fraction"], "duration": f["duration_s"]})
        print(f"  {task_name:18s} {mode:8s} seed {seed}: {'success' if episode.rollout.success else 'failure'} "
              f"(value {episode.rollout.progress:.3f}, {time.perf_counter() - start:.1f} s)", flush=True)
    task.close()
    planned = [r for r in rows if "error" not in r]

    def mean(key: str) -> float:
        return float(np.mean([r[key] for r in planned])) if planned else float("nan")

    return {"task": task_name, "mode": mode, "n": len(rows), "successes": sum(r["success"] for r in rows),
            "tracking_mm": mean("tracking_mm"), "ik_fail": mean("ik_fail"), "duration": mean("duration"),
            "plan_failures": len(rows) - len(planned)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tasks", default=",".join(TASKS))
    parser.add_argument("--modes", default="rigid,anchored")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--samples", type=int, default=EpisodeConfig.samples, help="K samples per scripted demonstration")
    parser.add_argument("--calib-error", default="0,0",
                        help="CM,DEG: retarget with a calibration this far off (random direction)")
    args = parser.parse_args()
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    cm, deg = (float(v) for v in args.calib_error.split(","))
    results = [evaluate(t, m, seeds, args.samples, (cm / 100.0, deg))
               for t in args.tasks.split(",") for m in args.modes.split(",")]
    print(f"\nPredictions: scripted human demonstrations (not a learned predictor), K={args.samples:d}, "
          "best-ranked sample executed.")
    print(f"Calibration used for retargeting: the scene's ego camera, off by {cm:g} cm and {deg:g} deg.")
    print(f"{'task':22s} {'mode':9s} {'success':>9s} {'track mm':>9s} {'IK fail':>8s} {'plan s':>7s} {'no plan':>8s}")
    for r in results:
        print(f"{r['task']:22s} {r['mode']:9s} {r['successes']:>4d}/{r['n']:<4d} {r['tracking_mm']:9.1f} "
              f"{100 * r['ik_fail']:7.1f}% {r['duration']:7.2f} {r['plan_failures']:8d}")


if __name__ == "__main__":
    main()
