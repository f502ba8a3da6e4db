import imageio.v3 as iio
import numpy as np
import rerun as rr

from egoman_robot.cli.main import main
from egoman_robot.plan.plan_file import read_plan


def test_retarget_for_a_task_then_rollout_with_video_and_rerun(capsys, tmp_path):
    plan_path = tmp_path / "cab"
    plan_rrd = tmp_path / "plan.rrd"
    assert main(["retarget", "--task", "open-cabinet", "--seed", "2", "--mode", "anchored", "--samples", "3",
                 "--source", "scripted", "--no-rollout", "--out", str(plan_path), "--rerun", str(plan_rrd)]) == 0
    plan = read_plan(plan_path.with_suffix(".npz"))
    ego = iio.imread(tmp_path / "cab_ego.png")
    assert ego.shape == (448, 448, 3)  # the scene's ego view, saved beside the plan
    planned = {c.entity_path for c in rr.dataframe.load_recording(str(plan_rrd)).schema().component_columns()}
    assert {"/image", "/image/right", "/image/right/contact"} <= planned  # trajectories projected into it
    assert plan.header["task"] == {"name": "open-cabinet", "seed": 2}
    assert plan.header["retarget_mode"] == "anchored"
    capsys.readouterr()
    video, rrd = tmp_path / "cab.mp4", tmp_path / "cab.rrd"
    code = main(["rollout", "--task", "open-cabinet", "--plan", str(plan_path.with_suffix(".npz")),
                 "--video", str(video), "--video-size", "96x128", "--rerun", str(rrd)])
    out = capsys.readouterr().out
    assert code == 0 and "SUCCESS" in out, out
    frames = iio.imread(video)
    assert frames.ndim == 4 and frames.shape[1:] == (96, 128, 3) and len(frames) > 50
    recording = rr.dataframe.load_recording(str(rrd))
    paths = {c.entity_path for c in recording.schema().component_columns()}
    assert {"/cameras/ego", "/cameras/front", "/cameras/wrist", "/world/arm0/tool"} <= paths
    front = recording.view(index="sim_time", contents="/cameras/front").select().read_all()
    assert front.num_rows == -(-len(frames) // 3)  # every third video frame, at the video's times
    middle = front.num_rows // 2
    buffer = np.asarray(front.column("/cameras/front:Image:buffer")[middle][0].as_py(), dtype=np.uint8)
    assert buffer.size == 96 * 128 * 3
    assert np.abs(buffer.reshape(96, 128, 3).astype(int) - frames[3 * middle]).mean() < 8  # the video's frame (lossy)
    wrist = recording.view(index="sim_time", contents="/cameras/wrist").select().read_all()
    assert wrist.num_rows == front.num_rows  # the other views rendered at those frames only
    joint = recording.view(index="sim_time", contents="/plots/q_target/joint1").select().read_all()
    targets = np.array([v[0] for v in joint.column("/plots/q_target/joint1:Scalars:scalars").to_pylist()])
    assert len(targets) > 100 and np.ptp(targets) > 0.05  # the joint's target over the rollout, not a constant


def test_tasks_lists_the_suite(capsys):
    assert main(["tasks"]) == 0
    out = capsys.readouterr().out
    for name in ("open-cabinet", "open-drawer", "close-laptop", "open-fridge", "pick-bottle"):
        assert name in out
    assert "success:" in out and "intents:" in out


def test_rollout_refuses_a_plan_for_another_robot(capsys, tmp_path, egoman_examples_dir):
    assert main(["retarget", "--prediction", str(egoman_examples_dir / "close_the_laptop_with_right_hand_result.pkl"),
                 "--robot", "ur5e", "--sample", "0", "--out", str(tmp_path / "ur")]) == 0
    capsys.readouterr()
    code = main(["rollout", "--task", "open-cabinet", "--plan", str(tmp_path / "ur.npz")])
    err = capsys.readouterr().err
    assert code == 2 and "ur5e" in err and "Traceback" not in err
