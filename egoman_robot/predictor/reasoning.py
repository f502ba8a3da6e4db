"""EgoMAN's reasoning module: from the backbone's states at the four trajectory tokens to the
action embedding and the START / CONTACT / END waypoints, and the paper's losses
(egoman-format.md §2.1).

The backbone is interchangeable (`ReasoningBackbone`): a small CPU model
(`backbones/small.py`) or Qwen2.5-VL / Qwen3-VL (`backbones/qwen_vl.py`). Every backbone hands
over one hidden state per token, in TRAJECTORY_TOKENS order, and an image feature for the
motion expert's context token; the heads and losses here are shared.

Waypoint rows use the official 23-vector (`gt_traj` rows, §1.5; egoman.format's row layout):
    [τ, L_xyz, R_xyz, uL, vL, uR, vR, L_6d, R_6d]      MISSING (-1000) = not supervised
uv are pixels of the upright image divided by `image_size` in the 2D loss.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from egoman_robot.egoman.format import (
    HOI_QUERY,
    MISSING,
    PAST_TOKEN,
    POSE_DIM,
    ROW_ROT,
    ROW_UV,
    ROW_XYZ,
    TRAJECTORY_TOKENS,
    row_rot,
)

# the official order (reason_pretrain.py L151-173)
SPECIAL_TOKENS = (*TRAJECTORY_TOKENS, "<HAND_BOTH>", "<HAND_LEFT>", "<HAND_RIGHT>", PAST_TOKEN, HOI_QUERY)

# The paper's weights (hand_decoder.py L205-342, model.py L902-955).
HEAD_WEIGHTS = {"time": 1.0, "xyz": 2.0, "uv": 0.5, "rot6d": 0.5, "geo": 0.15}
HUBER_BETA = {"time": 3.0, "xyz": 0.07, "uv": 0.02, "rot6d": 0.2}
TIME_SIGMA = 3.0
WAYPOINT_WEIGHT, ACT_WEIGHT = 0.3, 0.1
INFO_NCE_MIN_BATCH, INFO_NCE_TEMPERATURE = 10, 0.07


@dataclass
class BackboneOutput:
    hidden: Tensor  # (B, 4, D): the states that produce <ACT> <START> <CONTACT> <END>
    image_feature: Tensor  # (B, D_img): for the motion expert's context token (vis_proj)
    aux_loss: Tensor | None = None  # e.g. the language model's cross-entropy on the answer


class ReasoningBackbone(Protocol):
    """What a backbone offers. `batch` keys (built by predictor/dataset.py for training and
    predictor/predict.py's make_batch for inference): image (B,3,H,W) float in [0,1], optional
    image_feature (B, D_img) precomputed (e.g. DINOv3), intent list[str], question list[str]
    (the official question with <past_motion>x5 and <HOI_QUERY>), intent_embedding (B, 384),
    past (B, 5, 18) pre layout [L_xyz, R_xyz, L_6d, R_6d]."""

    hidden_dim: int
    image_dim: int

    def __call__(self, batch: Mapping[str, Any]) -> BackboneOutput: ...


class BackboneModule(nn.Module):
    """The nn.Module base of the backbones (a ReasoningBackbone that is also a module): it
    declares the two widths, which every backbone sets in __init__."""

    hidden_dim: int
    image_dim: int


@dataclass
class TrajectoryTokens:
    """What the reasoning module predicts for a batch."""

    action_embedding: Tensor  # (B, A), unit norm
    waypoints: Tensor  # (B, 3, 23) START, CONTACT, END rows in the official layout

    @property
    def tau(self) -> Tensor:  # (B, 3)
        return self.waypoints[..., 0]


def _mlp(d_in: int, hidden: int, d_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(d_in, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                         nn.Linear(hidden, d_out))


class WaypointHead(nn.Module):
    """One TrajDecoder (hand_decoder.py L129-163): four MLPs, time 1, 3D 6, 2D 4, rotation 12."""

    def __init__(self, token_dim: int, hidden_dim: int = 512) -> None:
        super().__init__()
        self.time, self.xyz = _mlp(token_dim, hidden_dim, 1), _mlp(token_dim, hidden_dim, 6)
        self.uv, self.rot = _mlp(token_dim, hidden_dim, 4), _mlp(token_dim, hidden_dim, 12)

    def forward(self, h: Tensor) -> Tensor:
        return torch.cat([self.time(h), self.xyz(h), self.uv(h), self.rot(h)], dim=-1)  # (B, 23)


class PastMotionEncoder(nn.Module):
    """TrajBlock (model.py L200-215): per frame 18 -> 256 -> 512 -> D -> D, then LayerNorm."""

    def __init__(self, token_dim: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Linear(POSE_DIM, 256), nn.ReLU(), nn.Linear(256, 512), nn.ReLU(),
                                 nn.Linear(512, token_dim), nn.ReLU(), nn.Linear(token_dim, token_dim))
        self.norm = nn.LayerNorm(token_dim)

    def forward(self, past: Tensor) -> Tensor:  # (B, 5, 18) -> (B, 5, D)
        return self.norm(self.net(past))


class ReasoningModule(nn.Module):
    """Backbone + the three waypoint heads + the ACT head (SemanticAligner)."""

    def __init__(self, backbone: BackboneModule, act_dim: int = 384, head_hidden: int = 512) -> None:
        super().__init__()
        self.backbone = backbone
        D = backbone.hidden_dim
        self.start_head, self.contact_head, self.end_head = (WaypointHead(D, head_hidden) for _ in range(3))
        self.act_head = nn.Sequential(nn.Linear(D, act_dim), nn.LayerNorm(act_dim))

    @property
    def image_dim(self) -> int:
        return self.backbone.image_dim

    def forward(self, batch: Mapping[str, Any]) -> tuple[TrajectoryTokens, BackboneOutput]:
        out = self.backbone(batch)
        h = out.hidden
        waypoints = torch.stack([self.start_head(h[:, 1]), self.contact_head(h[:, 2]), self.end_head(h[:, 3])], 1)
        act = F.normalize(self.act_head(h[:, 0]), dim=-1)
        return TrajectoryTokens(act, waypoints), out


# ---------------------------------------------------------------- losses


def _valid(x: Tensor) -> Tensor:
    return (x > MISSING / 2) & torch.isfinite(x)


def _weighted_huber(pred: Tensor, gt: Tensor, beta: float, weight: Tensor) -> Tensor:
    """Huber over the valid entries of (N, d), each row weighted; normalised by Σ(mask·w)."""
    mask = _valid(gt).to(pred.dtype) * weight[:, None]
    err = F.smooth_l1_loss(pred, torch.where(_valid(gt), gt, pred.detach()), beta=beta, reduction="none")
    return (err * mask).sum() / mask.sum().clamp_min(1e-6)


def _gram_schmidt(a: Tensor) -> Tensor:
    """(..., 6) row 6D -> (..., 3, 3) rotation with rows b1, b2, b3."""
    b1 = F.normalize(a[..., :3], dim=-1)
    a2 = a[..., 3:]
    b2 = F.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    return torch.stack([b1, b2, torch.cross(b1, b2, dim=-1)], dim=-2)


def geodesic_angle(a: Tensor, b: Tensor) -> Tensor:
    """(..., 6), (..., 6) -> (...) radians between the Gram-Schmidt rotations (atan2 form)."""
    Ra, Rb = _gram_schmidt(a), _gram_schmidt(b)
    M = Ra.transpose(-1, -2) @ Rb
    cos = (M.diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    axis = torch.stack([M[..., 2, 1] - M[..., 1, 2], M[..., 0, 2] - M[..., 2, 0], M[..., 1, 0] - M[..., 0, 1]], -1)
    return torch.atan2(axis.norm(dim=-1) / 2, cos)


def waypoint_loss(pred: Tensor, gt: Tensor, image_size: float, return_parts: bool = False):
    """The per-head loss of one waypoint, pred/gt (N, 23): 1·time + 2·3D + 0.5·2D + 0.5·6D + 0.15·geo.

    Rows whose time is MISSING (START, always) get time weight 1 everywhere; otherwise
    w = exp(-½(|τ̂-τ|/σ)²) weights the spatial and rotation terms (σ = 3, so w ≈ 1 for τ in [0, 1]).
    """
    t_valid = _valid(gt[:, 0])
    if t_valid.any():
        l_time = F.smooth_l1_loss(pred[t_valid, 0], gt[t_valid, 0], beta=HUBER_BETA["time"])
    else:
        l_time = pred.sum() * 0.0
    w = torch.where(t_valid, torch.exp(-0.5 * ((pred[:, 0].detach() - gt[:, 0]).abs() / TIME_SIGMA) ** 2),
                    torch.ones_like(pred[:, 0]))
    l_xyz = _weighted_huber(pred[:, ROW_XYZ], gt[:, ROW_XYZ], HUBER_BETA["xyz"], w)
    uv_gt = torch.where(_valid(gt[:, ROW_UV]), gt[:, ROW_UV] / image_size, gt[:, ROW_UV])
    l_uv = _weighted_huber(pred[:, ROW_UV] / image_size, uv_gt, HUBER_BETA["uv"], w)
    l_rot = _weighted_huber(pred[:, ROW_ROT], gt[:, ROW_ROT], HUBER_BETA["rot6d"], w)
    geo_terms = []
    for hand in range(2):
        g = gt[:, row_rot(hand)]
        ok = _valid(g).all(-1)
        if ok.any():
            geo_terms.append((geodesic_angle(pred[ok, row_rot(hand)], g[ok]) * w[ok]).sum()
                             / w[ok].sum().clamp_min(1e-6))
    l_geo = torch.stack(geo_terms).mean() if geo_terms else pred.sum() * 0.0
    parts = {"time": l_time, "xyz": l_xyz, "uv": l_uv, "rot6d": l_rot, "geo": l_geo}
    total = sum(HEAD_WEIGHTS[k] * v for k, v in parts.items())
    return (total, {k: v.detach() for k, v in parts.items()}) if return_parts else total


def action_loss(pred: Tensor, gt: Tensor) -> Tensor:
    """SemanticAligner: 0 without targets, 1 - cos below 10 valid rows, InfoNCE (τ = 0.07) from 10 on."""
    ok = _valid(gt).all(-1)
    if not ok.any():
        return pred.sum() * 0.0
    p, g = F.normalize(pred[ok], dim=-1), F.normalize(gt[ok], dim=-1)
    if len(p) < INFO_NCE_MIN_BATCH:
        return 1.0 - (p * g).sum(-1).mean()
    logits = p @ g.T / INFO_NCE_TEMPERATURE
    return F.cross_entropy(logits, torch.arange(len(p), device=p.device))


def reasoning_loss(tokens: TrajectoryTokens, out: BackboneOutput, target_waypoints: Tensor, target_act: Tensor,
                   image_size: float) -> tuple[Tensor, dict[str, float]]:
    """Stage-1 loss: [CE] + 0.3·(L_start + L_contact + L_end) + 0.1·L_act."""
    parts: dict[str, Tensor] = {}
    for i, stage in enumerate(("start", "contact", "end")):
        parts[stage] = waypoint_loss(tokens.waypoints[:, i], target_waypoints[:, i], image_size)
    parts["act"] = action_loss(tokens.action_embedding, target_act)
    loss = WAYPOINT_WEIGHT * (parts["start"] + parts["contact"] + parts["end"]) + ACT_WEIGHT * parts["act"]
    if out.aux_loss is not None:
        parts["ce"] = out.aux_loss
        loss = loss + out.aux_loss
    return loss, {k: float(v.detach()) for k, v in parts.items()}
