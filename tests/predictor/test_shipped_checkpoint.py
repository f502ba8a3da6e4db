"""The shipped checkpoint (assets/checkpoints/egoman_small.pt) on scenes it never saw: it loads
through the weights-only reader and predicts better than holding the last pose."""

import contextlib
import importlib.util
import io
from pathlib import Path

import numpy as np
import pytest
import torch

from egoman_robot.egoman.records import read_records
from egoman_robot.predictor.dataset import encode_records
from egoman_robot.predictor.layouts import fm_to_positions_rotations
from egoman_robot.predictor.metrics import summarize, trajectory_metrics
from egoman_robot.predictor.predict import ASSET_CHECKPOINT, Predictor

SEEDS = [1000, 1005, 1010]  # test-split seeds (seed % 5 == 0) far beyond the training seeds


@pytest.fixture(scope="module")
def predictor():
    return Predictor.load()


@pytest.fixture(scope="module")
def unseen(tmp_path_factory):
    script = Path(__file__).resolve().parents[2] / "sim_eval" / "make_training_records.py"  # the training data's generator
    spec = importlib.util.spec_from_file_location("make_training_records", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path_factory.mktemp("unseen")
    with contextlib.redirect_stdout(io.StringIO()):
        module.make_records(["open-drawer", "pick-bottle"], SEEDS, 3, 224, out, log=lambda *a, **k: None)
    return read_records(out / "records_test.pkl", image_root=out, split="test")


@pytest.fixture(scope="module")
def unseen_batch(predictor, unseen):
    return encode_records(unseen, predictor.image_size, predictor.text).batch(range(len(unseen)))


def test_the_checkpoint_is_small_and_complete(predictor):
    assert ASSET_CHECKPOINT.stat().st_size < 10e6
    info = predictor.model.training_info
    assert (info["data"]["train_records"] >= 1000
            and set(info["train_config"]["stages"]) >= {"reason", "motion", "joint", "fm-base"})


def test_full_model_beats_fm_base_and_static_on_unseen_scenes(predictor, unseen, unseen_batch):
    batch = unseen_batch
    ade = {}
    for variant in ("static", "fm-base", "full"):
        _, futures = predictor.model.trajectories(batch, variant, samples=5, steps=30,
                                                  generator=torch.Generator().manual_seed(0))
        pos, rot = fm_to_positions_rotations(futures)
        results = [trajectory_metrics(pos[i], rot[i], r.future_pos, r.future_rot) for i, r in enumerate(unseen)]
        ade[variant] = summarize(results, (5,))[5]["ADE"]
    assert ade["full"] < ade["fm-base"] < ade["static"], ade
    assert ade["full"] < 0.06, ade


def test_contact_waypoint_lands_near_the_handle(predictor, unseen, unseen_batch):
    tokens, _ = predictor.model.reasoning(unseen_batch)
    errors = []
    for i, rec in enumerate(unseen):
        hand = ("left", "right").index(rec.acting_hands[0])
        predicted = tokens.waypoints[i, 1, 1 + 3 * hand: 4 + 3 * hand].detach().numpy()
        errors.append(np.linalg.norm(predicted - rec.waypoints["contact"].pos_cam[hand]))
    assert np.median(errors) < 0.05, errors
