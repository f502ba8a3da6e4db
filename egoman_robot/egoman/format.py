"""EgoMAN's format facts, each written once (egoman-format.md §0, §1.5, §1.6, §2.3).

Time grid    FPS, PAST_FRAMES (and their times), STEPS_PER_TAU, tau_to_step, FUTURE_STEPS
Horizon      LAST_TRUSTED_STEP and trusted_steps, the rule that cuts a prediction's horizon
Sentinels    MISSING (-1000), the quaternion-norm tolerance
Text         the trajectory tokens, the answer, the question template
Layouts      the vectors of both wrists (hands [left, right]; 6D = the first two ROWS of
             R_cam<-wrist), with one splitter and one joiner each:
               pre       (18) [L_xyz, R_xyz, L_6d, R_6d]            pre_wrist_pose, reasoning module
               FM        (18) [L_xyz, L_6d, R_xyz, R_6d]            ori_pred_wrist_pose, motion expert
               waypoint  (19) [tau, pre]                           pred_start / pred_contact / pred_end
               row       (23) [tau, L_xyz, R_xyz, uL, vL, uR, vR, L_6d, R_6d]   gt_traj / wrist_pose rows;
                              the annotation's value[0] rows are its first 11 entries
The splitters and joiners take and give numpy arrays; rotations stay 6D here (the callers
Gram-Schmidt them, each with its own error handling).
"""

from __future__ import annotations

import numpy as np

# ---------------------------------------------------------------- time grid

FPS = 10.0  # trajectories are sampled at 10 Hz
HORIZON_S = 4.5  # normalised time tau = seconds / 4.5
STEPS_PER_TAU = round(HORIZON_S * FPS)  # 45: step = round(45 tau)
PAST_FRAMES = 5  # t0-0.5 ... t0-0.1 s; the image frame is index 5 of an annotation's full arrays
PAST_TIMES_S = np.arange(-PAST_FRAMES, 0) / FPS  # -0.5 ... -0.1 s
PAST_TIMES_S.setflags(write=False)  # shared: callers copy it
FUTURE_STEPS = 50  # the motion expert always emits 50 steps; the tail is garbage
LAST_TRUSTED_STEP = 43  # steps >= 44 are never trained and diverge (egoman-format.md §1.6)


def tau_to_step(tau, *, clip: bool = True):
    """Future step of a normalised time: round(45 * clip(tau, 0, 1)), half to even (np.rint).

    A scalar gives an int, an array an int64 array. clip=False keeps an out-of-range tau out
    of range (the record reader reports it instead of moving it).
    """
    t = np.asarray(tau, dtype=np.float64)
    if clip:
        t = np.clip(t, 0.0, 1.0)
    steps = np.rint(STEPS_PER_TAU * t).astype(np.int64)
    return int(steps) if steps.ndim == 0 else steps


def trusted_steps(tau_contact: float, tau_end: float) -> tuple[int, int]:
    """(CONTACT, END) steps of a prediction: END at most LAST_TRUSTED_STEP, CONTACT not after END.
    The trajectory runs from step 0 to END inclusive; START is step 0 (its tau is garbage)."""
    end = min(tau_to_step(tau_end), LAST_TRUSTED_STEP)
    return min(tau_to_step(tau_contact), end), end


# ---------------------------------------------------------------- sentinels

MISSING = -1000.0  # the official "no value" (unsupervised field, invisible uv)
QUAT_NORM_TOL = 1e-2  # after rounding to 4 decimals, norms stay within ~2e-4 of 1


def quaternion_norm_problem(quats: np.ndarray) -> str | None:
    """Why (..., 4) quaternions are not unit ones, or None if they are (within QUAT_NORM_TOL)."""
    norms = np.linalg.norm(quats, axis=-1)
    if np.any(np.abs(norms - 1.0) > QUAT_NORM_TOL):
        return f"quaternions must have unit norm, got norms {norms.min():.3g}..{norms.max():.3g}"
    return None


# ---------------------------------------------------------------- text

TRAJECTORY_TOKENS = ("<ACT>", "<START>", "<CONTACT>", "<END>")
ANSWER = "".join(TRAJECTORY_TOKENS)  # the finetune `answer`
PREDICTION_TEXT = ANSWER + "<|im_end|>"  # what the official model decodes (`prediction`)
PAST_TOKEN = "<past_motion>"  # one per past frame; the model swaps in their encodings
HOI_QUERY = "<HOI_QUERY>"


def question_for(intention: str, past_motion: bool = True) -> str:
    """The step-5 question for an intention; without past motion, the demo's shorter one."""
    question = f"Where will the hands move to {intention}?{HOI_QUERY}"
    if not past_motion:
        return question
    return f"Given the past wrist motion: {PAST_TOKEN * PAST_FRAMES}. {question}"


# ---------------------------------------------------------------- vector layouts

POSE_DIM = 18  # one pose of both wrists: 2 x (xyz + 6D)
WAYPOINT_DIM = 19
ROW_DIM = 23
ANNOTATION_ROW_DIM = 11  # value[0] rows: [tau, L_xyz, R_xyz, uL, vL, uR, vR]

# Index maps as tuples (immutable, and torch.as_tensor takes them): fm[..., i] = pre[..., PRE_TO_FM[i]].
PRE_TO_FM = tuple(np.r_[0:3, 6:12, 3:6, 12:18].tolist())
FM_TO_PRE = tuple(int(i) for i in np.argsort(PRE_TO_FM))
FM_XYZ_DIMS = (0, 1, 2, 9, 10, 11)
FM_ROT_DIMS = (3, 4, 5, 6, 7, 8, 12, 13, 14, 15, 16, 17)

ROW_TAU, ROW_XYZ, ROW_UV, ROW_ROT = slice(0, 1), slice(1, 7), slice(7, 11), slice(11, 23)


def row_xyz(hand: int) -> slice:
    """One hand's xyz in a row (23) or an annotation row (11)."""
    return slice(1 + 3 * hand, 4 + 3 * hand)


def row_uv(hand: int) -> slice:
    return slice(7 + 2 * hand, 9 + 2 * hand)


def row_rot(hand: int) -> slice:
    return slice(11 + 6 * hand, 17 + 6 * hand)


def split_pre(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 18) pre layout -> positions (..., 2, 3), 6D (..., 2, 6)."""
    lead = x.shape[:-1]
    return x[..., :6].reshape(lead + (2, 3)), x[..., 6:].reshape(lead + (2, 6))


def join_pre(pos: np.ndarray, six: np.ndarray) -> np.ndarray:
    """Inverse of split_pre: (..., 2, 3) + (..., 2, 6) -> (..., 18)."""
    lead = pos.shape[:-2]
    return np.concatenate([pos.reshape(lead + (6,)), six.reshape(lead + (12,))], axis=-1)


def split_fm(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 18) FM layout -> positions (..., 2, 3), 6D (..., 2, 6)."""
    per_hand = x.reshape(x.shape[:-1] + (2, 9))
    return per_hand[..., :3], per_hand[..., 3:]


def join_fm(pos: np.ndarray, six: np.ndarray) -> np.ndarray:
    """Inverse of split_fm: (..., 2, 3) + (..., 2, 6) -> (..., 18)."""
    return np.concatenate([pos, six], axis=-1).reshape(pos.shape[:-2] + (POSE_DIM,))


def split_waypoint(v: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """(19,) -> tau, positions (2, 3), 6D (2, 6)."""
    pos, six = split_pre(v[1:WAYPOINT_DIM])
    return float(v[0]), pos, six


def join_waypoint(tau: float, pos: np.ndarray, six: np.ndarray) -> list[float]:
    """Inverse of split_waypoint, as plain floats like the official lists."""
    return [float(tau), *(float(x) for x in join_pre(pos, six))]


def waypoint_of_row(row: np.ndarray) -> np.ndarray:
    """(..., 23) row -> (..., 19) waypoint vector: the row without its uv."""
    return np.concatenate([row[..., ROW_TAU], row[..., ROW_XYZ], row[..., ROW_ROT]], axis=-1)
