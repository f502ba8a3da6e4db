"""`egoman-robot predict`: run the EgoMAN predictor, write predictions in the official layout."""

from __future__ import annotations

import argparse
import pickle
import time
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from egoman_robot.cli.args import FLOW_STEPS, SAMPLES, SEED, THREADS
from egoman_robot.egoman.camera import read_intrinsics
from egoman_robot.egoman.readers import read_past_motion, read_predictions
from egoman_robot.errors import EgomanError
from egoman_robot.file_limits import read_rgb
from egoman_robot.output_paths import PathKind, StagedOutputs, check_paths
from egoman_robot.predictor.model import VARIANTS
from egoman_robot.predictor.predict import Predictor, PredictorInput, with_hand
from egoman_robot.predictor.sampling import SamplingConfig

SAMPLING = SamplingConfig()  # the defaults


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--intent", required=True, help='e.g. "open cabinet" (the hand is taken from the task or appended: right)')
    scene = p.add_argument_group("input from a simulated scene")
    scene.add_argument("--task", help="built-in task whose scene gives the ego image and past motion (see `egoman-robot tasks`)")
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
                   help=f"Euler steps of the flow, {FLOW_STEPS} (default {SAMPLING.flow_steps}, as the paper)")
    p.add_argument("--variant", default="full", choices=VARIANTS, help="full model, FM-base (no waypoints) or static")
    p.add_argument("--checkpoint", type=Path, help="predictor.pt (default: the shipped assets/checkpoints/egoman_small.pt)")
    p.add_argument("--threads", type=THREADS, default=1, help=f"torch CPU threads, {THREADS} (default 1)")
    p.add_argument("--out", type=Path, default=Path("out/prediction_result.pkl"), help="output pickle")


def _file_input(args: argparse.Namespace) -> PredictorInput:
    rgb = read_rgb(args.image)
    past = read_past_motion(args.past_motion) if args.past_motion else None
    feature = None
    if args.image_feature:
        try:
            feature = np.load(args.image_feature, allow_pickle=False).astype(np.float32).reshape(-1)
        except (OSError, ValueError) as e:
            raise EgomanError(f"cannot read image feature {args.image_feature}: {e}") from None
        if not np.all(np.isfinite(feature)):
            raise EgomanError(f"{args.image_feature} contains NaN or inf")
    return PredictorInput(rgb, with_hand(args.intent, args.hand), past, image_name=args.image.name,
                          image_feature=feature)


def _scene_input(args: argparse.Namespace) -> PredictorInput:
    from egoman_robot.compose.scene_prediction import person_view_task, scene_input

    task = person_view_task(args.task)
    try:
        query = scene_input(task, args.seed, args.intent)
    finally:
        task.close()
    return query


def _check_paths(args: argparse.Namespace) -> None:
    """--out writable and none of the inputs, before the model is loaded; a bad intrinsics file
    is refused now, not after the prediction."""
    if args.out.suffix not in (".pkl", ".pickle"):
        raise EgomanError(f"--out must name a .pkl file, not {args.out}")
    from egoman_robot.compose.scene_prediction import scene_image_name

    outputs: dict[str, tuple[Path, PathKind]] = {"--out": (args.out, "file")}
    if args.task:
        outputs["--out's ego image"] = (args.out.with_name(scene_image_name(args.task, args.seed)), "file")
    if args.intrinsics:
        read_intrinsics(args.intrinsics)
        outputs["--out's intrinsics"] = (args.out.parent / _intrinsics_name(args), "file")
    check_paths(outputs, {"--image": args.image, "--past-motion": args.past_motion, "--intrinsics": args.intrinsics,
                          "--image-feature": args.image_feature, "--checkpoint": args.checkpoint})


def _intrinsics_name(args: argparse.Namespace) -> str:
    from egoman_robot.compose.scene_prediction import scene_image_name

    image = scene_image_name(args.task, args.seed) if args.task else args.image.name
    return f"{Path(image).stem}+cam_intri.json"


def run(args: argparse.Namespace) -> int:
    torch.set_num_threads(max(1, args.threads))
    if bool(args.task) == bool(args.image):
        raise EgomanError("give either --task (a simulated scene) or --image (with --past-motion)")
    _check_paths(args)
    t0 = time.perf_counter()
    query = _scene_input(args) if args.task else _file_input(args)
    t1 = time.perf_counter()
    predictor = Predictor.load(args.checkpoint)
    t2 = time.perf_counter()
    records = predictor.records([query], args.samples, args.flow_steps, args.seed, args.variant)
    t3 = time.perf_counter()
    with StagedOutputs() as staged:  # the pickle and the files beside it appear together
        if args.task:  # the scene's ego image beside the pickle, as official result files have it
            image_path = args.out.with_name(query.image_name)
            Image.fromarray(query.image).save(staged.path(image_path), format="PNG")
            for r in records:
                r["image"] = image_path.name
        if args.intrinsics:
            staged.path(args.out.parent / _intrinsics_name(args)).write_bytes(args.intrinsics.read_bytes())
        with open(staged.path(args.out), "wb") as fh:
            pickle.dump(records, fh, protocol=4)
        staged.commit()
    pred = read_predictions(args.out)[0]  # what every consumer will see
    t4 = time.perf_counter()
    wp = pred.waypoints
    hand = 1 if "right" in query.intent else 0
    print(f"prediction '{pred.intent}': K={pred.trajectory.num_samples}, {pred.trajectory.num_steps} steps "
          f"({pred.trajectory.times_s[-1]:.1f} s), variant {args.variant}")
    print(f"  waypoints: contact step {wp['contact'].step}, end step {wp['end'].step}; {('left', 'right')[hand]} wrist "
          f"at contact {np.round(wp['contact'].pos_cam[hand], 3).tolist()} m (camera frame)")
    print(f"time: input {t1 - t0:.2f} s, load {t2 - t1:.2f} s, predict {t3 - t2:.2f} s "
          f"({args.samples} x {args.flow_steps} flow steps), write {t4 - t3:.2f} s")
    print(f"wrote {args.out}" + (f" and {args.out.with_name(query.image_name)}" if args.task else ""))
    return 0
