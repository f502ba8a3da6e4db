"""`egoman-robot train`'s options, and the refusals of their values and of the paths."""

from __future__ import annotations

import argparse
from pathlib import Path

from egoman_robot.cli.args import BATCH_SIZE, LEARNING_RATE, SEED, STEPS, THREADS, TRAIN_IMAGE_SIZE, Ranged
from egoman_robot.errors import EgomanError
from egoman_robot.output_paths import check_paths
from egoman_robot.predictor.config import DEFAULT_LR, DEFAULT_STEPS, STAGES, SmallBackboneConfig, TrainConfig

TRAIN = TrainConfig()  # the defaults


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--records", type=Path, required=True,
                   help="folder with records_train.pkl (and records_val.pkl), e.g. from sim_eval/make_training_records.py")
    p.add_argument("--out", type=Path, required=True, help="run folder: stage checkpoints, loss_log.jsonl, predictor.pt")
    p.add_argument("--stages", default=",".join(STAGES), help=f"comma-separated, in order (default {','.join(STAGES)})")
    p.add_argument("--steps", default="", help="per-stage steps, e.g. reason=1500,motion=3000 (defaults: "
                   + ",".join(f"{k}={v}" for k, v in DEFAULT_STEPS.items()) + ")")
    p.add_argument("--lr", default="", help="per-stage learning rates, e.g. reason=1e-3 (defaults: "
                   + ",".join(f"{k}={v:g}" for k, v in DEFAULT_LR.items()) + ")")
    p.add_argument("--batch-size", type=BATCH_SIZE, default=TRAIN.batch_size, help=f"{BATCH_SIZE} (default %(default)s)")
    p.add_argument("--image-size", type=TRAIN_IMAGE_SIZE, default=SmallBackboneConfig.image_size,
                   help=f"square image size the CNN sees, {TRAIN_IMAGE_SIZE} (default %(default)s px)")
    p.add_argument("--image-features", type=Path,
                   help="precomputed image vectors instead of the CNN: a pickle {image: vector}, e.g. the official "
                        "egoman_dinov3_features.pkl (read without running code)")
    p.add_argument("--qwen", type=Path, help="a local Qwen2.5-VL / Qwen3-VL folder as the reasoning backbone (full size)")
    p.add_argument("--motion", default="small", choices=["small", "paper"],
                   help="motion expert size: small (128 wide, 2+2 layers) or the paper's (768 wide, 6+6)")
    p.add_argument("--seed", type=SEED, default=TRAIN.seed, help=f"{SEED} (default %(default)s)")
    p.add_argument("--threads", type=THREADS, default=1,
                   help=f"torch CPU threads, {THREADS} (default 1: fastest on 2 shared cores)")
    p.add_argument("--resume", action="store_true", help="continue an unfinished stage in --out")


def _per_stage(text: str, kind: Ranged, defaults: dict, flag: str) -> dict:
    values = dict(defaults)
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, _, value = item.partition("=")
        if name not in STAGES or not value:
            raise EgomanError(f"{flag}: expected STAGE=VALUE with a stage in {', '.join(STAGES)}, got {item!r}")
        try:
            values[name] = kind(value)
        except argparse.ArgumentTypeError as exc:
            raise EgomanError(f"{flag} {item}: {exc}") from None
    return values


def train_config(args: argparse.Namespace) -> TrainConfig:
    return TrainConfig(stages=tuple(s for s in args.stages.split(",") if s),
                       steps=_per_stage(args.steps, STEPS, DEFAULT_STEPS, "--steps"),
                       lr=_per_stage(args.lr, LEARNING_RATE, DEFAULT_LR, "--lr"),
                       batch_size=args.batch_size, seed=args.seed)


def check(args: argparse.Namespace) -> None:
    """The training configuration, and --out writable and none of the inputs."""
    train_config(args)
    check_paths({"--out": (args.out, "folder")},
                {"--records": args.records, "--image-features": args.image_features, "--qwen": args.qwen})
