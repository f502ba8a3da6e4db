import numpy as np
import pytest

from egoman_robot.errors import EgomanError
from egoman_robot.retarget.calibration import load_calibration, rotation_from_look

# The preset measured in retargeting-notes.md: columns = camera x, y, z in the base frame.
NOTES_R_BASE_CAM = np.array([[0, -0.643, 0.766], [-1, 0, 0], [0, -0.766, -0.643]])


def test_default_preset_matches_the_measured_placement():
    calib = load_calibration()
    assert calib.name == "head_standing"
    np.testing.assert_allclose(calib.T_base_cam_upright[:3, :3], NOTES_R_BASE_CAM, atol=1e-3)
    np.testing.assert_allclose(calib.T_base_cam_upright[:3, 3], [-0.20, 0.0, 1.00])


def test_raw_frame_goes_through_the_upright_rotation():
    calib = load_calibration()
    # Raw +x points down in the upright image (egoman-format.md §0): raw x == upright y.
    down_in_base = calib.T_base_cam_upright[:3, 1]
    np.testing.assert_allclose(calib.T_base_cam_raw[:3, 0], down_in_base, atol=1e-12)
    np.testing.assert_allclose(calib.T_base_cam_raw[:3, 2], calib.T_base_cam_upright[:3, 2], atol=1e-12)


def test_look_angles_give_a_proper_rotation():
    R = rotation_from_look(30.0, 20.0, 5.0)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert R[2, 2] == pytest.approx(-np.sin(np.radians(20.0)))  # optical axis pitched 20 deg down


def test_user_calibration_file_with_matrix_and_raw_frame(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("name: mine\ncamera_frame: raw\nT_base_cam:\n  position: [0.1, 0.2, 0.9]\n"
                    "  rotation: [[1,0,0],[0,1,0],[0,0,1]]\n")
    calib = load_calibration(path)
    # Given for the raw frame, so T_base_cam_raw is exactly the file's pose.
    np.testing.assert_allclose(calib.T_base_cam_raw[:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(calib.T_base_cam_raw[:3, 3], [0.1, 0.2, 0.9])


@pytest.mark.parametrize("text", ["T_base_cam: {position: [0, 0]}\n",
                                  "T_base_cam:\n  position: [0,0,1]\n  rotation: [[2,0,0],[0,1,0],[0,0,1]]\n",
                                  ": : :"])
def test_bad_calibration_files_are_refused(tmp_path, text):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(EgomanError):
        load_calibration(path)


def test_unknown_preset_lists_the_known_ones():
    with pytest.raises(EgomanError, match="head_standing"):
        load_calibration("no_such_preset")


def test_perturbed_calibration_moves_and_turns_by_the_requested_amounts():
    from egoman_robot.retarget.calibration import perturbed

    calib = load_calibration()
    off = perturbed(calib, 0.03, 3.0, np.random.default_rng(0))
    assert np.linalg.norm(off.T_base_cam_upright[:3, 3] - calib.T_base_cam_upright[:3, 3]) == pytest.approx(0.03)
    delta = off.T_base_cam_upright[:3, :3] @ calib.T_base_cam_upright[:3, :3].T
    assert np.degrees(np.arccos((np.trace(delta) - 1) / 2)) == pytest.approx(3.0)


@pytest.mark.parametrize(("text", "message"), [
    ("- a list\n", "the file must be a mapping, not list"),
    ("T_base_cam: [0, 0, 1]\n", "T_base_cam must be a mapping"),
    ("T_base_cam:\n  position: [0, 0, .nan]\n  look: {pitch_down_deg: 40}\n", r"T_base_cam\.position must be 3 finite numbers"),
    ("T_base_cam:\n  position: [0, 0, 1]\n  look: {pitch_down_deg: 1e999}\n", r"look\.pitch_down_deg must be 1 finite number"),
    ("T_base_cam:\n  position: [0, 0, 1]\n  look: [40]\n", r"T_base_cam\.look must be a mapping"),
    ("T_base_cam:\n  position: [0, 0, 1]\n  rotation: [[1,0,0],[0,1,0],[0,0,-1]]\n", "not a proper rotation matrix"),  # det -1
    ("T_base_cam:\n  position: [0, 0, 1]\n  rotation: [[1.0e+308,0,0],[0,1,0],[0,0,1]]\n", "not a proper rotation matrix"),
    ("T_base_cam:\n  position: [0, 0, 1]\n  rotation: [[1,0],[0,1]]\n", "3x3 matrix"),
    ("T_base_cam:\n  position: [0, 0, " + "9" * 400 + "]\n  look: {pitch_down_deg: 40}\n", "3 finite numbers"),
    ("T_base_cam:\n  position: [0, 0, 1]\n", "needs a rotation"),
    ("T_base_cam: {position: [0, 0, 1], look: {pitch_down_deg: 40}}\ncamera_frame: [raw]\n", "camera_frame must be"),
    ("T_base_cam: {position: [0, 0, 1], look: {pitch_down_deg: 40}}\ncolour: red\n", "unknown keys 'colour'"),
    ("T_base_cam: {position: [0, 0, 1], look: {pitch_down_deg: 40}}\nname: [1]\n", "name must be a string"),
    ("a: " + "[" * 80 + "]" * 80 + "\n", "nested deeper"),
])
def test_malformed_calibrations_are_refused_in_one_line_naming_the_key(tmp_path, text, message):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(EgomanError, match=message) as info:
        load_calibration(path)
    assert "\n" not in str(info.value)


def test_a_flat_rotation_matrix_is_read_row_by_row(tmp_path):
    path = tmp_path / "flat.yaml"
    path.write_text("T_base_cam:\n  position: [0, 0, 1]\n  rotation: [0, -1, 0, 1, 0, 0, 0, 0, 1]\n")
    np.testing.assert_allclose(load_calibration(path).T_base_cam_upright[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]])
