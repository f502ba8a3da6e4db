"""`egoman-robot predict`'s options, and the refusals of their combinations and of the paths."""

from __future__ import annotations

import argparse
from pathlib import Path

from egoman_robot.cli.args import FLOW_STEPS, SAMPLES, SEED, THREADS, add_solver_option
from egoman_robot.compose.config import scene_image_name
from egoman_robot.egoman.camera import read_intrinsics
from egoman_robot.errors import EgomanError
from egoman_robot.output_paths import PathKind, check_paths
from egoman_robot.predictor.config import VARIANTS
from egoman_robot.predictor.sampling import OFFICIAL_FLOW_STEPS, SamplingConfig
from egoman_robot.sim.task_names import TASK_NAMES

SAMPLING = SamplingConfig()  # the defaults


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--intent", required=True, help='e.g. "open cabinet" (the hand is taken from the task or appended: right)')
    scene = p.add_argument_group("input from a simulated scene")
    scene.add_argument("--task", choices=TASK_NAMES, metavar="TASK",
                       help="built-in task whose scene gives the ego image and past motion (see `egoman-robot tasks`)")
    scene.add_argument("--seed", type=SEED, default=0, help=f"scene seed (also seeds the sampling noise), {SEED}")
    files = p.add_argument_group("input from files")
    files.add_argument("--image", type=Path, help="upright egocentric RGB image at t0")
    files.add_argument("--past-motion", type=Path, help="official +past_motion.npy (5, 2, 7); without it the past is zeros")
    files.add_argument("--intrinsics", type=Path, help="official +cam_intri.json, copied beside --out for the reader")
    files.add_argument("--image-feature", type=Path,
                       help="a precomputed image vector (.npy, e.g. DINOv3) for a model trained with --image-features")
    p.add_argument("--hand", choices=["left", "right", "both"], help="acting hand if the intent names none")
    p.add_argument("--samples", type=SAMPLES, default=SAMPLING.samples,
                   help=f"K trajectories, {SAMPLES} (default {SAMPLING.samples})")
    p.add_argument("--flow-steps", type=FLOW_STEPS, default=SAMPLING.flow_steps,
                   help=f"steps of the flow, {FLOW_STEPS} (default {SAMPLING.flow_steps}; the paper: {OFFICIAL_FLOW_STEPS})")
    add_solver_option(p, SAMPLING.solver)
    p.add_argument("--variant", default="full", choices=VARIANTS, help="full model, FM-base (no waypoints) or static")
    p.add_argument("--checkpoint", type=Path, help="predictor.pt (default: the shipped assets/checkpoints/egoman_small.pt)")
    p.add_argument("--threads", type=THREADS, default=1, help=f"torch CPU threads, {THREADS} (default 1)")
    p.add_argument("--out", type=Path, default=Path("out/prediction_result.pkl"), help="output pickle")


def check(args: argparse.Namespace) -> None:
    """One input (a scene or an image), --out writable and none of the inputs, before the model
    is loaded; a bad intrinsics file is refused now, not after the prediction."""
    if bool(args.task) == bool(args.image):
        raise EgomanError("give either --task (a simulated scene) or --image (with --past-motion)")
    if args.out.suffix not in (".pkl", ".pickle"):
        raise EgomanError(f"--out must name a .pkl file, not {args.out}")
    outputs: dict[str, tuple[Path, PathKind]] = {"--out": (args.out, "file")}
    if args.task:
        outputs["--out's ego image"] = (args.out.with_name(scene_image_name(args.task, args.seed)), "file")
    if args.intrinsics:
        read_intrinsics(args.intrinsics)
        outputs["--out's intrinsics"] = (args.out.parent / intrinsics_name(args), "file")
    check_paths(outputs, {"--image": args.image, "--past-motion": args.past_motion, "--intrinsics": args.intrinsics,
                          "--image-feature": args.image_feature, "--checkpoint": args.checkpoint})


def intrinsics_name(args: argparse.Namespace) -> str:
    image = scene_image_name(args.task, args.seed) if args.task else args.image.name
    return f"{Path(image).stem}+cam_intri.json"
