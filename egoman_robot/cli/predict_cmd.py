"""`egoman-robot predict`: run the EgoMAN predictor, write predictions in the official layout."""

from __future__ import annotations

import argparse
import pickle
import time
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from egoman_robot.atomic_write import atomic_write
from egoman_robot.egoman.readers import read_past_motion, read_predictions
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.model import VARIANTS
from egoman_robot.predictor.predict import Predictor, PredictorInput, with_hand
from egoman_robot.predictor.sampling import SamplingConfig

SAMPLING = SamplingConfig()  # the defaults


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--intent", required=True, help='e.g. "open cabinet" (the hand is taken from the task or appended: right)')
    scene = p.add_argument_group("input from a simulated scene")
    scene.add_argument("--task", help="built-in task whose scene gives the ego image and past motion (see `egoman-robot tasks`)")
    scene.add_argument("--seed", type=int, default=0, help="scene seed (also seeds the sampling noise)")
    files = p.add_argument_group("input from files")
    files.add_argument("--image", type=Path, help="upright egocentric RGB image at t0")
    files.add_argument("--past-motion", type=Path, help="official +past_motion.npy (5, 2, 7); without it the past is zeros")
    files.add_argument("--intrinsics", type=Path, help="official +cam_intri.json, copied beside --out for the reader")
    files.add_argument("--image-feature", type=Path,
                       help="a precomputed image vector (.npy, e.g. DINOv3) for a model trained with --image-features")
    p.add_argument("--hand", choices=["left", "right", "both"], help="acting hand if the intent names none")
    p.add_argument("--samples", type=int, default=SAMPLING.samples, help=f"K trajectories (default {SAMPLING.samples})")
    p.add_argument("--flow-steps", type=int, default=SAMPLING.flow_steps,
                   help=f"Euler steps of the flow (default {SAMPLING.flow_steps}, as the paper)")
    p.add_argument("--variant", default="full", choices=VARIANTS, help="full model, FM-base (no waypoints) or static")
    p.add_argument("--checkpoint", type=Path, help="predictor.pt (default: the shipped assets/checkpoints/egoman_small.pt)")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--out", type=Path, default=Path("out/prediction_result.pkl"), help="output pickle")


def _file_input(args: argparse.Namespace) -> PredictorInput:
    try:
        with Image.open(args.image) as im:
            rgb = np.asarray(im.convert("RGB"))
    except (OSError, ValueError) as e:
        raise EgomanError(f"cannot read image {args.image}: {e}") from None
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


def write_records_atomic(records: list[dict], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as fh:
        pickle.dump(records, fh, protocol=4)


def run(args: argparse.Namespace) -> int:
    torch.set_num_threads(max(1, args.threads))
    if bool(args.task) == bool(args.image):
        raise EgomanError("give either --task (a simulated scene) or --image (with --past-motion)")
    t0 = time.perf_counter()
    query = _scene_input(args) if args.task else _file_input(args)
    t1 = time.perf_counter()
    predictor = Predictor.load(args.checkpoint)
    t2 = time.perf_counter()
    records = predictor.records([query], args.samples, args.flow_steps, args.seed, args.variant)
    t3 = time.perf_counter()
    if args.task:  # the scene's ego image beside the pickle, as official result files have it
        image_path = args.out.with_name(query.image_name)
        image_path.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(query.image).save(image_path)
        for r in records:
            r["image"] = image_path.name
    if args.intrinsics:
        (args.out.parent / f"{Path(query.image_name).stem}+cam_intri.json").write_bytes(args.intrinsics.read_bytes())
    write_records_atomic(records, args.out)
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
