"""Training tensors from EgoMAN annotation records (ours or the real dataset's), as the official
joint-finetune loader builds them (egoman-format.md §1.5 "Tensors the loaders build").

Per record:
  image             (3, S, S) float in [0, 1], the upright image resized to S
  past              (5, 18) pre layout [L_xyz, R_xyz, L_6d, R_6d]
  target_waypoints  (3, 23) START/CONTACT/END [τ, L_xyz, R_xyz, uv(4), L_6d, R_6d], MISSING where
                    unsupervised: START's τ always; the idle hand's CONTACT/END fields for a
                    one-hand phrase; uv of a wrist outside the image
  waypoints         (3, 18) GT waypoint tokens in the FM layout (motion pretraining), both hands
  waypoint_steps    (3,) [0, contact step, end step]
  future, future_valid  (50, 18) FM layout, (50,) True for steps 0..END
  intent_embedding  (384,) MiniLM of the intent (hand included); target_act (384,) of the act caption
  intent, question, action  strings

One deliberate difference: for a one-hand phrase whose acting wrist is outside the image at
CONTACT or END, the official loader drops the row; we keep its 3D and rotation (our 3D is
exact, not lifted from 2D) and mask only its uv.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from PIL import Image

from egoman_robot.egoman.format import (
    FUTURE_STEPS,
    MISSING,
    ROW_DIM,
    join_pre,
    question_for,
    row_rot,
    row_uv,
    row_xyz,
)
from egoman_robot.egoman.records import TrainingRecord
from egoman_robot.egoman.rotations import matrix_to_rot6d_rows
from egoman_robot.egoman.types import HANDS, STAGES
from egoman_robot.errors import EgomanError
from egoman_robot.file_limits import image_dimensions, read_rgb
from egoman_robot.predictor.layouts import pre_to_fm
from egoman_robot.predictor.text import TextEncoder, action_caption


def image_tensor(rgb: np.ndarray, size: int) -> torch.Tensor:
    """(H, W, 3) uint8 upright image -> (3, size, size) float in [0, 1] (bilinear resize)."""
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise EgomanError(f"expected an (H, W, 3) RGB image, got shape {rgb.shape}")
    img = Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8)).resize((size, size), Image.Resampling.BILINEAR)
    return torch.from_numpy(np.asarray(img, dtype=np.float32) / 255.0).permute(2, 0, 1).contiguous()


def load_image(path: Path, size: int) -> torch.Tensor:
    return image_tensor(read_rgb(path), size)  # dimensions checked before decoding


def pre_vector(pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """(..., 2, 3) positions + (..., 2, 3, 3) rotations -> (..., 18) pre layout."""
    return join_pre(pos, matrix_to_rot6d_rows(rot))


def past_vector(record_past) -> np.ndarray:
    return pre_vector(record_past.pos_cam, record_past.rot_cam).astype(np.float32)


def _waypoint_rows(rec: TrainingRecord) -> np.ndarray:
    rows = np.full((3, ROW_DIM), MISSING, dtype=np.float32)
    one_hand = len(rec.acting_hands) == 1
    for i, stage in enumerate(STAGES):
        wp = rec.waypoints[stage]
        R = rec.future_rot[wp.step]
        six = matrix_to_rot6d_rows(R)
        if stage != "start":
            rows[i, 0] = wp.tau
        for h, hand in enumerate(HANDS):
            if one_hand and stage != "start" and hand not in rec.acting_hands:
                continue  # the idle hand's contact/end are not supervised (L587-622)
            rows[i, row_xyz(h)] = wp.pos_cam[h]
            rows[i, row_rot(h)] = six[h]
            if wp.uv[h] is not None:
                rows[i, row_uv(h)] = wp.uv[h]
    return rows


@dataclass
class EncodedRecords:
    """All records of a split as stacked tensors (small enough to keep in memory)."""

    tensors: dict[str, torch.Tensor]  # per record
    strings: dict[str, list[str]]
    images: torch.Tensor  # (n_images, 3, S, S): records share scene images; tensors["image_index"] points here
    image_size: int
    uv_scale: float  # pixels of the records' upright image (the 2D loss divides uv by it)

    def __len__(self) -> int:
        return len(self.strings["intent"])

    def batch(self, index: Sequence[int] | torch.Tensor) -> dict[str, Any]:
        idx = torch.as_tensor(index, dtype=torch.long)
        out: dict[str, Any] = {k: v[idx] for k, v in self.tensors.items()}
        out["image"] = self.images[out.pop("image_index")]
        for k, v in self.strings.items():
            out[k] = [v[i] for i in idx.tolist()]
        return out


def encode_records(records: Sequence[TrainingRecord], image_size: int, text: TextEncoder | None = None,
                   uv_scale: float | None = None, image_features: Mapping[str, np.ndarray] | None = None
                   ) -> EncodedRecords:
    """Stack a list of records into training tensors (images loaded once per file).
    `image_features`: precomputed per-image vectors (e.g. the official DINOv3 dict, keyed by the
    record's `image`), given to the backbone as batch["image_feature"]."""
    if not records:
        raise EgomanError("no training records given")
    text = text or TextEncoder()
    images: dict[Path, torch.Tensor] = {}
    order: dict[Path, int] = {}
    image_index, past, rows, wps, steps, future, valid = [], [], [], [], [], [], []
    for rec in records:
        path = rec.image_path
        if path not in images:
            images[path] = load_image(path, image_size)
        image_index.append(order.setdefault(path, len(order)))
        past.append(past_vector(rec.past))
        rows.append(_waypoint_rows(rec))
        L = rec.num_future_steps
        if L > FUTURE_STEPS:
            raise EgomanError(f"record {rec.name}: {L} future steps, the motion expert has {FUTURE_STEPS}")
        fut = pre_to_fm(pre_vector(rec.future_pos, rec.future_rot)).astype(np.float32)
        pad = np.repeat(fut[-1:], FUTURE_STEPS - L, axis=0)
        future.append(np.concatenate([fut, pad]))
        valid.append(np.arange(FUTURE_STEPS) < L)
        st = [rec.waypoints[s].step for s in STAGES]
        steps.append(st)
        wps.append(fut[st])
    if uv_scale is None:
        uv_scale = float(max(image_dimensions(records[0].image_path)))
    intents = [r.intent for r in records]
    actions = [r.action for r in records]
    tensors = {
        "image_index": torch.as_tensor(image_index, dtype=torch.long),
        "past": torch.from_numpy(np.stack(past)),
        "target_waypoints": torch.from_numpy(np.stack(rows)),
        "waypoints": torch.from_numpy(np.stack(wps)),
        "waypoint_steps": torch.as_tensor(steps, dtype=torch.long),
        "future": torch.from_numpy(np.stack(future)),
        "future_valid": torch.from_numpy(np.stack(valid)),
        "intent_embedding": torch.from_numpy(text.encode(intents)),
        "target_act": torch.from_numpy(text.encode([action_caption(a) for a in actions])),
    }
    if image_features is not None:
        missing = next((r.image for r in records if r.image not in image_features), None)
        if missing is not None:
            raise EgomanError(f"no precomputed image feature for {missing!r}")
        tensors["image_feature"] = torch.from_numpy(
            np.stack([np.asarray(image_features[r.image], dtype=np.float32).reshape(-1) for r in records]))
    strings = {"intent": intents, "question": [question_for(i) for i in intents], "action": actions,
               "name": [r.name for r in records]}
    return EncodedRecords(tensors, strings, torch.stack(list(images.values())), image_size, uv_scale)
