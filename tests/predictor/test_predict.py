"""Predictions from a model: official records, the reader's view of them, intent handling."""

import pickle

import numpy as np
import pytest
import torch

from egoman_robot.compose.scene_prediction import task_for_intent
from egoman_robot.egoman.readers import read_predictions
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.config import PredictorConfig, SmallBackboneConfig
from egoman_robot.predictor.model import EgomanModel
from egoman_robot.predictor.predict import Predictor, PredictorInput, with_hand
from egoman_robot.sim.registry import MUJOCO_TASKS

TINY = PredictorConfig(backbone=SmallBackboneConfig(image_size=32, channels=(16, 16), hidden_dim=32, layers=1),
                       head_hidden=32)


@pytest.fixture(scope="module")
def predictor():
    torch.manual_seed(0)
    return Predictor(EgomanModel(TINY), source="tiny")


def _query(train_records, i=0):
    rec = train_records[i]
    rgb = (np.random.default_rng(i).uniform(0, 255, (48, 64, 3))).astype(np.uint8)
    return PredictorInput(rgb, rec.intent, rec.past, image_name="scene.png")


def test_records_have_the_official_layout_and_read_back(predictor, train_records, tmp_path):
    q = _query(train_records)
    recs = predictor.records([q], samples=3, steps=4, seed=1)
    r = recs[0]
    assert np.asarray(r["ori_pred_wrist_pose"]).shape == (3, 50, 18)
    assert len(r["pred_start"]) == len(r["pred_contact"]) == len(r["pred_end"]) == 19
    assert len(r["pred_act_emb"]) == 384 and np.asarray(r["pre_wrist_pose"]).shape == (5, 18)
    path = tmp_path / "x_result.pkl"
    path.write_bytes(pickle.dumps(recs, protocol=4))  # as `egoman-robot predict` writes them
    pred = read_predictions(path)[0]
    end = pred.end_step
    assert pred.trajectory.num_samples == 3 and pred.trajectory.num_steps == end + 1
    assert end == min(round(45 * min(max(r["pred_end"][0], 0), 1)), 43)
    assert np.allclose(pred.trajectory.pos_cam[1, :, 1], np.asarray(r["ori_pred_wrist_pose"])[1, : end + 1, 9:12],
                       atol=1e-6)
    assert np.allclose(pred.past_motion.pos_cam, q.past.pos_cam, atol=1e-5)  # past kept through the 6D copy
    assert pred.acting_hands == train_records[0].acting_hands


def test_same_seed_same_samples(predictor, train_records):
    q = _query(train_records)
    a = predictor.predict([q], samples=2, steps=3, seed=5)[0]
    b = predictor.predict([q], samples=2, steps=3, seed=5)[0]
    c = predictor.predict([q], samples=2, steps=3, seed=6)[0]
    assert np.array_equal(a.trajectory.pos_cam, b.trajectory.pos_cam)
    assert not np.allclose(a.trajectory.pos_cam, c.trajectory.pos_cam)


def test_bad_requests_are_one_line_errors(predictor, train_records):
    with pytest.raises(EgomanError, match="variant"):
        predictor.records([_query(train_records)], variant="oracle")
    with pytest.raises(EgomanError, match="nothing to predict"):
        predictor.records([])
    with pytest.raises(EgomanError, match=r"\(H, W, 3\)"):
        predictor.records([PredictorInput(np.zeros((8, 8)), "open cabinet with right hand")])


def test_intents_name_their_hand_and_task():
    assert with_hand("open  cabinet", None) == "open cabinet with right hand"
    assert with_hand("open the fridge", "left") == "open the fridge with left hand"
    assert with_hand("open drawer with left hand", "right") == "open drawer with left hand"
    tasks = {k: v for k, v in MUJOCO_TASKS.items() if k != "kitchen"}
    assert task_for_intent("open cabinet", tasks) == "open-cabinet"
    assert task_for_intent("Open the fridge door", tasks) == "open-fridge"
    assert task_for_intent("pick up the bottle", tasks) == "pick-bottle"
    assert task_for_intent("close the laptop", tasks) == "close-laptop"
    with pytest.raises(EgomanError, match="no single built-in task"):
        task_for_intent("juggle three oranges", tasks)


def test_kitchen_observations_do_not_give_the_target_away():
    """In the kitchen the person waits at rest until t0: the past motion is the same for every
    target (up to noise), so only the intent can tell the predictor which object is meant."""
    from egoman_robot.compose.scene_prediction import scene_input
    from egoman_robot.sim.registry import make_task

    task = make_task("kitchen")
    try:
        pasts, images = [], []
        for target in task.targets:
            task.set_target(target)
            q = scene_input(task, 10, task.info.intents[0])
            pasts.append(q.past)
            images.append(q.image)
    finally:
        task.close()
    for p in pasts[1:]:
        assert np.abs(p.pos_cam - pasts[0].pos_cam).max() < 0.01
        angles = np.degrees(np.arccos(np.clip((np.einsum("fhij,fhij->fh", p.rot_cam, pasts[0].rot_cam) - 1) / 2, -1, 1)))
        assert angles.max() < 5.0
    assert all(np.array_equal(im, images[0]) for im in images)
