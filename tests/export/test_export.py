"""The export end to end: what lerobot reads back, interruptions, kills, resumes, Ray faults."""

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from egoman_robot.cli.main import main
from egoman_robot.export import runner
from egoman_robot.export.keys import ACTION, IMAGE_PREFIX, STATE
from egoman_robot.export.generate import generate_episode
from egoman_robot.export.settings import EpisodeSpec, ExportSettings
from egoman_robot.export.runner import RunConfig, export
from egoman_robot.export.journal import JOURNAL, read_journal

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


def test_export_reloads_with_lerobot_and_matches_the_rollout(exported):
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

    # The first episode, made again from its seed, is what the dataset holds.
    first = successes[0]
    again = generate_episode(settings, EpisodeSpec(first["attempt"], first["seed"]))
    assert again.success and again.sample == first["sample"]
    frames = again.frames
    assert len(frames) == first["frames"]
    np.testing.assert_allclose(episode_column(dataset, 0, STATE), frames.state, atol=1e-6)
    np.testing.assert_allclose(episode_column(dataset, 0, ACTION), frames.action, atol=1e-6)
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


def test_a_killed_export_is_readable_and_resume_completes_it_without_duplicates(tmp_path):
    out = tmp_path / "ds"
    args = scripted_cli(episodes=3, out=out)
    proc = subprocess.Popen([sys.executable, "-m", "egoman_robot.cli.main", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        _wait_for_episodes(out, 1, proc)
        time.sleep(1.0)  # into the next episode (or its commit)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    killed = load(out)  # whatever the kill interrupted, the committed dataset reads
    assert 1 <= killed.num_episodes < 3

    assert main(args) == 2  # the folder exists: without --resume nothing is touched
    assert load(out).num_episodes == killed.num_episodes
    assert main(args + ["--resume"]) == 0
    dataset = load(out)
    journal = read_journal(out)
    assert dataset.num_episodes == 3
    attempts = [a["attempt"] for a in journal["attempts"]]
    assert attempts == list(range(len(attempts)))  # every attempt once, in order
    episode_attempts = [int(episode_column(dataset, e, "provenance.attempt").ravel()[0]) for e in range(3)]
    assert episode_attempts == [a["attempt"] for a in journal["attempts"] if a["success"]]
    assert len(set(episode_attempts)) == 3
    assert main(args + ["--resume"]) == 0  # complete: nothing to do, nothing added
    assert load(out).num_episodes == 3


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


def test_resume_refuses_other_settings(tmp_path, exported, capsys):
    root, _ = exported
    code = main(["export", "--task", "close-laptop", "--episodes", "3", "--out", str(root), "--resume", "--fps", "10"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "other settings" in err[0] and "fps" in err[0]
    assert load(root).num_episodes == 2


@pytest.mark.parametrize("argv, message", [
    (["--task", "no-such-task"], "unknown task"),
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
    code = main(["export", *[x for kv in base.items() for x in kv]])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and message in err[0]
    assert not (tmp_path / "ds").exists()


def test_ray_workers_survive_a_crash_and_a_hang(tmp_path):
    out = tmp_path / "ds"
    settings = replace(SCRIPTED, first_seed=30)
    report = export(settings, RunConfig(episodes=2, workers=2, episode_timeout_s=25.0, inject_faults={0: "crash", 1: "hang"}),
                    out, progress=False)
    reasons = {f["attempt"]: f["reason"] for f in report.failures}
    assert reasons[0].startswith("worker crashed")
    assert reasons[1].startswith("timeout")
    dataset = load(out)
    assert dataset.num_episodes == 2
    journal = read_journal(out)
    assert [a["attempt"] for a in journal["attempts"]] == list(range(len(journal["attempts"])))
    assert [a["attempt"] for a in journal["attempts"] if a["success"]][:2] == [2, 3]


def test_official_prediction_files_as_the_source(tmp_path, egoman_examples_dir):
    """The real EgoMAN-7B prediction of 'close the laptop', retargeted into simulated laptop scenes."""
    from egoman_robot.egoman.readers import read_predictions

    path = egoman_examples_dir / "close_the_laptop_with_right_hand_result.pkl"
    settings = replace(SCRIPTED, source="file", predictions=str(path), first_seed=0)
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
