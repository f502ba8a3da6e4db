"""`egoman-robot predict`: run the EgoMAN predictor, write predictions in the official layout.

Its options and their checks: cli/options/predict.py."""

from __future__ import annotations

import argparse
import pickle
import time

import numpy as np
import torch
from PIL import Image

from egoman_robot.cli.options.predict import intrinsics_name
from egoman_robot.egoman.readers import read_past_motion, read_predictions
from egoman_robot.errors import EgomanError
from egoman_robot.file_limits import read_rgb
from egoman_robot.output_paths import StagedOutputs
from egoman_robot.predictor.predict import Predictor, PredictorInput, with_hand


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


def run(args: argparse.Namespace) -> int:
    torch.set_num_threads(max(1, args.threads))
    t0 = time.perf_counter()
    query = _scene_input(args) if args.task else _file_input(args)
    t1 = time.perf_counter()
    predictor = Predictor.load(args.checkpoint)
    t2 = time.perf_counter()
    records = predictor.records([query], args.samples, args.flow_steps, args.seed, args.variant, args.solver)
    t3 = time.perf_counter()
    with StagedOutputs() as staged:  # the pickle and the files beside it appear together
        if args.task:  # the scene's ego image beside the pickle, as official result files have it
            image_path = args.out.with_name(query.image_name)
            Image.fromarray(query.image).save(staged.path(image_path), format="PNG")
            for r in records:
                r["image"] = image_path.name
        if args.intrinsics:
            staged.path(args.out.parent / intrinsics_name(args)).write_bytes(args.intrinsics.read_bytes())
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
          f"({args.samples} x {args.flow_steps} {args.solver} flow steps), write {t4 - t3:.2f} s")
    print(f"wrote {args.out}" + (f" and {args.out.with_name(query.image_name)}" if args.task else ""))
    return 0
