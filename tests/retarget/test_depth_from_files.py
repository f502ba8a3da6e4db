"""`retarget --prediction F --depth D.npy --intrinsics K.json --calib C.yaml`: depth mode from
files alone, as on a user's own robot. The files come from a MuJoCo scene (its ego depth image,
camera and pose), the prediction is its scripted demonstration moved off the handle."""

import json
from dataclasses import replace

import numpy as np
import pytest
import yaml

from egoman_robot.cli.main import main
from egoman_robot.compose.depth_anchoring import scene_depth_image
from egoman_robot.compose.episodes import demonstrate_task
from egoman_robot.egoman.readers import write_predictions
from egoman_robot.plan.plan_file import read_plan
from egoman_robot.sim.registry import make_task

SEED = 4
OFFSET_CAM = np.array([0.015, 0.02, -0.02])  # m, raw camera frame


@pytest.fixture(scope="module")
def drawer_files(tmp_path_factory):
    root = tmp_path_factory.mktemp("depth_files")
    task = make_task("open-drawer")
    try:
        task.reset(SEED)
        calibration = task.ego_calibration()
        ix = task.interaction()
        demo = demonstrate_task(task, calibration, 2, SEED)
        trajectory = replace(demo.trajectory, pos_cam=demo.trajectory.pos_cam + OFFSET_CAM)
        waypoints = {k: replace(w, pos_cam=w.pos_cam + OFFSET_CAM) for k, w in demo.waypoints.items()}
        write_predictions([replace(demo, trajectory=trajectory, waypoints=waypoints)], root / "pred.pkl")
        image = scene_depth_image(task, calibration)
        np.save(root / "depth.npy", image.depth_m.astype(np.float32))
        intrinsics = {k: v for k, v in image.camera.to_dict().items() if k != "model"}
        (root / "k.json").write_text(json.dumps(intrinsics))
        T = calibration.T_base_cam_upright
        (root / "calib.yaml").write_text(yaml.safe_dump({"name": "drawer_head", "T_base_cam": {
            "position": T[:3, 3].tolist(), "rotation": T[:3, :3].tolist()}}))
        bar_axis = np.cross(ix.approach_dir, ix.closing_dir)  # the drawer's horizontal bar
        yield root, ix.grasp_pos.copy(), bar_axis / np.linalg.norm(bar_axis)
    finally:
        task.close()


def _off_axis(point, site, axis):
    rel = np.asarray(point) - site
    return float(np.linalg.norm(rel - (rel @ axis) * axis))


@pytest.mark.parametrize("intrinsics", [True, False], ids=["intrinsics", "default-pinhole"])
def test_retarget_corrects_the_contact_from_a_depth_file(drawer_files, capsys, intrinsics):
    root, site, axis = drawer_files
    argv = ["retarget", "--prediction", str(root / "pred.pkl"), "--depth", str(root / "depth.npy"),
            "--calib", str(root / "calib.yaml"), "--sample", "first", "--out", str(root / f"plan_{intrinsics}")]
    if intrinsics:
        argv += ["--intrinsics", str(root / "k.json")]
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "depth: the right hand's predicted contact, at pixel" in out and "bar fitted" in out
    plan = read_plan(root / f"plan_{intrinsics}.npz")
    record = plan.header["depth"]["contacts"]["right"]
    assert record["fitted"] == "bar" and plan.header["retarget_mode"] == "anchored"
    assert _off_axis(record["predicted"], site, axis) > 0.015
    assert _off_axis(record["corrected"], site, axis) < 0.01  # on the bar's axis
    assert plan.header["depth"]["intrinsics"]["width"] == 640
    assert plan.header["gripper_schedule"]["close_at"] == "contact"
