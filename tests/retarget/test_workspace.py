import numpy as np

from egoman_robot.retarget.calibration import load_calibration
from egoman_robot.retarget.retarget import RetargetConfig, retarget
from egoman_robot.retarget.workspace import check_workspace
from egoman_robot.robots.registry import load_robot
from egoman_robot.scripted.human_demo import scripted_prediction


def _far_away_calibration(tmp_path):
    path = tmp_path / "far.yaml"
    # The camera 0.9 m higher than the default: the hands end up out of the Panda's reach.
    path.write_text("name: far\nT_base_cam:\n  position: [-0.2, 0.0, 1.9]\n  look: {pitch_down_deg: 40}\n")
    return load_calibration(path)


def test_workspace_report_and_fit(tmp_path):
    robot = load_robot("panda")
    calib = load_calibration()
    pred = scripted_prediction("open cabinet", calib, samples=1)
    far = _far_away_calibration(tmp_path)
    report = retarget(pred, 0, robot, far).workspace
    assert report.inside_fraction < 0.5
    assert len(report.outside_steps["arm"]) > pred.trajectory.num_steps // 2
    fitted = retarget(pred, 0, robot, far, RetargetConfig(fit_workspace=True))
    assert fitted.workspace.inside_fraction == 1.0
    shift = fitted.workspace.shift_base
    assert 0.05 < np.linalg.norm(shift) <= 1.0
    # The reported fraction agrees with a fresh check of the shifted targets.
    assert check_workspace(robot, list(fitted.arms)).inside_fraction == 1.0
