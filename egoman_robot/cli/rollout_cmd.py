"""`egoman-robot rollout`: execute a plan file in a simulated task and report what happened.

Its options and their checks: cli/options/rollout.py."""

from __future__ import annotations

import argparse
import time

from egoman_robot.cli.options.rollout import video_size
from egoman_robot.cli.simulation import simulate
from egoman_robot.errors import EgomanError
from egoman_robot.output_paths import StagedOutputs
from egoman_robot.plan.plan_file import read_plan
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.registry import make_task


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    plan = read_plan(args.plan)
    task = make_task(args.task)
    try:
        seed = args.seed if args.seed is not None else plan.header.get("task", {}).get("seed")
        robot = load_robot(task.info.robot)
        if plan.header.get("robot") != robot.name:
            raise EgomanError(f"plan {args.plan} is for robot {plan.header.get('robot')!r}; task {args.task} runs "
                              f"{robot.name!r}")
        cameras: tuple[str, ...] = ()
        size = (128, 128)
        if args.rerun:
            cameras = tuple(task.camera_names)
        if args.video:
            size = video_size(args)
            cameras = tuple(dict.fromkeys(cameras + (args.video_camera,)))
        load_s = time.perf_counter() - t0
        with StagedOutputs() as staged:
            result, stages = simulate(task, plan, seed, cameras, size, args.video, args.video_camera, args.rerun,
                                      staged, args.controller)
            staged.commit()
    finally:
        task.close()
    print("stage times: " + ", ".join(f"{k} {v:.2f} s" for k, v in {"load": load_s, **stages}.items()))
    return 0 if result.success else 1
