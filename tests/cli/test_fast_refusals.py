"""Every argument error, `--help` and a bare `egoman-robot` answer before torch, MuJoCo, lerobot,
Ray or any other heavy library is imported (how fast that is: sim_eval/benchmarks/bench_cli.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.cli.fast_refusals import cases, make_inputs, run_case


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("fast_refusals")
    make_inputs(folder)
    return folder


@pytest.mark.parametrize("name", list(cases(Path("."))))
def test_refused_before_heavy_imports(name, folder):
    outcome = run_case(cases(folder)[name], folder)
    assert outcome.heavy == (), f"{name}: imported {', '.join(outcome.heavy)} before answering"
    if name == "--help":
        assert outcome.code == 0
        return
    assert outcome.code == 2, (name, outcome.stderr)
    assert len(outcome.stderr.strip().splitlines()) == 1 and "Traceback" not in outcome.stderr, (name, outcome.stderr)


def test_a_command_that_runs_does_import_them(folder):
    """The check above can fail: `tasks` gets past its options and lists the tasks from the
    simulator registry, which imports MuJoCo."""
    outcome = run_case(["tasks"], folder)
    assert outcome.code == 0 and "mujoco" in outcome.heavy
