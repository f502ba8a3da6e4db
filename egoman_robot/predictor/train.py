"""EgoMAN's progressive training (§2.5), resumable, with a loss log.

Stages, in order (each its own checkpoint RUN/stage_<name>.pt):
  reason   reasoning pretraining: backbone + heads on the waypoint and ACT losses (+ the LM's CE
           for a language backbone)
  motion   motion pretraining: the motion expert on ground-truth waypoints, steps and action
           embeddings, the image feature from the (now frozen) image encoder
  joint    joint training: the motion expert conditioned on PREDICTED tokens, FM loss + the
           reasoning loss (the official joint loss forgets to add the waypoint loss, §2.3; we add
           it so the heads stay supervised); the image encoder stays frozen (the paper freezes
           its vision tower)
  fm-base  the FM-base baseline: a second motion expert trained like `motion` but with the
           waypoint slots masked out of its context
A stage whose checkpoint says done is skipped; an unfinished one continues with --resume
(model, optimizer, schedule, data order and step restored). Every stage appends to
RUN/loss_log.jsonl; at the end RUN/predictor.pt gathers the newest weights (see checkpoint.py).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import torch
from torch import nn

from egoman_robot.errors import EgomanError, ResumableError
from egoman_robot.predictor.checkpoint import (
    atomic_torch_save,
    load_stage,
    save_predictor,
)
from egoman_robot.predictor.config import STAGES, PredictorConfig, TrainConfig
from egoman_robot.predictor.dataset import EncodedRecords
from egoman_robot.predictor.layouts import pre_to_fm
from egoman_robot.predictor.model import EgomanModel, fm_base_valid
from egoman_robot.predictor.motion_expert import flow_matching_loss
from egoman_robot.predictor.reasoning import reasoning_loss

# The modules each stage trains: what its checkpoint contributes when it is loaded. Other
# modules in a stage file are copies from when it ran (a stage run in a second process may
# hold stale ones) and are never loaded from it.
STAGE_MODULES = {"reason": ("reasoning.",), "motion": ("motion.",), "joint": ("reasoning.", "motion."),
                 "fm-base": ("fm_base.",)}


def load_stage_weights(model: nn.Module, name: str, weights: dict) -> None:
    prefixes = STAGE_MODULES[name]
    own = {k: v for k, v in weights.items() if k.startswith(prefixes)}
    expected = {k for k in model.state_dict() if k.startswith(prefixes)}
    if set(own) != expected:
        raise EgomanError(f"stage {name!r} checkpoint does not match this model's configuration")
    model.load_state_dict(own, strict=False)


def _freeze(module: nn.Module, frozen: bool) -> None:
    for p in module.parameters():
        p.requires_grad_(not frozen)


def _image_encoder(model: EgomanModel) -> nn.Module | None:
    return getattr(model.reasoning.backbone, "image_encoder", None)


class _Stage:
    """What one stage trains and how it computes its loss."""

    def __init__(self, name: str, model: EgomanModel, uv_scale: float) -> None:
        self.name, self.model, self.uv_scale = name, model, uv_scale

    def trainable(self) -> list[nn.Parameter]:
        m = self.model
        _freeze(m, True)
        if self.name == "reason":
            _freeze(m.reasoning, False)
        elif self.name == "motion":
            _freeze(m.motion, False)
        elif self.name == "fm-base":
            _freeze(m.fm_base, False)
        else:  # joint
            _freeze(m.reasoning, False)
            _freeze(m.motion, False)
            if (enc := _image_encoder(m)) is not None:
                _freeze(enc, True)
        return [p for p in m.parameters() if p.requires_grad]

    def set_mode(self, train: bool) -> None:
        self.model.train(train)
        enc = _image_encoder(self.model)
        if enc is not None and self.name != "reason":
            enc.eval()  # frozen: no dropout / statistics updates

    def loss(self, batch: dict[str, Any], generator: torch.Generator) -> tuple[torch.Tensor, dict[str, float]]:
        m = self.model
        if self.name == "reason":
            tokens, out = m.reasoning(batch)
            return reasoning_loss(tokens, out, batch["target_waypoints"], batch["target_act"], self.uv_scale)
        if self.name in ("motion", "fm-base"):
            with torch.no_grad():
                feature = m.image_feature(batch)
            fm = {"future": batch["future"], "future_valid": batch["future_valid"], "past": pre_to_fm(batch["past"]),
                  "waypoints": batch["waypoints"], "waypoint_steps": batch["waypoint_steps"],
                  "image_feature": feature, "action_embedding": batch["target_act"]}
            expert = m.motion
            if self.name == "fm-base":
                fm["context_valid"] = fm_base_valid(len(feature), m.fm_base.cfg.context_len, feature.device)
                expert = m.fm_base
            loss, parts = flow_matching_loss(expert, fm, generator=generator, return_parts=True)
            return loss, {k: float(v) for k, v in parts.items()}
        tokens, out = m.reasoning(batch)  # joint
        r_loss, parts = reasoning_loss(tokens, out, batch["target_waypoints"], batch["target_act"], self.uv_scale)
        fm = {"future": batch["future"], "future_valid": batch["future_valid"],
              **m.motion_condition(tokens, out.image_feature, batch["past"])}
        fm_loss, fm_parts = flow_matching_loss(m.motion, fm, generator=generator, return_parts=True)
        parts.update({"fm": float(fm_loss.detach()), **{f"fm_{k}": float(v) for k, v in fm_parts.items()}})
        return fm_loss + r_loss, parts


def _lr_at(step: int, total: int, base: float, warmup: float) -> float:
    """Linear warm-up, then cosine to zero (the paper's schedules)."""
    w = max(1, round(warmup * total))
    if step < w:
        return base * (step + 1) / w
    return base * 0.5 * (1 + math.cos(math.pi * (step - w) / max(1, total - w)))


def _log(path: Path, entry: dict) -> None:
    with open(path, "a") as fh:
        fh.write(json.dumps(entry) + "\n")


def _val_loss(stage: _Stage, val: EncodedRecords | None, cfg: TrainConfig) -> float | None:
    if val is None or len(val) == 0:
        return None
    stage.set_mode(False)
    g = torch.Generator().manual_seed(0)  # the same noise every time: comparable numbers
    losses = []
    with torch.no_grad():
        for i in range(cfg.val_batches):
            idx = torch.arange(i * cfg.batch_size, (i + 1) * cfg.batch_size) % len(val)
            losses.append(float(stage.loss(val.batch(idx), g)[0]))
    stage.set_mode(True)
    return sum(losses) / len(losses)


def train(model: EgomanModel, train_data: EncodedRecords, out: Path, cfg: TrainConfig = TrainConfig(),
          val_data: EncodedRecords | None = None, resume: bool = False,
          progress: Callable[[str, int, int, dict], None] | None = None, log=print) -> dict[str, Any]:
    """Run the configured stages into `out`; returns a summary (per stage: steps, seconds, losses)."""
    out.mkdir(parents=True, exist_ok=True)
    log_path = out / "loss_log.jsonl"
    summary: dict[str, Any] = {"stages": {}}
    for name in STAGES:
        path = out / f"stage_{name}.pt"
        state = load_stage(path) if path.exists() else None
        if name not in cfg.stages:
            if state is not None and state["done"]:  # an earlier run's weights of a stage we skip now
                load_stage_weights(model, name, state["model"])
            continue
        if state is not None and state["done"]:
            load_stage_weights(model, name, state["model"])
            log(f"stage {name}: done earlier ({state['step']} steps), loaded {path}")
            summary["stages"][name] = {"skipped": True, "steps": state["step"]}
            continue
        if state is not None and not resume:
            raise ResumableError(f"{path} holds an unfinished stage {name!r}: resume to continue it, "
                                 f"or train into a new folder")
        summary["stages"][name] = _run_stage(name, model, train_data, val_data, out, cfg, state, log_path,
                                             progress, log)
    summary["predictor"] = str(save_predictor(model, out / "predictor.pt", train_config=_plain(cfg),
                                              data={"train_records": len(train_data)}))
    return summary


def _plain(cfg: TrainConfig) -> dict:
    d = asdict(cfg)
    d["stages"] = list(cfg.stages)
    return d


def _run_stage(name: str, model: EgomanModel, data: EncodedRecords, val: EncodedRecords | None, out: Path,
               cfg: TrainConfig, state: dict | None, log_path: Path, progress, log) -> dict[str, Any]:
    stage = _Stage(name, model, data.uv_scale)
    params = stage.trainable()
    total = cfg.steps[name]
    opt = torch.optim.AdamW(params, lr=cfg.lr[name], weight_decay=cfg.weight_decay)
    order = torch.Generator().manual_seed(cfg.seed + STAGES.index(name))
    noise = torch.Generator().manual_seed(cfg.seed + 100 + STAGES.index(name))
    step, perm, cursor = 0, None, 0
    if state is not None:
        load_stage_weights(model, name, state["model"])
        opt.load_state_dict(state["optimizer"])
        order.set_state(state["order_rng"])
        noise.set_state(state["noise_rng"])
        step, perm, cursor = state["step"], state["perm"], state["cursor"]
        torch.set_rng_state(state["torch_rng"])  # dropout: a resumed run continues bit for bit
        log(f"stage {name}: resuming at step {step}/{total}")
    path = out / f"stage_{name}.pt"

    def save(done: bool) -> None:
        atomic_torch_save({"stage": name, "step": step, "done": done, "model": model.state_dict(),
                           "optimizer": opt.state_dict(), "order_rng": order.get_state(),
                           "noise_rng": noise.get_state(), "torch_rng": torch.get_rng_state(), "perm": perm,
                           "cursor": cursor}, path)

    stage.set_mode(True)
    t0, first_loss = time.perf_counter(), None
    recent: list[float] = []
    try:
        while step < total:
            if perm is None or cursor + cfg.batch_size > len(perm):
                perm, cursor = torch.randperm(len(data), generator=order), 0
            idx = perm[cursor: cursor + cfg.batch_size] if len(data) >= cfg.batch_size else perm
            cursor += cfg.batch_size
            for group in opt.param_groups:
                group["lr"] = _lr_at(step, total, cfg.lr[name], cfg.warmup)
            loss, parts = stage.loss(data.batch(idx), noise)
            if not torch.isfinite(loss):
                raise EgomanError(f"stage {name} step {step}: the loss is {float(loss)}; lower the learning rate")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, cfg.grad_clip)
            opt.step()
            step += 1
            value = float(loss.detach())
            first_loss = value if first_loss is None else first_loss
            recent = (recent + [value])[-cfg.log_every:]
            entry = None
            if step % cfg.log_every == 0 or step == total:
                entry = {"stage": name, "step": step, "loss": sum(recent) / len(recent), **parts,
                         "lr": opt.param_groups[0]["lr"], "elapsed_s": round(time.perf_counter() - t0, 2)}
                if step % cfg.val_every == 0 or step == total:
                    entry["val_loss"] = _val_loss(stage, val, cfg)
                _log(log_path, entry)
            if progress is not None:
                progress(name, step, total, {"loss": value, **(entry or {})})
            if step % cfg.checkpoint_every == 0 and step < total:
                save(False)
    except KeyboardInterrupt:
        save(False)
        raise ResumableError(f"interrupted in stage {name} at step {step}/{total}; saved {path}, "
                             f"resume to continue") from None
    save(True)
    seconds = time.perf_counter() - t0
    last = sum(recent) / max(1, len(recent))
    log(f"stage {name}: {total} steps in {seconds:.0f} s, loss {first_loss:.4f} -> {last:.4f} (last "
        f"{len(recent)} steps)")
    return {"steps": total, "seconds": round(seconds, 1), "first_loss": first_loss, "last_loss": last,
            "val_loss": _val_loss(stage, val, cfg)}


def new_model(config: PredictorConfig | None = None, seed: int = 42) -> EgomanModel:
    torch.manual_seed(seed)
    return EgomanModel(config or PredictorConfig())
