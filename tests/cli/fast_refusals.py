"""Argument errors the CLI must refuse before any heavy library loads, and a runner that reports
for one case its exit code, stderr, wall time, peak memory and the heavy modules it imported.

Shared by tests/cli/test_fast_refusals.py (which modules) and
sim_eval/benchmarks/bench_cli.py (how fast, against importing the job first).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

HEAVY = ("torch", "mujoco", "lerobot", "ray", "mink", "toppra", "ruckig", "robosuite", "pinocchio", "rerun",
         "scipy", "gymnasium", "matplotlib", "datasets", "av", "cv2")

_DRIVER = """
import json, resource, sys
from egoman_robot.cli.main import main
try:
    code = main(sys.argv[2:])
except SystemExit as exc:
    code = exc.code if isinstance(exc.code, int) else 1
heavy = sorted(m for m in json.loads(sys.argv[1]) if m in sys.modules)
peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
sys.__stdout__.write("\\n" + json.dumps({"code": code, "heavy": heavy, "peak_mb": peak_kb / 1024}) + "\\n")
"""
_IMPORT_ONLY = """
import importlib, json, resource, sys
importlib.import_module(sys.argv[1])
print(json.dumps({"peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def make_inputs(folder: Path) -> None:
    """The files and folders the cases name: a dataset, an existing export, a plan."""
    (folder / "dataset").mkdir(exist_ok=True)
    (folder / "export").mkdir(exist_ok=True)
    (folder / "plan.npz").write_bytes(b"")


def cases(folder: Path) -> dict[str, list[str]]:
    """name -> argv; each is an argument error except `--help`. `folder` holds make_inputs' files."""
    dataset, existing, plan = folder / "dataset", folder / "export", folder / "plan.npz"
    return {
        "no sub-command": [],
        "--help": ["--help"],
        "retarget: unknown option": ["retarget", "--bogus"],
        "retarget: --samples 0": ["retarget", "--samples", "0"],
        "retarget: unknown task": ["retarget", "--task", "nope"],
        "retarget: snap without a scene": ["retarget", "--mode", "snap", "--prediction", str(plan)],
        "retarget: --anchor not X,Y,Z": ["retarget", "--intent", "open drawer", "--source", "scripted",
                                         "--mode", "anchored", "--anchor", "1,2"],
        "retarget: --video not .mp4": ["retarget", "--task", "open-drawer", "--video", str(folder / "v.avi")],
        "predict: no input": ["predict", "--intent", "open drawer"],
        "predict: --out not .pkl": ["predict", "--intent", "open drawer", "--task", "open-drawer",
                                    "--out", str(folder / "p.txt")],
        "export: --episodes 0": ["export", "--task", "open-drawer", "--episodes", "0", "--out", str(folder / "new")],
        "export: --target-noise too large": ["export", "--task", "open-drawer", "--episodes", "1", "--target-noise", "0.5",
                                             "--out", str(folder / "new")],
        "export: --out exists": ["export", "--task", "open-drawer", "--episodes", "1", "--out", str(existing)],
        "export: 0 workers and a cluster": ["export", "--task", "open-drawer", "--episodes", "1", "--workers", "0",
                                            "--ray-address", "auto", "--out", str(folder / "new")],
        "export: unknown camera": ["export", "--task", "open-drawer", "--episodes", "1", "--cameras", "top",
                                   "--out", str(folder / "new")],
        "rollout: --video not .mp4": ["rollout", "--task", "open-drawer", "--plan", str(plan),
                                      "--video", str(folder / "v.avi")],
        "rollout: bad --video-size": ["rollout", "--task", "open-drawer", "--plan", str(plan), "--video-size", "9x9"],
        "train: --steps reason=0": ["train", "--records", str(folder), "--out", str(folder / "run"),
                                    "--steps", "reason=0"],
        "dataset-info: previews inside": ["dataset-info", str(dataset), "--previews", str(dataset / "previews")],
        "robots: unknown option": ["robots", "--bogus"],
        "tasks: unknown option": ["tasks", "--bogus"],
    }


@dataclass(frozen=True)
class Outcome:
    code: int
    stderr: str
    heavy: tuple[str, ...]  # the HEAVY modules the process had imported when it answered
    seconds: float  # wall time of the whole process
    peak_mb: float  # its peak resident memory


def _measured(command: list[str], cwd: Path) -> tuple[dict, str, float]:
    """The report the child writes as its last stdout line, its stderr, and its wall time."""
    start = time.perf_counter()
    proc = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONWARNINGS": "ignore"})
    seconds = time.perf_counter() - start
    return json.loads(proc.stdout.rstrip().splitlines()[-1]), proc.stderr, seconds


def run_case(argv: list[str], cwd: Path) -> Outcome:
    report, err, seconds = _measured([sys.executable, "-c", _DRIVER, json.dumps(HEAVY), *argv], cwd)
    return Outcome(report["code"], err, tuple(report["heavy"]), seconds, report["peak_mb"])


def import_cost(module: str, cwd: Path) -> tuple[float, float]:
    """(seconds, peak MB) of a process that only imports `module`."""
    report, _, seconds = _measured([sys.executable, "-c", _IMPORT_ONLY, module], cwd)
    return seconds, report["peak_mb"]
