"""The predictor's configurations, importable without torch: the backbone, the motion expert, the
whole model (its variants) and training (its stages, steps and learning rates)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from egoman_robot.egoman.format import FUTURE_STEPS, PAST_FRAMES, POSE_DIM
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.text import TEXT_DIM

VARIANTS = ("full", "fm-base", "static")


@dataclass(frozen=True)
class SmallBackboneConfig:
    image_size: int = 96
    channels: tuple[int, ...] = (32, 64, 96, 128)
    hidden_dim: int = 128
    layers: int = 3
    heads: int = 4
    ffn_dim: int = 256
    dropout: float = 0.1
    text_dim: int = TEXT_DIM
    feature_dim: int | None = None  # precomputed image features instead of the CNN

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SmallBackboneConfig:
        d = dict(d)
        d["channels"] = tuple(d.get("channels", cls.channels))
        return cls(**d)


@dataclass(frozen=True)
class MotionExpertConfig:
    cond_dim: int = 768  # width of the context token before cond_proj
    action_dim: int = POSE_DIM
    hidden_dim: int = 768
    num_encoder_layers: int = 6
    num_decoder_layers: int = 6
    nhead: int = 8
    ffn_dim: int = 2048
    dropout: float = 0.1
    time_emb_dim: int = 256
    future_steps: int = FUTURE_STEPS
    max_positions: int = 56
    image_dim: int = 1024  # DINOv3 feature (vis_proj input)
    act_emb_dim: int = 768  # CLIP ACT embedding (text_proj input)
    num_past: int = PAST_FRAMES
    num_waypoints: int = 3
    num_self_attn_layers: int = 2  # the residual SelfAttnEncoder in the decoder branch
    film_clamp: float = 3.0
    time_max_period: float = 1e4

    def __post_init__(self) -> None:
        if self.hidden_dim % self.nhead:
            raise ValueError("hidden_dim must be divisible by nhead")
        if self.time_emb_dim % 2 or self.time_emb_dim < 4:
            raise ValueError("time_emb_dim must be even and >= 4")
        if self.action_dim != POSE_DIM:
            raise ValueError("the xyz/6D heads assume the 18-d two-hand FM layout")
        if self.num_past + self.future_steps + 1 > self.max_positions:
            raise ValueError("max_positions must be >= num_past + future_steps + 1")

    @property
    def context_len(self) -> int:
        return 1 + self.num_past + self.num_waypoints

    @classmethod
    def paper(cls, **overrides: Any) -> MotionExpertConfig:
        """The released layout: 768 wide, 6 encoder + 6 decoder layers, 8 heads, FFN 2048."""
        return replace(cls(), **overrides)

    @classmethod
    def small(cls, cond_dim: int = 768, **overrides: Any) -> MotionExpertConfig:
        """A CPU-trainable default (hidden 128, 2+2 layers, 4 heads, FFN 256)."""
        base = cls(
            cond_dim=cond_dim,
            hidden_dim=128,
            num_encoder_layers=2,
            num_decoder_layers=2,
            nhead=4,
            ffn_dim=256,
            time_emb_dim=64,
        )
        return replace(base, **overrides)


def default_motion_config(image_dim: int, size: str = "small") -> MotionExpertConfig:
    """small: 128 wide, 2+2 layers (trains here); paper: 768 wide, 6+6 layers (§2.2)."""
    if size == "paper":
        return MotionExpertConfig.paper(image_dim=image_dim, act_emb_dim=TEXT_DIM)
    if size != "small":
        raise EgomanError(f"motion expert size must be small or paper, not {size!r}")
    return MotionExpertConfig.small(cond_dim=128, image_dim=image_dim, act_emb_dim=TEXT_DIM)


@dataclass(frozen=True)
class PredictorConfig:
    backbone: SmallBackboneConfig = field(default_factory=SmallBackboneConfig)
    head_hidden: int = 128  # the paper's heads are 512 wide over a 3584-wide LLM
    act_dim: int = TEXT_DIM
    motion: MotionExpertConfig | None = None  # None: default_motion_config(backbone's image_dim, motion_size)
    motion_size: str = "small"
    qwen_path: str | None = None  # a local Qwen2.5-VL / Qwen3-VL folder: the reasoning backbone instead of `backbone`

    def to_dict(self) -> dict:
        return {"backbone": self.backbone.to_dict(), "head_hidden": self.head_hidden, "act_dim": self.act_dim,
                "motion": asdict(self.motion) if self.motion else None, "motion_size": self.motion_size,
                "qwen_path": self.qwen_path}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> PredictorConfig:
        try:
            return cls(backbone=SmallBackboneConfig.from_dict(d["backbone"]), head_hidden=int(d["head_hidden"]),
                       act_dim=int(d["act_dim"]), motion=MotionExpertConfig(**d["motion"]) if d.get("motion") else None,
                       motion_size=d.get("motion_size", "small"), qwen_path=d.get("qwen_path"))
        except (KeyError, TypeError, ValueError) as e:
            raise EgomanError(f"bad predictor configuration: {e}") from None


STAGES = ("reason", "motion", "joint", "fm-base")
DEFAULT_STEPS = {"reason": 1500, "motion": 3000, "joint": 600, "fm-base": 3000}
DEFAULT_LR = {"reason": 1e-3, "motion": 5e-4, "joint": 1e-4, "fm-base": 5e-4}


@dataclass
class TrainConfig:
    stages: tuple[str, ...] = STAGES
    steps: dict[str, int] = field(default_factory=lambda: dict(DEFAULT_STEPS))
    lr: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_LR))
    batch_size: int = 64
    weight_decay: float = 1e-4
    warmup: float = 0.05  # share of a stage's steps
    grad_clip: float = 1.0
    seed: int = 42
    log_every: int = 25
    checkpoint_every: int = 200
    val_every: int = 250
    val_batches: int = 4

    def __post_init__(self) -> None:
        unknown = [s for s in self.stages if s not in STAGES]
        if unknown:
            raise EgomanError(f"unknown training stage {unknown[0]!r}; stages: {', '.join(STAGES)}")
        if self.batch_size < 1 or any(self.steps.get(s, 1) < 1 for s in self.stages):
            raise EgomanError("batch size and steps must be >= 1")
