"""EgoMAN's Motion Expert: a flow-matching transformer over 6-DoF wrist trajectories.

Written from the description in egoman-format.md §2.2-§2.4 (official class
``FMTransformerDecoder6DoF``). Trajectory vectors use the FM layout
``[L_xyz, L_6d, R_xyz, R_6d]`` (18-d, raw metres / raw row-6D, no normalisation).

Encoder ("context", 9 tokens): slot 0 = context token ``cond_proj(vis_proj(img) + text_proj(act))``
(positional embedding 0, modal id 1); slots 1-5 = past frames (``input_proj``, pos ids 0..4);
slots 6-8 = START/CONTACT/END waypoints (pos ids 5 + step, step clamped to 0..future_steps).
Decoder: ``noisy_proj(x_t)`` -> FiLM(t) -> + pos ids 5..54 + modal 0 -> LN -> h + SelfAttn₂(h)
-> TransformerDecoder (cross-attends to the encoded context) -> xyz / 6D heads -> velocity.

Differences from the official code (deliberate): padding masks are BOOLEAN (True = padded),
so padded keys are excluded; the official float ``1 - valid`` mask only adds +1 to their
logits (§2.2 "Masks"). With everything valid (inference) the two are identical.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import overload

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from egoman_robot.egoman.format import FM_ROT_DIMS, FM_XYZ_DIMS
from egoman_robot.predictor.config import MotionExpertConfig
from egoman_robot.predictor.layouts import (  # re-exported for convenience
    fm_to_positions_rotations,
    fm_to_pre,
    pre_to_fm,
    pred19_to_fm,
    waypoint_steps_from_tau,
)
from egoman_robot.predictor.sampling import SamplingConfig, Solver

__all__ = [
    "MotionExpert",
    "SinusoidalPosEmb",
    "flow_matching_loss",
    "sample",
    "pre_to_fm",
    "fm_to_pre",
    "pred19_to_fm",
    "waypoint_steps_from_tau",
    "fm_to_positions_rotations",
]

CONTEXT_KEYS = (
    "image_feature",
    "action_embedding",
    "context",
    "past",
    "waypoints",
    "waypoint_steps",
    "context_valid",
)


class SinusoidalPosEmb(nn.Module):
    """t (B,) -> (B, dim) = [sin(t·f_k), cos(t·f_k)], f_k = period^(-k/(half-1)); t not rescaled."""

    freqs: Tensor  # buffer

    def __init__(self, dim: int, max_period: float = 1e4) -> None:
        super().__init__()
        half = dim // 2
        freqs = torch.exp(-math.log(max_period) * torch.arange(half, dtype=torch.float32) / (half - 1))
        self.register_buffer("freqs", freqs, persistent=False)

    def forward(self, t: Tensor) -> Tensor:
        arg = t.float()[:, None] * self.freqs[None]
        return torch.cat([arg.sin(), arg.cos()], dim=-1)


def _encoder(cfg: MotionExpertConfig, n_layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(
        cfg.hidden_dim, cfg.nhead, cfg.ffn_dim, cfg.dropout, activation="gelu", batch_first=True
    )
    return nn.TransformerEncoder(layer, n_layers, enable_nested_tensor=False)


class MotionExpert(nn.Module):
    future_pos_ids: Tensor  # buffer

    def __init__(self, cfg: MotionExpertConfig | None = None) -> None:
        super().__init__()
        cfg = cfg or MotionExpertConfig.paper()
        self.cfg = cfg
        H = cfg.hidden_dim
        # context token
        self.vis_proj = nn.Linear(cfg.image_dim, cfg.cond_dim)
        self.text_proj = nn.Linear(cfg.act_emb_dim, cfg.cond_dim)
        self.cond_proj = nn.Linear(cfg.cond_dim, H)
        # shared embeddings
        self.input_proj = nn.Linear(cfg.action_dim, H)
        self.query_pos_emb = nn.Embedding(cfg.max_positions, H)
        self.modal_emb = nn.Embedding(3, H)
        self.encoder_norm = nn.LayerNorm(H)
        self.encoder = _encoder(cfg, cfg.num_encoder_layers)
        # decoder branch
        self.noisy_proj = nn.Linear(cfg.action_dim, H)
        self.time_emb = SinusoidalPosEmb(cfg.time_emb_dim, cfg.time_max_period)
        film_in, film_out = nn.Linear(cfg.time_emb_dim, H), nn.Linear(H, 2 * H)
        self.film = nn.Sequential(film_in, nn.SiLU(), film_out)
        nn.init.zeros_(film_out.weight)
        nn.init.zeros_(film_out.bias)
        self.decoder_norm = nn.LayerNorm(H)
        self.self_attn = _encoder(cfg, cfg.num_self_attn_layers)
        dec_layer = nn.TransformerDecoderLayer(
            H, cfg.nhead, cfg.ffn_dim, cfg.dropout, activation="gelu", batch_first=True
        )
        self.decoder = nn.TransformerDecoder(dec_layer, cfg.num_decoder_layers)
        self.output_proj = nn.Linear(H, 6)  # (2 hands, xyz)
        self.rot_output_proj = nn.Linear(H, 12)  # (2 hands, 6D)
        self.register_buffer(
            "future_pos_ids", torch.arange(cfg.future_steps) + cfg.num_past, persistent=False
        )

    # ------------------------------------------------------------------ context
    def context_proj(self, image_feature: Tensor, action_embedding: Tensor) -> Tensor:
        """(B, D_img), (B, D_act) -> (B, cond_dim) = vis_proj(img) + text_proj(act)."""
        return self.vis_proj(image_feature) + self.text_proj(action_embedding)

    def encode(
        self,
        past: Tensor,
        waypoints: Tensor,
        waypoint_steps: Tensor,
        image_feature: Tensor | None = None,
        action_embedding: Tensor | None = None,
        context: Tensor | None = None,
        context_valid: Tensor | None = None,
    ) -> tuple[Tensor, Tensor]:
        """Encode the 9-token context. Returns (memory (B,9,H), key padding mask (B,9), True = pad).

        ``context`` (B, cond_dim) replaces ``context_proj(image_feature, action_embedding)``.
        ``past`` (B,5,18), ``waypoints`` (B,3,18) in FM layout; ``waypoint_steps`` (B,3) future
        step indices (START = 0), clamped to 0..future_steps.
        """
        cfg = self.cfg
        if context is None:
            if image_feature is None or action_embedding is None:
                raise ValueError("give either context or both image_feature and action_embedding")
            context = self.context_proj(image_feature, action_embedding)
        B = context.shape[0]
        if past.shape[1:] != (cfg.num_past, cfg.action_dim):
            raise ValueError(f"past must be (B,{cfg.num_past},18), got {tuple(past.shape)}")
        if waypoints.shape[1:] != (cfg.num_waypoints, cfg.action_dim):
            raise ValueError(f"waypoints must be (B,{cfg.num_waypoints},18), got {tuple(waypoints.shape)}")
        ctx_tok = self.cond_proj(context)[:, None]  # (B,1,H)
        traj = self.input_proj(torch.cat([past, waypoints], dim=1))  # (B,8,H)
        steps = torch.as_tensor(waypoint_steps, device=traj.device).round().long()
        steps = steps.clamp(0, cfg.future_steps)
        past_ids = torch.arange(cfg.num_past, device=traj.device).expand(B, -1)
        pos = self.query_pos_emb(torch.cat([past_ids, cfg.num_past + steps], dim=1))
        traj = traj + pos + self.modal_emb.weight[0]
        ctx_tok = ctx_tok + self.modal_emb.weight[1]  # no positional embedding
        x = self.encoder_norm(torch.cat([ctx_tok, traj], dim=1))
        pad = self._pad_mask(context_valid, B, cfg.context_len, x.device)
        pad[:, 0] = False  # the context token is always a valid key
        return self.encoder(x, src_key_padding_mask=pad), pad

    @staticmethod
    def _pad_mask(valid: Tensor | None, B: int, L: int, device: torch.device) -> Tensor:
        if valid is None:
            return torch.zeros(B, L, dtype=torch.bool, device=device)
        valid = torch.as_tensor(valid, device=device)
        if valid.dtype != torch.bool:
            raise TypeError("validity masks must be boolean (True = valid)")
        if valid.shape != (B, L):
            raise ValueError(f"validity mask must be ({B},{L}), got {tuple(valid.shape)}")
        pad = ~valid
        # a row with no valid key would give NaN attention; treat it as fully valid (its loss is 0)
        return pad & valid.any(dim=1, keepdim=True)

    # ------------------------------------------------------------------ decoder
    def decode(
        self,
        x_t: Tensor,
        t: Tensor,
        memory: Tensor,
        memory_pad: Tensor,
        future_valid: Tensor | None = None,
    ) -> Tensor:
        """Velocity v(x_t, t | memory): x_t (B,50,18), t (B,) or scalar in [0,1] -> (B,50,18)."""
        cfg = self.cfg
        B, T, _ = x_t.shape
        if T != cfg.future_steps:
            raise ValueError(f"x_t must have {cfg.future_steps} steps, got {T}")
        t = torch.as_tensor(t, dtype=x_t.dtype, device=x_t.device)
        if t.dim() == 0:
            t = t.expand(B)
        h = self.noisy_proj(x_t)
        gamma, beta = self.film(self.time_emb(t)).chunk(2, dim=-1)
        gamma = gamma.clamp(-cfg.film_clamp, cfg.film_clamp)[:, None]
        beta = beta.clamp(-cfg.film_clamp, cfg.film_clamp)[:, None]
        h = F.layer_norm(h, (cfg.hidden_dim,)) * (1 + gamma) + beta
        h = h + self.query_pos_emb(self.future_pos_ids)[None] + self.modal_emb.weight[0]
        h = self.decoder_norm(h)
        pad = self._pad_mask(future_valid, B, T, h.device)
        h = h + self.self_attn(h, src_key_padding_mask=pad)
        h = self.decoder(h, memory, tgt_key_padding_mask=pad, memory_key_padding_mask=memory_pad)
        xyz = self.output_proj(h).view(B, T, 2, 3)
        rot = self.rot_output_proj(h).view(B, T, 2, 6)
        return torch.cat([xyz, rot], dim=-1).reshape(B, T, 18)

    def forward(
        self,
        x_t: Tensor,
        t: Tensor,
        past: Tensor,
        waypoints: Tensor,
        waypoint_steps: Tensor,
        image_feature: Tensor | None = None,
        action_embedding: Tensor | None = None,
        context: Tensor | None = None,
        context_valid: Tensor | None = None,
        future_valid: Tensor | None = None,
    ) -> Tensor:
        memory, mpad = self.encode(
            past, waypoints, waypoint_steps, image_feature, action_embedding, context, context_valid
        )
        return self.decode(x_t, t, memory, mpad, future_valid)


# ---------------------------------------------------------------------------- objective


def _masked_mse(err2: Tensor, valid: Tensor) -> Tensor:
    """err2 (B,T,D) squared errors, valid (B,T) -> mean over valid (step, dim) entries."""
    w = valid.to(err2.dtype)[..., None]
    return (err2 * w).sum() / (w.sum() * err2.shape[-1]).clamp_min(1.0)


def flow_matching_loss(
    model: MotionExpert,
    batch: Mapping[str, Tensor],
    generator: torch.Generator | None = None,
    rot_weight: float = 0.5,
    return_parts: bool = False,
) -> Tensor | tuple[Tensor, dict[str, Tensor]]:
    """Rectified-flow loss (§2.2): x_t = (1-t)ε + t x₁, v* = x₁ - ε.

    ``batch``: ``future`` (B,50,18) FM layout, optional ``future_valid`` (B,50) bool, plus the
    :meth:`MotionExpert.encode` inputs (``past``, ``waypoints``, ``waypoint_steps``,
    ``image_feature``/``action_embedding`` or ``context``, optional ``context_valid``).
    Loss = MSE_valid(xyz dims) + rot_weight · MSE_valid(6D dims).
    """
    x1 = batch["future"]
    B, T, D = x1.shape
    dev = x1.device
    t = torch.rand(B, device=dev, dtype=x1.dtype, generator=generator)
    eps = torch.randn(B, T, D, device=dev, dtype=x1.dtype, generator=generator)
    tt = t[:, None, None]
    x_t = (1 - tt) * eps + tt * x1
    target = x1 - eps
    fv = batch.get("future_valid")
    kw = {k: batch[k] for k in CONTEXT_KEYS if k in batch}
    v = model(x_t, t, future_valid=fv, **kw)
    valid = torch.ones(B, T, dtype=torch.bool, device=dev) if fv is None else fv.to(dev)
    err2 = (v - target) ** 2
    xyz = torch.as_tensor(FM_XYZ_DIMS, device=dev)
    rot = torch.as_tensor(FM_ROT_DIMS, device=dev)
    l_xyz = _masked_mse(err2[..., xyz], valid)
    l_rot = _masked_mse(err2[..., rot], valid)
    loss = l_xyz + rot_weight * l_rot
    if return_parts:
        return loss, {"xyz": l_xyz.detach(), "rot": l_rot.detach()}
    return loss


# ---------------------------------------------------------------------------- sampling


@overload
def _repeat(x: Tensor, k: int) -> Tensor: ...


@overload
def _repeat(x: Tensor | None, k: int) -> Tensor | None: ...


def _repeat(x: Tensor | None, k: int) -> Tensor | None:
    return None if x is None else torch.as_tensor(x).repeat_interleave(k, dim=0)


@torch.no_grad()
def sample(
    model: MotionExpert,
    past: Tensor,
    waypoints: Tensor,
    waypoint_steps: Tensor,
    image_feature: Tensor | None = None,
    action_embedding: Tensor | None = None,
    context: Tensor | None = None,
    context_valid: Tensor | None = None,
    num_samples: int = SamplingConfig.samples,
    steps: int = SamplingConfig.flow_steps,
    generator: torch.Generator | None = None,
    x0: Tensor | None = None,
    solver: Solver = SamplingConfig.solver,
) -> Tensor:
    """K trajectories per condition: the flow's ODE integrated from noise in `steps` steps.

    x ~ N(0, I) of shape (B·K, 50, 18) (or ``x0``, same shape). "euler" is the official sampler,
    explicit Euler with midpoint times (§2.2 "Sampling"): x <- x + v(x, (i+0.5)/N)/N for i in
    0..N-1; "midpoint", "heun" and "rk4" are the higher-order Runge-Kutta steps
    (sampling.Solver). The context is encoded ONCE. Returns (B, K, 50, 18).
    Runs in whatever train/eval mode the model is in (call ``model.eval()`` first).
    """
    if steps < 1 or num_samples < 1:
        raise ValueError("steps and num_samples must be >= 1")
    cfg = model.cfg
    K = num_samples
    memory, mpad = model.encode(
        _repeat(past, K),
        _repeat(waypoints, K),
        _repeat(waypoint_steps, K),
        _repeat(image_feature, K),
        _repeat(action_embedding, K),
        _repeat(context, K),
        _repeat(context_valid, K),
    )
    BK = memory.shape[0]
    shape = (BK, cfg.future_steps, cfg.action_dim)
    if x0 is None:
        x = torch.randn(shape, device=memory.device, dtype=memory.dtype, generator=generator)
    else:
        if tuple(x0.shape) != shape:
            raise ValueError(f"x0 must be {shape}, got {tuple(x0.shape)}")
        x = x0.to(device=memory.device, dtype=memory.dtype).clone()
    def v(x: Tensor, t: float) -> Tensor:
        return model.decode(x, torch.full((BK,), t, device=x.device, dtype=x.dtype), memory, mpad)

    dt = 1.0 / steps
    for i in range(steps):
        t = i * dt
        if solver == "euler":
            x = x + dt * v(x, t + 0.5 * dt)
        elif solver == "midpoint":
            x = x + dt * v(x + 0.5 * dt * v(x, t), t + 0.5 * dt)
        elif solver == "heun":
            k1 = v(x, t)
            x = x + 0.5 * dt * (k1 + v(x + dt * k1, t + dt))
        elif solver == "rk4":
            k1 = v(x, t)
            k2 = v(x + 0.5 * dt * k1, t + 0.5 * dt)
            k3 = v(x + 0.5 * dt * k2, t + 0.5 * dt)
            x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + v(x + dt * k3, t + dt))
        else:
            raise ValueError(f"unknown flow solver {solver!r}")
    return x.view(BK // K, K, cfg.future_steps, cfg.action_dim)
