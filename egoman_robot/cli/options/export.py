"""`egoman-robot export`'s options, and the refusals of their values and of the output folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from egoman_robot.cli.args import (
    ATTEMPTS,
    EPISODES,
    FLOW_STEPS,
    FPS,
    INTERVAL_S,
    NO_CAMERAS,
    SAMPLES,
    SEED,
    TARGET_NOISE_RAD,
    TIMEOUT_S,
    WORKERS,
    add_solver_option,
    camera_list,
    image_size,
)
from egoman_robot.compose.config import EPISODE_MODES
from egoman_robot.errors import EgomanError
from egoman_robot.export.settings import SELECTIONS, SOURCES, ExportSettings, RunConfig
from egoman_robot.output_paths import check_paths
from egoman_robot.sim.interface import CAMERAS, CONTROLLERS, ROBOT_MESHES
from egoman_robot.sim.task_names import TASK_NAMES

SETTINGS = ExportSettings(task="")  # the defaults


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--task", required=True, choices=TASK_NAMES, metavar="TASK",
                   help="simulated task (see `egoman-robot tasks`); the kitchen cycles its objects")
    p.add_argument("--episodes", type=EPISODES, required=True, help=f"successful episodes the dataset should hold, {EPISODES}")
    p.add_argument("--out", type=Path, required=True, help="dataset folder (must not exist, unless --resume)")
    p.add_argument("--resume", action="store_true", help="continue the export in --out (same settings) up to --episodes")
    p.add_argument("--seed", type=SEED, default=SETTINGS.first_seed,
                   help=f"first scene seed: attempt i uses seed + i, {SEED} (default {SETTINGS.first_seed})")
    p.add_argument("--samples", type=SAMPLES, default=SETTINGS.samples,
                   help=f"K trajectories predicted per scene, {SAMPLES} (default {SETTINGS.samples})")
    src = p.add_argument_group("prediction")
    src.add_argument("--source", default=SETTINGS.source, choices=SOURCES,
                     help="model: the built-in predictor (default); scripted: scripted demonstrations; "
                          "file: official EgoMAN predictions (--predictions)")
    src.add_argument("--predictions", type=Path, help="official prediction pickle; attempt i uses record i mod count")
    src.add_argument("--checkpoint", type=Path, help="predictor checkpoint (default: the shipped one)")
    src.add_argument("--flow-steps", type=FLOW_STEPS, default=SETTINGS.flow_steps,
                     help=f"steps of the predictor's flow, {FLOW_STEPS} (default {SETTINGS.flow_steps})")
    add_solver_option(src, SETTINGS.solver)
    src.add_argument("--mode", default=SETTINGS.mode, choices=EPISODE_MODES, help=f"retargeting mode (default {SETTINGS.mode})")
    src.add_argument("--selection", default=SETTINGS.selection, choices=SELECTIONS,
                     help="sample executed: the first clean plan, medoid first (default; fast), or the best of all K")
    rec = p.add_argument_group("recording")
    rec.add_argument("--fps", type=FPS, default=SETTINGS.fps,
                     help=f"dataset frame rate, {FPS} dividing the control rate (default {SETTINGS.fps})")
    rec.add_argument("--cameras", default=",".join(SETTINGS.cameras),
                     help=f"comma-separated cameras recorded as videos, or {NO_CAMERAS!r} (low-dimensional data only: "
                          "state, object state, force)")
    rec.add_argument("--image-size", default="x".join(map(str, SETTINGS.image_size)),
                     help="HxW of the videos (default %(default)s)")
    rec.add_argument("--target-noise", type=TARGET_NOISE_RAD, default=SETTINGS.target_noise_rad, metavar="RAD",
                     help=f"std of slowly varying offsets on the executed joint targets on the way to the grasp, "
                          f"{TARGET_NOISE_RAD}; the actions recorded stay the plan's, so the data shows the way back "
                          f"to the path (default %(default)g: none)")
    rec.add_argument("--robot-meshes", default=SETTINGS.robot_meshes, choices=ROBOT_MESHES,
                     help="how cameras draw the robot: detailed meshes, or its collision meshes (about 5x faster)")
    src.add_argument("--controller", default=SETTINGS.controller, choices=CONTROLLERS,
                     help="how the robot follows the plan: compliant (default: tracks in free space, yields on "
                          "contact, force-guarded) or the stiff servos")
    keep = p.add_argument_group("what is kept")
    keep.add_argument("--max-contact-n", default=limit_text(SETTINGS.max_contact_n), metavar="N",
                      help="reject an episode that met the task's rule but whose peak robot contact force exceeded N newtons "
                           "(recorded as 'too forceful'; default %(default)s; off: no limit)")
    run = p.add_argument_group("workers")
    run.add_argument("--workers", type=WORKERS, default=None,
                     help=f"Ray worker processes, {WORKERS} (default 1, or with --ray-address all the cluster's CPUs; "
                          "0: no Ray, in this process)")
    run.add_argument("--ray-address", help="join this Ray cluster (e.g. auto or HOST:6379) instead of a local instance")
    run.add_argument("--episode-timeout", type=TIMEOUT_S, default=RunConfig.episode_timeout_s,
                     help=f"seconds before a hung episode's worker is killed, {TIMEOUT_S} (default %(default)g)")
    run.add_argument("--max-attempts", type=ATTEMPTS,
                     help=f"give up after this many attempts in all, {ATTEMPTS} (default 3 x episodes + 10)")
    run.add_argument("--commit-every", type=INTERVAL_S, default=RunConfig.commit_every_s,
                     help=f"seconds between commits to disk, {INTERVAL_S} (default %(default)g; 0: after every "
                          "successful episode)")


def limit_text(limit: float | None) -> str:
    """A contact force limit as --max-contact-n writes it."""
    return "off" if limit is None else f"{limit:g}"


def contact_limit(text: str) -> float | None:
    """--max-contact-n: a positive number of newtons, or 'off' (no limit)."""
    if text.strip().lower() == "off":
        return None
    try:
        limit = float(text)
    except ValueError:
        limit = float("nan")
    if not limit > 0 or limit == float("inf"):
        raise EgomanError(f"--max-contact-n must be a positive number of newtons or 'off', not {text!r}")
    return limit


def settings_from(args: argparse.Namespace) -> ExportSettings:
    cameras = camera_list(args.cameras)
    if any(c not in CAMERAS for c in cameras):
        raise EgomanError(f"--cameras must list some of {', '.join(CAMERAS)}, or be {NO_CAMERAS!r}, not {args.cameras!r}")
    if args.source == "file":
        if args.predictions is None:
            raise EgomanError("--source file needs --predictions FILE")
        if not args.predictions.is_file():
            raise EgomanError(f"--predictions {args.predictions}: no such file")
    if args.checkpoint is not None and not args.checkpoint.is_file():
        raise EgomanError(f"--checkpoint {args.checkpoint}: no such file")
    return ExportSettings(
        task=args.task, first_seed=args.seed, source=args.source,
        predictions=str(args.predictions.resolve()) if args.predictions else None,
        checkpoint=str(args.checkpoint.resolve()) if args.checkpoint else None, samples=args.samples,
        flow_steps=args.flow_steps, solver=args.solver, mode=args.mode, selection=args.selection, fps=args.fps, cameras=cameras,
        image_size=image_size(args.image_size, "--image-size", (1024, 1024)), robot_meshes=args.robot_meshes,
        controller=args.controller, target_noise_rad=args.target_noise,
        max_contact_n=contact_limit(args.max_contact_n))


def run_config(args: argparse.Namespace) -> RunConfig:
    return RunConfig(episodes=args.episodes, workers=args.workers, ray_address=args.ray_address,
                     episode_timeout_s=args.episode_timeout, max_attempts=args.max_attempts,
                     commit_every_s=args.commit_every)


def check(args: argparse.Namespace) -> None:
    """The settings, how the run goes, and --out a new folder (or the export --resume continues)
    that is no input."""
    settings_from(args)
    run_config(args)
    if args.out.exists() and not args.resume:
        raise EgomanError(f"{args.out} exists: --resume continues that export; or choose another --out")
    check_paths({"--out": (args.out, "folder")}, {"--predictions": args.predictions, "--checkpoint": args.checkpoint})
