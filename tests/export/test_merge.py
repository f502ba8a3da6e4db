"""`merge`: exports of one task as one dataset, in order, with every part's journal kept."""

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest

from egoman_robot.cli.main import main
from egoman_robot.export.journal import JOURNAL, read_journal
from egoman_robot.export.runner import export
from egoman_robot.export.settings import RunConfig
from tests.export.conftest import SETTINGS


@pytest.fixture(scope="module")
def scripted(tmp_path_factory):
    """One scripted close-laptop episode with the predicted export's cameras and sizes."""
    out = tmp_path_factory.mktemp("scripted") / "laptop"
    export(replace(SETTINGS, source="scripted", first_seed=40), RunConfig(episodes=1, workers=0), out, progress=False,
           log=lambda *a: None)
    return out


def _load(root):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(read_journal(root)["repo_id"], root=root)


def _column(dataset, episode, key):
    rows = np.flatnonzero(np.asarray(dataset.hf_dataset["episode_index"]) == episode)
    return np.stack([np.asarray(dataset.hf_dataset[int(i)][key]) for i in rows])


def test_a_merge_holds_every_part_in_order_and_says_where_each_episode_came_from(exported, scripted, tmp_path, capsys):
    from policies.common import dataset_info

    predicted, _ = exported
    out = tmp_path / "merged"
    assert main(["merge", str(scripted), str(predicted), "--out", str(out)]) == 0
    assert "merged 2 exports" in capsys.readouterr().out
    merged, first, second = _load(out), _load(scripted), _load(predicted)
    assert merged.num_episodes == first.num_episodes + second.num_episodes == 3
    assert merged.num_frames == first.num_frames + second.num_frames
    np.testing.assert_array_equal(_column(merged, 0, "action"), _column(first, 0, "action"))
    np.testing.assert_array_equal(_column(merged, 2, "observation.state"), _column(second, 1, "observation.state"))
    frame = merged[int(np.flatnonzero(np.asarray(merged.hf_dataset["episode_index"]) == 1)[3])]
    assert frame["observation.images.front"].shape == (3, 64, 64)  # the videos came along and decode
    journal = read_journal(out)
    assert [p["settings"]["source"] for p in journal["parts"]] == ["scripted", "model"]
    kept = [a for a in journal["attempts"] if a["success"]]
    assert [a["episode_index"] for a in kept] == [0, 1, 2] and [a["part"] for a in kept] == [0, 1, 1]
    assert [a["attempt"] for a in journal["attempts"]] == list(range(len(journal["attempts"])))
    info = dataset_info(out)  # what training and evaluation read
    assert set(info.seeds) == {a["seed"] for a in kept} and info.settings.task == "close-laptop"


def test_a_merge_is_not_resumed_as_an_export(exported, scripted, tmp_path, capsys):
    out = tmp_path / "merged"
    assert main(["merge", str(scripted), str(exported[0]), "--out", str(out)]) == 0
    capsys.readouterr()
    code = main(["export", "--task", "close-laptop", "--source", "scripted", "--episodes", "5", "--workers", "0",
                 "--out", str(out), "--resume"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "is a merge of 2 exports" in err[0], err


def test_parts_of_another_kind_or_a_bad_output_are_refused_before_anything_is_written(exported, scripted, tmp_path,
                                                                                      capsys):
    other = tmp_path / "other"
    shutil.copytree(scripted, other)
    journal = json.loads((other / JOURNAL).read_text())
    journal["settings"]["image_size"] = [96, 96]
    (other / JOURNAL).write_text(json.dumps(journal))
    existing = tmp_path / "existing"
    existing.mkdir()
    cases = [
        ([str(scripted), str(other)], tmp_path / "a", "differs from"),
        ([str(scripted)], tmp_path / "b", "at least 2"),
        ([str(scripted), str(scripted)], tmp_path / "c", "named twice"),
        ([str(scripted), str(exported[0])], existing, "exists"),
        ([str(scripted), str(tmp_path / "missing")], tmp_path / "d", "not an egoman-robot export"),
        ([str(scripted), str(exported[0])], scripted / "inside", "inside the export"),
    ]
    for parts, out, message in cases:
        code = main(["merge", *parts, "--out", str(out)])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and message in err[0], (parts, err)
        assert out == existing or not out.exists()
    assert not list(tmp_path.glob(".*merging"))


def test_how_the_robot_is_drawn_matters_only_where_a_camera_records_it(scripted, tmp_path):
    from egoman_robot.errors import EgomanError
    from egoman_robot.export.merge import check_parts

    def edited(name, **settings):
        root = tmp_path / name
        (root / "meta").mkdir(parents=True)
        journal = json.loads((scripted / JOURNAL).read_text())
        journal["settings"].update(settings)
        (root / JOURNAL).write_text(json.dumps(journal))
        return root

    blind = [edited("a", cameras=[], robot_meshes="visual"), edited("b", cameras=[], robot_meshes="collision")]
    assert [s["cameras"] for s in check_parts(blind)[1]] == [[], []]
    seen = [edited("c", robot_meshes="visual"), edited("d", robot_meshes="collision")]
    with pytest.raises(EgomanError, match="robot_meshes"):
        check_parts(seen)


def test_camera_less_exports_merge_into_a_dataset_that_reads_back(tmp_path, capsys):
    from egoman_robot.export.info import read_info
    from policies.common import dataset_info

    parts = []
    for seed in (40, 41):
        part = tmp_path / f"scripted{seed}"
        export(replace(SETTINGS, source="scripted", first_seed=seed, cameras=()), RunConfig(episodes=1, workers=0), part,
               progress=False, log=lambda *a: None)
        parts.append(part)
    out = tmp_path / "merged"
    assert main(["merge", *map(str, parts), "--out", str(out)]) == 0, capsys.readouterr().err
    assert read_info(out)["video_path"] is None  # what lerobot writes for a dataset without videos
    info = dataset_info(out)  # what training and evaluation read
    assert info.cameras == () and len(info.seeds) == 2
    assert info.environment_state_names == dataset_info(parts[0]).environment_state_names
    merged = _load(out)
    np.testing.assert_array_equal(_column(merged, 1, "observation.environment_state"),
                                  _column(_load(parts[1]), 0, "observation.environment_state"))
