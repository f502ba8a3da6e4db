"""`egoman-robot retarget`'s options, and the refusals of their combinations and output paths."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from egoman_robot.cli.args import FLOW_STEPS, INDEX, RATE_HZ, SAMPLES, SEED, add_solver_option, require_suffix
from egoman_robot.compose.config import EPISODE_MODES, RolloutConfig
from egoman_robot.egoman.camera import Pinhole
from egoman_robot.errors import EgomanError
from egoman_robot.export.settings import ExportSettings
from egoman_robot.ik.config import FLIPS, IKConfig
from egoman_robot.output_paths import PathKind, check_paths
from egoman_robot.perception.depth_image import check_depth, read_depth, read_pinhole
from egoman_robot.plan.config import TIMING_MODES, TimingConfig
from egoman_robot.predictor.sampling import SamplingConfig
from egoman_robot.retarget.calibration import DEFAULT_CALIBRATION
from egoman_robot.retarget.gripper import STAGE_EVENTS, GripperSchedule
from egoman_robot.robots.registry import DEFAULT_ROBOT
from egoman_robot.sim.interface import CONTROLLERS
from egoman_robot.sim.task_names import TASK_NAMES

SAMPLING, GRIPPER, IK, TIMING = SamplingConfig(), GripperSchedule(), IKConfig(), TimingConfig()  # the defaults
SAMPLE_CHOICES = ("best", "first", "medoid", "all")  # or a sample index
DEFAULT_SAMPLE = ExportSettings.selection  # retarget plans what export would: about one sample, not K


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_argument_group("prediction")
    src.add_argument("--prediction", type=Path, help="official EgoMAN prediction pickle (*_result.pkl or a batch file)")
    src.add_argument("--example", type=INDEX, default=None,
                     help="record index in a batch file (default: 0, or the one matching --intent)")
    src.add_argument("--intent", help="intent text; without --prediction, the built-in predictor runs on the scene of the task "
                                      "this intent names (or --task), or --source scripted demonstrates it")
    src.add_argument("--source", default="model", choices=["model", "scripted"],
                     help="without --prediction: the EgoMAN predictor (default) or a scripted demonstration")
    src.add_argument("--checkpoint", type=Path,
                     help="predictor checkpoint (default: the shipped assets/checkpoints/egoman_small.pt)")
    src.add_argument("--samples", type=SAMPLES, default=SAMPLING.samples,
                     help=f"K trajectories predicted / demonstrated, {SAMPLES} (default {SAMPLING.samples})")
    src.add_argument("--flow-steps", type=FLOW_STEPS, default=SAMPLING.flow_steps,
                     help=f"steps of the predictor's flow, {FLOW_STEPS} (default {SAMPLING.flow_steps})")
    add_solver_option(src, SAMPLING.solver)
    src.add_argument("--seed", type=SEED, default=0, help=f"scene seed; also seeds sampling and IK starts ({SEED})")
    rob = p.add_argument_group("robot and frames")
    rob.add_argument("--robot", default=None,
                     help=f"robot spec name or YAML path (see `egoman-robot robots`; default {DEFAULT_ROBOT})")
    rob.add_argument("--task", choices=TASK_NAMES, metavar="TASK",
                     help="plan for a simulated task's scene (see `egoman-robot tasks`): its ego camera is the "
                          "calibration, its grasp site the anchor, its scripted demonstration the default prediction")
    rob.add_argument("--calib", default=None, help=f"calibration preset or YAML file (default {DEFAULT_CALIBRATION}; a task "
                                                  "scene brings its own)")
    rob.add_argument("--hand", choices=["left", "right", "both"], help="acting hand (default: from the intent text, else right)")
    ret = p.add_argument_group("retargeting")
    ret.add_argument("--mode", default=None, choices=EPISODE_MODES,
                     help="default: snap in a task scene (the predicted CONTACT picks the nearest known grasp site, "
                          "which anchors the plan), depth with --depth (the robot's depth image corrects the "
                          "predicted CONTACT), rigid otherwise")
    ret.add_argument("--anchor",
                     help="anchored mode: X,Y,Z target in the robot base frame (metres) for the acting hand's CONTACT")
    ret.add_argument("--depth", type=Path,
                     help="depth mode without a scene: the robot camera's depth image at the prediction's time (.npy of "
                          "(H, W) floats, metres, 0 = no return; the upright image of the --calib camera)")
    ret.add_argument("--intrinsics", type=Path,
                     help="--depth's pinhole intrinsics: JSON {fx, fy, cx, cy, width, height} (pixels; default: a "
                          "90 deg vertical field of view, the simulated ego camera's, centred)")
    ret.add_argument("--fit-workspace", action="store_true",
                     help="shift the trajectory into the robot's reachable space if needed")
    ret.add_argument("--close-at", default=GRIPPER.close_at, choices=STAGE_EVENTS, help="stage at which the gripper closes")
    ret.add_argument("--open-at", default=GRIPPER.open_at, choices=STAGE_EVENTS, help="stage at which the gripper opens")
    ret.add_argument("--flip", default=IK.flip, choices=FLIPS, help="gripper turned 180 deg about its axis")
    tim = p.add_argument_group("planning")
    tim.add_argument("--sample", default=DEFAULT_SAMPLE, type=_sample_choice,
                     help="first | best | medoid | all | N (default first: the samples medoid first, stop at the "
                          "first clean plan, as export does; best: plan all K, keep the most feasible)")
    tim.add_argument("--timing", default=TIMING.mode, choices=TIMING_MODES,
                     help="TOPPRA time-optimal, or human pace slowed only where needed")
    tim.add_argument("--torque-limits", action="store_true", help="add Pinocchio RNEA torque limits to TOPPRA")
    tim.add_argument("--rate", type=RATE_HZ, default=IK.rate_hz,
                     help=f"control rate in Hz, {RATE_HZ} (default {IK.rate_hz:g})")
    out = p.add_argument_group("output")
    out.add_argument("--out", type=Path, default=Path("out/plan"), help="plan file (.npz); with --sample all, a prefix")
    out.add_argument("--rerun", type=Path, help="write a rerun recording (.rrd) of the best plan")
    out.add_argument("--no-rollout", action="store_true", help="in a task scene: plan only, do not execute the plan")
    out.add_argument("--controller", default=RolloutConfig.controller, choices=CONTROLLERS,
                     help="how the rollout follows the plan: stiff joint servos (default) or compliant ones")
    out.add_argument("--video", type=Path, help="rollout video (default: the plan path with .mp4)")


def _sample_choice(text: str) -> str:
    """--sample: best | first | medoid | all | a sample index."""
    if text in SAMPLE_CHOICES or text.isdigit():
        return text
    raise argparse.ArgumentTypeError(f"must be {', '.join(SAMPLE_CHOICES)} or a sample index, not {text!r}")


def anchor_point(text: str | None) -> np.ndarray | None:
    """--anchor X,Y,Z (metres, base frame), or None without one."""
    if text is None:
        return None
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        raise EgomanError(f"--anchor must be X,Y,Z in metres, not {text!r}") from None
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise EgomanError(f"--anchor must be three finite numbers X,Y,Z, not {text!r}")
    return values


def uses_scene(args: argparse.Namespace) -> bool:
    """A task scene is built for --task, and for --intent alone unless a calibration-only
    scripted demonstration was asked for (--source scripted without --task)."""
    if args.task:
        return True
    return args.prediction is None and args.source == "model"


def rolls_out(args: argparse.Namespace) -> bool:
    return uses_scene(args) and not args.no_rollout


def plan_path(args: argparse.Namespace, sample: int) -> Path:
    return args.out.with_name(f"{args.out.stem}_s{sample}.npz") if args.sample == "all" else args.out.with_suffix(".npz")


def ego_image_path(args: argparse.Namespace) -> Path:
    return args.out.with_name(f"{args.out.stem}_ego.png")


def video_path(args: argparse.Namespace) -> Path:
    return args.video or args.out.with_suffix(".mp4")


def rollout_recording_path(rerun: Path) -> Path:
    return rerun.with_name(f"{rerun.stem}_rollout.rrd")


def _check_depth(args: argparse.Namespace, scene: bool) -> None:
    """--depth and --intrinsics: their combinations, and the files read and checked."""
    if args.depth is None:
        raise EgomanError("--intrinsics describes the --depth image: give --depth D.npy")
    if scene:
        raise EgomanError("--depth and a task scene exclude each other: the scene renders its own depth")
    if args.mode not in (None, "depth"):
        raise EgomanError(f"--depth corrects the contact in depth mode, not {args.mode}: leave out --mode or --depth")
    if args.anchor:
        raise EgomanError("--anchor and --depth exclude each other: the depth image places the contact")
    depth_inputs(args)


def depth_inputs(args: argparse.Namespace) -> tuple[np.ndarray, Pinhole | None]:
    """The --depth image (H, W) metres and the --intrinsics pinhole (None: the default for its size), read with
    the bounded readers and checked against each other."""
    depth = read_depth(args.depth)
    camera = read_pinhole(args.intrinsics) if args.intrinsics is not None else None
    check_depth(depth, camera)
    return depth, camera


def check(args: argparse.Namespace) -> None:
    """Option combinations that exclude each other, --anchor's value, and every output writable
    and none an input."""
    scene = uses_scene(args)
    if args.mode == "snap" and not scene:
        raise EgomanError("--mode snap needs a scene's grasp sites: give --task (or --intent alone)")
    if args.depth is not None or args.intrinsics is not None:
        _check_depth(args, scene)
    elif args.mode == "depth" and not scene:
        raise EgomanError("--mode depth needs a depth image: give --depth D.npy (or --task)")
    if scene and args.anchor:
        raise EgomanError("--anchor and a task scene exclude each other: the scene's grasp site is the anchor")
    if scene and args.calib:
        raise EgomanError("--calib and a task scene exclude each other: the scene's ego camera is the calibration")
    if not scene and args.prediction is None and not args.intent:
        raise EgomanError("give --prediction FILE, --intent TEXT or --task T")
    if not scene and args.mode == "anchored" and args.anchor is None:
        raise EgomanError("--mode anchored needs --anchor X,Y,Z (or --task)")
    anchor_point(args.anchor)
    if args.video and not rolls_out(args):
        raise EgomanError("--video is the video of a task scene's rollout: give --task (without --no-rollout)")
    outputs: dict[str, tuple[Path, PathKind]] = {"--out": (plan_path(args, 0), "file")}
    if scene:
        outputs["--out's ego image"] = (ego_image_path(args), "file")
    if args.rerun:
        outputs["--rerun"] = (require_suffix(args.rerun, ".rrd", "--rerun", "a .rrd"), "file")
        if rolls_out(args):
            outputs["--rerun's rollout recording"] = (rollout_recording_path(args.rerun), "file")
    if rolls_out(args):
        outputs["--video"] = (require_suffix(video_path(args), ".mp4", "--video", "an .mp4"), "file")
    inputs = {"--prediction": args.prediction, "--checkpoint": args.checkpoint, "--depth": args.depth,
              "--intrinsics": args.intrinsics}
    for flag, value in (("--calib", args.calib), ("--robot", args.robot)):
        if value and Path(value).suffix in (".yaml", ".yml"):
            inputs[flag] = Path(value)
    check_paths(outputs, inputs)
