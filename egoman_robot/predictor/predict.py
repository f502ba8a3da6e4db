"""Run a trained predictor on images: inputs -> batch -> official prediction records ->
Prediction objects (through the same reader as official files, so both are handled alike).

The records follow the official `*_result.pkl` layout (egoman-format.md §1.6): pred_start /
pred_contact / pred_end 19-vectors [τ, L_xyz, R_xyz, L_6d, R_6d], pred_act_emb (ours: 384-d
MiniLM space), ori_pred_wrist_pose (K, 50, 18) FM layout, pre_wrist_pose (5, 18).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from egoman_robot.egoman.format import (
    MISSING,
    PAST_FRAMES,
    POSE_DIM,
    PREDICTION_TEXT,
    ROW_DIM,
    question_for,
    waypoint_of_row,
)
from egoman_robot.egoman.intent_text import with_hands
from egoman_robot.egoman.readers import prediction_from_record
from egoman_robot.egoman.types import HANDS, PastMotion, Prediction
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.config import VARIANTS
from egoman_robot.predictor.dataset import image_tensor, past_vector
from egoman_robot.predictor.model import EgomanModel
from egoman_robot.predictor.sampling import SamplingConfig, Solver
from egoman_robot.predictor.text import TextEncoder

ASSET_CHECKPOINT = Path(__file__).resolve().parents[2] / "assets" / "checkpoints" / "egoman_small.pt"


@dataclass(frozen=True)
class PredictorInput:
    """One query: the upright egocentric image at t0, the intent, the past 0.5 s (or None)."""

    image: np.ndarray  # (H, W, 3) uint8, upright
    intent: str
    past: PastMotion | None = None
    image_name: str = ""
    image_feature: np.ndarray | None = None  # a precomputed vector (e.g. DINOv3) for a model trained on them


def with_hand(intent: str, hand: str | None) -> str:
    """The intent as the model was trained on it: naming the hand ('... with right hand').
    An intent that already names a hand is kept; otherwise `hand` (default right) is appended."""
    return with_hands(" ".join(intent.split()), HANDS if hand == "both" else (hand or "right",))


def make_batch(inputs: Sequence[PredictorInput], image_size: int, text: TextEncoder) -> dict[str, Any]:
    if not inputs:
        raise EgomanError("nothing to predict")
    intents = [q.intent for q in inputs]
    past = [past_vector(q.past) if q.past is not None else np.zeros((PAST_FRAMES, POSE_DIM), np.float32)
            for q in inputs]
    batch = {
        "image": torch.stack([image_tensor(q.image, image_size) for q in inputs]),
        "past": torch.from_numpy(np.stack(past)),
        "intent_embedding": torch.from_numpy(text.encode(intents)),
        "intent": intents,
        "question": [question_for(i) for i in intents],
    }
    if all(q.image_feature is not None for q in inputs):
        batch["image_feature"] = torch.from_numpy(np.stack([np.asarray(q.image_feature, np.float32) for q in inputs]))
    return batch


def _row19(row23: np.ndarray) -> list[float]:
    return [float(x) for x in waypoint_of_row(row23)]


def official_records(inputs: Sequence[PredictorInput], batch: dict[str, Any], waypoints: np.ndarray,
                     action: np.ndarray, futures: np.ndarray) -> list[dict]:
    """Model outputs -> the official per-image result dicts."""
    records = []
    for i, q in enumerate(inputs):
        records.append({
            "intention": q.intent,
            "question": batch["question"][i],
            "image": q.image_name,
            "pre_wrist_pose": batch["past"][i].numpy().astype(np.float64),
            "wrist_pose": np.full((3, ROW_DIM), MISSING),
            "prediction": PREDICTION_TEXT,
            "pred_start": _row19(waypoints[i, 0]),
            "pred_contact": _row19(waypoints[i, 1]),
            "pred_end": _row19(waypoints[i, 2]),
            "pred_act_emb": [float(x) for x in action[i]],
            "ori_pred_wrist_pose": futures[i].astype(np.float32),
        })
    return records


class Predictor:
    """A loaded model plus its text encoder; `predict` gives records and Predictions."""

    def __init__(self, model: EgomanModel, text: TextEncoder | None = None, source: str = "") -> None:
        self.model = model.eval()
        self.text = text or TextEncoder()
        self.source = source

    @classmethod
    def load(cls, path: str | Path | None = None) -> Predictor:
        from egoman_robot.predictor.checkpoint import load_predictor

        path = Path(path) if path else ASSET_CHECKPOINT
        return cls(load_predictor(path), source=str(path))

    @property
    def image_size(self) -> int:
        return self.model.cfg.backbone.image_size

    def records(self, inputs: Sequence[PredictorInput], samples: int = SamplingConfig.samples,
                steps: int = SamplingConfig.flow_steps, seed: int = 0,
                variant: str = "full", solver: Solver = SamplingConfig.solver) -> list[dict]:
        if samples < 1 or steps < 1:
            raise EgomanError(f"samples ({samples}) and flow steps ({steps}) must be >= 1")
        if variant not in VARIANTS:
            raise EgomanError(f"unknown variant {variant!r}; known: {', '.join(VARIANTS)}")
        batch = make_batch(inputs, self.image_size, self.text)
        generator = torch.Generator().manual_seed(seed)
        tokens, futures = self.model.trajectories(batch, variant, samples, steps, generator, solver)
        return official_records(inputs, batch, tokens.waypoints.numpy(), tokens.action_embedding.numpy(),
                                futures.numpy())

    def predict(self, inputs: Sequence[PredictorInput], samples: int = SamplingConfig.samples,
                steps: int = SamplingConfig.flow_steps, seed: int = 0,
                variant: str = "full", solver: Solver = SamplingConfig.solver) -> list[Prediction]:
        preds = []
        for q, rec in zip(inputs, self.records(inputs, samples, steps, seed, variant, solver)):
            pred = prediction_from_record(rec, source=f"{self.source or 'predictor'}:{variant}")
            preds.append(replace(pred, past_motion=q.past, meta={**pred.meta, "variant": variant}))
        return preds

