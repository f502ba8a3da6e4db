"""`egoman-robot train`: EgoMAN's progressive training on annotation records."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch
from tqdm import tqdm

from egoman_robot.atomic_write import atomic_write
from egoman_robot.cli.options.train import train_config
from egoman_robot.egoman.records import read_records
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.config import PredictorConfig, SmallBackboneConfig
from egoman_robot.predictor.dataset import encode_records
from egoman_robot.predictor.train import new_model, train


def _features(path: Path | None) -> dict | None:
    if path is None:
        return None
    from egoman_robot.egoman.safe_pickle import safe_load_pickle

    data = safe_load_pickle(path)
    if not isinstance(data, dict) or not data:
        raise EgomanError(f"{path}: expected a non-empty dict {{image: feature vector}}")
    return data


def _read(folder: Path, split: str, required: bool):
    path = folder / f"records_{split}.pkl"
    if not path.is_file():
        if required:
            raise EgomanError(f"{path} does not exist (make records with sim_eval/make_training_records.py)")
        return None
    return read_records(path, image_root=folder, split=split)


def _write_summary(path: Path, summary: dict) -> None:
    """summary.json keeps what earlier runs into the folder measured for stages skipped now."""
    merged = dict(summary)
    if path.is_file():
        try:
            old = json.loads(path.read_text()).get("stages", {})
        except (OSError, ValueError, AttributeError):
            old = {}
        merged["stages"] = {name: old[name] if s.get("skipped") and name in old and not old[name].get("skipped")
                            else s for name, s in summary["stages"].items()}
    with atomic_write(path) as fh:
        fh.write((json.dumps(merged, indent=2) + "\n").encode())


def run(args: argparse.Namespace) -> int:
    torch.set_num_threads(max(1, args.threads))
    t0 = time.perf_counter()
    cfg = train_config(args)
    train_records, val_records = _read(args.records, "train", True), _read(args.records, "val", False)
    print(f"records: {len(train_records)} train, {len(val_records or [])} val from {args.records}")
    features = _features(args.image_features)
    data = encode_records(train_records, args.image_size, image_features=features)
    val = (encode_records(val_records, args.image_size, uv_scale=data.uv_scale, image_features=features)
           if val_records else None)
    load_s = time.perf_counter() - t0
    print(f"encoded in {load_s:.1f} s ({len(data.images)} images at {args.image_size} px, text embeddings)")
    feature_dim = len(next(iter(features.values()))) if features else None
    backbone = SmallBackboneConfig(image_size=args.image_size, feature_dim=feature_dim)
    model = new_model(PredictorConfig(backbone=backbone, motion_size=args.motion,
                                      qwen_path=str(args.qwen) if args.qwen else None,
                                      head_hidden=512 if args.qwen else 128), seed=args.seed)
    bars: dict[str, tqdm] = {}

    def progress(stage: str, step: int, total: int, info: dict) -> None:
        if stage not in bars:
            bars[stage] = tqdm(total=total, initial=step - 1, desc=f"train {stage}", unit="step", dynamic_ncols=True)
        bar = bars[stage]
        bar.update(step - bar.n)
        bar.set_postfix(loss=f"{info['loss']:.4f}", refresh=False)
        if step == total:
            bar.close()

    summary = train(model, data, args.out, cfg, val_data=val, resume=args.resume, progress=progress,
                    log=lambda m: tqdm.write(m))
    summary["encode_s"] = round(load_s, 1)
    summary["total_s"] = round(time.perf_counter() - t0, 1)
    _write_summary(args.out / "summary.json", summary)
    print("stages: " + "; ".join(
        f"{name} " + ("done earlier" if s.get("skipped") else f"{s['steps']} steps {s['seconds']:.0f} s, loss "
                      f"{s['first_loss']:.3f} -> {s['last_loss']:.3f}, "
                      f"val {s['val_loss'] if s['val_loss'] is None else round(s['val_loss'], 3)}")
        for name, s in summary["stages"].items()))
    print(f"time: encode {load_s:.1f} s, total {summary['total_s']:.0f} s")
    print(f"wrote {summary['predictor']} ({Path(summary['predictor']).stat().st_size / 1e6:.1f} MB), "
          f"{args.out / 'loss_log.jsonl'}, {args.out / 'summary.json'}")
    return 0
