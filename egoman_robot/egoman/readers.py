"""Read (and write) the official EgoMAN prediction files (egoman-format.md §1.1, §1.6).

Three vector layouts meet here, split and joined by egoman.format's one splitter/joiner each:
  pred_start/contact/end (19): [tau, L_xyz, R_xyz, L_6d, R_6d]   (waypoint)
  ori_pred_wrist_pose   (18): [L_xyz, L_6d, R_xyz, R_6d]        (FM, motion-expert layout)
  pre_wrist_pose        (18): [L_xyz, R_xyz, L_6d, R_6d]        (pre, reasoning-module layout)
A prediction's horizon is cut by format.trusted_steps; its hands come from the intent's text.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path

import numpy as np

from egoman_robot.atomic_write import atomic_write
from egoman_robot.egoman.camera import read_intrinsics
from egoman_robot.egoman.format import (
    FPS,
    FUTURE_STEPS,
    LAST_TRUSTED_STEP,
    MISSING,
    PAST_FRAMES,
    PAST_TIMES_S,
    POSE_DIM,
    PREDICTION_TEXT,
    ROW_DIM,
    STEPS_PER_TAU,
    WAYPOINT_DIM,
    join_fm,
    join_pre,
    join_waypoint,
    quaternion_norm_problem,
    question_for,
    split_fm,
    split_pre,
    split_waypoint,
    trusted_steps,
)
from egoman_robot.egoman.intent_text import acting_hands_from_text
from egoman_robot.egoman.rotations import (
    matrix_to_rot6d_rows,
    quat_xyzw_to_matrix,
    rot6d_rows_to_matrix,
)
from egoman_robot.egoman.safe_pickle import safe_load_pickle
from egoman_robot.egoman.types import (
    STAGES,
    PastMotion,
    Prediction,
    Waypoint,
    WristTrajectory,
)
from egoman_robot.errors import EgomanError
from egoman_robot.file_limits import MAX_NPY_BYTES, read_bytes, read_npy

EMBEDDING_DIM = 768  # CLIP ViT-L/14 text space of the official pred_act_emb
_STAGE_FIELDS = {stage: f"pred_{stage}" for stage in STAGES}
# No field of a prediction comes near this (metres, 6D rows, tau, a unit embedding) up to its END
# step: beyond it a value is damage, and squaring it (rotation norms) would overflow.
MAX_ABS_VALUE = 1e6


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

    def array(self, field: str, shape: tuple[int | None, ...], bounded: bool = True) -> np.ndarray:
        """A finite float64 array of `shape` (None = any length >= 1), within ±MAX_ABS_VALUE if `bounded`."""
        try:
            raw = np.asarray(self.get(field))
        except (ValueError, TypeError, OverflowError):  # ragged nested lists, ints beyond int64
            raise self.fail(field, "is not a rectangular array of numbers") from None
        if raw.dtype.kind not in "fiu":
            raise self.fail(field, f"must be numeric, got dtype {raw.dtype}")
        if raw.ndim != len(shape) or any(
            got == 0 or (want is not None and got != want) for got, want in zip(raw.shape, shape)
        ):
            pretty = "(" + ", ".join("K" if s is None else str(s) for s in shape) + ")"
            raise self.fail(field, f"has shape {raw.shape}, expected {pretty}")
        if not np.all(np.isfinite(raw)):
            raise self.fail(field, "contains NaN or inf")
        if bounded:
            self.bounded(field, raw)
        return raw.astype(np.float64)

    def bounded(self, field: str, values: np.ndarray) -> None:
        if np.abs(values).max() > MAX_ABS_VALUE:
            raise self.fail(field, f"has values beyond ±{MAX_ABS_VALUE:g}")

    def rotations(self, field: str, a6: np.ndarray) -> np.ndarray:
        try:
            return rot6d_rows_to_matrix(a6)
        except ValueError as e:
            raise self.fail(field, f"has a {e}") from None


def _waypoints(rec: _Record) -> dict[str, Waypoint]:
    vecs = {stage: rec.array(name, (WAYPOINT_DIM,)) for stage, name in _STAGE_FIELDS.items()}
    contact_step, end_step = trusted_steps(vecs["contact"][0], vecs["end"][0])
    steps = {"start": 0, "contact": contact_step, "end": end_step}
    waypoints = {}
    for stage, vec in vecs.items():
        _, pos, a6 = split_waypoint(vec)  # START's tau is garbage: START is step 0 by definition
        rot = rec.rotations(_STAGE_FIELDS[stage], a6)
        waypoints[stage] = Waypoint(stage, steps[stage] / FPS, steps[stage], pos, rot)
    return waypoints


def _trajectory(rec: _Record, end_step: int) -> WristTrajectory:
    raw = rec.array("ori_pred_wrist_pose", (None, FUTURE_STEPS, POSE_DIM), bounded=False)  # its tail is garbage
    trusted = raw[:, : end_step + 1]  # END is the last valid step, inclusive
    rec.bounded("ori_pred_wrist_pose", trusted)
    pos, a6 = split_fm(trusted)
    rot = rec.rotations("ori_pred_wrist_pose", a6)
    return WristTrajectory(np.arange(end_step + 1) / FPS, pos, rot)


def _past_from_record(rec: _Record) -> PastMotion | None:
    raw = rec.array("pre_wrist_pose", (PAST_FRAMES, POSE_DIM))
    if not raw.any():  # the demo writes zeros when no past motion was given
        return None
    pos, a6 = split_pre(raw)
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
        image_path = _sibling(path, image_name)
        if intri := _sibling(path, f"{stem}+cam_intri.json"):
            intrinsics = read_intrinsics(intri)
        if npy := _sibling(path, f"{stem}+past_motion.npy"):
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


def _sibling(path: Path, name: str) -> Path | None:
    """The file `name` beside `path`, or None: a name the file system cannot hold (too long,
    a NUL byte) names no file either."""
    sibling = path.parent / name
    try:
        return sibling if sibling.is_file() else None
    except (OSError, ValueError):
        return None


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
    """Read a `+past_motion.npy`: (5, 2, 7) [x, y, z, qx, qy, qz, qw], [left, right]. Its
    header is checked (numeric, that shape) before its data is read; it is never unpickled."""
    data = read_bytes(path, MAX_NPY_BYTES, "past-motion file")
    raw = read_npy(io.BytesIO(data), str(path), MAX_NPY_BYTES, shape=(PAST_FRAMES, 2, 7))
    if raw.dtype.kind not in "fiu":
        raise EgomanError(f"{path}: expected a numeric array, got dtype {raw.dtype}")
    raw = raw.astype(np.float64)
    if not np.all(np.isfinite(raw)):
        raise EgomanError(f"{path}: contains NaN or inf")
    if np.abs(raw).max() > MAX_ABS_VALUE:
        raise EgomanError(f"{path}: has values beyond ±{MAX_ABS_VALUE:g}")
    if (problem := quaternion_norm_problem(raw[..., 3:])) is not None:
        raise EgomanError(f"{path}: {problem}")
    return PastMotion(PAST_TIMES_S.copy(), raw[..., :3], quat_xyzw_to_matrix(raw[..., 3:]))


# ---------------------------------------------------------------- writing


def _record_of(pred: Prediction) -> dict:
    traj = join_fm(pred.trajectory.pos_cam, matrix_to_rot6d_rows(pred.trajectory.rot_cam))  # (K, T, 18)
    pad = np.repeat(traj[:, -1:], FUTURE_STEPS - traj.shape[1], axis=1)  # tail: hold the last step
    if pred.past_motion is None:
        past = np.zeros((PAST_FRAMES, POSE_DIM))  # what the demo writes without past motion
    else:
        past = join_pre(pred.past_motion.pos_cam, matrix_to_rot6d_rows(pred.past_motion.rot_cam))
    question = question_for(pred.intent, past_motion=pred.past_motion is not None)  # the demo's wording
    emb = np.zeros(EMBEDDING_DIM) if pred.action_embedding is None else pred.action_embedding

    def waypoint(stage: str, tau: float) -> list[float]:
        wp = pred.waypoints[stage]
        return join_waypoint(tau, wp.pos_cam, matrix_to_rot6d_rows(wp.rot_cam))

    wps = pred.waypoints
    return {
        "intention": pred.intent,
        "question": pred.meta.get("question", question),
        "image": pred.image_path.name if pred.image_path else "",
        "pre_wrist_pose": past,
        "wrist_pose": np.full((3, ROW_DIM), MISSING),  # GT placeholder, as at inference
        "prediction": PREDICTION_TEXT,
        # tau = step / 45 reads back to exactly the same step; START's tau is unused.
        "pred_start": waypoint("start", 0.0),
        "pred_contact": waypoint("contact", wps["contact"].step / STEPS_PER_TAU),
        "pred_end": waypoint("end", wps["end"].step / STEPS_PER_TAU),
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
