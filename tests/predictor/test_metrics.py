"""Tests of the EgoMAN metrics (egoman-format.md §3) against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egoman_robot.egoman.rotations import matrix_to_rot6d_rows
from egoman_robot.predictor.metrics import (
    acting_hand,
    best_of_k,
    dtw_distance,
    dtw_path,
    print_table,
    summarize,
    summarize_waypoints,
    trajectory_metrics,
    waypoint_metrics,
)

RNG = np.random.default_rng(0)


def line_traj(T: int, K: int = 1) -> np.ndarray:
    """(K, T, 2, 3): left hand moves along +x, right along +y, 0.05 m per step."""
    t = np.arange(T) * 0.05
    pos = np.zeros((T, 2, 3))
    pos[:, 0, 0] = t
    pos[:, 1, 1] = t
    pos[:, 1, 2] = 0.5
    return np.broadcast_to(pos, (K, T, 2, 3)).copy()


def eye_rot(*shape: int) -> np.ndarray:
    return np.broadcast_to(np.eye(3), (*shape, 3, 3)).copy()


def metrics_of(pred_pos, gt_pos, pred_rot=None, gt_rot=None, **kw):
    K, T = pred_pos.shape[:2]
    pred_rot = eye_rot(K, T, 2) if pred_rot is None else pred_rot
    gt_rot = eye_rot(gt_pos.shape[0], 2) if gt_rot is None else gt_rot
    return trajectory_metrics(pred_pos, pred_rot, gt_pos, gt_rot, **kw)


# ----------------------------------------------------------------------- ADE / FDE


def test_constant_offset_gives_ade_equal_fde():
    gt = line_traj(20)[0]
    pred = gt[None] + np.array([0.0, 0.1, 0.0])  # 0.1 m along y, both hands
    m = metrics_of(pred, gt)
    np.testing.assert_allclose(m["ADE"], [[0.1, 0.1]], atol=1e-12)
    np.testing.assert_allclose(m["FDE"], [[0.1, 0.1]], atol=1e-12)
    assert m["num_valid"] == 20


def test_ade_fde_hand_computed_growing_error():
    gt = np.zeros((4, 2, 3))
    pred = np.zeros((1, 4, 2, 3))
    pred[0, :, 0, 0] = [0.0, 0.1, 0.2, 0.3]  # left error grows linearly
    pred[0, :, 1, :] = [0.3, 0.4, 0.0]  # right: constant 0.5 m
    m = metrics_of(pred, gt)
    np.testing.assert_allclose(m["ADE"], [[0.15, 0.5]], atol=1e-12)
    np.testing.assert_allclose(m["FDE"], [[0.3, 0.5]], atol=1e-12)


# ----------------------------------------------------------------------------- DTW


def test_dtw_identical_is_zero_and_shifted_copy_beats_ade():
    gt = line_traj(30)[0]
    assert dtw_distance(gt[:, 0], gt[:, 0]) == 0.0
    shifted = np.concatenate([np.repeat(gt[:1], 3, 0), gt[:-3]])  # same path, 3 steps late
    m = metrics_of(shifted[None], gt)
    np.testing.assert_allclose(m["ADE"], [[0.14, 0.14]], atol=1e-12)  # (27*0.15+0.05+0.1)/30
    assert np.all(m["DTW"] < 0.5 * m["ADE"])
    assert np.all(m["DTW"] > 0.0)


def test_dtw_normalised_by_backtracked_path_length_3x3():
    a = np.array([[0.0], [1.0], [2.0]])
    b = np.array([[0.0], [0.0], [2.0]])
    # |a_i - b_j| = [[0,0,2],[1,1,1],[2,2,0]]; accumulated D[3,3] = 1.
    # Backtrack (2,2) -> up (1,2) -> diag (0,1) -> left (0,0): 4 cells.
    total, path = dtw_path(a, b)
    assert total == pytest.approx(1.0)
    np.testing.assert_array_equal(path, [[0, 0], [0, 1], [1, 2], [2, 2]])
    assert dtw_distance(a, b) == pytest.approx(0.25)  # not 1/3 (max len) or 1/6 (N+M)


def brute_force_dtw(a: np.ndarray, b: np.ndarray) -> tuple[float, int]:
    """Minimum-cost monotone warping path by exhaustive enumeration: (cost, length)."""
    n, m = len(a), len(b)
    best = (np.inf, 0)

    def walk(i: int, j: int, cost: float, length: int) -> None:
        nonlocal best
        cost += float(np.linalg.norm(a[i] - b[j]))
        length += 1
        if (i, j) == (n - 1, m - 1):
            best = min(best, (cost, length))
            return
        for di, dj in ((1, 0), (0, 1), (1, 1)):
            if i + di < n and j + dj < m:
                walk(i + di, j + dj, cost, length)

    walk(0, 0, 0.0, 0)
    return best


@pytest.mark.parametrize("n,m", [(5, 5), (4, 6), (6, 3), (1, 4)])
def test_dtw_matches_exhaustive_search_on_random_data(n, m):
    for _ in range(5):
        a, b = RNG.normal(size=(n, 3)), RNG.normal(size=(m, 3))
        cost, length = brute_force_dtw(a, b)
        total, path = dtw_path(a, b)
        assert total == pytest.approx(cost, rel=1e-12)
        assert len(path) == length
        assert dtw_distance(a, b) == pytest.approx(cost / length, rel=1e-12)


# ----------------------------------------------------------------------------- Rot


def test_rot_of_known_30_degree_rotation():
    T = 10
    R30 = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    axes = Rotation.from_rotvec(RNG.normal(size=(T, 2, 3)).reshape(-1, 3)).as_matrix()
    gt_rot = axes.reshape(T, 2, 3, 3)
    pred_rot = (R30 @ gt_rot)[None]  # R̂ Rᵀ = R30 at every step
    m = metrics_of(line_traj(T), line_traj(T)[0], pred_rot, gt_rot)
    np.testing.assert_allclose(m["ROT"], [[30.0, 30.0]], atol=1e-9)
    np.testing.assert_allclose(m["ADE"], 0.0, atol=1e-15)


def test_rot_accepts_raw_unnormalised_6d():
    T = 6
    R45 = Rotation.from_euler("x", 45, degrees=True).as_matrix()
    gt6 = matrix_to_rot6d_rows(eye_rot(T, 2))
    pred6 = matrix_to_rot6d_rows(eye_rot(1, T, 2) @ R45.T)  # R̂ = R45ᵀ
    pred6 = pred6 * 1.3 + np.concatenate([np.zeros(3), 0.4 * pred6[..., :3].mean((0, 1, 2))])
    m = metrics_of(line_traj(T), line_traj(T)[0], pred6, gt6)
    np.testing.assert_allclose(m["ROT"], [[45.0, 45.0]], atol=1e-9)


# ------------------------------------------------------------------------- masking


def test_padding_beyond_gt_length_is_ignored():
    L, T = 12, 50
    gt = np.full((T, 2, 3), -1000.0)
    gt[:L] = line_traj(L)[0]
    gt_rot = eye_rot(T, 2)
    gt_rot[L:] = -1000.0  # padded 6D would be degenerate if it were used
    pred = np.zeros((1, T, 2, 3))
    pred[0, :L] = gt[:L] + np.array([0.0, 0.0, 0.2])
    pred[0, L:] = 99.0  # garbage beyond the GT length
    m = metrics_of(pred, gt, gt_rot=gt_rot)
    assert m["num_valid"] == L
    np.testing.assert_allclose(m["ADE"], 0.2, atol=1e-12)
    np.testing.assert_allclose(m["FDE"], 0.2, atol=1e-12)
    np.testing.assert_allclose(m["DTW"], 0.2, atol=1e-12)
    np.testing.assert_allclose(m["ROT"], 0.0, atol=1e-9)


def test_prediction_longer_than_unpadded_gt_uses_first_steps():
    gt = line_traj(8)[0]
    pred = line_traj(50)
    pred[0, 8:] += 5.0
    m = metrics_of(pred, gt)
    np.testing.assert_allclose(m["FDE"], 0.0, atol=1e-15)
    np.testing.assert_allclose(m["DTW"], 0.0, atol=1e-15)


def test_step_valid_if_any_coordinate_is_real_and_extra_mask():
    gt = line_traj(5)[0]
    gt[4, 1] = -1000.0  # right hand missing but left real -> step still valid
    pred = line_traj(5)
    assert metrics_of(pred, gt)["num_valid"] == 5
    mask = np.array([1, 1, 1, 0, 0], bool)
    pred[0, 3:] += 1.0
    m = metrics_of(pred, gt, gt_valid=mask)
    assert m["num_valid"] == 3
    np.testing.assert_allclose(m["ADE"], 0.0, atol=1e-15)


def test_no_valid_gt_or_short_prediction_raises():
    gt = np.full((5, 2, 3), -1000.0)
    with pytest.raises(ValueError, match="no valid"):
        metrics_of(line_traj(5), gt)
    with pytest.raises(ValueError, match="steps"):
        metrics_of(line_traj(4), line_traj(6)[0])


# ---------------------------------------------------------------------- best-of-K


def per_sample(ade_l, ade_r, rot_l, rot_r):
    K = len(ade_l)
    other = np.arange(K * 2, dtype=float).reshape(K, 2)  # tags to check the same index
    return {
        "ADE": np.stack([ade_l, ade_r], -1),
        "FDE": other,
        "DTW": other + 100.0,
        "ROT": np.stack([rot_l, rot_r], -1),
    }


def test_best_of_k_picks_hand_computed_sample_and_k1_is_sample0():
    ade_l = np.array([0.30, 0.20, 0.25, 0.10, 0.05, 0.08, 0.12, 0.40, 0.02, 0.50])
    ade_r = np.array([0.10, 0.20, 0.05, 0.10, 0.25, 0.08, 0.10, 0.40, 0.30, 0.50])
    rot = np.full(10, 20.0)
    res = best_of_k(per_sample(ade_l, ade_r, rot, rot))
    # ADE_both = [.2, .2, .15, .1, .15, .08, .11, .4, .16, .5]
    assert res[1]["index"] == 0 and res[1]["ADE"] == pytest.approx(0.2)
    assert res[5]["index"] == 3 and res[5]["ADE"] == pytest.approx(0.1)
    assert res[10]["index"] == 5 and res[10]["ADE"] == pytest.approx(0.08)
    # FDE/DTW/ROT are those of the same sample: both = 0.5*(2i + 2i+1) = 2i + 0.5
    assert res[10]["FDE"] == pytest.approx(10.5) and res[10]["DTW"] == pytest.approx(110.5)
    assert res[10]["ROT"] == pytest.approx(20.0)


def test_best_of_k_rot_tiebreaker():
    ade = np.array([0.100, 0.101, 0.100])
    rot_l, rot_r = np.array([40.0, 10.0, 30.0]), np.array([40.0, 10.0, 30.0])
    res = best_of_k(per_sample(ade, ade, rot_l, rot_r), k_caps=(3,))
    # scores: 0.1+0.04=0.140, 0.101+0.01=0.111, 0.1+0.03=0.130 -> sample 1 despite its ADE
    assert res[3]["index"] == 1
    assert res[3]["ROT"] == pytest.approx(10.0)
    # Without a rotation difference the tie goes to the first minimum.
    res = best_of_k(per_sample(ade, ade, np.full(3, 5.0), np.full(3, 5.0)), k_caps=(3,))
    assert res[3]["index"] == 0


def test_both_hands_average_and_summarize():
    gt = line_traj(10)[0]
    pred = np.repeat(gt[None], 2, 0)
    pred[0, :, 0] += [0.2, 0.0, 0.0]  # sample 0: left 0.2, right 0
    pred[1, :, 1] += [0.0, 0.0, 0.3]  # sample 1: left 0, right 0.3
    m = metrics_of(pred, gt)
    res = best_of_k(m, k_caps=(1, 5))
    assert res[1]["ADE"] == pytest.approx(0.1) and res[1]["FDE"] == pytest.approx(0.1)
    assert res[5]["index"] == 0  # 0.1 < 0.15
    second = metrics_of(pred[::-1].copy(), gt)  # now sample 0 is the 0.15 one
    s = summarize([m, best_of_k(second, k_caps=(1, 5))], k_caps=(1, 5))
    assert s[1]["ADE"] == pytest.approx(0.125) and s[1]["N"] == 2
    assert s[5]["ADE"] == pytest.approx(0.1)


# ------------------------------------------------------------------------ waypoints


@pytest.mark.parametrize(
    "phrase,hand",
    [
        ("open refrigerator with left hand", 0),
        ("close the laptop with right hand", 1),
        ("lift the pot with both hands", 1),
        ("Left hand grasp the cup", 0),
        ("left hand hold, right hand pour", 1),
    ],
)
def test_acting_hand_rule(phrase, hand):
    assert acting_hand(phrase) == hand


def waypoint_case():
    traj = np.zeros((4, 2, 3))
    traj[:, 0] = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]  # left along x
    traj[:, 1] = [[0, 0, 1], [0, 1, 1], [0, 2, 1], [0, 3, 1]]  # right along y
    contact = np.array([[1.0, 0.3, 0.0], [0.4, 1.0, 1.0]])
    end = np.array([[3.0, 0.0, 0.8], [0.0, 3.5, 1.0]])
    gt_contact = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0]])
    return contact, end, gt_contact, traj


def test_waypoint_contact_and_traj_warp_values():
    contact, end, gt_contact, traj = waypoint_case()
    left = waypoint_metrics("open refrigerator with left hand", contact, end, gt_contact, traj)
    assert left["hand"] == "left"
    assert left["Contact"] == pytest.approx(0.3)
    assert left["Traj_contact"] == pytest.approx(0.3) and left["Traj_end"] == pytest.approx(0.8)
    assert left["Traj"] == pytest.approx(0.55)
    right = waypoint_metrics("lift the pot with both hands", contact, end, gt_contact, traj)
    assert right["hand"] == "right"
    assert right["Contact"] == pytest.approx(0.4)
    # end (0,3.5,1): nearest samples are (0,3,1) -> 0.5 (not the segment)
    assert right["Traj"] == pytest.approx(0.5 * (0.4 + 0.5))


def test_waypoint_nn_uses_samples_not_segments_and_skips_padding():
    contact, end, gt_contact, traj = waypoint_case()
    contact[0] = [1.5, 0.0, 0.0]  # on the segment between samples 1 and 2
    traj = np.concatenate([traj, np.full((3, 2, 3), -1000.0)])
    m = waypoint_metrics("left hand open drawer", contact, end, gt_contact, traj)
    assert m["Traj_contact"] == pytest.approx(0.5)
    assert m["Contact"] == pytest.approx(0.5)


def test_waypoint_shift_radius():
    contact, end, gt_contact, traj = waypoint_case()
    m = waypoint_metrics("left hand open", contact, end, gt_contact, traj, shift_radius=0.06)
    assert m["Contact"] == pytest.approx(0.24)
    assert m["Traj"] == pytest.approx(0.5 * (0.24 + 0.74))
    m = waypoint_metrics("left hand open", contact, end, gt_contact, traj, shift_radius=0.5)
    assert m["Contact"] == 0.0 and m["Traj_contact"] == 0.0  # within r: error vanishes
    assert m["Traj_end"] == pytest.approx(0.3)


def test_waypoint_shift_equals_explicit_shift_toward_nearest_point():
    """The official code moves p toward its nearest sample by r, then re-takes the NN."""
    traj = RNG.normal(size=(30, 3))
    for _ in range(20):
        p, r = RNG.normal(size=3), 0.3
        d = np.linalg.norm(traj - p, axis=1)
        q = traj[np.argmin(d)]
        v = q - p
        moved = q if np.linalg.norm(v) <= r else p + r * v / np.linalg.norm(v)
        ref = np.linalg.norm(traj - moved, axis=1).min()
        full = np.stack([traj, traj], 1)
        pts = np.stack([p, p])
        m = waypoint_metrics("right hand", pts, pts, pts, full, shift_radius=r)
        assert m["Traj_contact"] == pytest.approx(ref, abs=1e-12)


def test_summarize_waypoints_and_table(capsys):
    contact, end, gt_contact, traj = waypoint_case()
    wps = [
        waypoint_metrics("left hand x", contact, end, gt_contact, traj),
        waypoint_metrics("right hand x", contact, end, gt_contact, traj),
    ]
    w = summarize_waypoints(wps)
    assert w["Contact"] == pytest.approx(0.35)
    s = {k: {"ADE": 0.15, "FDE": 0.207, "DTW": 0.137, "ROT": 34.0, "N": 1} for k in (1, 5, 10)}
    text = print_table({"EgoMAN": {**s, **w}, "Baseline": {1: s[1]}})
    assert capsys.readouterr().out.strip() == text.strip()
    lines = text.splitlines()
    assert "K=1" in lines[0] and "K=10" in lines[0] and "Waypoints" in lines[0]
    assert lines[1].split() == ["Method"] + ["ADE", "FDE", "DTW", "Rot"] * 3 + ["Contact", "Traj"]
    egoman = lines[2].split()
    assert egoman[0] == "EgoMAN" and egoman[1:5] == ["0.150", "0.207", "0.137", "34.0"]
    assert egoman[-2:] == ["0.350", "0.500"]  # Traj: (0.55 + 0.45) / 2
    assert lines[3].split()[5:] == ["-"] * 10
