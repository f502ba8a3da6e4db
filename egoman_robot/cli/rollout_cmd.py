"""`egoman-robot rollout`: execute a plan file in a simulated task and report what happened."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from egoman_robot.cli.args import image_size
from egoman_robot.errors import EgomanError
from egoman_robot.plan.plan_file import read_plan
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.registry import make_task
from egoman_robot.sim.rollout import RolloutConfig, rollout
from egoman_robot.timing.limits import JointLimits
from egoman_robot.viz.rerun_log import write_rollout_recording
from egoman_robot.viz.video import write_video

HELP = "execute a plan in a simulated task (success, tracking error, contact forces, video)"
VIDEO_FPS = 25.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", required=True, help="task name (see `egoman-robot tasks`)")
    p.add_argument("--plan", type=Path, required=True, help="plan file from `egoman-robot retarget`")
    p.add_argument("--seed", type=int, default=None, help="scene seed (default: the seed the plan was made for)")
    p.add_argument("--video", type=Path, help="write an mp4 of the --video-camera view")
    p.add_argument("--video-camera", default="front", help="ego | front | wrist (default front)")
    p.add_argument("--video-size", default="360x480", help="HxW of the video (default 360x480)")
    p.add_argument("--rerun", type=Path, help="write a rerun recording (.rrd) with all three cameras")


def simulate(task, plan, robot, seed, cameras: tuple[str, ...], size: tuple[int, int], video: Path | None,
             video_camera: str, rerun: Path | None):
    """Roll the plan out with progress, print what happened, write the video and the recording;
    returns (the rollout, seconds per stage)."""
    every = max(1, int(round(1.0 / (VIDEO_FPS * task.control_dt))))

    def progress(step: int, total: int) -> None:
        if step % 100 == 0 or step == total:
            print(f"\r  simulating {step}/{total} steps", end="" if step < total else "\n", file=sys.stderr, flush=True)

    result = rollout(task, plan, JointLimits.from_spec(robot), seed=seed,
                     config=RolloutConfig(cameras=cameras, image_size=size, image_every=every, progress=progress))
    error = result.tracking_error()
    print(f"task {task.info.name} seed {seed}: {'SUCCESS' if result.success else 'FAILURE'} ({task.info.success_rule}; "
          f"final value {result.progress:.3f})")
    print(f"  tool tracking error planned vs simulated: mean {1000 * error['mean_m']:.1f} mm, max {1000 * error['max_m']:.1f} mm; "
          f"peak contact force {result.peak_contact_force:.1f} N")
    print(f"  simulated {result.sim_s:.2f} s in {result.wall_s:.2f} s wall ({result.sim_s / max(result.wall_s, 1e-9):.1f}x real time)")
    stages = {"rollout": result.wall_s}
    if video:
        t = time.perf_counter()
        print(f"video: {write_video(video, result.images[video_camera], fps=1.0 / (every * task.control_dt))}")
        stages["video"] = time.perf_counter() - t
    if rerun:
        t = time.perf_counter()
        print(f"rerun recording: {write_rollout_recording(rerun, result, plan.header['joint_names'])}")
        stages["rerun"] = time.perf_counter() - t
    return result, stages


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    plan = read_plan(args.plan)
    task = make_task(args.task)
    seed = args.seed if args.seed is not None else plan.header.get("task", {}).get("seed")
    robot = load_robot(task.info.robot)
    if plan.header.get("robot") != robot.name:
        raise EgomanError(f"plan {args.plan} is for robot {plan.header.get('robot')!r}; task {args.task} runs {robot.name!r}")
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
    result, stages = simulate(task, plan, robot, seed, cameras, size, args.video, args.video_camera, args.rerun)
    task.close()
    print("stage times: " + ", ".join(f"{k} {v:.2f} s" for k, v in {"load": load_s, **stages}.items()))
    return 0 if result.success else 1
