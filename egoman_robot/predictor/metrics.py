"""EgoMAN's evaluation metrics, as egoman-format.md §3 defines them.

§3.1 trajectory metrics (ADE, FDE, DTW, Rot, best-of-K) and §3.2 waypoint metrics
(Contact, Traj-warp). Layouts follow §0: hand axis (left, right), metres, rotations
R_cam<-wrist, future step 0 = image frame, -1000 = missing (§1.5, §1.6).

Units: ADE/FDE/DTW/Contact/Traj in metres, ROT in degrees.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from egoman_robot.egoman.format import MISSING
from egoman_robot.egoman.intent_text import hands_of_phrase
from egoman_robot.egoman.rotations import matrix_to_rot6d_rows, rot6d_rows_to_matrix

K_CAPS = (1, 5, 10)  # best-of-K caps of the paper's Table 1 (§3.1)
TRAJ_METRICS = ("ADE", "FDE", "DTW", "ROT")
ROT_TIEBREAK = 0.001  # best-of-K score = ADE_both + 0.001 * ROT_both(deg) (§3.1)
PAPER_SHIFT_RADIUS = 0.06  # m, baselines only; EgoMAN itself is unshifted (§3.2)


# ----------------------------------------------------------------------------- helpers


def gt_valid_mask(gt_pos: np.ndarray) -> np.ndarray:
    """(T, 2, 3) -> (T,) bool: a GT step is valid if any coordinate != -1000 (§3.1)."""
    gt_pos = np.asarray(gt_pos, dtype=np.float64)
    return np.any(gt_pos.reshape(gt_pos.shape[0], -1) != MISSING, axis=-1)


def gram_schmidt_rotations(rot: np.ndarray) -> np.ndarray:
    """(..., 6) row-6D or (..., 3, 3) matrices -> (..., 3, 3) Gram-Schmidt'ed rotations.

    A matrix is reduced to its first two rows (its row-6D, §0) before Gram-Schmidt, so
    both layouts give exactly what the official code scores (§3.1, §2.2 post-processing).
    """
    rot = np.asarray(rot, dtype=np.float64)
    if rot.shape[-2:] == (3, 3):
        rot = matrix_to_rot6d_rows(rot)
    return rot6d_rows_to_matrix(rot)


def rotation_angle_deg(R_pred: np.ndarray, R_gt: np.ndarray) -> np.ndarray:
    """Geodesic angle arccos((tr(R̂ Rᵀ) - 1)/2) in degrees, broadcast over (..., 3, 3) (§3.1)."""
    trace = np.einsum("...ij,...ij->...", R_pred, R_gt)  # tr(A Bᵀ) = Σ A_ij B_ij
    return np.degrees(np.arccos(np.clip((trace - 1.0) / 2.0, -1.0, 1.0)))


def dtw_path(a: np.ndarray, b: np.ndarray) -> tuple[float, np.ndarray]:
    """Classic DTW of (N, D) vs (M, D): (total cost, backtracked path (P, 2) of (i, j)).

    No band, Euclidean local cost, steps (i-1,j), (i,j-1), (i-1,j-1) (§3.1). The
    backtrack breaks ties like the official code (utils/eval_utils/metrics.py
    L118-144): up (i-1,j) first, then left (i,j-1), then the diagonal.
    """
    a, b = np.atleast_2d(np.asarray(a, float)), np.atleast_2d(np.asarray(b, float))
    n, m = len(a), len(b)
    if n == 0 or m == 0:
        raise ValueError("DTW needs two non-empty sequences")
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1).tolist()
    acc = np.full((n + 1, m + 1), np.inf).tolist()  # plain floats: the DP is sequential
    acc[0][0] = 0.0
    for i in range(1, n + 1):
        prev, row, c = acc[i - 1], acc[i], cost[i - 1]
        for j in range(1, m + 1):
            row[j] = c[j - 1] + min(prev[j], row[j - 1], prev[j - 1])
    i, j, path = n, m, []
    while i > 0 and j > 0:  # acc[0][*] and acc[*][0] are inf, so (1,1) exits via the diagonal
        path.append((i - 1, j - 1))
        up, left, diag = acc[i - 1][j], acc[i][j - 1], acc[i - 1][j - 1]
        if up <= left and up <= diag:
            i -= 1
        elif left <= up and left <= diag:
            j -= 1
        else:
            i, j = i - 1, j - 1
    return float(acc[n][m]), np.asarray(path[::-1], dtype=int)


def dtw_distance(a: np.ndarray, b: np.ndarray) -> float:
    """DTW total cost divided by the length of the backtracked warping path (§3.1)."""
    total, path = dtw_path(a, b)
    return total / len(path)


# ------------------------------------------------------------------- §3.1 trajectories


def trajectory_metrics(
    pred_pos: np.ndarray,
    pred_rot: np.ndarray,
    gt_pos: np.ndarray,
    gt_rot: np.ndarray,
    gt_valid: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Per-sample, per-hand ADE/FDE/DTW/ROT of K predictions against one GT (§3.1).

    pred_pos (K, T, 2, 3), pred_rot (K, T, 2, 3, 3) or (K, T, 2, 6) row-6D;
    gt_pos (T', 2, 3), gt_rot (T', 2, 3, 3) or (T', 2, 6), -1000 padded.
    gt_valid (T',) optional extra mask, AND-ed with the -1000 rule. Only the first T'
    predicted steps can be compared; predicted steps beyond the GT length are ignored.

    Returns {"ADE"|"FDE"|"DTW"|"ROT": (K, 2) array [left, right], "num_valid": int}.
    FDE is taken at the last valid GT step. Raises ValueError when no GT step is valid
    (the official code scores such a record as all zeros; we make the caller skip it).
    """
    pred_pos, gt_pos = np.asarray(pred_pos, float), np.asarray(gt_pos, float)
    valid = gt_valid_mask(gt_pos)
    if gt_valid is not None:
        valid &= np.asarray(gt_valid, dtype=bool)
    steps = np.flatnonzero(valid)
    if steps.size == 0:
        raise ValueError("ground truth has no valid step")
    if steps[-1] >= pred_pos.shape[1]:
        raise ValueError(f"prediction has {pred_pos.shape[1]} steps, GT is valid up to {steps[-1]}")

    p, g = pred_pos[:, steps], gt_pos[steps]  # (K, L, 2, 3), (L, 2, 3)
    dist = np.linalg.norm(p - g, axis=-1)  # (K, L, 2)
    R_pred = gram_schmidt_rotations(np.asarray(pred_rot)[:, steps])
    R_gt = gram_schmidt_rotations(np.asarray(gt_rot)[steps])
    dtw = np.array([[dtw_distance(pk[:, h], g[:, h]) for h in range(2)] for pk in p])
    return {
        "ADE": dist.mean(axis=1),
        "FDE": dist[:, -1],
        "DTW": dtw.reshape(len(p), 2),
        "ROT": rotation_angle_deg(R_pred, R_gt).mean(axis=1),
        "num_valid": int(steps.size),
    }


def both_hands(per_sample: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """(K,) "both hands" value 0.5·(left + right) of every metric (§3.1)."""
    return {m: 0.5 * np.asarray(per_sample[m]).sum(axis=-1) for m in TRAJ_METRICS}


def best_of_k(
    per_sample: Mapping[str, np.ndarray], k_caps: Sequence[int] = K_CAPS
) -> dict[int, dict[str, float]]:
    """Best-of-K (§3.1): among the first K_cap samples pick argmin ADE_both + 0.001·ROT_both.

    Returns {K_cap: {"index", "ADE", "FDE", "DTW", "ROT"}}, all both-hand values of the
    chosen sample. Fewer than K_cap samples: all of them are used (as the official slice).
    Ties go to the lowest index (np.argmin).
    """
    both = both_hands(per_sample)
    score = both["ADE"] + ROT_TIEBREAK * both["ROT"]
    out: dict[int, dict[str, float]] = {}
    for cap in k_caps:
        if cap < 1:
            raise ValueError(f"K_cap must be >= 1, got {cap}")
        idx = int(np.argmin(score[:cap]))
        out[int(cap)] = {"index": idx, **{m: float(both[m][idx]) for m in TRAJ_METRICS}}
    return out


def summarize(
    results: Sequence[Mapping], k_caps: Sequence[int] = K_CAPS
) -> dict[int, dict[str, float]]:
    """Mean over predictions of the best-of-K metrics: {K: {ADE, FDE, DTW, ROT, N}} (§3.1).

    Each item is a `best_of_k` output or a `trajectory_metrics` output (converted here).
    """
    if not results:
        raise ValueError("nothing to summarize")
    bests = [r if "ADE" not in r else best_of_k(r, k_caps) for r in results]
    return {
        cap: {
            **{m: float(np.mean([b[cap][m] for b in bests])) for m in TRAJ_METRICS},
            "N": len(bests),
        }
        for cap in k_caps
    }


# ---------------------------------------------------------------------- §3.2 waypoints


def acting_hand(intent: str) -> int:
    """0 (left) if the phrase says "left hand" and not "right hand", else 1 (right) (§3.2).

    Both-hand actions count as right, like the official waypoint_metrics.py L207-231.
    """
    return 0 if hands_of_phrase(intent) == ("left",) else 1


def waypoint_metrics(
    intent: str,
    pred_contact: np.ndarray,
    pred_end: np.ndarray,
    gt_contact: np.ndarray,
    gt_traj: np.ndarray,
    shift_radius: float = 0.0,
    gt_end: np.ndarray | None = None,
) -> dict[str, float | str]:
    """Contact and Traj-warp errors of the acting hand's reasoning waypoints (§3.2).

    pred_contact, pred_end, gt_contact, gt_end: (2, 3) [left, right]; gt_traj (T, 2, 3)
    (steps that are -1000 are dropped). Contact = ‖ĉ − c_gt‖, Traj = ½(NN(ĉ) + NN(ê))
    with NN the distance to the nearest GT trajectory sample. shift_radius r > 0 (the
    paper's baselines, r = 0.06) moves each prediction toward its target by at most r,
    which makes every error max(0, d − r): for Traj the shifted point is r closer to its
    nearest sample, and no sample can be more than r closer than before.
    Returns {"hand", "Contact", "Traj", "Traj_contact", "Traj_end"} (+ "End" if gt_end).
    """
    h = acting_hand(intent)
    traj = np.asarray(gt_traj, float)[:, h]
    traj = traj[np.any(traj != MISSING, axis=-1)]
    if len(traj) == 0:
        raise ValueError("GT trajectory of the acting hand is empty")
    c_hat, e_hat = np.asarray(pred_contact, float)[h], np.asarray(pred_end, float)[h]

    def err(d: float | np.floating) -> float:
        return max(0.0, float(d) - shift_radius)

    nn = np.linalg.norm(traj[None] - np.stack([c_hat, e_hat])[:, None], axis=-1).min(axis=1)
    traj_contact, traj_end = err(nn[0]), err(nn[1])
    out: dict[str, float | str] = {
        "hand": ("left", "right")[h],
        "Contact": err(np.linalg.norm(c_hat - np.asarray(gt_contact, float)[h])),
        "Traj_contact": traj_contact,
        "Traj_end": traj_end,
    }
    out["Traj"] = 0.5 * (traj_contact + traj_end)
    if gt_end is not None:
        out["End"] = err(np.linalg.norm(e_hat - np.asarray(gt_end, float)[h]))
    return out


def summarize_waypoints(results: Sequence[Mapping]) -> dict[str, float]:
    """Mean Contact and Traj over predictions (§3.2)."""
    if not results:
        raise ValueError("nothing to summarize")
    return {m: float(np.mean([r[m] for r in results])) for m in ("Contact", "Traj")}


# ------------------------------------------------------------------------------ table


def print_table(rows: Mapping[str, Mapping], k_caps: Sequence[int] = K_CAPS) -> str:
    """Print (and return) the paper's Table 1 layout: one row per method.

    rows: {method: {K: {ADE, FDE, DTW, ROT}, ..., "Contact": float, "Traj": float}}, i.e.
    a `summarize` output optionally merged with a `summarize_waypoints` output; missing
    entries print as "-". Distances in metres, Rot in degrees.
    """

    def cell(v: float | None, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    width = max([6, *map(len, rows)])
    groups = [f"K={k}".center(4 * 8) for k in k_caps] + ["Waypoints".center(2 * 8)]
    cols = [f"{m.capitalize() if m == 'ROT' else m:>8}" for _ in k_caps for m in TRAJ_METRICS]
    lines = [
        " " * width + " " + "".join(groups),
        f"{'Method':<{width}} " + "".join(cols) + f"{'Contact':>8}{'Traj':>8}",
    ]
    for name, row in rows.items():
        vals = []
        for k in k_caps:
            res = row.get(k, {})
            vals += [cell(res.get(m), "8.1f" if m == "ROT" else "8.3f") for m in TRAJ_METRICS]
        vals += [cell(row.get(m), "8.3f").rjust(8) for m in ("Contact", "Traj")]
        lines.append(f"{name:<{width}} " + "".join(v.rjust(8) for v in vals))
    text = "\n".join(lines)
    print(text)
    return text
