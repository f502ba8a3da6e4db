"""sim_eval/make_training_records.py: simulated scenes -> EgoMAN-format training records."""

import contextlib
import importlib.util
import io
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from egoman_robot.egoman.records import read_records
from egoman_robot.egoman.types import STAGES
from egoman_robot.robots.spec import HAND_TO_TOOL_PRESETS
from egoman_robot.sim.registry import make_task
from egoman_robot.sim.render import RenderOptions

SCRIPT = Path(__file__).resolve().parents[2] / "sim_eval" / "make_training_records.py"
TASKS, SEEDS, K, SIZE = ("open-cabinet", "pick-bottle"), (0, 1, 2), 2, 64
TCP = np.array(HAND_TO_TOOL_PRESETS["palm"].tcp_offset_wrist)  # what demonstrate uses by default


def _load_script():
    spec = importlib.util.spec_from_file_location("make_training_records", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def gen():
    return _load_script()


@pytest.fixture(scope="module")
def generated(gen, tmp_path_factory):
    out = tmp_path_factory.mktemp("records")
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        rc = gen.main(["--tasks", ",".join(TASKS), "--seeds", str(len(SEEDS)), "--first-seed", str(SEEDS[0]),
                       "--samples-per-scene", str(K), "--image-size", str(SIZE), "--out", str(out)])
    assert rc == 0
    records = {split: read_records(out / f"records_{split}.pkl", image_root=out) for split in gen.SPLITS}
    return out, records, printed.getvalue()


def test_split_rule(gen):
    assert [gen.split_of_seed(s) for s in range(11)] == ["test", "val", "train", "train", "train"] * 2 + ["test"]


def test_files_splits_and_manifest(gen, generated):
    out, records, printed = generated
    assert (out / "manifest.json").is_file()
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["split_rule"] == gen.SPLIT_RULE
    assert manifest["parameters"]["samples_per_scene"] == K and manifest["parameters"]["image_size"] == SIZE
    for split, recs in records.items():
        seeds = [s for s in SEEDS if gen.split_of_seed(s) == split]
        assert len(recs) == len(TASKS) * len(seeds) * K
        assert all(r.split == split and gen.split_of_seed(r.seed) == split for r in recs)
        for task in TASKS:
            mine = [r for r in recs if r.task == task]
            assert sorted((r.seed, r.sample) for r in mine) == [(s, k) for s in seeds for k in range(K)]
            assert manifest["counts"][split][task] == len(mine)
            assert manifest["scene_seeds"][split][task] == seeds
    assert {r.seed for r in records["test"]} == {0} and {r.seed for r in records["val"]} == {1}
    assert manifest["records_total"] == len(TASKS) * len(SEEDS) * K
    # Progress per scene and a summary with the stage timings and where it wrote.
    assert printed.count("seed ") >= len(TASKS) * len(SEEDS)
    for word in ("render", "demonstrate", "write", "records_train.pkl", str(out)):
        assert word in printed


def test_images_exist_with_the_right_size(generated):
    out, records, _ = generated
    images = {r.image for recs in records.values() for r in recs}
    assert images == {f"images/{t}_{s}.png" for t in TASKS for s in SEEDS}
    for name in images:
        with Image.open(out / name) as im:
            assert im.size == (SIZE, SIZE) and im.mode == "RGB"


def test_records_are_self_consistent(generated):
    _, records, _ = generated
    for r in (r for recs in records.values() for r in recs):
        L = r.num_future_steps
        assert r.waypoints["start"].step == 0 and r.waypoints["end"].step == L - 1
        assert 0 < r.waypoints["contact"].step < L - 1
        assert r.acting_hands == ("right",) and r.intent.endswith("with right hand")
        assert r.action.startswith("right hand ")
        for stage in STAGES:
            np.testing.assert_allclose(r.waypoints[stage].pos_cam, r.future_pos[r.waypoints[stage].step], atol=1e-9)


def test_contact_lands_on_the_grasp_site_as_demonstrated(gen, generated):
    """Each record's CONTACT: visible, at the grasp site through the same camera, and the
    wrist where demonstrate put it (the grasp site minus the TCP offset)."""
    out, records, _ = generated
    by_scene = {}
    for r in (r for recs in records.values() for r in recs):
        by_scene.setdefault((r.task, r.seed), []).append(r)
    for task_name in TASKS:
        task = make_task(task_name, render_options=RenderOptions(hide_robot_in=("ego",)))
        for seed in SEEDS:
            task.reset(seed)
            camera = gen.ego_camera(task, SIZE)
            pred = gen.scene_demonstration(task, seed, K)  # deterministic: the same demonstration again
            T_cam_base = np.linalg.inv(task.ego_calibration().T_base_cam_raw)
            grasp = T_cam_base[:3, :3] @ task.interaction().grasp_pos + T_cam_base[:3, 3]
            grasp_uv, grasp_visible = camera.project_upright(grasp)
            assert grasp_visible
            h = ("left", "right").index(task.interaction().hand)
            for r in sorted(by_scene[(task_name, seed)], key=lambda r: r.sample):
                k, c = r.sample, r.waypoints["contact"]
                # Each sample keeps its own timing, and its future runs to its own END (never cut).
                assert c.step == pred.meta["sample_contact_step"][k]
                assert r.num_future_steps - 1 == pred.meta["sample_end_step"][k] <= pred.trajectory.num_steps - 1
                assert not r.end_cut
                np.testing.assert_allclose(r.future_pos, pred.trajectory.pos_cam[k, :r.num_future_steps], atol=5e-4 + 1e-9)
                np.testing.assert_allclose(r.past.pos_cam, pred.meta["sample_past_motion"][k].pos_cam, atol=5e-4 + 1e-9)
                # Visible, and its stored pixel is the wrist's projection.
                assert c.uv[h] is not None, f"{r.name}: the acting wrist is outside the image at CONTACT"
                wrist_uv, _ = camera.project_upright(c.pos_cam[h])
                assert np.abs(np.array(c.uv[h]) - wrist_uv).max() <= 0.5 + 0.05
                # The wrist where the grasp site puts it (1.5 cm for the grasp jitter, noise and timing).
                R = r.future_rot[c.step, h]
                expected_wrist = grasp - R @ TCP
                assert np.linalg.norm(c.pos_cam[h] - expected_wrist) < 0.015, r.name
                assert np.linalg.norm(np.array(c.uv[h]) - camera.project_upright(expected_wrist)[0]) < 2.0, r.name
                tcp_uv, _ = camera.project_upright(c.pos_cam[h] + R @ TCP)
                assert np.linalg.norm(tcp_uv - grasp_uv) < 2.0, r.name
            kept = gen.records_of_scene(pred, camera, task=task_name, seed=seed, split="x", image="i.png",
                                        image_root=out, drop_cut=True)
            assert [r.sample for r in kept] == list(range(K))  # nothing to drop
            # The PNG is the ego view without the robot, as rendered now.
            with Image.open(out / f"images/{task_name}_{seed}.png") as im:
                np.testing.assert_array_equal(np.asarray(im), task.render("ego", SIZE, SIZE))
            seen = task.segmentation("ego", SIZE, SIZE)
            robot = task.subtree_geoms("base")
            assert not robot[seen[seen >= 0]].any(), "the robot is visible in the ego image"
        task.close()


def test_no_record_is_cut_and_slower_samples_end_later(gen, generated):
    """The demonstration's window runs to the slowest sample: every record ends at its own END
    (some after the nominal END), and the manifest counts no cut samples."""
    out, _, printed = generated
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["samples_end_cut"] == 0 and "cut at the window end" not in printed
    task = make_task("open-cabinet")
    later = 0
    for seed in SEEDS:
        task.reset(seed)
        pred = gen.scene_demonstration(task, seed, 6)
        ends = pred.meta["sample_end_step"]
        later += int((ends > pred.end_step).sum())
        assert not any(gen.sample_steps(pred, k)[2] for k in range(6))
        assert [gen.sample_steps(pred, k)[1] for k in range(6)] == list(ends)
    task.close()
    assert later > 0  # the case the old nominal window cut short


def test_cut_samples_are_still_flagged_and_dropped(gen):
    """The end_cut machinery for an END past the window (only possible beyond step 43)."""
    from egoman_robot.scripted.human_demo import cut_at_end

    task = make_task("open-cabinet")
    pred = cut_at_end(gen.scene_demonstration(task, 3, 6))  # the nominal window: slower samples cut
    task.close()
    cut = [k for k in range(6) if pred.meta["sample_end_step"][k] > pred.end_step]
    assert cut and all(gen.sample_steps(pred, k)[2] for k in cut)
    camera = gen.ego_camera(task, SIZE)
    recs = gen.records_of_scene(pred, camera, task="t", seed=3, split="x", image="i.png", image_root=Path("."))
    assert [r.sample for r in recs if r.end_cut] == cut
    kept = gen.records_of_scene(pred, camera, task="t", seed=3, split="x", image="i.png", image_root=Path("."),
                                drop_cut=True)
    assert [r.sample for r in kept] == [k for k in range(6) if k not in cut]


def test_the_kitchen_makes_records_for_every_target_on_one_image(gen, tmp_path):
    from egoman_robot.sim.registry import MUJOCO_TASKS

    targets = MUJOCO_TASKS["kitchen"].targets
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        rc = gen.main(["--tasks", "kitchen", "--seeds", "2", "--first-seed", "0", "--samples-per-scene", "1",
                       "--image-size", str(SIZE), "--out", str(tmp_path)])
    assert rc == 0
    records = {split: read_records(tmp_path / f"records_{split}.pkl", image_root=tmp_path) for split in gen.SPLITS}
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert sorted(p.name for p in (tmp_path / "images").iterdir()) == ["kitchen_0.png", "kitchen_1.png"]
    for seed, split in ((0, "test"), (1, "val")):
        recs = [r for r in records[split] if r.seed == seed]
        assert sorted(r.task for r in recs) == sorted(f"kitchen:{t}" for t in targets)  # K=1: one record per target
        assert {r.image for r in recs} == {f"images/kitchen_{seed}.png"}
        assert manifest["scene_seeds"][split]["kitchen"] == [seed]
        for r in recs:
            target = r.task.split(":", 1)[1]
            intents = MUJOCO_TASKS[target].info.intents
            assert r.intent.startswith(intents[seed % len(intents)]) and not r.end_cut
            assert manifest["counts"][split][r.task] == 1
            assert r.acting_hands == (("left",) if target == "open-fridge" else ("right",))
    assert records["train"] == [] and manifest["records_total"] == 2 * len(targets)
    # Each target's CONTACT lands on its own grasp site in the shared image.
    kitchen = make_task("kitchen")
    kitchen.reset(1)
    camera = gen.ego_camera(kitchen, SIZE)
    T_cam_base = np.linalg.inv(kitchen.ego_calibration().T_base_cam_raw)
    sites = kitchen.grasp_sites()
    for r in records["val"]:
        target = r.task.split(":", 1)[1]
        h = ("left", "right").index(r.acting_hands[0])
        c = r.waypoints["contact"]
        tcp_cam = c.pos_cam[h] + r.future_rot[c.step, h] @ TCP
        site_cam = T_cam_base[:3, :3] @ sites[target] + T_cam_base[:3, 3]
        assert np.linalg.norm(tcp_cam - site_cam) < 0.015, r.name
        assert c.uv[h] is not None and camera.project_upright(site_cam)[1]
    kitchen.close()


def test_unknown_task_is_an_error(gen, tmp_path, capsys):
    assert gen.main(["--tasks", "fly-kite", "--seeds", "1", "--out", str(tmp_path)]) == 2
    assert "unknown MuJoCo task 'fly-kite'" in capsys.readouterr().err
