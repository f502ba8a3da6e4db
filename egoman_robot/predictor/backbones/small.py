"""A reasoning backbone that trains on a CPU: the role of Qwen-VL, at ~1 M parameters.

Tokens, one sequence per sample (width D):
  image    a small CNN (4 stride-2 conv blocks) turns the S x S upright image into an
           (S/16)^2 grid of tokens with learned 2D positions, or, with precomputed features
           (e.g. DINOv3, `feature_dim`), one projected token
  intent   the MiniLM embedding of the intent text, projected (one token)
  past     the 5 past frames through the paper's TrajBlock (reasoning.PastMotionEncoder)
  queries  4 learned tokens, one per trajectory token <ACT> <START> <CONTACT> <END>
A pre-LN transformer encoder mixes them; the outputs at the 4 queries are the hidden states
the heads read (what the LLM's states before those tokens are in the paper). The image
feature for the motion expert is the mean of the CNN's grid (or the given feature).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import torch
from torch import Tensor, nn

from egoman_robot.egoman.format import PAST_FRAMES, TRAJECTORY_TOKENS
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.config import SmallBackboneConfig
from egoman_robot.predictor.reasoning import BackboneModule, BackboneOutput, PastMotionEncoder


def _conv_block(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, stride=2, padding=1), nn.GroupNorm(8, c_out), nn.GELU(),
                         nn.Conv2d(c_out, c_out, 3, padding=1), nn.GroupNorm(8, c_out), nn.GELU())


class ImageEncoder(nn.Module):
    """(B, 3, S, S) in [0, 1] -> (B, (S/16)^2, C) grid tokens."""

    mean: Tensor  # buffers
    std: Tensor

    def __init__(self, channels: tuple[int, ...]) -> None:
        super().__init__()
        blocks, c = [], 3
        for c_out in channels:
            blocks.append(_conv_block(c, c_out))
            c = c_out
        self.net = nn.Sequential(*blocks)
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)

    def forward(self, image: Tensor) -> Tensor:
        x = self.net((image - self.mean) / self.std)
        return x.flatten(2).transpose(1, 2)


class SmallBackbone(BackboneModule):
    def __init__(self, cfg: SmallBackboneConfig = SmallBackboneConfig()) -> None:
        super().__init__()
        self.cfg = cfg
        D = self.hidden_dim = cfg.hidden_dim
        if cfg.feature_dim is None:
            if cfg.image_size % 2 ** len(cfg.channels):
                raise ValueError(f"image_size must be a multiple of {2 ** len(cfg.channels)}")
            self.image_encoder = ImageEncoder(cfg.channels)
            grid = (cfg.image_size // 2 ** len(cfg.channels)) ** 2
            self.image_proj = nn.Linear(cfg.channels[-1], D)
            self.image_pos = nn.Parameter(torch.randn(1, grid, D) * 0.02)
            self.image_dim = cfg.channels[-1]
        else:
            self.image_proj = nn.Linear(cfg.feature_dim, D)
            self.image_dim = cfg.feature_dim
        self.text_proj = nn.Linear(cfg.text_dim, D)
        self.past_encoder = PastMotionEncoder(D)
        self.past_pos = nn.Parameter(torch.randn(1, PAST_FRAMES, D) * 0.02)
        self.queries = nn.Parameter(torch.randn(1, len(TRAJECTORY_TOKENS), D) * 0.02)
        self.kind = nn.Parameter(torch.randn(4, D) * 0.02)  # image, intent, past, query
        layer = nn.TransformerEncoderLayer(D, cfg.heads, cfg.ffn_dim, cfg.dropout, activation="gelu",
                                           batch_first=True, norm_first=True)
        self.encoder = nn.TransformerEncoder(layer, cfg.layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(D)

    def image_tokens(self, batch: Mapping[str, Any]) -> tuple[Tensor, Tensor]:
        """(tokens (B, n, D), image feature (B, image_dim))."""
        if self.cfg.feature_dim is not None:
            feature = batch.get("image_feature")
            if feature is None or feature.shape[-1] != self.cfg.feature_dim:
                raise EgomanError(f"this model reads precomputed {self.cfg.feature_dim}-d image features "
                                  "(e.g. DINOv3) as the batch's image_feature")
            return self.image_proj(feature)[:, None], feature
        grid = self.image_encoder(batch["image"])
        return self.image_proj(grid) + self.image_pos, grid.mean(dim=1)

    def forward(self, batch: Mapping[str, Any]) -> BackboneOutput:
        img, feature = self.image_tokens(batch)
        B = img.shape[0]
        text = self.text_proj(batch["intent_embedding"])[:, None]
        past = self.past_encoder(batch["past"]) + self.past_pos
        queries = self.queries.expand(B, -1, -1)
        k = self.kind
        x = torch.cat([img + k[0], text + k[1], past + k[2], queries + k[3]], dim=1)
        h = self.norm(self.encoder(x))
        return BackboneOutput(hidden=h[:, -len(TRAJECTORY_TOKENS):], image_feature=feature)
