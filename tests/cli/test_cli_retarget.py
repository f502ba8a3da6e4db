import os
import pickle
import subprocess
import sys

import numpy as np
import pytest
import rerun as rr

from egoman_robot.cli.main import main
from egoman_robot.plan.plan_file import read_plan

LAPTOP = "close_the_laptop_with_right_hand_result.pkl"


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _assert_one_line_error(code, err, needle):
    assert code == 2
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in err


def test_builtin_demonstration_writes_a_plan(capsys, tmp_path):
    code, out, err = _run(capsys, "retarget", "--intent", "open cabinet", "--source", "scripted", "--samples", "2",
                          "--out", str(tmp_path / "p"))
    assert code == 0, err
    plan = read_plan(tmp_path / "p.npz")
    assert plan.header["provenance"]["intent"] == "open cabinet with right hand"
    assert "stage times:" in out and "ik" in out and "toppra" in out and "ruckig" in out
    assert "[1/2]" in err and "[2/2]" not in err  # progress per sample; the default stops at the first clean plan
    code, out, err = _run(capsys, "retarget", "--intent", "open cabinet", "--source", "scripted", "--samples", "2",
                          "--sample", "best", "--out", str(tmp_path / "b"))
    assert code == 0 and "[2/2]" in err, err  # best: every sample planned


def test_official_prediction_all_samples_and_rerun(capsys, tmp_path, egoman_examples_dir):
    rrd = tmp_path / "run.rrd"
    code, out, err = _run(capsys, "retarget", "--prediction", str(egoman_examples_dir / LAPTOP), "--sample", "all",
                          "--out", str(tmp_path / "laptop"), "--rerun", str(rrd))
    assert code == 0, err
    files = sorted(tmp_path.glob("laptop_s*.npz"))
    assert len(files) == 10
    assert out.count("plan ") >= 10
    recording = rr.dataframe.load_recording(str(rrd))
    paths = {c.entity_path for c in recording.schema().component_columns()}
    for entity in ("/image", "/image/right", "/camera_frame/right", "/base_frame/wrists/right",
                   "/base_frame/plan/arm/links", "/base_frame/plan/arm/tool", "/plots/q/joint1"):
        assert entity in paths, entity
    motion = recording.view(index="plan_time", contents="/base_frame/plan/arm/links").select().read_all()
    assert motion.num_rows > 100  # the robot's planned motion over time


@pytest.mark.parametrize("robot, joints", [("ur5e", 6), ("panda_bimanual", 14)])
def test_other_robots(capsys, tmp_path, egoman_examples_dir, robot, joints):
    code, out, err = _run(capsys, "retarget", "--prediction", str(egoman_examples_dir / LAPTOP), "--robot", robot,
                          "--sample", "medoid", "--out", str(tmp_path / robot))
    assert code == 0, err
    plan = read_plan(tmp_path / f"{robot}.npz")
    assert plan.q.shape[1] == joints and plan.header["robot"] == robot


def test_anchored_mode_from_the_cli(capsys, tmp_path, egoman_examples_dir):
    code, out, err = _run(capsys, "retarget", "--prediction", str(egoman_examples_dir / LAPTOP), "--mode", "anchored",
                          "--anchor", "0.5,-0.1,0.2", "--sample", "0", "--out", str(tmp_path / "a"))
    assert code == 0, err
    plan = read_plan(tmp_path / "a.npz")
    assert plan.header["retarget_mode"] == "anchored"
    contact = plan.header["stage_times_s"]["contact"]
    i = int(np.argmin(np.abs(plan.t - contact)))
    assert np.linalg.norm(plan.tool_pos_planned[i, 0] - [0.5, -0.1, 0.2]) < 0.02


def test_missing_file(capsys, tmp_path):
    code, _, err = _run(capsys, "retarget", "--prediction", str(tmp_path / "nope.pkl"))
    _assert_one_line_error(code, err, "nope.pkl")


def test_unknown_robot(capsys):
    code, _, err = _run(capsys, "retarget", "--intent", "open cabinet", "--source", "scripted", "--robot", "r2d2")
    _assert_one_line_error(code, err, "r2d2")


def test_sample_out_of_range(capsys, egoman_examples_dir):
    code, _, err = _run(capsys, "retarget", "--prediction", str(egoman_examples_dir / LAPTOP), "--sample", "10")
    _assert_one_line_error(code, err, "out of range")


def test_wrong_shape(capsys, tmp_path, egoman_examples_dir):
    with open(egoman_examples_dir / LAPTOP, "rb") as f:
        records = pickle.load(f)  # trusted test fixture, written by the official code
    records[0]["ori_pred_wrist_pose"] = records[0]["ori_pred_wrist_pose"][:, :, :9]
    bad = tmp_path / "bad_result.pkl"
    bad.write_bytes(pickle.dumps(records))
    code, _, err = _run(capsys, "retarget", "--prediction", str(bad))
    _assert_one_line_error(code, err, "ori_pred_wrist_pose")


class _Exploit:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_foreign_pickle_is_refused_and_its_code_does_not_run(capsys, tmp_path):
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil_result.pkl"
    evil.write_bytes(pickle.dumps([{"intention": _Exploit(marker)}]))
    code, _, err = _run(capsys, "retarget", "--prediction", str(evil))
    _assert_one_line_error(code, err, "system")
    assert not marker.exists()


def test_nothing_reachable(capsys, tmp_path, egoman_examples_dir):
    calib = tmp_path / "far.yaml"  # the camera 3 m above the robot: every predicted hand is out of reach
    calib.write_text("name: far\nT_base_cam:\n  position: [-0.2, 0.0, 4.0]\n  look: {pitch_down_deg: 40}\n")
    code, _, err = _run(capsys, "retarget", "--prediction", str(egoman_examples_dir / LAPTOP), "--calib", str(calib),
                        "--out", str(tmp_path / "p"))
    _assert_one_line_error(code, err, "nothing reachable")
    assert not (tmp_path / "p.npz").exists()


def test_console_script_prints_no_traceback(tmp_path):
    result = subprocess.run([sys.executable, "-m", "egoman_robot.cli.main", "retarget", "--prediction", str(tmp_path / "x.pkl")],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
