"""`egoman-robot retarget`: EgoMAN prediction -> timed, limit-respecting robot plan file(s).

Its options and their checks: cli/options/retarget.py."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from PIL import Image

from egoman_robot.cli.options.retarget import (
    anchor_point,
    depth_inputs,
    ego_image_path,
    plan_path,
    rollout_recording_path,
    uses_scene,
    video_path,
)
from egoman_robot.cli.options.rollout import VIDEO_SIZE
from egoman_robot.cli.simulation import simulate
from egoman_robot.compose.config import EpisodeMode
from egoman_robot.compose.depth_anchoring import depth_retarget_config
from egoman_robot.compose.episodes import EpisodeConfig, plan_for_task
from egoman_robot.compose.planning import PlanningConfig, plan_prediction
from egoman_robot.egoman.camera import Pinhole
from egoman_robot.egoman.readers import read_predictions
from egoman_robot.egoman.types import Prediction
from egoman_robot.errors import EgomanError
from egoman_robot.ik.config import IKConfig
from egoman_robot.output_paths import StagedOutputs
from egoman_robot.perception.depth_image import DepthImage
from egoman_robot.plan.config import TimingConfig
from egoman_robot.plan.plan_file import Plan, write_plan
from egoman_robot.predictor.sampling import SamplingConfig
from egoman_robot.retarget.calibration import DEFAULT_CALIBRATION, load_calibration
from egoman_robot.retarget.gripper import GripperSchedule
from egoman_robot.retarget.retarget import Anchor, RetargetConfig, resolve_acting_hands
from egoman_robot.robots.model import build_robot_model
from egoman_robot.robots.registry import DEFAULT_ROBOT, load_robot
from egoman_robot.scripted.human_demo import scripted_prediction
from egoman_robot.sim.interface import SimTask
from egoman_robot.sim.scene import EGO_FOVY_DEG
from egoman_robot.viz.rerun_log import write_recording

EGO_IMAGE_SIZE = 448  # px, the square ego image saved beside a task plan


def _load_prediction(args: argparse.Namespace, calibration):
    if args.prediction is None:
        return scripted_prediction(args.intent, calibration, samples=args.samples, seed=args.seed)
    predictions = read_predictions(args.prediction)
    if args.example is not None:
        if not 0 <= args.example < len(predictions):
            raise EgomanError(f"--example {args.example} out of range: {args.prediction} holds {len(predictions)} prediction(s)")
        return predictions[args.example]
    if args.intent:
        matches = [p for p in predictions if args.intent.lower() in p.intent.lower()]
        if not matches:
            raise EgomanError(f"no prediction in {args.prediction} has an intent containing {args.intent!r}")
        return matches[0]
    return predictions[0]


def _predict_in_scene(args: argparse.Namespace, task: SimTask, intent: str, staged: StagedOutputs) -> Prediction:
    """The built-in predictor on the scene's ego image and the person's past motion."""
    import torch

    from egoman_robot.compose.scene_prediction import predict_in_scene
    from egoman_robot.predictor.predict import Predictor

    torch.set_num_threads(1)  # the small model is fastest on one thread here (two threads: many times slower)
    predictor = Predictor.load(args.checkpoint)
    sampling = SamplingConfig(args.samples, args.flow_steps, args.solver)
    made = predict_in_scene(predictor, task, args.seed, intent, sampling)
    print(f"predicted '{made.query.intent}' with {predictor.source}: K={args.samples}, "
          f"{args.flow_steps} {args.solver} flow steps, {made.seconds:.2f} s", file=sys.stderr)
    return _with_ego_image(made.prediction, made.query.image, task.ego_fovy_deg, staged.path(ego_image_path(args)))


def _plan_for_task(args: argparse.Namespace, ik: IKConfig, staged: StagedOutputs):
    """A task scene supplies calibration, grasp sites, gripper schedule and the prediction's inputs."""
    from egoman_robot.compose.scene_prediction import scene_for_intent

    try:
        # The built-in predictor sees the scene as the person would (no robot in the ego view).
        task = scene_for_intent(args.intent, args.task, person_view=args.prediction is None and args.source == "model")
    except EgomanError as exc:
        if args.task:
            raise
        raise EgomanError(f"{exc} with --task") from None
    name = task.info.name
    if args.robot not in (None, task.info.robot):
        raise EgomanError(f"task {name} runs robot {task.info.robot!r}, not {args.robot!r}")
    intent = args.intent or task.info.intents[0]
    mode: EpisodeMode = args.mode or ("snap" if args.prediction is None and args.source == "model" else "anchored")
    config = EpisodeConfig(mode=mode, samples=args.samples, selection=args.sample,
                           planning=PlanningConfig(ik=ik, timing=TimingConfig(mode=args.timing),
                                                   torque_limits=args.torque_limits))
    if args.prediction:
        prediction = _load_prediction(args, None)
    elif args.source == "model":
        prediction = _predict_in_scene(args, task, intent, staged)
    else:
        print(f"--source scripted: using the scripted demonstration of {name} (seed {args.seed})", file=sys.stderr)
        prediction = None
    prediction, ranked = plan_for_task(task, args.seed, config, prediction)
    calibration = task.ego_calibration()
    if prediction.image_path is None:  # the scene's ego view, for the recording's projected trajectories
        prediction = _with_ego_image(prediction, task.render("ego", EGO_IMAGE_SIZE, EGO_IMAGE_SIZE), task.ego_fovy_deg,
                                     staged.path(ego_image_path(args)))
    for planned in ranked:
        planned.plan.header["task"] = {"name": name, "seed": args.seed}
    return task, prediction, ranked, calibration, load_robot(task.info.robot)


def _failure_runs(failures: list[dict]) -> list[str]:
    """Group consecutive failing steps with the same arm and reason: 'steps 40-62 arm: joint limit'."""
    runs: list[list] = []
    for f in failures:
        if runs and runs[-1][2] == f["arm"] and runs[-1][3] == f["reason"] and f["step"] <= runs[-1][1] + 1:
            runs[-1][1] = f["step"]
        else:
            runs.append([f["step"], f["step"], f["arm"], f["reason"]])
    return [f"steps {a}-{b} {arm}: {reason}" if a != b else f"step {a} {arm}: {reason}" for a, b, arm, reason in runs]


def _progress(done: int, total: int, planned) -> None:
    print(f"  [{done}/{total}] sample {planned.sample}: score {planned.score:.2f}, "
          f"{sum(planned.stage_seconds.values()):.2f} s", file=sys.stderr, flush=True)


def print_summary(path: Path, planned, rank: int, total: int) -> None:
    f = planned.plan.feasibility
    h = planned.plan.header
    print(f"plan {path}  sample {planned.sample} (rank {rank}/{total}, score {planned.score:.2f})  "
          f"robot {h['robot']}  mode {h['retarget_mode']}  timing {h['timing_mode']}")
    print(f"  duration {f['duration_s']:.2f} s (motion {f['motion_duration_s']:.2f} s = {f['slowdown']:.2f}x the human "
          f"{f['human_duration_s']:.2f} s)  peaks of limits: vel {f['peak_velocity_fraction']:.2f} "
          f"acc {f['peak_acceleration_fraction']:.2f} jerk {f['peak_jerk_fraction']:.2f}  "
          f"joint margin {f['min_joint_limit_margin_rad']:.3f} rad  collision samples {f['collision_samples']}")
    print(f"  IK: {100 * f['ik_within_tolerance_fraction']:.0f}% of steps within 1 cm / 5 deg; "
          f"mean {1000 * f['ik_position_error_mean_m']:.1f} mm / {f['ik_rotation_error_mean_deg']:.1f} deg, "
          f"max {1000 * f['ik_position_error_max_m']:.1f} mm / {f['ik_rotation_error_max_deg']:.1f} deg; "
          f"{f['ik_failing_steps']} infeasible step(s); workspace {100 * h['workspace']['inside_fraction']:.0f}% inside")
    runs = _failure_runs(h["failures"])
    for line in runs[:6]:
        print(f"    infeasible: {line}")
    if len(runs) > 6:
        print(f"    ... {len(runs) - 6} more runs (all listed in the plan file header)")


def _with_ego_image(prediction, rgb, fovy_deg: float, path: Path):
    """Save the scene's ego image (the upright image EgoMAN sees) and attach it with its pinhole model."""
    Image.fromarray(rgb).save(path, format="PNG")
    height, width = rgb.shape[:2]
    return dataclasses.replace(prediction, image_path=path, intrinsics=Pinhole.from_fovy(fovy_deg, width, height))


def _roll_out(args: argparse.Namespace, task: SimTask, plan: Plan, staged: StagedOutputs) -> tuple[bool, dict]:
    """Execute the plan in the scene it was made for; video of the front camera, rerun of all three."""
    cameras = tuple(dict.fromkeys(("front",) + (tuple(task.camera_names) if args.rerun else ())))
    rrd = rollout_recording_path(args.rerun) if args.rerun else None
    result, stages = simulate(task, plan, args.seed, cameras, VIDEO_SIZE, video_path(args), "front", rrd,
                              staged, args.controller)
    return result.success, stages


def _plan_without_scene(args: argparse.Namespace, ik: IKConfig):
    """A prediction file (or the calibration-only scripted demonstration) in a calibration."""
    t0 = time.perf_counter()
    robot = load_robot(args.robot or DEFAULT_ROBOT)
    calibration = load_calibration(args.calib or DEFAULT_CALIBRATION)
    prediction = _load_prediction(args, calibration)
    read_s = time.perf_counter() - t0
    anchor = anchor_point(args.anchor)
    mode = args.mode or ("depth" if args.depth is not None else "rigid")
    hands = resolve_acting_hands(prediction, args.hand)
    depth = None
    if mode == "depth":  # the robot's depth image places the contact (options.retarget.check: --depth given)
        retarget, depth = _depth_retarget(args, prediction, robot, calibration)
    else:
        retarget = RetargetConfig(mode=mode, anchors={hands[0]: Anchor(anchor)} if anchor is not None else {},
                                  fit_workspace=args.fit_workspace, hand=args.hand,
                                  gripper=GripperSchedule(close_at=args.close_at, open_at=args.open_at))
    config = PlanningConfig(retarget=retarget, ik=ik, timing=TimingConfig(mode=args.timing),
                            torque_limits=args.torque_limits)
    if prediction.meta.get("scripted"):
        print("--source scripted: using the built-in scripted demonstration of this intent", file=sys.stderr)
    ranked = plan_prediction(prediction, robot, calibration, config, selection=args.sample, progress=_progress)
    if depth is not None:
        for planned in ranked:
            planned.plan.header["depth"] = depth
    return prediction, ranked, calibration, robot, read_s


def _depth_retarget(args: argparse.Namespace, prediction: Prediction, robot, calibration) -> tuple[RetargetConfig, dict]:
    """depth mode from files: the --depth image (its --intrinsics, else the simulated ego camera's pinhole for
    its size) posed by the calibration corrects the predicted contact; the plan header's record of it."""
    depth, camera = depth_inputs(args)
    height, width = depth.shape
    image = DepthImage(depth, camera or Pinhole.from_fovy(EGO_FOVY_DEG, width, height), calibration.T_base_cam_upright)
    retarget, record = depth_retarget_config(prediction, robot, calibration, image, hand=args.hand, open_at=args.open_at)
    return dataclasses.replace(retarget, fit_workspace=args.fit_workspace), {"camera": str(args.depth), **record}


def _write_plans(args: argparse.Namespace, ranked: list, staged: StagedOutputs) -> list[Path]:
    """The best plan (--sample best/first/N/medoid) or every ranked plan (--sample all), with
    summaries; staged, they appear together when the run ends without an error."""
    kept = ranked[:1] if args.sample in ("best", "first") else ranked
    written = []
    for rank, planned in enumerate(kept, 1):
        path = plan_path(args, planned.sample)
        write_plan(planned.plan, staged.path(path))
        written.append(path)
        print_summary(path, planned, rank, len(ranked))
    return written


def _print_prediction(prediction: Prediction, ranked: list) -> None:
    k = prediction.trajectory.num_samples
    print(f"prediction {prediction.source}: '{prediction.intent}', K={k}, "
          f"{prediction.trajectory.num_steps} steps ({prediction.trajectory.times_s[-1]:.1f} s)", file=sys.stderr)
    for hand, c in ranked[0].plan.header.get("snap", {}).items():
        print(f"snap: the {hand} hand's predicted contact is {100 * c['distance_m']:.1f} cm from {c['site']}'s grasp "
              f"site (nearest of {len(c['distances_m'])})")
    for hand, c in ranked[0].plan.header.get("depth", {}).get("contacts", {}).items():
        seen = "outside the image" if c["pixel"] is None else (
            f"at pixel ({c['pixel'][0]:.0f}, {c['pixel'][1]:.0f}), depth "
            + ("none" if c["depth_m"] is None else f"{c['depth_m']:.3f} m"))
        print(f"depth: the {hand} hand's predicted contact, {seen}: {c['fitted']} fitted to {c['points']} points, "
              f"contact moved {100 * c['shift_m']:.1f} cm")


def _stage_times(read_s: float, prediction: Prediction, ranked: list) -> dict[str, float]:
    stages = {"read": read_s}
    if "predict_s" in prediction.meta:
        stages["predict"] = prediction.meta["predict_s"]
    for planned in ranked:
        for name, seconds in planned.stage_seconds.items():
            stages[name] = stages.get(name, 0.0) + seconds
    return stages


def run(args: argparse.Namespace) -> int:
    t0 = time.perf_counter()
    ik = IKConfig(rate_hz=args.rate, flip=args.flip, seed=args.seed)
    task = None
    with StagedOutputs() as staged:  # nothing appears unless the whole run gets through
        try:
            if uses_scene(args):
                task, prediction, ranked, calibration, robot = _plan_for_task(args, ik, staged)
                read_s = 0.0
            else:
                prediction, ranked, calibration, robot, read_s = _plan_without_scene(args, ik)
            _print_prediction(prediction, ranked)
            written = _write_plans(args, ranked, staged)
            if args.rerun:
                write_recording(staged.path(args.rerun), prediction, ranked[0].plan, build_robot_model(robot),
                                calibration)
                print(f"rerun recording: {args.rerun}")
            stages = _stage_times(read_s, prediction, ranked)
            success = True  # a rollout that fails the task still keeps its plan and video: exit 1
            if task is not None and not args.no_rollout:
                success, times = _roll_out(args, task, ranked[0].plan, staged)
                stages.update(times)
        finally:
            if task is not None:
                task.close()
        staged.commit()
    print("stage times: " + ", ".join(f"{name} {s:.2f} s" for name, s in stages.items())
          + f"; total {time.perf_counter() - t0:.2f} s")
    print(f"wrote {len(written)} plan file(s): {', '.join(str(p) for p in written)}")
    return 0 if success else 1
