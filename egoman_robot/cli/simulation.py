"""Execute a plan in its task with a progress line, print what happened, write the video and the
rerun recording: what `rollout` and `retarget` in a task scene both report."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from egoman_robot.compose.config import RolloutConfig
from egoman_robot.compose.execution import execute_plan, video_stride
from egoman_robot.output_paths import StagedOutputs
from egoman_robot.plan.plan_file import Plan
from egoman_robot.sim.interface import Controller, SimTask
from egoman_robot.viz.rerun_log import write_rollout_recording
from egoman_robot.viz.video import write_video

VIDEO_FPS = 25.0
# The recording's cameras are at every third video frame (about 8 fps; the video has its camera at
# the full rate): rendering, and the image bytes, are most of a recorded rollout's time.
RECORDING_STRIDE = 3


def simulate(task: SimTask, plan: Plan, seed: int | None, cameras: tuple[str, ...], size: tuple[int, int], video: Path | None,
             video_camera: str, rerun: Path | None, staged: StagedOutputs,
             controller: Controller = RolloutConfig.controller):
    """Roll the plan out with progress, print what happened, write the video (video_camera at
    VIDEO_FPS) and the recording (every camera at VIDEO_FPS / RECORDING_STRIDE), staged:
    they appear when the caller commits; returns (the rollout, seconds per stage)."""
    every = video_stride(task.control_dt, VIDEO_FPS)

    def progress(step: int, total: int) -> None:
        if step % 100 == 0 or step == total:
            print(f"\r  simulating {step}/{total} steps", end="" if step < total else "\n", file=sys.stderr, flush=True)

    sparse = tuple(c for c in cameras if c != video_camera)  # the recording's other views: fewer frames
    result = execute_plan(task, plan, seed, RolloutConfig(cameras=cameras, image_size=size, image_every=every,
                                                          sparse_cameras=sparse, sparse_every=RECORDING_STRIDE,
                                                          progress=progress, controller=controller))
    error = result.tracking_error()
    print(f"task {task.info.name} seed {seed}: {'SUCCESS' if result.success else 'FAILURE'} ({task.info.success_rule}; "
          f"final value {result.progress:.3f})")
    print(f"  tool tracking error planned vs simulated: mean {1000 * error['mean_m']:.1f} mm, "
          f"max {1000 * error['max_m']:.1f} mm ({controller} controller); "
          f"peak contact force {result.peak_contact_force:.1f} N")
    speed = result.sim_s / max(result.wall_s, 1e-9)
    print(f"  simulated {result.sim_s:.2f} s in {result.wall_s:.2f} s wall ({speed:.1f}x real time)")
    stages = {"rollout": result.wall_s}
    if video:
        t = time.perf_counter()
        write_video(staged.path(video), result.images[video_camera], fps=1.0 / (every * task.control_dt))
        print(f"video: {video}")
        stages["video"] = time.perf_counter() - t
    if rerun:
        t = time.perf_counter()
        write_rollout_recording(staged.path(rerun), result, plan.header["joint_names"],
                                image_fps=VIDEO_FPS / RECORDING_STRIDE)  # the video has the full rate
        print(f"rerun recording: {rerun}")
        stages["rerun"] = time.perf_counter() - t
    return result, stages
