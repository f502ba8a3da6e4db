"""Records -> training tensors, as the official joint-finetune loader builds them."""

import numpy as np
import pytest
import torch

from egoman_robot.egoman.format import MISSING
from egoman_robot.predictor.layouts import fm_to_positions_rotations


def test_shapes_and_image_sharing(encoded, train_records):
    n = len(train_records)
    assert len(encoded) == n >= 200
    b = encoded.batch(range(5))
    assert b["image"].shape == (5, 3, 32, 32) and 0.0 <= float(b["image"].min()) and float(b["image"].max()) <= 1.0
    assert b["past"].shape == (5, 5, 18) and b["target_waypoints"].shape == (5, 3, 23)
    assert b["future"].shape == (5, 50, 18) and b["future_valid"].dtype == torch.bool
    assert len(encoded.images) == len({r.image for r in train_records}) < n  # one tensor per scene image


def test_waypoint_rows_follow_the_official_masking(encoded, train_records):
    rows = encoded.tensors["target_waypoints"].numpy()
    for i, rec in enumerate(train_records[:40]):
        r = rows[i]
        assert r[0, 0] == MISSING  # START time is never supervised
        assert r[1, 0] == pytest.approx(rec.waypoints["contact"].tau) and r[2, 0] == pytest.approx(rec.waypoints["end"].tau)
        acting = ("left", "right").index(rec.acting_hands[0])
        idle = 1 - acting
        for stage in (1, 2):
            wp = rec.waypoints[("start", "contact", "end")[stage]]
            assert np.allclose(r[stage, 1 + 3 * acting: 4 + 3 * acting], wp.pos_cam[acting], atol=1e-6)
            assert np.all(r[stage, 1 + 3 * idle: 4 + 3 * idle] == MISSING)  # idle hand: unsupervised
            assert np.all(r[stage, 11 + 6 * idle: 17 + 6 * idle] == MISSING)
        assert np.allclose(r[0, 1:7].reshape(2, 3), rec.waypoints["start"].pos_cam, atol=1e-6)  # START: both hands


def test_future_round_trips_and_is_padded_after_end(encoded, train_records):
    fut, valid = encoded.tensors["future"], encoded.tensors["future_valid"]
    for i, rec in enumerate(train_records[:20]):
        L = rec.num_future_steps
        assert int(valid[i].sum()) == L and bool(valid[i, :L].all())
        pos, rot = fm_to_positions_rotations(fut[i])
        assert np.allclose(pos[:L], rec.future_pos, atol=1e-5)
        assert np.allclose(rot[:L], rec.future_rot, atol=1e-4)
        steps = encoded.tensors["waypoint_steps"][i].tolist()
        assert steps == [0, rec.waypoints["contact"].step, L - 1]


def test_text_targets_are_unit_vectors_that_tell_actions_apart(encoded):
    act = encoded.tensors["target_act"]
    assert torch.allclose(act.norm(dim=-1), torch.ones(len(act)), atol=1e-4)
    actions = encoded.strings["action"]
    a, b = actions.index(next(x for x in actions if "cabinet" in x)), actions.index(next(x for x in actions if "fridge" in x))
    same = [i for i, x in enumerate(actions) if x == actions[a]]
    assert torch.allclose(act[same[0]], act[same[-1]])
    assert float(act[a] @ act[b]) < 0.95
