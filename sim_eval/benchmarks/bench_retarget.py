"""Time each planning stage for K-sample predictions, today's settings against the legacy ones.

    python sim_eval/benchmarks/bench_retarget.py [--prediction FILE ...] [--robot panda] [--repeats 3]
        [--out sim_eval/results/bench_retarget.json]

Uses both official examples from ../shared when present (close the laptop, K = 10; open the
fridge, K = 3), else the built-in scripted demonstration (K = 10). Each repeat plans every
sample (`--sample all`) with today's defaults (PlanningConfig()) and with the settings before
issue 15 (LEGACY_IK, LEGACY_TIMING), one after the other, so both meet the same load on a
shared machine. Prints seconds per stage (summed over the K samples, median of the repeats),
CPU and wall seconds of the whole planning, the ratio of planning time to the planned motions'
own duration (all K plans, home to home), IK accuracy on the motion segments of all K plans
(share of steps within 1 cm and 5 deg, mean and max errors) and of the best-ranked plan, and
new / legacy ratios; writes it all as JSON.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from egoman_robot.compose.planning import PlanningConfig, plan_prediction
from egoman_robot.egoman.readers import read_predictions
from egoman_robot.ik.config import LEGACY_IK
from egoman_robot.plan.config import LEGACY_TIMING
from egoman_robot.plan.plan_file import SEGMENT_MOTION
from egoman_robot.retarget.calibration import load_calibration
from egoman_robot.robots.model import build_robot_model
from egoman_robot.robots.registry import load_robot
from egoman_robot.scripted.human_demo import scripted_prediction

EXAMPLES = Path(__file__).resolve().parents[3] / "shared" / "egoman_examples"
DEFAULT_PREDICTIONS = [EXAMPLES / "close_the_laptop_with_right_hand_result.pkl",
                       EXAMPLES / "open_refrigerator_to_access_contents_with_left_hand_result.pkl"]
STAGES = ("retarget", "ik", "toppra", "ruckig", "summary")
CONFIGS = {"new": PlanningConfig(), "legacy": PlanningConfig(ik=LEGACY_IK, timing=LEGACY_TIMING)}


def accuracy(plans) -> dict:
    """IK accuracy over the motion segments of these plans (every arm, every step)."""
    pos = np.concatenate([p.ik_position_error_m[p.segment == SEGMENT_MOTION].ravel() for p in plans])
    rot = np.concatenate([p.ik_rotation_error_deg[p.segment == SEGMENT_MOTION].ravel() for p in plans])
    known = np.isfinite(pos) & np.isfinite(rot)
    pos, rot = pos[known], rot[known]
    return {"within_1cm_5deg": float(np.mean((pos <= 0.01) & (rot <= 5.0))),
            "position_mean_mm": float(1e3 * pos.mean()), "position_max_mm": float(1e3 * pos.max()),
            "rotation_mean_deg": float(rot.mean()), "rotation_max_deg": float(rot.max())}


def run_once(prediction, calibration, robot, config: PlanningConfig) -> dict:
    cpu, wall = time.process_time(), time.perf_counter()
    ranked = plan_prediction(prediction, robot, calibration, config, selection="all")
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    stages = {s: sum(p.stage_seconds.get(s, 0.0) for p in ranked) for s in STAGES}
    return {"cpu_s": cpu, "wall_s": wall, "stages_s": stages, "samples": len(ranked),
            "motion_s": sum(p.plan.feasibility["duration_s"] for p in ranked),
            "accuracy_all": accuracy([p.plan for p in ranked]), "accuracy_best": accuracy([ranked[0].plan]),
            "flipped": sorted(int(p.plan.header["arms"][0]["flipped"]) for p in ranked)}


def summarize(runs: list[dict]) -> dict:
    med = lambda key: float(np.median([r[key] for r in runs]))  # noqa: E731
    out = {"samples": runs[0]["samples"], "cpu_s": med("cpu_s"), "wall_s": med("wall_s"), "motion_s": med("motion_s"),
           "stages_s": {s: float(np.median([r["stages_s"][s] for r in runs])) for s in STAGES},
           "accuracy_all": runs[-1]["accuracy_all"], "accuracy_best": runs[-1]["accuracy_best"],
           "cpu_s_runs": [round(r["cpu_s"], 3) for r in runs], "wall_s_runs": [round(r["wall_s"], 3) for r in runs]}
    out["cpu_ratio"], out["wall_ratio"] = out["cpu_s"] / out["motion_s"], out["wall_s"] / out["motion_s"]
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--prediction", type=Path, nargs="*", default=DEFAULT_PREDICTIONS)
    parser.add_argument("--robot", default="panda")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "results" / "bench_retarget.json")
    args = parser.parse_args()
    calibration, robot = load_calibration(), load_robot(args.robot)
    build_robot_model(robot)  # model compilation is a one-off cost: keep it out of the figures
    sources = [p for p in args.prediction if p.is_file()]
    predictions = {p.name: read_predictions(p)[0] for p in sources} or \
        {"scripted open cabinet (no ../shared)": scripted_prediction("open cabinet", calibration, samples=10)}
    warm = next(iter(predictions.values()))
    plan_prediction(warm, robot, calibration, PlanningConfig(), selection="0")  # imports (toppra) outside the figures
    report: dict = {"robot": args.robot, "repeats": args.repeats, "machine": f"{platform.node()}, {platform.processor()}",
                    "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "predictions": {}}
    for name, prediction in predictions.items():
        runs: dict[str, list[dict]] = {c: [] for c in CONFIGS}
        for _ in range(args.repeats):
            for c, config in CONFIGS.items():
                runs[c].append(run_once(prediction, calibration, robot, config))
        result = {c: summarize(r) for c, r in runs.items()}
        result["new_over_legacy_cpu"] = result["new"]["cpu_s"] / result["legacy"]["cpu_s"]
        result["new_over_legacy_wall"] = result["new"]["wall_s"] / result["legacy"]["wall_s"]
        report["predictions"][name] = result
        k = result["new"]["samples"]
        print(f"\n{name} (K = {k}), median of {args.repeats}")
        print(f"{'stage (s, all K)':18s} {'legacy':>9s} {'new':>9s} {'new/legacy':>11s}")
        for stage in STAGES:
            a, b = result["legacy"]["stages_s"][stage], result["new"]["stages_s"][stage]
            print(f"{stage:18s} {a:9.3f} {b:9.3f} {b / a if a else float('nan'):11.3f}")
        for key, label in (("wall_s", "planning wall s"), ("cpu_s", "planning CPU s"), ("motion_s", "motion s (all K)"),
                           ("wall_ratio", "wall / motion"), ("cpu_ratio", "CPU / motion")):
            a, b = result["legacy"][key], result["new"][key]
            print(f"{label:18s} {a:9.4f} {b:9.4f} {b / a:11.3f}")
        for scope in ("accuracy_all", "accuracy_best"):
            for key in ("within_1cm_5deg", "position_mean_mm", "position_max_mm", "rotation_mean_deg", "rotation_max_deg"):
                print(f"{scope[9:]:4s} {key:17s} {result['legacy'][scope][key]:9.4f} {result['new'][scope][key]:9.4f}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=2) + "\n")
    print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
