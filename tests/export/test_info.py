"""`dataset-info`: the summary agrees with the dataset and its journal; previews; CLI errors."""

from __future__ import annotations

import json
import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from egoman_robot.cli.main import main
from egoman_robot.errors import EgomanError
from egoman_robot.export.info import FORCE_HISTOGRAM, frame_indices, summarize, write_force_histogram, write_previews
from egoman_robot.export.journal import JOURNAL, read_journal


@pytest.fixture(scope="module")
def plain_copy(exported, tmp_path_factory) -> Path:
    """The export without its journal: any LeRobot dataset, as far as dataset-info can tell."""
    root = tmp_path_factory.mktemp("plain") / "laptop"
    shutil.copytree(exported[0], root)
    (root / JOURNAL).unlink()
    return root


def _episode_frames(root: Path, episode: int) -> int:
    return next(a["frames"] for a in read_journal(root)["attempts"] if a.get("episode_index") == episode)


def test_summary_matches_dataset_and_journal(exported):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root, report = exported
    journal = read_journal(root)
    dataset = LeRobotDataset(journal["repo_id"], root=root)
    summary = summarize(root)

    good = [a for a in journal["attempts"] if a["success"]]
    assert summary.episodes == 2 == report.episodes == dataset.num_episodes
    assert summary.frames == sum(a["frames"] for a in good) == dataset.num_frames
    assert summary.fps == journal["fps"] == dataset.fps
    assert summary.duration_s == pytest.approx(dataset.num_frames / dataset.fps)
    assert summary.robot_type == dataset.meta.robot_type == "panda"
    assert summary.cameras == ["ego", "front", "wrist"]
    assert {f.name: (f.dtype, f.shape) for f in summary.features} == {
        name: (spec["dtype"], tuple(spec["shape"])) for name, spec in dataset.features.items()
        if name not in ("timestamp", "frame_index", "episode_index", "index", "task_index")}

    lengths = [int(n) for n in dataset.meta.episodes["length"]]
    assert sorted(lengths) == sorted(a["frames"] for a in good)
    assert summary.episode_length == {"min": min(lengths), "mean": pytest.approx(sum(lengths) / 2), "max": max(lengths)}
    tasks = Counter(t for ep_tasks in dataset.meta.episodes["tasks"] for t in ep_tasks)
    assert summary.tasks == dict(tasks) == dict(Counter(a["intent"] for a in good))

    j = summary.journal
    assert j is not None and j.repo_id == journal["repo_id"] and j.settings == journal["settings"]
    assert (j.attempts, j.successes) == (len(journal["attempts"]), len(good)) == (report.attempts, 2)
    assert j.success_rate == pytest.approx(len(good) / len(journal["attempts"]))
    assert sum(j.failures.values()) == j.attempts - j.successes
    assert j.failures == report.failure_counts()
    assert j.mean_progress == pytest.approx(sum(a["progress"] for a in good) / 2)
    assert j.mean_peak_contact_force_n == pytest.approx(sum(a["peak_contact_force_n"] for a in good) / 2)
    assert j.stage_s["predict"] == pytest.approx(sum(a["stage_s"]["predict"] for a in journal["attempts"]), abs=1e-3)
    assert summary.warnings == []

    text = "\n".join(summary.lines())
    assert f"2 episodes, {dataset.num_frames} frames at 20 fps" in text
    assert f"successes 2 ({100 * len(good) / j.attempts:.0f}%)" in text


def test_summary_of_plain_lerobot_dataset(plain_copy, exported):
    summary = summarize(plain_copy)
    assert summary.journal is None
    assert (summary.episodes, summary.frames) == (2, summarize(exported[0]).frames)
    assert not any("egoman export" in line for line in summary.lines())


def test_previews_are_pngs_of_all_cameras(exported, tmp_path):
    root, _ = exported
    summary = summarize(root)
    paths = write_previews(root, tmp_path / "prev", episode=1, frames=3)
    length = _episode_frames(root, 1)
    expected = [f"episode_001_frame_{i:04d}.png" for i in frame_indices(length, 3)] + ["episode_001_signals.png"]
    assert [p.name for p in paths] == expected and frame_indices(length, 3) == [0, round((length - 1) / 2), length - 1]
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        with Image.open(path) as image:
            image.verify()
    for path in paths[:-1]:
        with Image.open(path) as image:
            assert image.size == (64 * len(summary.cameras), 64) and image.mode == "RGB"
            assert len(np.unique(np.asarray(image).reshape(-1, 3), axis=0)) > 10  # a rendered scene, not a blank frame
    with Image.open(paths[-1]) as plot:
        assert plot.size == (800, 512)  # two panels (action, state) of 10 x 3.2 in at 80 dpi


def test_previews_bad_episode(exported, tmp_path):
    with pytest.raises(EgomanError, match="episode 2 out of range"):
        write_previews(exported[0], tmp_path, episode=2)
    with pytest.raises(EgomanError, match="out of range"):
        write_previews(exported[0], tmp_path, episode=-1)


def test_previews_missing_video_file(exported, tmp_path):
    root = tmp_path / "laptop"
    shutil.copytree(exported[0], root)
    video = min((root / "videos" / "observation.images.front").rglob("*.mp4"))
    video.unlink()  # lerobot would go to the Hub for it
    with pytest.raises(EgomanError, match="missing: videos/observation.images.front/"):
        write_previews(root, tmp_path / "prev", episode=0)


@pytest.mark.parametrize("kind", ["missing", "not-a-dataset", "bad-info"])
def test_cli_bad_folder_is_one_line(kind, tmp_path, capsys):
    root = tmp_path / "ds"
    if kind != "missing":
        (root / "meta").mkdir(parents=True)
        (root / "notes.txt").write_text("hello")
    if kind == "bad-info":
        (root / "meta" / "info.json").write_text("{not json")
    assert main(["dataset-info", str(root)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("egoman-robot dataset-info: error: ")
    assert {"missing": "no such folder", "not-a-dataset": "not a LeRobot dataset", "bad-info": "unreadable"}[kind] in err
    assert kind != "missing" or not root.exists()  # nothing created on the way


def test_cli_episode_out_of_range(exported, tmp_path, capsys):
    assert main(["dataset-info", str(exported[0]), "--previews", str(tmp_path), "--episode", "5"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "episode 5 out of range" in err and list(tmp_path.iterdir()) == []


def test_cli_text_and_json(exported, plain_copy, tmp_path, capsys):
    assert main(["dataset-info", str(exported[0])]) == 0
    assert capsys.readouterr().out.splitlines() == summarize(exported[0]).lines()

    out_dir = tmp_path / "prev"
    assert main(["dataset-info", str(plain_copy), "--json", "--previews", str(out_dir), "--frames", "2"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["episodes"] == 2 and data["journal"] is None and data["cameras"] == ["ego", "front", "wrist"]
    assert data["frames"] == summarize(exported[0]).frames
    assert {f["name"]: f["shape"] for f in data["features"]}["action"] == [8]
    last = _episode_frames(exported[0], 0) - 1
    assert [Path(p).name for p in data["previews"]] == ["episode_000_frame_0000.png", f"episode_000_frame_{last:04d}.png",
                                                        "episode_000_signals.png"]
    assert all(Path(p).is_file() for p in data["previews"])


def _is_png(path: Path) -> tuple[int, int]:
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with Image.open(path) as image:
        image.verify()
    with Image.open(path) as image:
        return image.size


def test_summary_reports_the_peak_contact_forces_and_the_too_forceful(forceful, exported):
    root, report = forceful
    journal = read_journal(root)
    kept = [a["peak_contact_force_n"] for a in journal["attempts"] if a["success"]]
    j = summarize(root).journal
    assert j is not None and j.max_contact_n == journal["settings"]["max_contact_n"] == 20.0
    assert j.too_forceful == j.failures["too forceful"] == report.failure_counts()["too forceful"] >= 1
    assert j.peak_contact_force_n == {"min": min(kept), "median": pytest.approx(float(np.median(kept))),
                                      "p95": pytest.approx(float(np.percentile(kept, 95))), "max": max(kept)}
    assert j.peak_contact_force_n["max"] <= 20.0
    f = j.peak_contact_force_n
    text = "\n".join(summarize(root).lines())
    assert (f"peak contact force of the kept episodes: min {f['min']:.1f}, median {f['median']:.1f}, 95th percentile "
            f"{f['p95']:.1f}, max {f['max']:.1f} N (limit 20 N; {j.too_forceful} rejected as too forceful)") in text

    peaks = [a["peak_contact_force_n"] for a in read_journal(exported[0])["attempts"] if a["success"]]
    two = summarize(exported[0]).journal
    assert two is not None and two.max_contact_n == 150.0 and two.too_forceful == 0
    assert two.peak_contact_force_n == {"min": min(peaks), "median": pytest.approx(sum(peaks) / 2),
                                        "p95": pytest.approx(min(peaks) + 0.95 * (max(peaks) - min(peaks))), "max": max(peaks)}


def test_cli_previews_add_the_force_histogram(forceful, tmp_path, capsys):
    root, _ = forceful
    out_dir = tmp_path / "prev"
    assert main(["dataset-info", str(root), "--json", "--previews", str(out_dir), "--frames", "1"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["journal"]["max_contact_n"] == 20.0 and data["journal"]["too_forceful"] >= 1
    assert set(data["journal"]["peak_contact_force_n"]) == {"min", "median", "p95", "max"}
    assert [Path(p).name for p in data["previews"]][-1] == FORCE_HISTOGRAM
    assert _is_png(out_dir / FORCE_HISTOGRAM) == (640, 320)  # 8 x 4 in at 80 dpi
    with Image.open(out_dir / FORCE_HISTOGRAM) as image:
        pixels = np.asarray(image.convert("RGB")).reshape(-1, 3).astype(int)
    green, red = (44, 160, 44), (214, 39, 40)  # matplotlib's tab:green (kept), tab:red (rejected)
    assert all((np.abs(pixels - colour).sum(axis=1) < 30).sum() > 20 for colour in (green, red))

    assert main(["dataset-info", str(root)]) == 0
    assert "rejected as too forceful" in capsys.readouterr().out


def test_a_journal_from_before_the_limit_still_reads(exported, tmp_path):
    root = tmp_path / "old"
    shutil.copytree(exported[0], root)
    journal = read_journal(root)
    del journal["settings"]["max_contact_n"]
    (root / JOURNAL).write_text(json.dumps(journal))
    summary = summarize(root)
    assert summary.journal is not None and summary.journal.max_contact_n is None and summary.journal.too_forceful == 0
    assert summary.journal.peak_contact_force_n is not None
    assert any("(no limit; 0 rejected as too forceful)" in line for line in summary.lines())
    path = write_force_histogram(root, tmp_path / "prev")
    assert path is not None and _is_png(path) == (640, 320)
    assert write_force_histogram(tmp_path / "nothing", tmp_path / "prev2") is None  # no journal, no histogram


def test_a_dataset_with_videos_needs_a_video_path(exported, tmp_path):
    from egoman_robot.export.info import read_info

    root, _ = exported
    (tmp_path / "meta").mkdir()
    info = json.loads((root / "meta" / "info.json").read_text())
    (tmp_path / "meta" / "info.json").write_text(json.dumps({**info, "video_path": None}))
    with pytest.raises(EgomanError, match="video_path must be a string .the dataset has videos"):
        read_info(tmp_path)
