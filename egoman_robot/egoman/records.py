"""Training records in the official EgoMAN annotation layout (egoman-format.md §1.5).

EgoMAN's finetune/test annotation files (`egoman_finetune.pkl`, `egoman-test-final.pkl`) are
pickled lists of dicts built by `dataset/scripts/step5_reason_numeric_qa_generator.py`
(L885-941). `TrainingRecord` is the typed form of one such dict; `record_to_official` writes
exactly that dict layout and `record_from_official` reads it back, from our simulated records
or from the real dataset files, so one training loader serves both.

The official dict, per record (T = 5 past + L future frames, 10 Hz, raw Aria camera frame at t0):

  image, video       str: image path relative to the dataset's image root; the 5-s clip (our
                     records have no clip: "", but the key exists because the loaders pop it)
  start_sec, end_sec float: the interaction's start (= the image time t0) and end in the clip.
                     Our "clip" is the record's own window starting at the first past frame:
                     start_sec = 0.5, end_sec = 0.5 + (L-1)/10
  intention          str: the goal WITHOUT the hand; the loaders append " with right hand" etc.
                     from the action phrase (joint_finetune_dataset.py L587-622)
  question           "Given the past wrist motion: <past_motion>x5. Where will the hands move
                     to {intention}?<HOI_QUERY>"
  answer, field      "<ACT><START><CONTACT><END>", FINETUNE_FIELDS
  value[0]  (3, 11)  START, CONTACT, END rows [tau, L_xyz, R_xyz, uL, vL, uR, vR]; tau =
                     round(seconds / 4.5, 3), xyz rounded to 1 mm, uv integer pixels of the
                     upright image, -1000 where the wrist does not project into it
  value[1]  (5, 6)   past positions [L_xyz, R_xyz], rounded to 1 mm
  value[2]  str      action phrase "{hand} hand {verb} {object}", hand in left/right/both
  value[3]  (T, 6)   all positions, rounded to 3 decimals
  value[4]  (T, 8)   all quaternions [L(qx,qy,qz,qw), R(...)], rounded to 4 decimals
  dataset            str: "egoman-robot-sim" for ours (real files: "egoexo" / "nymeria")
  provenance         dict (ours only, builtins): task, seed, sample, split, end_cut. Real files carry
                     other misc keys (timestamp, take_uid, ...); readers index keys by name.

START is frame index 5 of the full arrays (the image frame) with tau 0; CONTACT is at index
5 + round(45 tau_c); END is the last frame, so round(45 tau_end) = L - 1. The official step 5
computes the contact frame as int(10 t / 4.5) (a quirk, §4); our records put CONTACT at the
sample's true contact step, which is self-consistent in the same way.

The format's constants and layouts come from egoman.format, the intent/hand text rules from
egoman.intent_text, and the cameras that give the uv from egoman.camera.
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from egoman_robot.atomic_write import atomic_write
from egoman_robot.egoman.format import (
    ANNOTATION_ROW_DIM,
    ANSWER,
    FPS,
    HORIZON_S,
    MISSING,
    PAST_FRAMES,
    PAST_TIMES_S,
    ROW_TAU,
    ROW_XYZ,
    quaternion_norm_problem,
    question_for,
    row_uv,
    tau_to_step,
)
from egoman_robot.egoman.intent_text import hands_of_phrase, strip_hand, with_hands
from egoman_robot.egoman.rotations import matrix_to_quat_xyzw, quat_xyzw_to_matrix
from egoman_robot.egoman.safe_pickle import safe_load_pickle
from egoman_robot.egoman.types import HANDS, STAGES, PastMotion
from egoman_robot.errors import EgomanError

FINETUNE_FIELDS = ("act.phrase", "start.timelr", "contact.timelr", "end.timelr", "past_motion")
SIM_DATASET = "egoman-robot-sim"
REQUIRED_KEYS = ("image", "video", "start_sec", "end_sec", "intention", "question", "answer", "field", "value")


# ---------------------------------------------------------------- the record


@dataclass(frozen=True, eq=False)
class RecordWaypoint:
    """START, CONTACT or END of one training record: what value[0] holds for it."""

    stage: str  # "start" | "contact" | "end"
    step: int  # index into the future trajectory (0 = the image frame)
    pos_cam: np.ndarray  # (2, 3) metres, raw camera frame, [left, right]
    uv: tuple[tuple[int, int] | None, tuple[int, int] | None]  # upright pixels per hand, None = not visible

    @property
    def time_s(self) -> float:
        return self.step / FPS

    @property
    def tau(self) -> float:
        """Normalised time, seconds / 4.5, rounded to 3 decimals as step 5 stores it."""
        return round(self.time_s / HORIZON_S, 3)


@dataclass(frozen=True, eq=False)
class TrainingRecord:
    """One training example: an image, 0.5 s of past wrist motion, the future until END.

    All 3D values are in the raw Aria RGB camera frame at t0 (EgoMAN's frame); rotations are
    R_cam_wrist. The future runs from step 0 (the image frame, = START) to step L-1 (= END).
    """

    intent: str  # what the model is conditioned on, hand included: "open cabinet with right hand"
    acting_hands: tuple[str, ...]  # ("right",), ("left",) or ("left", "right")
    image: str  # image path relative to image_root (the official `image` key)
    image_root: Path
    past: PastMotion  # (5, 2, 3) positions, (5, 2, 3, 3) rotations
    future_pos: np.ndarray  # (L, 2, 3)
    future_rot: np.ndarray  # (L, 2, 3, 3)
    waypoints: dict[str, RecordWaypoint]  # keyed by stage
    action: str  # the official act phrase, e.g. "right hand open cabinet"
    task: str  # provenance: simulated task name (real files: their `dataset`)
    seed: int | None  # scene seed (None for real data)
    split: str  # "train" | "val" | "test" | "" (unknown)
    sample: int = 0  # which of the scene's demonstration samples
    end_cut: bool = False  # the sample's manipulation ran past the demonstration's window: END is where it was cut
    video: str = ""  # the official clip path; our records have none
    start_sec: float | None = None  # None: 0.5 (t0 in the record's own window)
    end_sec: float | None = None  # None: start_sec + (L-1)/10
    extra: dict = field(default_factory=dict)  # other keys of a real record (timestamp, take_uid, ...)

    def __post_init__(self) -> None:
        L = self.num_future_steps
        if L < 1 or self.future_pos.shape != (L, 2, 3) or self.future_rot.shape != (L, 2, 3, 3):
            raise EgomanError(f"record {self.name}: future must be (L, 2, 3) positions and (L, 2, 3, 3) rotations, "
                              f"got {self.future_pos.shape} and {self.future_rot.shape}")
        if self.past.pos_cam.shape != (PAST_FRAMES, 2, 3) or self.past.rot_cam.shape != (PAST_FRAMES, 2, 3, 3):
            raise EgomanError(f"record {self.name}: past motion must be ({PAST_FRAMES}, 2, 3) and "
                              f"({PAST_FRAMES}, 2, 3, 3)")
        if set(self.waypoints) != set(STAGES):
            raise EgomanError(f"record {self.name}: waypoints must be {', '.join(STAGES)}, got {', '.join(self.waypoints)}")
        steps = {s: self.waypoints[s].step for s in STAGES}
        if steps["start"] != 0 or steps["end"] != L - 1 or not 0 <= steps["contact"] <= L - 1:
            raise EgomanError(f"record {self.name}: waypoint steps {steps} must be start 0, contact in 0..{L - 1}, "
                              f"end {L - 1} (the last future step)")
        if not self.acting_hands or any(h not in HANDS for h in self.acting_hands):
            raise EgomanError(f"record {self.name}: acting hands must be left and/or right, got {self.acting_hands}")
        arrays = (self.past.pos_cam, self.past.rot_cam, self.future_pos, self.future_rot,
                  *(w.pos_cam for w in self.waypoints.values()))
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise EgomanError(f"record {self.name}: contains NaN or inf")

    @property
    def name(self) -> str:
        return f"{self.task}/seed{self.seed}/sample{self.sample}" if self.seed is not None else (self.image or self.task)

    @property
    def image_path(self) -> Path:
        return Path(self.image_root) / self.image

    @property
    def num_future_steps(self) -> int:
        return int(self.future_pos.shape[0])

    @property
    def intention(self) -> str:
        """The official `intention`: the goal without the hand."""
        return strip_hand(self.intent)

    def full_positions(self) -> np.ndarray:
        """(5 + L, 2, 3): past frames, then the future from the image frame on."""
        return np.concatenate([self.past.pos_cam, self.future_pos], axis=0)

    def full_rotations(self) -> np.ndarray:
        """(5 + L, 2, 3, 3)."""
        return np.concatenate([self.past.rot_cam, self.future_rot], axis=0)


# ---------------------------------------------------------------- to the official layout


def _continuous_quats(R: np.ndarray) -> np.ndarray:
    """(T, 2, 3, 3) -> (T, 2, 4) xyzw, signs chosen so each hand's sequence does not flip."""
    q = matrix_to_quat_xyzw(R)
    for h in range(q.shape[1]):
        if q[0, h, 3] < 0:
            q[0, h] = -q[0, h]
        for t in range(1, q.shape[0]):
            if q[t, h] @ q[t - 1, h] < 0:
                q[t, h] = -q[t, h]
    return q


def _waypoint_row(wp: RecordWaypoint) -> list[float]:
    row = [float(MISSING)] * ANNOTATION_ROW_DIM
    row[ROW_TAU] = [0.0 if wp.stage == "start" else wp.tau]
    row[ROW_XYZ] = np.round(wp.pos_cam.reshape(6), 3).tolist()
    for h, uv in enumerate(wp.uv):
        if uv is not None:
            row[row_uv(h)] = [float(int(uv[0])), float(int(uv[1]))]
    return row


def record_to_official(record: TrainingRecord) -> dict:
    """The official finetune annotation dict of a record (numpy arrays, builtins otherwise)."""
    L = record.num_future_steps
    start_sec = PAST_FRAMES / FPS if record.start_sec is None else float(record.start_sec)
    end_sec = round(start_sec + (L - 1) / FPS, 1) if record.end_sec is None else float(record.end_sec)
    full_pos = record.full_positions().reshape(-1, 6)  # [L_xyz, R_xyz] per frame
    full_quat = _continuous_quats(record.full_rotations()).reshape(-1, 8)
    value = [
        np.array([_waypoint_row(record.waypoints[s]) for s in STAGES], dtype=np.float64),
        np.round(record.past.pos_cam.reshape(PAST_FRAMES, 6), 3),
        record.action,
        np.round(full_pos, 3),
        np.round(full_quat, 4),
    ]
    intention = record.intention
    out = {
        **record.extra,
        "image": record.image,
        "video": record.video,
        "start_sec": start_sec,
        "end_sec": end_sec,
        "intention": intention,
        "question": question_for(intention),
        "answer": ANSWER,
        "field": list(FINETUNE_FIELDS),
        "value": value,
    }
    if record.seed is not None:
        out["dataset"] = SIM_DATASET
        out["provenance"] = {"task": record.task, "seed": int(record.seed), "sample": int(record.sample),
                             "split": record.split, "end_cut": bool(record.end_cut)}
    return out


# ---------------------------------------------------------------- from the official layout


class _Reader:
    """One annotation dict, with one-line errors that say where and which key."""

    def __init__(self, d: object, where: str) -> None:
        self.where = where
        if not isinstance(d, dict):
            raise EgomanError(f"{where}: expected an annotation dict, got {type(d).__name__}")
        missing = [k for k in REQUIRED_KEYS if k not in d]
        if missing:
            raise EgomanError(f"{where}: key '{missing[0]}' is missing (an official finetune record has "
                              f"{', '.join(REQUIRED_KEYS)})")
        self.d = d

    def fail(self, key: str, problem: str) -> EgomanError:
        return EgomanError(f"{self.where}: '{key}' {problem}")

    def text(self, key: str, value: object = ...) -> str:
        value = self.d[key] if value is ... else value
        if not isinstance(value, str):
            raise self.fail(key, f"must be a string, got {type(value).__name__}")
        return value

    def number(self, key: str) -> float:
        value = self.d[key]
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not np.isfinite(value):
            raise self.fail(key, f"must be a finite number, got {value!r}")
        return float(value)

    def array(self, key: str, value: object, shape: tuple[int | None, ...]) -> np.ndarray:
        try:
            a = np.asarray(value)
        except ValueError:
            raise self.fail(key, "is not a rectangular array") from None
        if a.dtype.kind not in "fiu":
            raise self.fail(key, f"must be numeric, got dtype {a.dtype}")
        if a.ndim != len(shape) or any(want is not None and got != want for got, want in zip(a.shape, shape)):
            pretty = "(" + ", ".join("T" if s is None else str(s) for s in shape) + ")"
            raise self.fail(key, f"has shape {a.shape}, expected {pretty}")
        if not np.all(np.isfinite(a)):
            raise self.fail(key, "contains NaN or inf")
        return a.astype(np.float64)


def _uv(row: np.ndarray, hand: int) -> tuple[int, int] | None:
    u, v = row[row_uv(hand)]
    if u <= MISSING + 0.5 or v <= MISSING + 0.5:
        return None
    return int(np.round(u)), int(np.round(v))


def _value_arrays(r: _Reader) -> tuple[np.ndarray, str, np.ndarray, np.ndarray]:
    """value[0] waypoint rows (3, 11), the act phrase, full positions (T, 6) and quaternions
    (T, 8), checked for shape, frame count and unit norm (value[1] only for its shape)."""
    fields = r.d["field"]
    if not isinstance(fields, (list, tuple)) or tuple(fields) != FINETUNE_FIELDS:
        raise r.fail("field", f"is {fields!r}, expected {list(FINETUNE_FIELDS)} (only finetune/test records are read)")
    value = r.d["value"]
    if not isinstance(value, (list, tuple)) or len(value) != 5:
        raise r.fail("value", f"must be a list of 5 entries, got {type(value).__name__}"
                     + (f" of {len(value)}" if isinstance(value, (list, tuple)) else ""))
    waypoint_rows = r.array("value[0]", value[0], (3, ANNOTATION_ROW_DIM))
    r.array("value[1]", value[1], (PAST_FRAMES, 6))
    action = r.text("value[2]", value[2])
    full_pos = r.array("value[-2]", value[3], (None, 6))
    full_quat = r.array("value[-1]", value[4], (None, 8))
    T = full_pos.shape[0]
    if T < PAST_FRAMES + 1:
        raise r.fail("value[-2]", f"has {T} frames, expected at least {PAST_FRAMES + 1} "
                     f"({PAST_FRAMES} past, then the image frame)")
    if full_quat.shape[0] != T:
        raise r.fail("value[-1]", f"has {full_quat.shape[0]} frames but value[-2] has {T}")
    if (problem := quaternion_norm_problem(full_quat.reshape(T, 2, 4))) is not None:
        raise r.fail("value[-1]", problem)
    return waypoint_rows, action, full_pos, full_quat


def _waypoints(r: _Reader, rows: np.ndarray, L: int) -> dict[str, RecordWaypoint]:
    """The three waypoints of value[0]; END must be the last of the L future frames. The stored
    tau is checked as it is, not clipped to 0..1."""
    end_step = tau_to_step(rows[2, 0], clip=False)
    if end_step != L - 1:
        raise r.fail("value[0]", f"END tau {rows[2, 0]:g} means step {end_step}, but the trajectory has "
                     f"{L} future frames (END must be the last, step {L - 1})")
    contact_step = tau_to_step(rows[1, 0], clip=False)
    if not 0 <= contact_step <= L - 1:
        raise r.fail("value[0]", f"CONTACT tau {rows[1, 0]:g} means step {contact_step}, outside 0..{L - 1}")
    steps = {"start": 0, "contact": contact_step, "end": L - 1}
    return {stage: RecordWaypoint(stage, steps[stage], rows[i, ROW_XYZ].reshape(2, 3), (_uv(rows[i], 0), _uv(rows[i], 1)))
            for i, stage in enumerate(STAGES)}


def _provenance(r: _Reader) -> tuple[str, int | None, str | None, int, bool]:
    """(task, seed, split, sample, end_cut) from our provenance dict; a real record has none:
    its `dataset` names the task, seed is None and split None (the caller's)."""
    prov = r.d.get("provenance")
    if not isinstance(prov, dict):
        return str(r.d.get("dataset", "")), None, None, 0, False
    try:
        return (str(prov["task"]), int(prov["seed"]), str(prov["split"]), int(prov.get("sample", 0)),
                bool(prov.get("end_cut", False)))
    except (KeyError, TypeError, ValueError):
        raise r.fail("provenance", f"must hold task, seed, sample and split, got {prov!r}") from None


def record_from_official(d: dict, image_root: str | Path, *, split: str = "", where: str = "record") -> TrainingRecord:
    """Read one official finetune annotation dict (ours or the real dataset's).

    `split` is used for records that do not carry our provenance (real data); `where` prefixes
    the error messages (e.g. "file.pkl record 3").
    """
    r = _Reader(d, where)
    waypoint_rows, action, full_pos, full_quat = _value_arrays(r)
    T = full_pos.shape[0]
    waypoints = _waypoints(r, waypoint_rows, T - PAST_FRAMES)
    pos = full_pos.reshape(T, 2, 3)
    rot = quat_xyzw_to_matrix(full_quat.reshape(T, 2, 4))
    hands = hands_of_phrase(action)
    intention = r.text("intention")
    image = r.text("image")
    video = r.d["video"] if isinstance(r.d["video"], str) else str(r.d["video"])
    task, seed, own_split, sample, end_cut = _provenance(r)
    known = (set(REQUIRED_KEYS) | {"provenance", "dataset"}) if seed is not None else set(REQUIRED_KEYS)
    extra = {k: v for k, v in r.d.items() if k not in known}
    return TrainingRecord(
        intent=with_hands(intention, hands),  # what the model is conditioned on: the hand appended
        acting_hands=hands,
        image=image,
        image_root=Path(image_root),
        past=PastMotion(PAST_TIMES_S.copy(), pos[:PAST_FRAMES], rot[:PAST_FRAMES]),
        future_pos=pos[PAST_FRAMES:],
        future_rot=rot[PAST_FRAMES:],
        waypoints=waypoints,
        action=action,
        task=task,
        seed=seed,
        split=split if own_split is None else own_split,
        sample=sample,
        end_cut=end_cut,
        video=video,
        start_sec=r.number("start_sec"),
        end_sec=r.number("end_sec"),
        extra=extra,
    )


# ---------------------------------------------------------------- files


def write_records(records: list[TrainingRecord], path: str | Path) -> None:
    """Write records as an official annotation pickle (protocol 4; numpy arrays and builtins
    only), through a temporary file renamed into place: readers never see half a file."""
    path = Path(path)
    dicts = [record_to_official(rec) for rec in records]
    try:
        with atomic_write(path) as fh:
            pickle.dump(dicts, fh, protocol=4)
    except OSError as e:
        raise EgomanError(f"cannot write {path}: {e.strerror or e}") from None


def read_records(path: str | Path, image_root: str | Path | None = None, split: str = "") -> list[TrainingRecord]:
    """Read an annotation pickle (ours or the real EgoMAN finetune/test file) without running
    code. Images are looked up under image_root (default: the file's folder); `split` labels
    records that carry no provenance of their own."""
    path = Path(path)
    data = safe_load_pickle(path)
    if not isinstance(data, list):
        raise EgomanError(f"{path}: expected a list of annotation dicts, got {type(data).__name__}")
    root = path.parent if image_root is None else Path(image_root)
    return [record_from_official(d, root, split=split, where=f"{path} record {i}") for i, d in enumerate(data)]
