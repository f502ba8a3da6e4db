"""`egoman-robot rollout`'s options, and the refusals of its output paths."""

from __future__ import annotations

import argparse
from pathlib import Path

from egoman_robot.cli.args import SEED, image_size, require_suffix
from egoman_robot.compose.config import RolloutConfig
from egoman_robot.output_paths import PathKind, check_paths
from egoman_robot.sim.interface import CAMERAS, CONTROLLERS
from egoman_robot.sim.task_names import TASK_NAMES

VIDEO_SIZE = (360, 480)  # (height, width) of a rollout's video by default (`rollout`, `retarget` in a scene)
_VIDEO_SIZE_TEXT = f"{VIDEO_SIZE[0]}x{VIDEO_SIZE[1]}"
MAX_VIDEO_SIZE = (2160, 3840)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", required=True, choices=TASK_NAMES, metavar="TASK", help="task name (see `egoman-robot tasks`)")
    p.add_argument("--plan", type=Path, required=True, help="plan file from `egoman-robot retarget`")
    p.add_argument("--seed", type=SEED, default=None, help=f"scene seed, {SEED} (default: the seed the plan was made for)")
    p.add_argument("--video", type=Path, help="write an mp4 of the --video-camera view")
    p.add_argument("--video-camera", default="front", choices=CAMERAS, help="the camera the video shows (default front)")
    p.add_argument("--video-size", default=_VIDEO_SIZE_TEXT, help="HxW of the video (default %(default)s)")
    p.add_argument("--rerun", type=Path, help="write a rerun recording (.rrd) with all three cameras")
    p.add_argument("--controller", default=RolloutConfig.controller, choices=CONTROLLERS,
                   help="stiff joint servos (default) or compliant ones (track in free space, yield on contact, "
                        "force-guarded)")


def video_size(args: argparse.Namespace) -> tuple[int, int]:
    return image_size(args.video_size, "--video-size", MAX_VIDEO_SIZE, _VIDEO_SIZE_TEXT)


def check(args: argparse.Namespace) -> None:
    """--video-size's value, and --video and --rerun writable and neither the plan."""
    video_size(args)
    outputs: dict[str, tuple[Path, PathKind]] = {}
    if args.video:
        outputs["--video"] = (require_suffix(args.video, ".mp4", "--video", "an .mp4"), "file")
    if args.rerun:
        outputs["--rerun"] = (require_suffix(args.rerun, ".rrd", "--rerun", "a .rrd"), "file")
    check_paths(outputs, {"--plan": args.plan})
