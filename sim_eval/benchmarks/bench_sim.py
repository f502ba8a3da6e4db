"""Simulated seconds per wall second for one plan rollout: without cameras, and with the three
cameras (ego, front, wrist) rendered every control step at 128x128.

    python sim_eval/benchmarks/bench_sim.py [--task open-cabinet] [--seed 0]
"""

from __future__ import annotations

import argparse

from egoman_robot.compose.config import RolloutConfig
from egoman_robot.compose.episodes import EpisodeConfig, plan_for_task
from egoman_robot.compose.execution import rollout
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.registry import make_task
from egoman_robot.sim.render import RenderOptions
from egoman_robot.timing.limits import JointLimits


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="open-cabinet")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    task = make_task(args.task)
    _, ranked = plan_for_task(task, args.seed, EpisodeConfig(samples=3))
    plan = ranked[0].plan
    robot = load_robot(task.info.robot)
    limits = JointLimits.from_spec(robot)
    results = {}
    runs = [("no cameras", task, ()), ("3 cameras 128x128", task, tuple(task.camera_names))]
    if task.info.simulator == "mujoco":  # the same, drawing the robot's simple collision meshes (5x fewer ms)
        fast = make_task(args.task, render_options=RenderOptions(robot_meshes="collision"))
        runs.append(("3 cameras, coll. mesh", fast, tuple(task.camera_names)))
    for label, sim, cameras in runs:
        result = rollout(sim, plan, limits, seed=args.seed, config=RolloutConfig(cameras=cameras, image_size=(128, 128)))
        results[label] = result.sim_s / result.wall_s
        print(f"{label:20s} simulated {result.sim_s:6.2f} s in {result.wall_s:6.2f} s wall: "
              f"{results[label]:7.1f} sim-s per wall-s ({1000 * result.wall_s / len(result.t):.2f} ms per control step)")
    print(f"cameras cost: {results['no cameras'] / results['3 cameras 128x128']:.1f}x slower")
    task.close()


if __name__ == "__main__":
    main()
