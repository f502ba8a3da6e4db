"""`egoman-robot train` and `egoman-robot predict` end to end, and their one-line errors."""

import json

from egoman_robot.cli.main import main
from egoman_robot.egoman.readers import read_predictions
from egoman_robot.plan.plan_file import read_plan


def _err_line(err):
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_train_then_predict_from_a_scene(capsys, tmp_path, records_dir):
    run = tmp_path / "run"
    code = main(["train", "--records", str(records_dir), "--out", str(run), "--image-size", "32", "--batch-size", "8",
                 "--steps", "reason=4,motion=4,joint=2,fm-base=4"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert (run / "predictor.pt").is_file() and "wrote" in out and "reason 4 steps" in out
    log = [json.loads(line) for line in (run / "loss_log.jsonl").read_text().splitlines()]
    assert {e["stage"] for e in log} == {"reason", "motion", "joint", "fm-base"}
    summary = json.loads((run / "summary.json").read_text())
    assert summary["stages"]["motion"]["steps"] == 4

    pkl = tmp_path / "pred" / "cab_result.pkl"
    code = main(["predict", "--intent", "open the cabinet door", "--task", "open-cabinet", "--seed", "5",
                 "--samples", "3", "--flow-steps", "5", "--checkpoint", str(run / "predictor.pt"), "--out", str(pkl)])
    out = capsys.readouterr().out
    assert code == 0, out
    pred = read_predictions(pkl)[0]
    assert pred.intent == "open the cabinet door with right hand" and pred.trajectory.num_samples == 3
    assert pred.image_path is not None and pred.image_path.name == "open-cabinet_5.png"  # the scene's view beside it
    assert pred.past_motion is not None and "wrote" in out


def test_train_refuses_an_unfinished_run_without_resume(capsys, tmp_path, records_dir):
    (tmp_path / "stage_reason.pt").write_bytes(b"not a checkpoint")
    code = main(["train", "--records", str(records_dir), "--out", str(tmp_path), "--image-size", "32"])
    assert code == 2 and "cannot read checkpoint" in _err_line(capsys.readouterr().err)


def test_bad_inputs(capsys, tmp_path):
    assert main(["train", "--records", str(tmp_path), "--out", str(tmp_path / "r")]) == 2
    assert "records_train.pkl" in _err_line(capsys.readouterr().err)
    assert main(["train", "--records", str(tmp_path), "--out", str(tmp_path / "r"), "--steps", "dream=3"]) == 2
    assert "STAGE=VALUE" in _err_line(capsys.readouterr().err)
    assert main(["predict", "--intent", "open cabinet", "--task", "open-cabinet", "--image", "x.png"]) == 2
    assert "either --task" in _err_line(capsys.readouterr().err)
    assert main(["predict", "--intent", "open cabinet", "--image", str(tmp_path / "none.png")]) == 2
    assert "cannot read image" in _err_line(capsys.readouterr().err)
    assert main(["predict", "--intent", "open cabinet", "--task", "open-cabinet",
                 "--checkpoint", str(tmp_path / "none.pt")]) == 2
    assert "does not exist" in _err_line(capsys.readouterr().err)


def test_predict_on_the_official_example_files(capsys, tmp_path, egoman_examples_dir):
    """A real Aria image (1408 px, fisheye), its past motion and intrinsics, through the shipped model."""
    stem = "close_the_laptop_with_right_hand"
    out = tmp_path / f"{stem}_result.pkl"
    code = main(["predict", "--intent", "close the laptop with right hand", "--image", str(egoman_examples_dir / f"{stem}.jpg"),
                 "--past-motion", str(egoman_examples_dir / f"{stem}+past_motion.npy"),
                 "--intrinsics", str(egoman_examples_dir / f"{stem}+cam_intri.json"), "--samples", "2",
                 "--flow-steps", "5", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    pred = read_predictions(out)[0]
    assert pred.intrinsics is not None  # the copied intrinsics sit beside the pickle, as the reader expects
    assert pred.past_motion is not None and pred.trajectory.num_samples == 2
    assert pred.acting_hands == ("right",)


def test_retarget_intent_alone_is_the_whole_pipeline(capsys, tmp_path):
    """The README's main job: scene -> ego view -> shipped predictor -> snap -> plan -> rollout."""
    out = tmp_path / "open_cabinet"
    code = main(["retarget", "--intent", "open cabinet", "--seed", "5", "--samples", "5", "--flow-steps", "50",
                 "--out", str(out), "--rerun", str(tmp_path / "oc.rrd")])
    printed = capsys.readouterr()
    assert code == 0, printed.out + printed.err
    assert "SUCCESS" in printed.out and "snap:" in printed.out and "open-cabinet" in printed.out
    plan = read_plan(out.with_suffix(".npz"))
    assert plan.header["task"] == {"name": "open-cabinet", "seed": 5}
    assert plan.header["snap"]["right"]["site"] == "open-cabinet"
    assert plan.header["snap"]["right"]["distance_m"] < 0.1  # the prediction itself lands near the handle
    for path in (out.with_suffix(".mp4"), tmp_path / "open_cabinet_ego.png", tmp_path / "oc.rrd",
                 tmp_path / "oc_rollout.rrd"):
        assert path.is_file(), path
