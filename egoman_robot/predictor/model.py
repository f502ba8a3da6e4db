"""The whole EgoMAN predictor: reasoning module -> trajectory tokens -> motion expert (§2.4),
plus the FM-base baseline (the same motion expert without waypoint tokens) and the static
baseline (the last observed pose held).

`EgomanModel.trajectories(batch, variant)` runs one of them on a batch and returns raw
tensors; egoman_robot/predictor/predict.py turns them into official prediction records.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import torch
from torch import Tensor, nn

from egoman_robot.egoman.format import ROW_ROT, ROW_XYZ, STEPS_PER_TAU
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.backbones.small import SmallBackbone
from egoman_robot.predictor.config import VARIANTS, PredictorConfig, default_motion_config
from egoman_robot.predictor.layouts import pre_to_fm
from egoman_robot.predictor.motion_expert import MotionExpert, sample
from egoman_robot.predictor.reasoning import BackboneModule, ReasoningModule, TrajectoryTokens
from egoman_robot.predictor.sampling import SamplingConfig, Solver

WAYPOINT_SLOTS = slice(6, 9)  # the START/CONTACT/END slots of the motion expert's 9-token context


def build_backbone(cfg: PredictorConfig) -> BackboneModule:
    if cfg.qwen_path:
        from egoman_robot.predictor.backbones.qwen_vl import QwenVLBackbone

        return QwenVLBackbone.from_pretrained(cfg.qwen_path)
    return SmallBackbone(cfg.backbone)


def waypoint_tokens(rows: Tensor) -> tuple[Tensor, Tensor]:
    """Predicted rows (B, 3, 23) -> FM-layout waypoint tokens (B, 3, 18) and their future steps
    (B, 3) = [0, round(45·clip τ_c), round(45·clip τ_e)] (§2.3; START's τ is never used).
    The steps are format.tau_to_step's rule in the rows' own dtype: a float32 τ rounds as float32."""
    pre = torch.cat([rows[..., ROW_XYZ], rows[..., ROW_ROT]], dim=-1)
    tau = rows[..., 0].detach().clamp(0.0, 1.0)
    steps = torch.round(STEPS_PER_TAU * tau).long()
    steps[:, 0] = 0
    return pre_to_fm(pre), steps


def fm_base_valid(batch_size: int, context_len: int, device: torch.device) -> Tensor:
    """The FM-base context mask: context token and past frames valid, no waypoint tokens."""
    valid = torch.ones(batch_size, context_len, dtype=torch.bool, device=device)
    valid[:, WAYPOINT_SLOTS] = False
    return valid


class EgomanModel(nn.Module):
    """`backbone`: an already built ReasoningBackbone (e.g. a tiny Qwen-VL in tests); default
    from the configuration (the small CPU backbone, or Qwen-VL from cfg.qwen_path)."""

    def __init__(self, cfg: PredictorConfig = PredictorConfig(), backbone: BackboneModule | None = None) -> None:
        super().__init__()
        backbone = backbone if backbone is not None else build_backbone(cfg)
        if cfg.motion is None:
            cfg = replace(cfg, motion=default_motion_config(backbone.image_dim, cfg.motion_size))
        self.cfg = cfg
        self.reasoning = ReasoningModule(backbone, act_dim=cfg.act_dim, head_hidden=cfg.head_hidden)
        self.motion = MotionExpert(cfg.motion)
        self.fm_base = MotionExpert(cfg.motion)

    def motion_condition(self, tokens: TrajectoryTokens, image_feature: Tensor, past: Tensor) -> dict[str, Tensor]:
        """The motion expert's inputs from predicted trajectory tokens (joint training, inference)."""
        waypoints, steps = waypoint_tokens(tokens.waypoints)
        return {"past": pre_to_fm(past), "waypoints": waypoints, "waypoint_steps": steps,
                "image_feature": image_feature, "action_embedding": tokens.action_embedding}

    def image_feature(self, batch: Mapping[str, Any]) -> Tensor:
        """The context token's image feature alone (the small backbone skips its transformer)."""
        backbone = self.reasoning.backbone
        image_tokens = getattr(backbone, "image_tokens", None)  # SmallBackbone's
        if image_tokens is not None:
            return image_tokens(batch)[1]
        return backbone(batch).image_feature

    @torch.no_grad()
    def trajectories(self, batch: Mapping[str, Any], variant: str = "full", samples: int = SamplingConfig.samples,
                     steps: int = SamplingConfig.flow_steps, generator: torch.Generator | None = None,
                     solver: Solver = SamplingConfig.solver) -> tuple[TrajectoryTokens, Tensor]:
        """(trajectory tokens, (B, K, 50, 18) FM-layout futures) of one variant."""
        if variant not in VARIANTS:
            raise EgomanError(f"unknown predictor variant {variant!r}; known: {', '.join(VARIANTS)}")
        tokens, out = self.reasoning(batch)
        past = batch["past"]
        if variant == "static":
            last = pre_to_fm(past[:, -1])  # the last observed pose, held for every future step
            futures = last[:, None, None].expand(-1, samples, self.motion.cfg.future_steps, -1).clone()
            return tokens, futures
        cond = self.motion_condition(tokens, out.image_feature, past)
        if variant == "fm-base":
            cond["context_valid"] = fm_base_valid(past.shape[0], self.fm_base.cfg.context_len, past.device)
            return tokens, sample(self.fm_base, num_samples=samples, steps=steps, generator=generator, solver=solver,
                                  **cond)
        return tokens, sample(self.motion, num_samples=samples, steps=steps, generator=generator, solver=solver, **cond)
