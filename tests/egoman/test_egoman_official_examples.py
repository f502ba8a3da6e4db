"""Checks against the official example files and the numbers in egoman-format.md §5."""

import numpy as np
import pytest

from egoman_robot.egoman.readers import read_past_motion, read_predictions, write_predictions
from egoman_robot.egoman.rotations import matrix_to_rot6d_rows, quat_xyzw_to_matrix
from egoman_robot.egoman.safe_pickle import safe_load_pickle

# The whole module needs the (CC-BY-NC, not redistributed) files; the fixture skips with the reason.
pytestmark = pytest.mark.usefixtures("egoman_examples_dir")

LAPTOP = "close_the_laptop_with_right_hand"
FRIDGE = "open_refrigerator_to_access_contents_with_left_hand"
LEFT, RIGHT = 0, 1


@pytest.fixture(scope="module")
def examples(egoman_examples_dir):
    """name -> (typed predictions, the raw record list)."""
    files = {name: egoman_examples_dir / f"{name}_result.pkl" for name in (LAPTOP, FRIDGE)}
    return {name: (read_predictions(path), safe_load_pickle(path)) for name, path in files.items()}


def assert_rotations(R):
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)


def test_laptop_shapes_steps_and_horizon(examples):
    (pred,), (raw,) = examples[LAPTOP]
    assert pred.intent == "close the laptop with right hand" and pred.acting_hands == ("right",)
    assert abs(raw["pred_end"][0] - 0.366) < 1e-3  # §5.2
    assert (pred.contact_step, pred.end_step) == (6, 16)
    assert pred.trajectory.pos_cam.shape == (10, 17, 2, 3)  # K = 10, steps 0..16 inclusive
    assert pred.trajectory.rot_cam.shape == (10, 17, 2, 3, 3)
    np.testing.assert_allclose(pred.trajectory.times_s[[0, -1]], [0.0, 1.6])
    assert (pred.waypoints["contact"].time_s, pred.waypoints["end"].time_s) == (0.6, 1.6)
    assert pred.action_embedding.shape == (768,)
    np.testing.assert_allclose(np.linalg.norm(pred.action_embedding), 1.0, atol=1e-3)  # §1.6: L2-normalised
    np.testing.assert_allclose(pred.waypoints["contact"].pos_cam[RIGHT], [0.418, -0.222, 0.696], atol=1e-3)
    np.testing.assert_allclose(pred.waypoints["end"].pos_cam[RIGHT], [0.386, -0.198, 0.665], atol=1e-3)


def test_fridge_shapes_steps_and_horizon(examples):
    (pred,), (raw,) = examples[FRIDGE]
    assert pred.acting_hands == ("left",)
    tau_c, tau_e = raw["pred_contact"][0], raw["pred_end"][0]
    assert abs(tau_c - 0.082) < 1e-3 and abs(tau_e - 0.241) < 1e-3  # §5.2, demo row
    assert (pred.contact_step, pred.end_step) == (round(45 * tau_c), round(45 * tau_e)) == (4, 11)
    assert pred.trajectory.pos_cam.shape == (3, 12, 2, 3)  # K = 3 in the shipped demo
    np.testing.assert_allclose(pred.waypoints["contact"].pos_cam[LEFT], [0.239, 0.392, 0.783], atol=1e-3)
    np.testing.assert_allclose(pred.waypoints["end"].pos_cam[LEFT], [0.323, 0.528, 0.791], atol=1e-3)


@pytest.mark.parametrize("name", [LAPTOP, FRIDGE])
def test_trajectory_is_the_cut_motion_expert_output(examples, name):
    (pred,), (raw,) = examples[name]
    T = pred.end_step + 1
    ori = raw["ori_pred_wrist_pose"][:, :T].astype(np.float64)
    np.testing.assert_array_equal(pred.trajectory.pos_cam[:, :, LEFT], ori[..., 0:3])
    np.testing.assert_array_equal(pred.trajectory.pos_cam[:, :, RIGHT], ori[..., 9:12])
    # Gram-Schmidt keeps the direction of the first 6D row.
    a1 = ori[..., 12:15]
    b1 = a1 / np.linalg.norm(a1, axis=-1, keepdims=True)
    np.testing.assert_allclose(pred.trajectory.rot_cam[:, :, RIGHT, 0], b1, atol=1e-12)


@pytest.mark.parametrize("name", [LAPTOP, FRIDGE])
def test_all_rotations_are_orthonormal(examples, name):
    (pred,), _ = examples[name]
    assert_rotations(pred.trajectory.rot_cam)
    assert_rotations(np.stack([w.rot_cam for w in pred.waypoints.values()]))
    assert_rotations(pred.past_motion.rot_cam)


@pytest.mark.parametrize("name", [LAPTOP, FRIDGE])
def test_past_motion_is_the_npy_and_matches_pre_wrist_pose(examples, egoman_examples_dir, name):
    (pred,), (raw,) = examples[name]
    npy = np.load(egoman_examples_dir / f"{name}+past_motion.npy")
    np.testing.assert_array_equal(pred.past_motion.pos_cam, npy[..., :3])
    np.testing.assert_allclose(pred.past_motion.rot_cam, quat_xyzw_to_matrix(npy[..., 3:]), atol=1e-15)
    np.testing.assert_allclose(pred.past_motion.times_s, [-0.5, -0.4, -0.3, -0.2, -0.1])
    assert read_past_motion(egoman_examples_dir / f"{name}+past_motion.npy").pos_cam.shape == (5, 2, 3)
    # §5.1: pre_wrist_pose = [L_xyz, R_xyz, L_6d, R_6d] with ROW 6D of the npy quaternions (3e-16).
    pre = raw["pre_wrist_pose"]
    np.testing.assert_allclose(pre[:, :6], npy[..., :3].reshape(5, 6), atol=1e-12)
    rows = matrix_to_rot6d_rows(quat_xyzw_to_matrix(npy[..., 3:])).reshape(5, 12)
    assert np.abs(rows - pre[:, 6:]).max() < 1e-15
    cols = matrix_to_rot6d_rows(np.swapaxes(quat_xyzw_to_matrix(npy[..., 3:]), -1, -2)).reshape(5, 12)
    assert np.abs(cols - pre[:, 6:]).max() > 1.0  # the column convention would be badly wrong


def test_siblings_are_attached(examples, egoman_examples_dir):
    (pred,), _ = examples[LAPTOP]
    assert pred.image_path == egoman_examples_dir / f"{LAPTOP}.jpg"
    cam = pred.intrinsics
    np.testing.assert_allclose([cam.f, cam.cu, cam.cv], [609.0, 711.6, 709.6], atol=0.1)  # §1.2
    assert pred.source.endswith(f"{LAPTOP}_result.pkl#0")


def test_fridge_left_contact_lands_on_the_door_handle(examples):
    (pred,), _ = examples[FRIDGE]
    uv, valid = pred.intrinsics.project_upright(pred.waypoints["contact"].pos_cam[LEFT])
    assert valid
    assert np.linalg.norm(uv - [402, 892]) < 15  # §5.4, demo value
    # START of the left hand is 65° off-axis, outside the image (§5.4).
    assert not pred.intrinsics.project_upright(pred.waypoints["start"].pos_cam[LEFT])[1]


def test_laptop_right_contact_on_the_lid_and_left_hand_invisible(examples):
    (pred,), _ = examples[LAPTOP]
    uv, valid = pred.intrinsics.project_upright(pred.waypoints["contact"].pos_cam[RIGHT])
    assert valid and np.linalg.norm(uv - [885, 1066]) < 15
    # The observed left wrist (past frames, ~61° off-axis) and its waypoints are outside the image (§5.4).
    _, valid_past = pred.intrinsics.project_upright(pred.past_motion.pos_cam[:, LEFT])
    assert not valid_past.any()
    assert not any(pred.intrinsics.project_upright(w.pos_cam[LEFT])[1] for w in pred.waypoints.values())
    _, valid_right = pred.intrinsics.project_upright(pred.trajectory.pos_cam[:, :, RIGHT])
    assert valid_right.all()  # all 10x16 (here 10x17) right-hand points are inside


@pytest.mark.parametrize("name", [LAPTOP, FRIDGE])
def test_official_file_round_trips_through_write_predictions(examples, egoman_examples_dir, tmp_path, name):
    (pred,), (raw,) = examples[name]
    out = tmp_path / "copy.pkl"
    write_predictions([pred], out)
    written = safe_load_pickle(out)[0]
    assert set(written) <= set(raw)  # only official field names
    xyz, T = [0, 1, 2, 9, 10, 11], pred.end_step + 1
    traj, ori = written["ori_pred_wrist_pose"], raw["ori_pred_wrist_pose"]
    np.testing.assert_array_equal(traj[:, :T, xyz], ori[:, :T, xyz])
    (again,) = read_predictions(out)
    assert (again.contact_step, again.end_step) == (pred.contact_step, pred.end_step)
    assert again.intent == pred.intent
    np.testing.assert_allclose(again.trajectory.rot_cam, pred.trajectory.rot_cam, atol=1e-6)
    np.testing.assert_allclose(again.past_motion.rot_cam, pred.past_motion.rot_cam, atol=1e-12)
    assert again.image_path is None  # written elsewhere: the example siblings are not next to it
