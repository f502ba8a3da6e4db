"""Every sub-command on bad invocations (options, output paths, input files): exit code 2, one
line on stderr, no traceback, and the folder it ran in is unchanged (no file made, none changed).

Each case runs in its own process with its own copy of the fixture folder. The processes fork
from a server that has imported the commands once, so a case costs milliseconds instead of the
seconds of a fresh interpreter; a few cases also run the installed `egoman-robot` entry point.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import shutil
import subprocess
import sys
import zlib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from egoman_robot.plan.plan_file import SEGMENT_MOTION, Plan, write_plan
from egoman_robot.robots.registry import load_robot

CASE_TIMEOUT_S = 60.0
EXAMPLE = "close_the_laptop_with_right_hand"

# (sub-command, argv); run in a folder holding the fixture files below
CASES: list[list[str]] = [
    # -- the command line itself
    [],
    ["no-such-command"],
    ["retarget", "--bogus"],
    # -- retarget: options
    ["retarget", "--task", "open-drawer", "--rate", "0"],
    ["retarget", "--task", "open-drawer", "--rate", "-1"],
    ["retarget", "--task", "open-drawer", "--rate", "nan"],
    ["retarget", "--task", "open-drawer", "--rate", "inf"],
    ["retarget", "--task", "open-drawer", "--rate", "1e9"],
    ["retarget", "--task", "open-drawer", "--flow-steps", "10000000"],
    ["retarget", "--task", "open-drawer", "--flow-steps", "0"],
    ["retarget", "--task", "open-drawer", "--samples", "0"],
    ["retarget", "--task", "open-drawer", "--samples", "100000000"],
    ["retarget", "--task", "open-drawer", "--seed", "-1"],
    ["retarget", "--prediction", "pred.pkl", "--example", "-1"],
    ["retarget", "--prediction", "pred.pkl", "--example", "99"],
    ["retarget", "--task", "no-such-task"],
    ["retarget", "--prediction", "pred.pkl", "--anchor", "1,2"],
    ["retarget", "--prediction", "pred.pkl", "--mode", "anchored", "--anchor", "nan,0,0"],
    ["retarget", "--prediction", "pred.pkl", "--mode", "snap"],
    ["retarget", "--task", "open-drawer", "--sample", "bogus"],
    ["retarget", "--task", "open-drawer", "--calib", "front"],
    # -- retarget: output paths
    ["retarget", "--task", "open-drawer", "--out", "afile/plan"],
    ["retarget", "--task", "open-drawer", "--out", "/proc/x/plan"],
    ["retarget", "--task", "open-drawer", "--out", "adir"],
    ["retarget", "--task", "open-drawer", "--out", "p", "--rerun", "p.npz"],
    ["retarget", "--task", "open-drawer", "--out", "p", "--video", "p.npz"],
    ["retarget", "--task", "open-drawer", "--out", "keep", "--rerun", "/proc/x/r.rrd"],
    ["retarget", "--task", "open-drawer", "--out", "keep", "--video", "adir.mp4"],
    ["retarget", "--prediction", "pred.npz", "--out", "pred.npz"],
    ["retarget", "--prediction", "pred.pkl", "--out", "p", "--video", "p.mp4"],
    ["retarget", "--task", "open-drawer", "--out", "p", "--rerun", "p.rrd", "--video", "p.rrd"],
    ["retarget", "--task", "open-drawer", "--out", "p", "--rerun", "v.rrd", "--video", "v.mp4", "--no-rollout"],
    # -- retarget: input files
    ["retarget", "--prediction", "evil.pkl"],
    ["retarget", "--prediction", "afile"],
    ["retarget", "--prediction", "missing.pkl"],
    ["retarget", "--prediction", "pred.pkl", "--calib", "binary.yaml"],
    ["retarget", "--prediction", "pred.pkl", "--calib", "list.yaml"],
    ["retarget", "--prediction", "pred.pkl", "--robot", "binary.yaml"],
    ["retarget", "--prediction", "pred.pkl", "--robot", "list.yaml"],
    ["retarget", "--task", "open-drawer", "--checkpoint", "afile"],
    # -- retarget: depth images
    ["retarget", "--prediction", "pred.pkl", "--mode", "depth"],
    ["retarget", "--prediction", "pred.pkl", "--intrinsics", "k.json"],
    ["retarget", "--task", "open-drawer", "--depth", "depth.npy"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "depth.npy", "--mode", "rigid"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "depth.npy", "--anchor", "0.5,0,0.3"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "missing.npy"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "adir"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "afile"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "evil.pkl"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "depth_objects.npy"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "depth_ints.npy"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "depth_3d.npy"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "depth_nan.npy"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "depth_negative.npy"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "depth_truncated.npy"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "depth.npy", "--intrinsics", "k_other.json"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "depth.npy", "--intrinsics", "bad.json"],
    ["retarget", "--prediction", "pred.pkl", "--depth", "depth.npy", "--intrinsics", "missing.json"],
    # -- predict
    ["predict", "--intent", "open drawer", "--task", "open-drawer", "--samples", "0"],
    ["predict", "--intent", "open drawer", "--task", "open-drawer", "--samples", "1e6"],
    ["predict", "--intent", "open drawer", "--task", "open-drawer", "--flow-steps", "10000000"],
    ["predict", "--intent", "open drawer", "--task", "open-drawer", "--seed", "-5"],
    ["predict", "--intent", "open drawer", "--task", "open-drawer", "--threads", "0"],
    ["predict", "--intent", "open drawer", "--task", "open-drawer", "--threads", "-1"],
    ["predict", "--intent", "open drawer"],
    ["predict", "--intent", "open drawer", "--task", "open-drawer", "--image", "img.jpg"],
    ["predict", "--intent", "open drawer", "--image", "img.jpg", "--out", "img.jpg"],
    ["predict", "--intent", "open drawer", "--image", "pic.pkl", "--out", "pic.pkl"],
    ["predict", "--intent", "open drawer", "--image", "img.jpg", "--out", "/proc/x/r.pkl"],
    ["predict", "--intent", "open drawer", "--image", "img.jpg", "--out", "adir.pkl"],
    ["predict", "--intent", "open drawer", "--image", "afile", "--out", "r.pkl"],
    ["predict", "--intent", "open drawer", "--image", "missing.jpg", "--out", "r.pkl"],
    ["predict", "--intent", "open drawer", "--image", "bomb.png", "--out", "r.pkl"],
    ["predict", "--intent", "open drawer", "--image", "big.png", "--out", "r.pkl"],
    ["predict", "--intent", "open drawer", "--image", "img.jpg", "--intrinsics", "bad.json", "--out", "keep.pkl"],
    ["predict", "--intent", "open drawer", "--image", "img.jpg", "--intrinsics", "missing.json", "--out", "r.pkl"],
    ["predict", "--intent", "open drawer", "--image", "img.jpg", "--past-motion", "afile", "--out", "r.pkl"],
    ["predict", "--intent", "open drawer", "--image", "img.jpg", "--checkpoint", "afile", "--out", "r.pkl"],
    ["predict", "--intent", "open drawer", "--image", "img.jpg", "--checkpoint", "empty.pt", "--out", "r.pkl"],
    # -- train
    ["train", "--records", "records", "--out", "run", "--lr", "reason=nan"],
    ["train", "--records", "records", "--out", "run", "--lr", "reason=-1"],
    ["train", "--records", "records", "--out", "run", "--steps", "reason=0"],
    ["train", "--records", "records", "--out", "run", "--steps", "bogus=3"],
    ["train", "--records", "records", "--out", "run", "--batch-size", "0"],
    ["train", "--records", "records", "--out", "run", "--image-size", "0"],
    ["train", "--records", "records", "--out", "run", "--image-size", "-5"],
    ["train", "--records", "records", "--out", "run", "--image-size", "100000"],
    ["train", "--records", "records", "--out", "run", "--threads", "-1"],
    ["train", "--records", "records", "--out", "run", "--seed", "-1"],
    ["train", "--records", "missing", "--out", "run"],
    ["train", "--records", "records", "--out", "afile"],
    ["train", "--records", "records", "--out", "records"],
    ["train", "--records", "records", "--out", "/proc/x/run"],
    # -- export
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--fps", "0"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--fps", "7"],
    ["export", "--task", "open-drawer", "--episodes", "0", "--out", "new"],
    ["export", "--task", "open-drawer", "--episodes", "-3", "--out", "new"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--episode-timeout", "nan"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--episode-timeout", "0"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--commit-every", "nan"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--commit-every", "-1"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--workers", "-1"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--max-attempts", "0"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--samples", "0"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--image-size", "0x0"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--image-size", "99999x99999"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--cameras", "bogus"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--cameras", ","],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--max-contact-n", "nan"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--max-contact-n", "-5"],
    ["export", "--task", "no-such-task", "--episodes", "1", "--out", "new"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "afile/ds"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "/proc/x/ds"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "ds"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "ds", "--resume"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--source", "file"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--source", "file",
     "--predictions", "evil.pkl"],
    ["export", "--task", "open-drawer", "--episodes", "1", "--out", "new", "--checkpoint", "afile"],
    # -- rollout
    ["rollout", "--task", "open-drawer", "--plan", "missing.npz"],
    ["rollout", "--task", "open-drawer", "--plan", "afile"],
    ["rollout", "--task", "open-drawer", "--plan", "nan_plan.npz"],
    ["rollout", "--task", "open-drawer", "--plan", "far_plan.npz"],
    ["rollout", "--task", "open-drawer", "--plan", "backwards_plan.npz"],
    ["rollout", "--task", "open-drawer", "--plan", "list_header_plan.npz"],
    ["rollout", "--task", "no-such-task", "--plan", "plan.npz"],
    ["rollout", "--task", "open-drawer", "--plan", "plan.npz", "--video", "v.npz"],
    ["rollout", "--task", "open-drawer", "--plan", "plan.npz", "--rerun", "plan.npz"],
    ["rollout", "--task", "open-drawer", "--plan", "plan.npz", "--video", "afile/v.mp4"],
    ["rollout", "--task", "open-drawer", "--plan", "plan.npz", "--video", "v.mp4", "--video-size", "0x0"],
    ["rollout", "--task", "open-drawer", "--plan", "plan.npz", "--video", "v.mp4", "--video-camera", "bogus"],
    ["rollout", "--task", "open-drawer", "--plan", "plan.npz", "--seed", "-1"],
    # -- dataset-info
    ["dataset-info", "missing"],
    ["dataset-info", "afile"],
    ["dataset-info", "ds", "--previews", "afile"],
    ["dataset-info", "ds", "--previews", "ds/previews"],
    ["dataset-info", "ds", "--episode", "-1"],
    ["dataset-info", "ds", "--frames", "0"],
    ["dataset-info", "ds", "--frames", "1000"],
    ["dataset-info", "ds"],  # its info.json says fps 0
    ["dataset-info", "bad_journal"],
    # -- merge
    ["merge", "ds", "--out", "m"],
    ["merge", "ds", "ds", "--out", "m"],
    ["merge", "ds", "bad_journal", "--out", "m"],
    ["merge", "missing", "ds", "--out", "m"],
    ["merge", "afile", "ds", "--out", "m"],
    ["merge", "ds", "bad_journal"],
    ["merge", "ds", "bad_journal", "--out", "afile"],
    ["merge", "ds", "bad_journal", "--out", "adir"],
    ["merge", "ds", "bad_journal", "--out", "/proc/x/m"],
    ["merge", "ds", "bad_journal", "--out", "ds/m"],
]


def _panda_plan(q_offset: float = 0.0, **change) -> Plan:
    robot = load_robot("panda")
    n = 50
    t = np.arange(n) * 0.01
    q = np.repeat(robot.stacked("home_q")[None], n, axis=0) + q_offset
    zeros3 = np.zeros((n, 1, 3))
    rot = np.repeat(np.eye(3)[None, None], n, axis=0)
    fields = dict(t=t, q=q, qd=np.zeros_like(q), qdd=np.zeros_like(q), gripper=np.zeros((n, 1)),
                  segment=np.full(n, SEGMENT_MOTION), tool_pos_planned=zeros3, tool_rot_planned=rot,
                  tool_pos_achieved=zeros3, tool_rot_achieved=rot, ik_position_error_m=np.zeros((n, 1)),
                  ik_rotation_error_deg=np.zeros((n, 1)),
                  header={"robot": "panda", "joint_names": list(robot.joint_names), "task": {"name": "open-drawer",
                                                                                             "seed": 0}})
    fields.update(change)
    return Plan(**fields)


def _evil_pickle() -> bytes:
    class Evil:
        def __reduce__(self):
            return (os.system, ("touch pwned",))
    return pickle.dumps(Evil())


@pytest.fixture(scope="module")
def fixture_folder(tmp_path_factory, egoman_examples_dir) -> Path:
    """The files the cases name: good inputs to protect, bad ones to refuse."""
    root = tmp_path_factory.mktemp("bad_invocations")
    (root / "afile").write_text("just text\n")
    (root / "adir").mkdir()
    (root / "adir.npz").mkdir()
    (root / "adir.mp4").mkdir()
    (root / "adir.pkl").mkdir()
    (root / "keep.npz").write_bytes(b"a plan someone made yesterday")
    (root / "keep.pkl").write_bytes(b"a prediction someone made yesterday")
    shutil.copy(egoman_examples_dir / f"{EXAMPLE}_result.pkl", root / "pred.pkl")
    shutil.copy(egoman_examples_dir / f"{EXAMPLE}_result.pkl", root / "pred.npz")
    Image.new("RGB", (64, 48), (120, 80, 40)).save(root / "img.jpg")
    Image.new("RGB", (64, 48), (120, 80, 40)).save(root / "pic.pkl", format="PNG")
    # PNGs whose headers (valid checksums) claim 40000 x 40000 pixels (1.6 gigapixels: PIL's own
    # bomb limit) and 12000 x 12000 (144 megapixels: under PIL's limit, over ours)
    small = root / "small.png"
    Image.new("L", (1, 1)).save(small)
    for name, side in (("bomb.png", 40000), ("big.png", 12000)):
        data = bytearray(small.read_bytes())
        data[16:24] = side.to_bytes(4, "big") * 2
        data[29:33] = zlib.crc32(bytes(data[12:29])).to_bytes(4, "big")
        (root / name).write_bytes(bytes(data))
    small.unlink()
    (root / "bad.json").write_text('{"not": "intrinsics"}')
    depth = np.full((48, 64), 1.2, dtype=np.float32)  # depth images (metres) and pinhole intrinsics
    np.save(root / "depth.npy", depth)
    np.save(root / "depth_3d.npy", np.stack([depth, depth]))
    np.save(root / "depth_nan.npy", np.where(np.eye(48, 64) > 0, np.nan, depth))
    np.save(root / "depth_negative.npy", -depth)
    np.save(root / "depth_ints.npy", (1000 * depth).astype(np.uint16))
    np.save(root / "depth_objects.npy", np.array([[{"a": 1}]], dtype=object), allow_pickle=True)
    (root / "depth_truncated.npy").write_bytes((root / "depth.npy").read_bytes()[:500])
    (root / "k.json").write_text('{"fx": 32, "fy": 32, "cx": 31.5, "cy": 23.5, "width": 64, "height": 48}')
    (root / "k_other.json").write_text('{"fx": 320, "fy": 320, "cx": 319.5, "cy": 239.5, "width": 640, "height": 480}')
    (root / "evil.pkl").write_bytes(_evil_pickle())
    (root / "binary.yaml").write_bytes(bytes(range(256)) * 4)
    (root / "list.yaml").write_text("- 1\n- 2\n")
    (root / "empty.pt").write_bytes(b"")
    (root / "records").mkdir()
    write_plan(_panda_plan(), root / "plan.npz")
    write_plan(_panda_plan(q_offset=np.nan), root / "nan_plan.npz")
    write_plan(_panda_plan(q_offset=100.0), root / "far_plan.npz")
    write_plan(_panda_plan(t=np.arange(50)[::-1] * 0.01), root / "backwards_plan.npz")
    plan = _panda_plan()
    arrays = {name: np.asarray(getattr(plan, name)) for name in plan.__dataclass_fields__ if name != "header"}
    np.savez(root / "list_header_plan.npz", header=np.array(json.dumps([1, 2, 3])), **arrays)
    ds = root / "ds" / "meta"
    ds.mkdir(parents=True)
    (ds / "info.json").write_text(json.dumps({"codebase_version": "v3.0", "fps": 0, "total_episodes": 1,
                                              "features": {}}))
    (ds / "egoman_export.json").write_text(json.dumps({"format": 1, "settings": {"task": "open-drawer"},
                                                       "attempts": [], "fps": 20, "repo_id": "egoman/x"}))
    bad = root / "bad_journal" / "meta"
    bad.mkdir(parents=True)
    (bad / "info.json").write_text(json.dumps({"codebase_version": "v3.0", "fps": 20, "total_episodes": 1,
                                               "features": {}}))
    (bad / "egoman_export.json").write_text(json.dumps({"format": 1, "settings": [1, 2], "attempts": "many"}))
    return root


def _snapshot(folder: Path) -> dict[str, str]:
    """Every path under `folder` with its content hash (folders: '/')."""
    out = {}
    for path in sorted(folder.rglob("*")):
        rel = str(path.relative_to(folder))
        out[rel] = "/" if path.is_dir() else hashlib.sha256(path.read_bytes()).hexdigest()
    return out


RUNNER = Path(__file__).with_name("run_cases.py")


def _run_cases(cases: list[dict]) -> list[dict]:
    """Each case in its own process, forked from one that imported the commands (run_cases.py)."""
    run = subprocess.run([sys.executable, str(RUNNER)], input=json.dumps(cases), capture_output=True, text=True,
                         timeout=CASE_TIMEOUT_S * len(cases) + 120)
    assert run.returncode == 0, run.stderr[-3000:]
    return json.loads(run.stdout)


def test_every_bad_invocation_is_refused_in_one_line(fixture_folder, tmp_path):
    before = _snapshot(fixture_folder)
    cases = []
    for i, argv in enumerate(CASES):
        folder = tmp_path / f"case{i}"
        shutil.copytree(fixture_folder, folder, symlinks=True)
        cases.append({"argv": argv, "cwd": str(folder), "err": str(tmp_path / f"case{i}.err")})
    results = _run_cases(cases)
    failures = []
    for argv, case, result in zip(CASES, cases, results):
        err = Path(case["err"]).read_text()
        lines = err.strip().splitlines()
        changed = sorted(set(_snapshot(Path(case["cwd"])).items()) ^ set(before.items()))
        if result["code"] != 2 or len(lines) != 1 or "Traceback" in err or changed:
            failures.append(f"{' '.join(argv) or '(no arguments)'}: exit {result['code']}, {len(lines)} stderr "
                            f"line(s) {lines[-3:]}, changed {[c[0] for c in changed][:4]}")
    seconds = [r["seconds"] for r in results]
    per_command = Counter(argv[0] if argv and argv[0] != "no-such-command" else "(none)" for argv in CASES)
    print(f"\n{len(CASES)} bad invocations ({', '.join(f'{k} {v}' for k, v in per_command.items())}): "
          f"{len(failures)} not refused cleanly; slowest {max(seconds):.1f} s, median {np.median(seconds):.2f} s")
    assert len(CASES) >= 80
    assert not failures, "\n".join(failures)


@pytest.mark.parametrize("argv", [["retarget", "--rate", "nan"], ["export", "--task", "open-drawer", "--episodes",
                                                                   "0", "--out", "new"], []])
def test_the_entry_point_refuses_in_one_line(argv, tmp_path):
    entry = Path(sys.executable).with_name("egoman-robot")
    run = subprocess.run([str(entry), *argv], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr
    assert list(tmp_path.iterdir()) == []
