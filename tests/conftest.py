"""Shared fixtures."""

import contextlib
import importlib.util
import io
from pathlib import Path

import pytest
import torch

# The official EgoMAN examples (CC-BY-NC) live beside the repo, never inside it.
EGOMAN_EXAMPLES_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "egoman_examples"


@pytest.fixture(scope="session")
def egoman_examples_dir() -> Path:
    if not EGOMAN_EXAMPLES_DIR.is_dir():
        pytest.skip(f"official EgoMAN example files not found at {EGOMAN_EXAMPLES_DIR}")
    return EGOMAN_EXAMPLES_DIR


# ---- training records, made once per session from two simulated tasks (one right-, one left-handed)


SCRIPT = Path(__file__).resolve().parents[1] / "sim_eval" / "make_training_records.py"
TASKS = ("open-cabinet", "open-fridge")
SEEDS = 10  # 6 train, 2 val, 2 test scenes per task
K = 17  # records per scene: 204 train records in all ("a few hundred")


@pytest.fixture(scope="session", autouse=True)
def one_thread():
    torch.set_num_threads(1)  # 2-thread torch on 2 shared cores is many times slower


@pytest.fixture(scope="session")
def records_dir(tmp_path_factory) -> Path:
    spec = importlib.util.spec_from_file_location("make_training_records", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path_factory.mktemp("predictor_records")
    with contextlib.redirect_stdout(io.StringIO()):
        module.make_records(list(TASKS), list(range(SEEDS)), K, 64, out, log=lambda *a, **k: None)
    return out


@pytest.fixture(scope="session")
def train_records(records_dir):
    from egoman_robot.egoman.records import read_records

    return read_records(records_dir / "records_train.pkl", image_root=records_dir, split="train")


@pytest.fixture(scope="session")
def encoded(train_records):
    from egoman_robot.predictor.dataset import encode_records

    return encode_records(train_records, 32)


# ---- an anchored scripted plan in the cabinet scene, for rollouts


CABINET_SEED = 3


@pytest.fixture(scope="session")
def cabinet():
    """(the open-cabinet task, an anchored scripted plan of scene CABINET_SEED, its joint limits)."""
    from egoman_robot.compose.episodes import EpisodeConfig, plan_for_task
    from egoman_robot.robots.registry import load_robot
    from egoman_robot.sim.registry import make_task
    from egoman_robot.timing.limits import JointLimits

    task = make_task("open-cabinet")
    _, ranked = plan_for_task(task, CABINET_SEED, EpisodeConfig(mode="anchored", samples=3))
    yield task, ranked[0].plan, JointLimits.from_spec(load_robot(task.info.robot))
    task.close()
