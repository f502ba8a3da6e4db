"""Read (and write) the official EgoMAN prediction files (egoman-format.md §1.1, §1.6).

Three different 18/19-vector layouts meet here, so each has exactly one splitter (and joiner):
  pred_start/contact/end (19): [tau, L_xyz, R_xyz, L_6d, R_6d]
  ori_pred_wrist_pose   (18): [L_xyz, L_6d, R_xyz, R_6d]   (motion-expert layout)
  pre_wrist_pose        (18): [L_xyz, R_xyz, L_6d, R_6d]   (reasoning-module layout)
"""

from __future__ import annotations

import pickle
import re
from pathlib import Path

import numpy as np

from egoman_robot.egoman.camera import read_intrinsics
from egoman_robot.egoman.rotations import (
    matrix_to_rot6d_rows,
    quat_xyzw_to_matrix,
    rot6d_rows_to_matrix,
)
from egoman_robot.egoman.safe_pickle import safe_load_pickle
from egoman_robot.egoman.types import (
    FPS,
    HORIZON_S,
    LAST_TRUSTED_STEP,
    STAGES,
    PastMotion,
    Prediction,
    Waypoint,
    WristTrajectory,
)
from egoman_robot.atomic_write import atomic_write
from egoman_robot.errors import EgomanError

NUM_FUTURE_STEPS = 50  # the motion expert always emits 50 steps; the tail is garbage
NUM_PAST_FRAMES = 5
EMBEDDING_DIM = 768
STEPS_PER_TAU = round(HORIZON_S * FPS)  # tau = seconds / 4.5, so step = round(45 * tau)
PAST_TIMES_S = np.arange(-NUM_PAST_FRAMES, 0) / FPS  # -0.5 ... -0.1 s
_QUAT_NORM_TOL = 1e-2
_LEFT = re.compile(r"\bleft hands?\b")
_RIGHT = re.compile(r"\bright hands?\b")
_BOTH = re.compile(r"\bboth hands?\b")
_STAGE_FIELDS = {stage: f"pred_{stage}" for stage in STAGES}


def acting_hands_from_text(text: str) -> tuple[str, ...] | None:
    """Which hands an intent names ("... with left hand"); None if it does not say."""
    t = text.lower()
    left, right = bool(_LEFT.search(t)), bool(_RIGHT.search(t))
    if _BOTH.search(t) or (left and right):
        return ("left", "right")
    if left:
        return ("left",)
    if right:
        return ("right",)
    return None


def tau_to_step(tau: float) -> int:
    """Official frame index of a normalised time: round(45 * clip(tau, 0, 1))."""
    return int(np.rint(STEPS_PER_TAU * np.clip(tau, 0.0, 1.0)))


# ---------------------------------------------------------------- layout splitters


def _split_waypoint_vec(v: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """19 -> tau, pos (2, 3), 6D (2, 6)."""
    return float(v[0]), v[1:7].reshape(2, 3), v[7:19].reshape(2, 6)


def _split_trajectory(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 18) motion-expert layout -> pos (..., 2, 3), 6D (..., 2, 6)."""
    per_hand = x.reshape(x.shape[:-1] + (2, 9))
    return per_hand[..., :3], per_hand[..., 3:]


def _split_past(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 18) reasoning layout -> pos (..., 2, 3), 6D (..., 2, 6)."""
    lead = x.shape[:-1]
    return x[..., :6].reshape(lead + (2, 3)), x[..., 6:].reshape(lead + (2, 6))


# ---------------------------------------------------------------- reading


class _Record:
    """One record of a prediction file, with errors that name file, index and field."""

    def __init__(self, record: object, path: Path, index: int) -> None:
        self.where = f"{path} record {index}"
        if not isinstance(record, dict):
            raise EgomanError(f"{self.where}: expected a dict, got {type(record).__name__}")
        self.record = record

    def fail(self, field: str, problem: str) -> EgomanError:
        return EgomanError(f"{self.where}: field '{field}' {problem}")

    def get(self, field: str) -> object:
        if field not in self.record:
            raise self.fail(field, "is missing")
        return self.record[field]

    def text(self, field: str) -> str:
        value = self.get(field)
        if not isinstance(value, str):
            raise self.fail(field, f"must be a string, got {type(value).__name__}")
        return value

    def array(self, field: str, shape: tuple[int | None, ...]) -> np.ndarray:
        """A finite float64 array of `shape` (None = any length >= 1)."""
        try:
            raw = np.asarray(self.get(field))
        except ValueError:  # ragged nested lists
            raise self.fail(field, "is not a rectangular array") from None
        if raw.dtype.kind not in "fiu":
            raise self.fail(field, f"must be numeric, got dtype {raw.dtype}")
        if raw.ndim != len(shape) or any(
            got == 0 or (want is not None and got != want) for got, want in zip(raw.shape, shape)
        ):
            pretty = "(" + ", ".join("K" if s is None else str(s) for s in shape) + ")"
            raise self.fail(field, f"has shape {raw.shape}, expected {pretty}")
        if not np.all(np.isfinite(raw)):
            raise self.fail(field, "contains NaN or inf")
        return raw.astype(np.float64)

    def rotations(self, field: str, a6: np.ndarray) -> np.ndarray:
        try:
            return rot6d_rows_to_matrix(a6)
        except ValueError as e:
            raise self.fail(field, f"has a {e}") from None


def _waypoints(rec: _Record) -> dict[str, Waypoint]:
    vecs = {stage: rec.array(name, (19,)) for stage, name in _STAGE_FIELDS.items()}
    # Steps beyond 43 are never trusted, and CONTACT cannot come after END.
    end_step = min(tau_to_step(vecs["end"][0]), LAST_TRUSTED_STEP)
    steps = {"start": 0, "contact": min(tau_to_step(vecs["contact"][0]), end_step), "end": end_step}
    waypoints = {}
    for stage, vec in vecs.items():
        _, pos, a6 = _split_waypoint_vec(vec)  # START's tau is garbage: START is step 0 by definition
        rot = rec.rotations(_STAGE_FIELDS[stage], a6)
        waypoints[stage] = Waypoint(stage, steps[stage] / FPS, steps[stage], pos, rot)
    return waypoints


def _trajectory(rec: _Record, end_step: int) -> WristTrajectory:
    raw = rec.array("ori_pred_wrist_pose", (None, NUM_FUTURE_STEPS, 18))
    pos, a6 = _split_trajectory(raw[:, : end_step + 1])  # END is the last valid step, inclusive
    rot = rec.rotations("ori_pred_wrist_pose", a6)
    return WristTrajectory(np.arange(end_step + 1) / FPS, pos, rot)


def _past_from_record(rec: _Record) -> PastMotion | None:
    raw = rec.array("pre_wrist_pose", (NUM_PAST_FRAMES, 18))
    if not raw.any():  # the demo writes zeros when no past motion was given
        return None
    pos, a6 = _split_past(raw)
    return PastMotion(PAST_TIMES_S.copy(), pos, rec.rotations("pre_wrist_pose", a6))


def _embedding(rec: _Record) -> np.ndarray | None:
    emb = rec.array("pred_act_emb", (None,))  # 768 (CLIP) officially; our predictor's MiniLM space is 384
    return emb if emb.any() else None  # all zeros = "no embedding" (see write_predictions)


def _read_record(record: object, path: Path, index: int) -> Prediction:
    rec = _Record(record, path, index)
    intent = rec.text("intention")
    image_name = Path(rec.text("image")).name  # siblings only: never follow directories
    waypoints = _waypoints(rec)
    trajectory = _trajectory(rec, waypoints["end"].step)

    image_path = intrinsics = None
    past = _past_from_record(rec)
    if image_name:
        stem = Path(image_name).stem
        if (path.parent / image_name).is_file():
            image_path = path.parent / image_name
        if (intri := path.parent / f"{stem}+cam_intri.json").is_file():
            intrinsics = read_intrinsics(intri)
        if (npy := path.parent / f"{stem}+past_motion.npy").is_file():
            past = read_past_motion(npy)  # full-precision quaternions beat the 6D copy

    meta = {"question": rec.record["question"]} if isinstance(rec.record.get("question"), str) else {}
    return Prediction(
        intent=intent,
        acting_hands=acting_hands_from_text(intent) or (),
        trajectory=trajectory,
        waypoints=waypoints,
        action_embedding=_embedding(rec),
        past_motion=past,
        image_path=image_path,
        intrinsics=intrinsics,
        source=f"{path}#{index}",
        meta=meta,
    )


def read_predictions(path: str | Path) -> list[Prediction]:
    """Read an official prediction pickle (`*_result.pkl` or the batch file).

    acting_hands is () when the intent text names no hand; the caller picks a default.
    """
    path = Path(path)
    data = safe_load_pickle(path)
    records = [data] if isinstance(data, dict) else data
    if not isinstance(records, list):
        raise EgomanError(f"{path}: expected a list of prediction dicts, got {type(data).__name__}")
    if not records:
        raise EgomanError(f"{path}: contains no predictions")
    return [_read_record(record, path, i) for i, record in enumerate(records)]


def prediction_from_record(record: dict, source: str = "prediction") -> Prediction:
    """One official prediction dict (as a model emits it, before any file) -> Prediction,
    through the same checks and horizon rule as read_predictions; no sibling files are read."""
    if isinstance(record, dict) and record.get("image"):
        record = {**record, "image": ""}  # no folder to look in
    return _read_record(record, Path(source), 0)


def read_past_motion(path: str | Path) -> PastMotion:
    """Read a `+past_motion.npy`: (5, 2, 7) [x, y, z, qx, qy, qz, qw], [left, right]."""
    try:
        raw = np.load(path, allow_pickle=False)  # never unpickle from an npy either
    except OSError as e:
        raise EgomanError(f"cannot open {path}: {e.strerror or e}") from None
    except (ValueError, EOFError) as e:
        raise EgomanError(f"cannot read {path}: not a plain numpy array ({e})") from None
    if not isinstance(raw, np.ndarray) or raw.dtype.kind not in "fiu":
        raise EgomanError(f"{path}: expected a numeric array")
    if raw.shape != (NUM_PAST_FRAMES, 2, 7):
        raise EgomanError(f"{path}: has shape {raw.shape}, expected (5, 2, 7)")
    raw = raw.astype(np.float64)
    if not np.all(np.isfinite(raw)):
        raise EgomanError(f"{path}: contains NaN or inf")
    norms = np.linalg.norm(raw[..., 3:], axis=-1)
    if np.any(np.abs(norms - 1.0) > _QUAT_NORM_TOL):
        raise EgomanError(
            f"{path}: quaternions must have unit norm, got norms {norms.min():.3g}..{norms.max():.3g}"
        )
    return PastMotion(PAST_TIMES_S.copy(), raw[..., :3], quat_xyzw_to_matrix(raw[..., 3:]))


# ---------------------------------------------------------------- writing


def _join_waypoint(tau: float, wp: Waypoint) -> list[float]:
    """Inverse of _split_waypoint_vec, as plain floats like the official lists."""
    six = matrix_to_rot6d_rows(wp.rot_cam)
    return [float(x) for x in (tau, *wp.pos_cam.reshape(6), *six.reshape(12))]


def _join_trajectory(pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Inverse of _split_trajectory: (..., 2, 3) + (..., 2, 3, 3) -> (..., 18)."""
    per_hand = np.concatenate([pos, matrix_to_rot6d_rows(rot)], axis=-1)
    return per_hand.reshape(pos.shape[:-2] + (18,))


def _join_past(pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Inverse of _split_past: (..., 2, 3) + (..., 2, 3, 3) -> (..., 18)."""
    lead = pos.shape[:-2]
    six = matrix_to_rot6d_rows(rot)
    return np.concatenate([pos.reshape(lead + (6,)), six.reshape(lead + (12,))], axis=-1)


def _record_of(pred: Prediction) -> dict:
    traj = _join_trajectory(pred.trajectory.pos_cam, pred.trajectory.rot_cam)  # (K, T, 18)
    pad = np.repeat(traj[:, -1:], NUM_FUTURE_STEPS - traj.shape[1], axis=1)  # tail: hold the last step
    question = f"Where will the hands move to {pred.intent}?<HOI_QUERY>"  # the demo's wording
    if pred.past_motion is None:
        past = np.zeros((NUM_PAST_FRAMES, 18))  # what the demo writes without past motion
    else:
        past = _join_past(pred.past_motion.pos_cam, pred.past_motion.rot_cam)
        tokens = "<past_motion>" * NUM_PAST_FRAMES
        question = f"Given the past wrist motion: {tokens}. {question}"
    emb = np.zeros(EMBEDDING_DIM) if pred.action_embedding is None else pred.action_embedding
    wps = pred.waypoints
    return {
        "intention": pred.intent,
        "question": pred.meta.get("question", question),
        "image": pred.image_path.name if pred.image_path else "",
        "pre_wrist_pose": past,
        "wrist_pose": np.full((3, 23), -1000.0),  # GT placeholder, as at inference
        "prediction": "<ACT><START><CONTACT><END><|im_end|>",
        # tau = step / 45 reads back to exactly the same step; START's tau is unused.
        "pred_start": _join_waypoint(0.0, wps["start"]),
        "pred_contact": _join_waypoint(wps["contact"].step / STEPS_PER_TAU, wps["contact"]),
        "pred_end": _join_waypoint(wps["end"].step / STEPS_PER_TAU, wps["end"]),
        "pred_act_emb": [float(x) for x in emb],
        "ori_pred_wrist_pose": np.concatenate([traj, pad], axis=1).astype(np.float32),
    }


def write_predictions(predictions: list[Prediction], path: str | Path) -> None:
    """Write predictions in the official layout, readable by read_predictions."""
    if not predictions:
        raise EgomanError(f"refusing to write {path}: no predictions given")
    for pred in predictions:
        # The official layout has no horizon field: the END step is what marks it.
        if pred.trajectory.num_steps != pred.end_step + 1 or pred.end_step > LAST_TRUSTED_STEP:
            raise EgomanError(
                f"cannot write {pred.source or pred.intent!r}: its trajectory has "
                f"{pred.trajectory.num_steps} steps, but must run from step 0 to the END step "
                f"{pred.end_step} (at most {LAST_TRUSTED_STEP})"
            )
    records = [_record_of(pred) for pred in predictions]
    try:
        with atomic_write(path) as fh:  # a failed write never leaves half a file
            pickle.dump(records, fh, protocol=4)
    except OSError as e:
        raise EgomanError(f"cannot write {path}: {e.strerror or e}") from None
