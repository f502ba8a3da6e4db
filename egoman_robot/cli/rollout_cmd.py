"""`egoman-robot rollout`: execute a plan file in a simulated task and report what happened."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from egoman_robot.cli.args import SEED, image_size, require_suffix
from egoman_robot.cli.simulation import simulate
from egoman_robot.compose.execution import RolloutConfig
from egoman_robot.errors import EgomanError
from egoman_robot.output_paths import PathKind, StagedOutputs, check_paths
from egoman_robot.plan.plan_file import read_plan
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.interface import CONTROLLERS
from egoman_robot.sim.registry import make_task


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", required=True, help="task name (see `egoman-robot tasks`)")
    p.add_argument("--plan", type=Path, required=True, help="plan file from `egoman-robot retarget`")
    p.add_argument("--seed", type=SEED, default=None, help=f"scene seed, {SEED} (default: the seed the plan was made for)")
    p.add_argument("--video", type=Path, help="write an mp4 of the --video-camera view")
    p.add_argument("--video-camera", default="front", help="ego | front | wrist (default front)")
    p.add_argument("--video-size", default="360x480", help="HxW of the video (default 360x480)")
    p.add_argument("--rerun", type=Path, help="write a rerun recording (.rrd) with all three cameras")
    p.add_argument("--controller", default=RolloutConfig.controller, choices=CONTROLLERS,
                   help="stiff joint servos (default) or compliant ones (track in free space, yield on contact, "
                        "force-guarded)")


def _check_paths(args: argparse.Namespace) -> None:
    outputs: dict[str, tuple[Path, PathKind]] = {}
    if args.video:
        outputs["--video"] = (require_suffix(args.video, ".mp4", "--video", "an .mp4"), "file")
    if args.rerun:
        outputs["--rerun"] = (require_suffix(args.rerun, ".rrd", "--rerun", "a .rrd"), "file")
    check_paths(outputs, {"--plan": args.plan})


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    _check_paths(args)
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
            if args.video_camera not in task.camera_names:
                raise EgomanError(f"--video-camera must be one of {', '.join(task.camera_names)}")
            size = image_size(args.video_size, "--video-size", (2160, 3840), "360x480")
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
