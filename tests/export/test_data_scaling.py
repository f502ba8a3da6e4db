"""sim_eval/data_scaling.py's bookkeeping: steps from epochs, and taking a policy over from the
run that trained it with the same steps."""

import json
import math

from egoman_robot.export.journal import read_journal
from policies.common import dataset_info
from sim_eval.data_scaling import adopt, training_steps


def test_epochs_set_the_steps_from_the_first_episodes_frames(exported):
    root, _ = exported
    frames = [a["frames"] for a in read_journal(root)["attempts"] if a["success"]]
    assert len(frames) >= 2 and len(dataset_info(root).seeds) == len(frames)
    assert training_steps(root, 1, 3, None, 64) == 3  # no epochs: the steps asked for
    assert training_steps(root, 1, 3, 2.0, 64) == max(3, math.ceil(2.0 * frames[0] / 64))
    assert training_steps(root, 2, 3, 2.0, 4) == math.ceil(2.0 * (frames[0] + frames[1]) / 4)
    assert training_steps(root, 1, 10**6, 2.0, 64) == 10**6  # never fewer than --steps


def test_a_vision_run_counts_its_epochs_in_its_own_batches(exported):
    import argparse

    from policies.train_policy import IMAGE_BATCH, LOW_DIM_BATCH
    from sim_eval.data_scaling import add_policy_options, policy_run

    root, _ = exported
    parser = argparse.ArgumentParser()
    add_policy_options(parser, "act")
    args = parser.parse_args(["--epochs", "50", "--steps", "1"])
    low_dim, vision = policy_run(args), policy_run(args, images=True)
    assert low_dim.steps_for(root, 2) == training_steps(root, 2, 1, 50.0, LOW_DIM_BATCH)
    assert vision.steps_for(root, 2) == training_steps(root, 2, 1, 50.0, IMAGE_BATCH) > low_dim.steps_for(root, 2)


def test_a_policy_trained_with_the_same_steps_is_taken_over_not_retrained(tmp_path):
    base = tmp_path / "task" / "act" / "n100"
    (base / "policy").mkdir(parents=True)
    (base / "policy" / "train_summary.json").write_text(json.dumps({"steps": 3000}))
    (base / "eval.json").write_text(json.dumps({"seeds": [5000, 5001], "max_contact_n": 150.0, "policy_episodes": []}))
    run = tmp_path / "task" / "act-epochs=7.5" / "n100"
    assert not adopt(run, base, 3100, [5000, 5001], 150.0) and not run.exists()  # other steps: trained anew
    assert adopt(run, base, 3000, [5000, 5001], 150.0)
    assert (run / "policy").is_symlink() and (run / "policy" / "train_summary.json").is_file()
    assert json.loads((run / "eval.json").read_text())["seeds"] == [5000, 5001]
    other = tmp_path / "task" / "act-epochs=8" / "n100"
    assert adopt(other, base, 3000, [6000, 6001], 150.0)  # other seeds: the policy, not its evaluation
    assert (other / "policy").is_symlink() and not (other / "eval.json").exists()
    assert not adopt(run, base, 3000, [5000, 5001], 150.0)  # already there: left as it is


def test_a_policy_run_names_its_folder_and_evaluation_variant_by_its_settings():
    import argparse

    from sim_eval.data_scaling import EVAL_SEED, add_policy_options, policy_run

    parser = argparse.ArgumentParser()
    add_policy_options(parser, "act")
    run = policy_run(parser.parse_args(["--set", "dim_model=256", "--set", "dim_feedforward=1024", "--epochs", "7.5",
                                        "--inference", "n_action_steps=1", "--eval-seed", "6000"]))
    assert run.name == "act-dim_feedforward=1024-dim_model=256-epochs=7.5"
    assert run.base_name == "act-dim_feedforward=1024-dim_model=256"
    assert run.variant == "-n_action_steps=1-seeds6000" and run.seeds == list(range(6000, 6020))
    plain = policy_run(parser.parse_args([]))
    assert (plain.name, plain.base_name, plain.variant, plain.seeds[0]) == ("act", "act", "", EVAL_SEED)
    augmented = policy_run(parser.parse_args(["--image-augment", "affine", "--steps", "6000"]), images=True)
    assert augmented.name == augmented.base_name == "act-augment=affine" and augmented.image_augment == "affine"


def test_an_export_with_cameras_is_its_own_data_and_resumes_only_with_them(exported):
    import pytest

    from sim_eval.data_scaling import data_tag, export_stage

    assert data_tag("model", "snap") == "predicted-snap"
    assert data_tag("scripted", "snap", 0.02) == "scripted-snap-noise0.02"
    assert data_tag("model", "snap", cameras=("front", "wrist"), image_size=96) == "predicted-snap-front+wrist96"
    root, _ = exported  # three cameras at 64x64 from seed 3
    cameras = tuple(read_journal(root)["settings"]["cameras"])
    held = export_stage("close-laptop", root.parent, 2, "model", "snap", first_seed=3, name=root.name, cameras=cameras,
                        image_size=64)  # holds its 2 episodes: not reopened
    assert held == root
    for other in ({"cameras": ()}, {"cameras": cameras, "image_size": 96}):  # camera-less, or other sizes: refused
        with pytest.raises(SystemExit, match="other settings"):
            export_stage("close-laptop", root.parent, 2, "model", "snap", first_seed=3, name=root.name, **other)


def test_bad_options_are_refused_before_any_stage_makes_a_folder(tmp_path):
    import pytest

    from egoman_robot.errors import EgomanError
    from sim_eval import augmentation, data_scaling

    out = tmp_path / "out"
    (tmp_path / "file").write_text("")
    argument_errors = [["--tasks", "open-drawr"], ["--sizes", "0,10"], ["--cameras", "top"], ["--epochs", "-1"]]
    for argv in argument_errors:
        with pytest.raises(SystemExit):
            data_scaling.main([*argv, "--out", str(out)])
    refusals = [(["--out", str(tmp_path / "file")], "is a file"),
                (["--policy", "act", "--set", "dim_modl=256"], "not a valid act configuration"),
                (["--policy", "act", "--set", "dim_model=-3"], "not a valid act configuration"),
                (["--policy", "act", "--inference", "num_inference_steps=5"], "not an inference setting of a act"),
                (["--policy", "act", "--set", 'device="cuda"'], "the training device has a setting of its own"),
]
    import torch

    if not torch.cuda.is_available():  # refused before the export, not when the first policy trains
        refusals.append((["--device", "cuda"], "--device: device 'cuda': torch sees no CUDA device"))
    for argv, words in refusals:
        for script in (data_scaling, augmentation):
            with pytest.raises(EgomanError, match=words):
                script.main(["--tasks", "close-laptop", "--out", str(out), *argv])
    with pytest.raises(EgomanError, match="--image-augment affine: these policies see no images"):
        data_scaling.main(["--tasks", "close-laptop", "--out", str(out), "--image-augment", "affine"])
    with pytest.raises(SystemExit):  # the augmentation experiment's policies never see images
        augmentation.main(["--tasks", "close-laptop", "--out", str(out), "--image-augment", "affine"])
    assert not out.exists()


def test_export_only_makes_the_export_and_stops(tmp_path, capsys):
    from sim_eval import data_scaling

    out = tmp_path / "out"
    assert data_scaling.main(["--tasks", "close-laptop", "--sizes", "1", "--export-only", "--out", str(out)]) == 0
    folder = out / "predicted-snap" / "close-laptop"
    assert dataset_info(folder / "data").seeds == (data_scaling.EXPORT_SEED,)
    assert [p.name for p in folder.iterdir()] == ["data"]  # no baseline, no policy folder
    assert f"exported close-laptop up to 1 episodes under {out / 'predicted-snap'}" in capsys.readouterr().out


def test_a_saved_policy_of_another_type_or_norm_is_not_reused(exported, tmp_path):
    """A vision ACT saved before egoman_act (lerobot's ACT, type "act") or with the other backbone
    norm is refused in one line, not evaluated as if it were the run's configuration."""
    import argparse

    import pytest

    from egoman_robot.errors import EgomanError
    from sim_eval.data_scaling import add_policy_options, check_saved_policy, policy_run

    root, _ = exported  # it has cameras: the run trains a vision ACT, an egoman_act with GroupNorm
    parser = argparse.ArgumentParser()
    add_policy_options(parser, "act")
    run = policy_run(parser.parse_args([]), images=True)
    policy = tmp_path / "policy"
    policy.mkdir()
    (policy / "config.json").write_text(json.dumps({"type": "egoman_act", "backbone_norm": "group"}))
    check_saved_policy(policy, run, root)
    (policy / "config.json").write_text(json.dumps({"type": "act"}))
    with pytest.raises(EgomanError, match=r"a 'act' policy \(backbone norm None\) from an earlier version, where this "
                                          r"run now trains 'egoman_act' \(backbone norm group\)"):
        check_saved_policy(policy, run, root)
    frozen = policy_run(parser.parse_args(["--set", 'backbone_norm="frozen_batch"']), images=True)
    (policy / "config.json").write_text(json.dumps({"type": "egoman_act", "backbone_norm": "group"}))
    with pytest.raises(EgomanError, match="where this run now trains 'egoman_act' \\(backbone norm frozen_batch\\)"):
        check_saved_policy(policy, frozen, root)


def test_sources_are_compared_per_task_from_data_scaling_results(tmp_path):
    """sim_eval/compare_sources.py: one row per task and label with the policy's counts at N and its
    source's baseline, as the results hold them; a file that is no result, or has no policy at N,
    is one line."""
    from pathlib import Path

    import pytest

    from egoman_robot.errors import EgomanError
    from sim_eval.compare_sources import main, read_rows

    results = {"max_contact_n": 150.0, "tasks": {
        "open-drawer": {"policies": {"100": {"episodes": 20, "successes": 17, "task_successes": 18, "mean_peak_n": 39.1,
                                             "max_peak_n": 127.1}, "10": {"episodes": 20, "successes": 3,
                                             "task_successes": 3, "mean_peak_n": 1.0, "max_peak_n": 2.0}},
                        "baseline": {"episodes": 20, "successes": 12}},
        "close-laptop": {"policies": {"10": {"episodes": 20, "successes": 20, "task_successes": 20, "mean_peak_n": 9.0,
                                             "max_peak_n": 11.0}}, "baseline": {"episodes": 20, "successes": 20}}}}
    path = tmp_path / "results.json"
    path.write_text(json.dumps(results))
    rows = read_rows("rigid", path, 100)
    assert [(r["task"], r["successes"], r["task_successes"], r["baseline_successes"]) for r in rows] == [
        ("open-drawer", 17, 18, 12)]  # the laptop has no policy at N = 100
    out = tmp_path / "sources.png"
    main(["--n", "10", "--out", str(out), f"a={path}", f"b={path}"])
    table = json.loads(out.with_suffix(".json").read_text())
    assert [(r["label"], r["task"], r["successes"]) for r in table["rows"]] == [
        ("a", "open-drawer", 3), ("a", "close-laptop", 20), ("b", "open-drawer", 3), ("b", "close-laptop", 20)]
    assert out.stat().st_size > 0
    with pytest.raises(EgomanError, match="no policy trained on N = 300"):
        read_rows("rigid", path, 300)
    (tmp_path / "eval.json").write_text(json.dumps({"policy_episodes": []}))
    with pytest.raises(EgomanError, match="not a data_scaling.py result"):
        read_rows("x", tmp_path / "eval.json", 100)
    with pytest.raises(EgomanError, match="cannot be read"):
        read_rows("x", Path(tmp_path / "absent.json"), 100)
