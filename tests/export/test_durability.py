"""An export survives being killed at any moment and a disk that fills up.

Killed with SIGKILL at 20 random moments, half of them inside a commit (each run resumes the
last), then resumed to one more episode than it holds, the export ends with exactly the
episodes asked for, every attempt once and in order, no episode twice, and video frames that
belong to their rows (decoded frames against the same episode made again). A file size limit
in the child (RLIMIT_FSIZE: writes fail as on a full disk) gives one line and exit 2, and
leaves the last commit as it was, resumable.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from egoman_robot.cli.main import main
from egoman_robot.export.generate import generate_episode
from egoman_robot.export.journal import read_journal
from egoman_robot.export.keys import IMAGE_PREFIX
from egoman_robot.export.settings import EpisodeSpec, ExportSettings

RUNNER = Path(__file__).resolve().parents[1] / "cli" / "run_cases.py"
KILLS = 20
UNREACHED = 100


def _args(out: Path, episodes: int) -> list[str]:
    return ["export", "--task", "close-laptop", "--source", "scripted", "--samples", "3", "--episodes", str(episodes),
            "--image-size", "32x32", "--cameras", "front", "--robot-meshes", "collision", "--workers", "0",
            "--seed", "40", "--commit-every", "0", "--out", str(out)]


def _run(cases: list[dict]) -> list[dict]:
    run = subprocess.run([sys.executable, str(RUNNER)], input=json.dumps(cases), capture_output=True, text=True,
                         timeout=120 * len(cases) + 120)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout)


def _load(root: Path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    return LeRobotDataset(read_journal(root)["repo_id"], root=root)


def _tree(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_killed_at_twenty_random_moments_the_export_ends_whole(tmp_path):
    out = tmp_path / "ds"
    assert main(_args(out, episodes=1)) == 0  # the folder exists: every killed run resumes it
    rng = np.random.default_rng(7)
    # Half the kills at a random moment of the run (opening, planning, simulating, rendering), half
    # at a random moment of a commit (after its next version appears beside the dataset). The
    # runs ask for more episodes than they can make: each is at work when it is killed.
    kills = [{"kill_after_s": float(t)} for t in rng.uniform(0.3, 6.0, KILLS // 2)]
    kills += [{"kill_after_path": [str(out.with_name("ds.next")), float(t)]} for t in rng.uniform(0.0, 1.5, KILLS // 2)]
    order = rng.permutation(KILLS)
    results = _run([{"argv": _args(out, episodes=UNREACHED) + ["--resume"], "cwd": str(tmp_path),
                     "err": str(tmp_path / f"{i}.err"), **kills[k]} for i, k in enumerate(order)])
    killed = sum(r["code"] in (-9, None) for r in results)
    held = _load(out).num_episodes  # readable after the kills
    episodes = held + 1  # one more to finish
    assert main(_args(out, episodes=episodes) + ["--resume"]) == 0
    dataset = _load(out)
    journal = read_journal(out)
    assert dataset.num_episodes == episodes
    attempts = [a["attempt"] for a in journal["attempts"]]
    assert attempts == list(range(len(attempts)))  # every attempt once, in order
    kept = [a for a in journal["attempts"] if a["success"]]
    rows = np.asarray(dataset.hf_dataset["episode_index"])
    provenance = np.asarray(dataset.hf_dataset["provenance.attempt"]).ravel()
    episode_attempts = [int(provenance[np.flatnonzero(rows == e)[0]]) for e in range(episodes)]
    assert episode_attempts == [a["attempt"] for a in kept] and len(set(episode_attempts)) == episodes
    assert [int((rows == e).sum()) for e in range(episodes)] == [a["frames"] for a in kept]
    # Video frames belong to their rows: two episodes made again, frames decoded at three rows each.
    settings = ExportSettings.from_json(journal["settings"])
    for e in (0, episodes - 1):
        again = generate_episode(settings, EpisodeSpec(kept[e]["attempt"], kept[e]["seed"])).frames
        first = int(np.flatnonzero(rows == e)[0])
        for j in (0, len(again) // 2, len(again) - 1):
            decoded = dataset[first + j][IMAGE_PREFIX + "front"].permute(1, 2, 0).numpy() * 255.0
            errors = [np.abs(decoded - again.images["front"][i]).mean() for i in range(len(again))]
            assert errors[j] < 8.0 and int(np.argmin(errors)) in (j - 1, j, j + 1), (e, j, errors[j])
    print(f"\n{killed} of {KILLS} runs killed mid-way, {held - 1} episodes committed between kills; "
          f"{len(attempts)} attempts, {episodes} episodes in the end")
    assert killed == KILLS  # every run was at work when it was killed


def test_a_full_disk_gives_one_line_and_keeps_the_last_commit(tmp_path):
    out = tmp_path / "ds"
    assert main(_args(out, episodes=1)) == 0
    before = _tree(out)
    limit = 2000  # bytes per file: the commit's copies of the metadata files are larger
    result, = _run([{"argv": _args(out, episodes=2) + ["--resume"], "cwd": str(tmp_path), "err": str(tmp_path / "err"),
                     "max_file_bytes": limit}])
    text = (tmp_path / "err").read_text()
    err = text.strip().splitlines()  # the progress bar, then the error in one line
    assert result["code"] == 2 and "Traceback" not in text and err[-1].startswith("egoman-robot export: error:"), err[-5:]
    assert "could not commit" in err[-1] and "the last commit is intact" in err[-1]
    assert _tree(out) == before and not out.with_name("ds.next").exists()
    assert main(_args(out, episodes=2) + ["--resume"]) == 0  # with room again, the export goes on
    assert _load(out).num_episodes == 2
