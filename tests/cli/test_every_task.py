"""Every task through every command a user runs on it: `retarget --task` (plan only), `rollout`
of that plan, and `export --episodes 1` (scene -> scripted demonstration -> plan -> rollout ->
LeRobot dataset), so a path that breaks for one simulator or robot is caught here. Sized for CI:
one demonstrated sample, no cameras in the export."""

from __future__ import annotations

import json

import pytest

from egoman_robot.cli.main import main
from egoman_robot.plan.plan_file import read_plan
from egoman_robot.sim.registry import TASKS


@pytest.mark.parametrize("task", list(TASKS))
def test_retarget_rollout_and_export(task, tmp_path, capsys):
    plan = tmp_path / "plan"
    assert main(["retarget", "--task", task, "--source", "scripted", "--samples", "1", "--sample", "first",
                 "--seed", "1", "--no-rollout", "--out", str(plan)]) == 0
    made = read_plan(plan.with_suffix(".npz"))
    assert made.header["task"] == {"name": task, "seed": 1} and len(made.t) > 10
    code = main(["rollout", "--task", task, "--plan", str(plan.with_suffix(".npz"))])
    out = capsys.readouterr().out
    assert code in (0, 1) and f"task {task} seed 1:" in out  # executed and judged (success is not the point here)
    data = tmp_path / "data"
    assert main(["export", "--task", task, "--episodes", "1", "--out", str(data), "--workers", "0", "--source",
                 "scripted", "--mode", "anchored", "--samples", "1", "--cameras", "none", "--max-attempts", "4"]) == 0
    info = json.loads((data / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 1 and info["total_frames"] > 10
    assert "observation.environment_state" in info["features"]
