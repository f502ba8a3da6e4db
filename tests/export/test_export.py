"""The export end to end: what lerobot reads back, interruptions, kills, resumes, Ray faults."""

import json
import shutil
import signal
import socket
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from egoman_robot.cli.main import main
from egoman_robot.errors import EgomanError
from egoman_robot.export import generate, runner
from egoman_robot.export.frames import dataset_features
from egoman_robot.export.generate import generate_episode
from egoman_robot.export.journal import JOURNAL, TOO_FORCEFUL, failure_category, read_journal
from egoman_robot.export.keys import ACTION, CONTACT_FORCE, ENVIRONMENT_STATE, IMAGE_PREFIX, STATE
from egoman_robot.export.runner import check_reachable, export
from egoman_robot.export.settings import DEFAULT_MAX_CONTACT_N, EpisodeSpec, ExportSettings, RunConfig
from egoman_robot.export.writer import DatasetWriter
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES

SCRIPTED = ExportSettings(task="close-laptop", source="scripted", samples=3, image_size=(32, 32), cameras=("front",),
                          robot_meshes="collision", first_seed=20)


def scripted_cli(episodes: int, out: Path) -> list[str]:
    """`export` arguments for SCRIPTED, committing after every episode."""
    return ["export", "--task", "close-laptop", "--source", "scripted", "--samples", "3", "--episodes", str(episodes),
            "--image-size", "32x32", "--cameras", "front", "--robot-meshes", "collision", "--workers", "0",
            "--seed", "20", "--commit-every", "0", "--out", str(out)]


def load(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(read_journal(root)["repo_id"], root=root)


def episode_column(dataset, episode: int, key: str) -> np.ndarray:
    rows = np.flatnonzero(np.asarray(dataset.hf_dataset["episode_index"]) == episode)
    return np.stack([np.asarray(dataset.hf_dataset[int(i)][key]) for i in rows])


def test_export_reloads_with_lerobot_and_matches_the_rollout(exported, monkeypatch):
    root, report = exported
    dataset = load(root)
    journal = read_journal(root)
    settings = ExportSettings.from_json(journal["settings"])
    successes = [a for a in journal["attempts"] if a["success"]]
    assert dataset.num_episodes == report.episodes == len(successes) == 2
    assert dataset.num_frames == report.frames == sum(a["frames"] for a in successes)
    assert dataset.fps == settings.fps
    h, w = settings.image_size
    sample = dataset[0]
    for camera in settings.cameras:
        assert tuple(sample[IMAGE_PREFIX + camera].shape) == (3, h, w)
    assert tuple(sample[STATE].shape) == tuple(sample[ACTION].shape) == (8,)
    assert dataset.meta.features[STATE]["names"][-1] == "gripper"

    spec = dataset.meta.features[CONTACT_FORCE]
    assert (spec["dtype"], tuple(spec["shape"]), spec["names"]) == ("float32", (1,), ["contact_force_n"])
    assert sample[CONTACT_FORCE].numel() == 1  # lerobot hands a (1,) feature back as a scalar

    # The first episode, made again from its seed, is what the dataset holds.
    first = successes[0]
    rollouts = []  # the rollout the episode's frames are cut from
    cut = generate.frames_from_rollout
    monkeypatch.setattr(generate, "frames_from_rollout", lambda run, stride: rollouts.append((run, stride)) or cut(run, stride))
    again = generate_episode(settings, EpisodeSpec(first["attempt"], first["seed"]))
    assert again.success and again.sample == first["sample"]
    frames = again.frames
    assert len(frames) == first["frames"]
    np.testing.assert_allclose(episode_column(dataset, 0, STATE), frames.state, atol=1e-6)
    np.testing.assert_allclose(episode_column(dataset, 0, ACTION), frames.action, atol=1e-6)
    # Each frame's contact force: the largest of the rollout's control steps it stands for.
    run, stride = rollouts[0]
    per_frame = [run.contact_force[j * stride:(j + 1) * stride].max() for j in range(len(frames))]
    assert frames.contact_force.shape == (len(frames), 1) and frames.contact_force.dtype == np.float32
    force = episode_column(dataset, 0, CONTACT_FORCE).ravel()
    np.testing.assert_allclose(force, frames.contact_force.ravel(), atol=1e-4)
    np.testing.assert_allclose(force, per_frame, atol=1e-4)
    assert force.max() == pytest.approx(first["peak_contact_force_n"], abs=0.051)
    _environment_state_is_the_simulators(dataset, run, stride, settings, first["seed"])
    assert episode_column(dataset, 0, "provenance.seed").ravel().tolist() == [first["seed"]] * len(frames)
    np.testing.assert_allclose(episode_column(dataset, 0, "timestamp"), np.arange(len(frames)) / settings.fps, atol=1e-6)
    assert dataset[0]["task"] == again.intent == first["intent"]
    for j in (0, len(frames) // 2, len(frames) - 1):  # decoded video frames: AV1 is lossy, close is enough
        item = dataset[j]
        for camera in settings.cameras:
            decoded = item[IMAGE_PREFIX + camera].permute(1, 2, 0).numpy() * 255.0
            assert np.abs(decoded - frames.images[camera][j]).mean() < 8.0, (camera, j)
    # The episode ends settled and successful: the lid is down, the last action holds still.
    assert np.allclose(frames.action[-1], frames.action[-2])
    assert report.stage_s["predict"] > 0 and report.stage_s["render"] > 0 and report.stage_s["encode"] > 0


def _environment_state_is_the_simulators(dataset, run, stride, settings, seed) -> None:
    """The object state of episode 0, with its names, as the simulator reports it at each frame:
    the rollout's targets replayed in a fresh scene of the same seed, read there independently."""
    import mujoco

    from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES
    from egoman_robot.sim.registry import make_task

    spec = dataset.meta.features[ENVIRONMENT_STATE]
    assert spec["dtype"] == "float32" and spec["names"] == list(ENVIRONMENT_STATE_NAMES)
    stored = episode_column(dataset, 0, ENVIRONMENT_STATE)
    assert stored.shape == (len(range(0, len(run.t), stride)), len(ENVIRONMENT_STATE_NAMES))
    task = make_task(settings.task)
    try:
        task.set_controller(settings.controller)
        task.reset(seed)
        lid = task.model.joint(task.HINGE).qposadr[0]
        body = task.model.body(task.object_body).id
        for k in range(len(run.t)):
            task.step(run.action_q[k], run.action_gripper[k])
            if k % stride == 0:
                row = stored[k // stride]
                np.testing.assert_allclose(row[:3], task.data.xpos[body], atol=1e-5)
                np.testing.assert_allclose(np.abs(row[3:7] @ task.data.xquat[body]), 1.0, atol=1e-5)
                assert row[7] == pytest.approx(task.data.qpos[lid], abs=1e-5)
                grasp = task.data.site_xpos[task.model.site(task.grasp_site).id]
                np.testing.assert_allclose(row[8:11], grasp, atol=1e-5)
                tool = task.model.site(task.robot.arms[0].tool_site).id
                tool_pos, tool_rot = task.data.site_xpos[tool], task.data.site_xmat[tool].reshape(3, 3)
                np.testing.assert_allclose(row[11:14], tool_pos, atol=1e-5)
                tool_quat = np.empty(4)
                mujoco.mju_mat2Quat(tool_quat, task.data.site_xmat[tool])
                np.testing.assert_allclose(np.abs(row[14:18] @ tool_quat), 1.0, atol=1e-5)
                np.testing.assert_allclose(row[18:21], tool_rot.T @ (grasp - tool_pos), atol=1e-5)
        assert stored[-1, 7] < stored[0, 7] - 0.5  # the lid came down over the episode
        # the fingers reached the grasp site: it ends within 2 cm of the tool centre point
        assert np.linalg.norm(stored[0, 18:21]) > 0.1 and np.linalg.norm(stored[:, 18:21], axis=1).min() < 0.02
    finally:
        task.close()


def test_an_exception_mid_export_leaves_a_readable_dataset(tmp_path, monkeypatch):
    from tqdm import tqdm

    class Failing(tqdm):  # the driver breaks after the second success, as any bug could
        successes = 0

        def update(self, n=1):
            Failing.successes += n
            if Failing.successes >= 2:
                raise RuntimeError("driver bug")

    monkeypatch.setattr(runner, "_progress_bar", lambda total, initial, enabled: Failing(total=total, disable=True))
    out = tmp_path / "ds"
    with pytest.raises(RuntimeError, match="driver bug"):
        export(SCRIPTED, RunConfig(episodes=4, workers=0), out, progress=False)
    dataset = load(out)
    journal = read_journal(out)
    assert dataset.num_episodes == sum(a["success"] for a in journal["attempts"]) == 2
    assert not out.with_name("ds.next").exists()


def _wait_for_episodes(root: Path, count: int, proc: subprocess.Popen, timeout: float = 240.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if sum(a["success"] for a in json.loads((root / JOURNAL).read_text())["attempts"]) >= count:
                return
        except (OSError, ValueError, KeyError):
            pass
        assert proc.poll() is None, "the export ended before it was killed"
        time.sleep(0.05)
    raise AssertionError("no committed episode in time")


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)  # a background shell starts children with SIGINT ignored


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_ctrl_c_or_sigterm_saves_what_is_done_and_says_how_to_resume(tmp_path, signum):
    out = tmp_path / "ds"
    args = scripted_cli(episodes=5, out=out)
    proc = subprocess.Popen([sys.executable, "-m", "egoman_robot.cli.main", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    try:
        _wait_for_episodes(out, 1, proc)
        proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr[-2000:]
    assert "Traceback" not in stderr
    dataset = load(out)
    assert 1 <= dataset.num_episodes < 5
    assert f"{dataset.num_episodes} episodes are saved" in stdout and "--resume" in stdout


def test_a_stop_that_a_library_swallows_still_stops_the_export(tmp_path):
    """Ctrl-C inside code that catches the KeyboardInterrupt and fails instead: the export stops
    after that attempt, and the failure (an artefact of the stop) is not journaled."""
    from egoman_robot.stop_signals import stopping

    out = tmp_path / "ds"
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}  # pytest's, Ray's, ...
    with stopping():
        report = export(SCRIPTED, RunConfig(episodes=3, workers=0, commit_every_s=0.0,
                                            inject_faults={1: "swallowed-stop"}), out, progress=False)
    assert report.interrupted and report.episodes == 1
    assert [a["attempt"] for a in read_journal(out)["attempts"]] == [0]
    assert {s: signal.getsignal(s) for s in before} == before  # the handlers are back


def test_resume_refuses_other_settings(tmp_path, exported, capsys):
    root, _ = exported
    code = main(["export", "--task", "close-laptop", "--episodes", "3", "--out", str(root), "--resume", "--fps", "10"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "other settings" in err[0] and "fps" in err[0]
    assert load(root).num_episodes == 2


@pytest.mark.parametrize("argv, message", [
    (["--task", "no-such-task"], "invalid choice: 'no-such-task'"),
    (["--image-size", "big"], "--image-size"),
    (["--fps", "30"], "must divide"),
    (["--cameras", "top"], "--cameras"),
    (["--source", "file"], "--predictions"),
    (["--ray-address", "auto"], "cannot join"),  # with --workers 0
    (["--commit-every", "-1"], "--commit-every"),
])
def test_bad_arguments_give_one_line(tmp_path, capsys, argv, message):
    base = {"--task": "close-laptop", "--episodes": "1", "--out": str(tmp_path / "ds"), "--workers": "0"}
    for flag, value in zip(argv[::2], argv[1::2]):
        base[flag] = value
    try:
        code = main(["export", *[x for kv in base.items() for x in kv]])
    except SystemExit as exc:  # refused by the argument parser
        code = exc.code
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0]
    assert not (tmp_path / "ds").exists()


def test_an_output_folder_that_cannot_be_made_is_refused_before_any_attempt(tmp_path, capsys):
    blocker = tmp_path / "afile"
    blocker.write_text("kept")
    for out in (blocker / "ds", Path("/proc/no-such-folder/ds")):
        code = main(["export", "--task", "close-laptop", "--episodes", "1", "--source", "scripted", "--workers", "0",
                     "--cameras", "none", "--out", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and f"--out {out} cannot be" in err[0], err
    assert blocker.read_text() == "kept"


def test_ray_workers_survive_a_crash_and_a_hang(tmp_path, monkeypatch):
    # The timeout covers a worker's start (its imports): 25 s was too short on two busy cores,
    # where the crashing attempt's worker had not started when its time ran out.
    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:1")  # a cluster that is gone: the local export starts its own
    out = tmp_path / "ds"
    settings = replace(SCRIPTED, first_seed=30)
    report = export(settings, RunConfig(episodes=2, workers=2, episode_timeout_s=60.0, inject_faults={0: "crash", 1: "hang"}),
                    out, progress=False)
    reasons = {f["attempt"]: f["reason"] for f in report.failures}
    assert reasons[0].startswith("worker crashed")
    assert reasons[1].startswith("timeout")
    dataset = load(out)
    assert dataset.num_episodes == 2
    journal = read_journal(out)
    assert [a["attempt"] for a in journal["attempts"]] == list(range(len(journal["attempts"])))
    kept = [a["attempt"] for a in journal["attempts"] if a["success"]]
    assert len(kept) == 2 and min(kept) >= 2  # the faulted attempts cost themselves only (a busy machine may time out more)


def test_local_ray_workers_run_at_the_drivers_priority(monkeypatch):
    """Ray's default worker niceness (15) starves the workers beside any busy process (their
    predictions took 20x as long beside two training jobs); the local instance runs them at the
    driver's (Ray adds its worker niceness to the niceness they inherit)."""
    import os

    monkeypatch.setenv("RAY_ADDRESS", "127.0.0.1:1")
    executor = runner.RayExecutor(SCRIPTED, workers=1, address=None, timeout_s=60.0)
    try:
        worker_nice = executor.ray.get(executor.ray.remote(num_cpus=1)(lambda: os.nice(0)).remote())
    finally:
        executor.shutdown()
    assert runner.WORKER_NICENESS == 0 and worker_nice == os.nice(0)


def test_official_prediction_files_as_the_source(tmp_path, egoman_examples_dir):
    """The real EgoMAN-7B prediction of 'close the laptop', retargeted into simulated laptop scenes."""
    from egoman_robot.egoman.readers import read_predictions

    path = egoman_examples_dir / "close_the_laptop_with_right_hand_result.pkl"
    # No contact force limit: the first prediction closes the lid with about 450 N, which the
    # default limit rejects (the next attempts do not close it at all).
    # The stiff controller: the compliant one (the default) yields to the lid, and none of four
    # attempts closes it; this test is about reading the official file as the source.
    settings = replace(SCRIPTED, source="file", predictions=str(path), first_seed=0, max_contact_n=None, controller="stiff")
    report = export(settings, RunConfig(episodes=1, workers=0, max_attempts=4), tmp_path / "ds", progress=False)
    journal = read_journal(tmp_path / "ds")
    intent = read_predictions(path)[0].intent
    assert report.episodes == 1 and load(tmp_path / "ds").num_episodes == 1
    assert {a["intent"] for a in journal["attempts"]} == {intent}
    assert all(a["success"] or a["reason"].startswith(("rollout failed", "unplannable")) for a in journal["attempts"])


def test_the_kitchen_cycles_its_objects_one_intent_each(tmp_path):
    from egoman_robot.sim.tasks.kitchen import TARGETS

    report = export(replace(SCRIPTED, task="kitchen", first_seed=5), RunConfig(episodes=2, workers=0), tmp_path / "ds",
                    progress=False)
    journal = read_journal(tmp_path / "ds")
    dataset = load(tmp_path / "ds")
    targets = [a["target"] for a in journal["attempts"]]
    assert report.episodes == dataset.num_episodes == 2
    assert targets == [TARGETS[i % len(TARGETS)] for i in range(len(targets))]
    done = [a["target"].split("-")[1] for a in journal["attempts"] if a["success"]]  # cabinet, drawer, ...
    tasks = sorted(dataset.meta.tasks.index)
    assert len(tasks) == 2 and all(any(obj in t for t in tasks) for obj in done)


def test_a_too_forceful_attempt_is_not_kept_and_the_journal_says_why(forceful):
    root, report = forceful
    journal = read_journal(root)
    limit = journal["settings"]["max_contact_n"]
    first, *rest = journal["attempts"]
    assert limit == 20.0 and first["seed"] == journal["settings"]["first_seed"]
    assert not first["success"] and first["frames"] == 0 and first["peak_contact_force_n"] > limit
    assert first["reason"] == f"too forceful: peak contact {first['peak_contact_force_n']:.1f} N > 20 N"
    assert failure_category(first["reason"]) == TOO_FORCEFUL
    assert report.failure_counts().get(TOO_FORCEFUL, 0) >= 1 and report.failures[0]["attempt"] == 0
    kept = [a for a in journal["attempts"] if a["success"]]
    dataset = load(root)
    assert report.episodes == dataset.num_episodes == len(kept) == 1
    assert all(a["peak_contact_force_n"] <= limit for a in kept)
    assert episode_column(dataset, 0, "provenance.attempt").ravel()[0] == kept[0]["attempt"] > 0
    assert episode_column(dataset, 0, CONTACT_FORCE).max() <= limit


def test_the_contact_force_limit_is_on_by_default_and_off_switches_it_off(tmp_path):
    from egoman_robot.cli.main import build_parser
    from egoman_robot.cli.options.export import settings_from

    base = ["export", "--task", "close-laptop", "--episodes", "1", "--out", str(tmp_path / "ds")]
    assert ExportSettings(task="close-laptop").max_contact_n == DEFAULT_MAX_CONTACT_N == 150.0
    assert settings_from(build_parser(base).parse_args(base)).max_contact_n == DEFAULT_MAX_CONTACT_N
    for text, limit in (("off", None), ("OFF", None), ("80", 80.0), ("12.5", 12.5)):
        argv = base + ["--max-contact-n", text]
        assert settings_from(build_parser(argv).parse_args(argv)).max_contact_n == limit
    assert ExportSettings.from_json({**ExportSettings(task="close-laptop").to_json(),
                                     "max_contact_n": None}).max_contact_n is None
    with pytest.raises(EgomanError, match="contact force limit") as error:
        ExportSettings(task="close-laptop", max_contact_n=0.0)
    assert "--" not in str(error.value)  # the library names no flags


@pytest.mark.parametrize("value", ["0", "-5", "strong", "inf"])
def test_a_bad_contact_force_limit_is_one_line(tmp_path, capsys, value):
    code = main(["export", "--task", "close-laptop", "--episodes", "1", "--out", str(tmp_path / "ds"), "--workers", "0",
                 "--max-contact-n", value])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "--max-contact-n" in err[0] and "off" in err[0]
    assert not (tmp_path / "ds").exists()


def test_resume_refuses_a_dataset_from_before_the_contact_force(exported, tmp_path):
    """An export of an older version: its journal has no limit, its dataset no contact force feature."""
    root = tmp_path / "old"
    shutil.copytree(exported[0], root)
    journal = read_journal(root)
    old_settings = {k: v for k, v in journal["settings"].items() if k != "max_contact_n"}
    (root / JOURNAL).write_text(json.dumps({**journal, "settings": old_settings}))
    settings = ExportSettings.from_json(old_settings)
    assert settings.max_contact_n is None  # what it had: no limit
    features = dataset_features(load_robot("panda"), settings.cameras, settings.image_size)
    with pytest.raises(EgomanError, match="other settings: max_contact_n None"):
        DatasetWriter(root, replace(settings, max_contact_n=150.0), features, "panda", resume=True)
    info_path = root / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    del info["features"][CONTACT_FORCE]
    info_path.write_text(json.dumps(info))
    with pytest.raises(EgomanError, match=f"cannot be continued.*lacks {CONTACT_FORCE}"):
        DatasetWriter(root, settings, features, "panda", resume=True)


def test_resume_refuses_a_dataset_whose_environment_state_has_another_layout(exported, tmp_path):
    """An export of an older version with fewer object-state values: refused before any episode."""
    root = tmp_path / "old"
    shutil.copytree(exported[0], root)
    settings = ExportSettings.from_json(read_journal(root)["settings"])
    features = dataset_features(load_robot("panda"), settings.cameras, settings.image_size)
    info_path = root / "meta" / "info.json"
    info = json.loads(info_path.read_text())
    info["features"][ENVIRONMENT_STATE] = {**info["features"][ENVIRONMENT_STATE], "shape": [11],
                                           "names": info["features"][ENVIRONMENT_STATE]["names"][:11]}
    info_path.write_text(json.dumps(info))
    n = len(ENVIRONMENT_STATE_NAMES)
    with pytest.raises(EgomanError, match=rf"cannot be continued.*shapes {ENVIRONMENT_STATE} \(11,\) \(now \({n},\)\)"):
        DatasetWriter(root, settings, features, "panda", resume=True)
    info["features"][ENVIRONMENT_STATE] = {**info["features"][ENVIRONMENT_STATE], "shape": [n],
                                           "names": [f"v{i}" for i in range(n)]}
    info_path.write_text(json.dumps(info))
    with pytest.raises(EgomanError, match=f"other names in {ENVIRONMENT_STATE}"):
        DatasetWriter(root, settings, features, "panda", resume=True)


def test_a_ray_address_nothing_answers_at_is_refused_within_its_timeout():
    with pytest.raises(EgomanError, match="nothing answers"):
        check_reachable("127.0.0.1:1", timeout_s=2.0)  # a closed port
    with socket.socket() as silent:  # a port that accepts connections and never speaks Ray
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        start = time.monotonic()
        with pytest.raises(EgomanError, match="no Ray cluster answered"):
            check_reachable(f"127.0.0.1:{silent.getsockname()[1]}", timeout_s=2.0)
        assert time.monotonic() - start < 6.0
    with pytest.raises(EgomanError, match="HOST:PORT"):
        check_reachable("no-port-here")
