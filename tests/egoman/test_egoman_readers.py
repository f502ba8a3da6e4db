"""Reader/writer behaviour on synthetic records (no official files needed)."""

import json
import pickle

import numpy as np
import pytest

from egoman_robot.egoman.format import tau_to_step
from egoman_robot.egoman.intent_text import acting_hands_from_text
from egoman_robot.egoman.readers import (
    read_past_motion,
    read_predictions,
    write_predictions,
)
from egoman_robot.egoman.safe_pickle import safe_load_pickle
from egoman_robot.errors import EgomanError


def dump(obj, path):
    path.write_bytes(pickle.dumps(obj, protocol=4))
    return path


def test_reads_synthetic_record(tmp_path, synthetic):
    record, truth = synthetic
    (pred,) = read_predictions(dump([record], tmp_path / "p.pkl"))
    assert pred.intent == "pour water with right hand"
    assert pred.acting_hands == ("right",)
    assert (pred.contact_step, pred.end_step) == (9, 22)  # round(45*0.2), round(45*0.5)
    wps = pred.waypoints
    assert (wps["start"].step, wps["start"].time_s) == (0, 0.0)  # START's tau -0.17 is ignored
    assert (wps["contact"].time_s, wps["end"].time_s) == (0.9, 2.2)
    traj = pred.trajectory
    assert traj.pos_cam.shape == (4, 23, 2, 3) and traj.rot_cam.shape == (4, 23, 2, 3, 3)
    np.testing.assert_allclose(traj.times_s, np.arange(23) / 10)
    # The motion-expert layout [L_xyz, L_6d, R_xyz, R_6d], Gram-Schmidt'ed back to the true rotation.
    np.testing.assert_allclose(traj.pos_cam, truth["traj_p"][:, :23], atol=1e-6)
    np.testing.assert_allclose(traj.rot_cam, truth["traj_R"][:, :23], atol=1e-6)
    # The waypoint layout [tau, L_xyz, R_xyz, L_6d, R_6d].
    for i, stage in enumerate(["start", "contact", "end"]):
        np.testing.assert_allclose(wps[stage].pos_cam, truth["wp_p"][i], atol=1e-15)
        np.testing.assert_allclose(wps[stage].rot_cam, truth["wp_R"][i], atol=1e-12)
    # The reasoning layout [L_xyz, R_xyz, L_6d, R_6d].
    np.testing.assert_allclose(pred.past_motion.pos_cam, truth["past_p"], atol=1e-15)
    np.testing.assert_allclose(pred.past_motion.rot_cam, truth["past_R"], atol=1e-12)
    np.testing.assert_allclose(pred.past_motion.times_s, [-0.5, -0.4, -0.3, -0.2, -0.1])
    assert pred.action_embedding.shape == (768,)
    assert pred.source == f"{tmp_path / 'p.pkl'}#0"
    assert pred.meta["question"] == record["question"]
    assert pred.image_path is None and pred.intrinsics is None  # no sibling files here


def test_single_dict_is_accepted(tmp_path, synthetic):
    record, _ = synthetic
    assert len(read_predictions(dump(record, tmp_path / "p.pkl"))) == 1


def test_end_is_capped_at_step_43_and_contact_at_end(tmp_path, synthetic):
    record, _ = synthetic
    record["pred_end"][0] = 1.3  # -> clip to 1 -> step 45, beyond the trusted 43
    record["pred_contact"][0] = 1.0
    (pred,) = read_predictions(dump([record], tmp_path / "p.pkl"))
    assert pred.end_step == 43 and pred.contact_step == 43
    assert pred.trajectory.num_steps == 44
    record["pred_end"][0], record["pred_contact"][0] = 0.1, 0.3  # contact after end
    (pred,) = read_predictions(dump([record], tmp_path / "p.pkl"))
    assert (pred.contact_step, pred.end_step) == (4, 4)


def test_zero_past_motion_and_embedding_mean_absent(tmp_path, synthetic):
    record, _ = synthetic
    record["pre_wrist_pose"] = np.zeros((5, 18))
    record["pred_act_emb"] = [0.0] * 768
    (pred,) = read_predictions(dump([record], tmp_path / "p.pkl"))
    assert pred.past_motion is None and pred.action_embedding is None


def test_huge_but_finite_garbage_tail_is_accepted(tmp_path, synthetic):
    record, _ = synthetic
    record["ori_pred_wrist_pose"][:, 44:] = 3e4
    record["ori_pred_wrist_pose"][:, 45:, 3:9] = 0.0  # even a degenerate 6D there is never used
    (pred,) = read_predictions(dump([record], tmp_path / "p.pkl"))
    assert np.abs(pred.trajectory.pos_cam).max() < 2


def put(field, index, value):
    def mutate(record):
        record[field][index] = value

    return mutate


def replace(field, make):
    def mutate(record):
        record[field] = make(record[field])

    return mutate


TRAJ = "ori_pred_wrist_pose"


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (put(TRAJ, (1, 5, 2), np.nan), f"'{TRAJ}' contains NaN"),
        (put(TRAJ, (0, 48, 0), np.inf), f"'{TRAJ}' contains NaN or inf"),  # even in the unused tail
        (put("pred_contact", 3, float("nan")), "'pred_contact' contains NaN"),
        (put("pred_act_emb", 0, float("inf")), "'pred_act_emb' contains NaN"),
        (replace(TRAJ, lambda a: a[..., :17]), r"shape \(4, 50, 17\), expected \(K, 50, 18\)"),
        (replace(TRAJ, lambda a: a[:0]), r"shape \(0, 50, 18\)"),
        (replace("pred_end", lambda v: v[:18]), r"'pred_end' has shape \(18,\), expected \(19\)"),
        (replace("pre_wrist_pose", lambda a: a[:4]), "'pre_wrist_pose' has shape"),
        (replace("pred_start", lambda v: ["a"] * 19), "'pred_start' must be numeric"),
        (replace("pred_start", lambda v: [[1.0], [1.0, 2.0]]), "'pred_start' is not a rectangular array"),
        (replace("intention", lambda v: 3), "'intention' must be a string"),
        (put(TRAJ, (2, 7, slice(12, 18)), 0.0), f"'{TRAJ}' has a degenerate 6D"),
        (put("pred_end", slice(7, 13), [0.0] * 6), "'pred_end' has a degenerate 6D"),
    ],
)
def test_bad_fields_are_refused(tmp_path, synthetic, mutate, message):
    record, _ = synthetic
    good = {k: (v.copy() if isinstance(v, (np.ndarray, list)) else v) for k, v in record.items()}
    mutate(record)
    path = dump([good, record], tmp_path / "bad.pkl")
    with pytest.raises(EgomanError, match=message) as err:
        read_predictions(path)
    assert str(err.value).startswith(f"{path} record 1: field ")  # names file, index and field
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    "field",
    ["intention", "image", "pre_wrist_pose", "pred_start", "pred_contact", "pred_end", "pred_act_emb", TRAJ],
)
def test_missing_field_is_refused(tmp_path, synthetic, field):
    record, _ = synthetic
    del record[field]
    with pytest.raises(EgomanError, match=f"record 0: field '{field}' is missing"):
        read_predictions(dump([record], tmp_path / "p.pkl"))


@pytest.mark.parametrize(
    ("content", "message"),
    [([], "contains no predictions"), ([1.0], "record 0: expected a dict"), ("text", "expected a list")],
)
def test_bad_containers_are_refused(tmp_path, content, message):
    with pytest.raises(EgomanError, match=message):
        read_predictions(dump(content, tmp_path / "p.pkl"))


def test_truncated_prediction_file_is_refused(tmp_path, synthetic):
    record, _ = synthetic
    blob = pickle.dumps([record], protocol=4)
    path = tmp_path / "cut.pkl"
    path.write_bytes(blob[: len(blob) - 100])
    with pytest.raises(EgomanError, match="cannot read"):
        read_predictions(path)


@pytest.mark.parametrize(
    ("text", "hands"),
    [
        ("close the laptop with right hand", ("right",)),
        ("open refrigerator with left hand", ("left",)),
        ("lift the box with both hands", ("left", "right")),
        ("lift the box with both hand", ("left", "right")),
        ("pass the cup from left hand to right hand", ("left", "right")),
        ("Pour with LEFT HAND", ("left",)),
        ("pick up the bottle", None),
        ("grab the left handle", None),
    ],
)
def test_acting_hands_from_text(text, hands):
    assert acting_hands_from_text(text) == hands


def test_no_hand_in_intent_gives_empty_acting_hands(tmp_path, synthetic):
    record, _ = synthetic
    record["intention"] = "pour water"
    (pred,) = read_predictions(dump([record], tmp_path / "p.pkl"))
    assert pred.acting_hands == ()


@pytest.mark.parametrize(
    ("tau", "step"), [(-0.2, 0), (0.0, 0), (0.366, 16), (0.241, 11), (0.5, 22), (1.0, 45), (7.0, 45)]
)
def test_tau_to_step(tau, step):
    assert tau_to_step(tau) == step


def test_siblings_are_found_and_npy_past_motion_wins(tmp_path, synthetic):
    record, truth = synthetic
    record["image"] = "some/dir/pour_water.jpg"  # only the name counts: siblings of the pickle
    (tmp_path / "pour_water.jpg").write_bytes(b"\xff\xd8")
    intrinsics = [[600.0, 700.0, 705.0] + [0.0] * 12, [1408, 1408]]
    (tmp_path / "pour_water+cam_intri.json").write_text(json.dumps(intrinsics))
    quats = np.tile([0.0, 0.0, 0.0, 1.0], (5, 2, 1))
    np.save(tmp_path / "pour_water+past_motion.npy", np.concatenate([truth["past_p"] + 1.0, quats], axis=-1))
    (pred,) = read_predictions(dump([record], tmp_path / "p.pkl"))
    assert pred.image_path == tmp_path / "pour_water.jpg"
    assert pred.intrinsics.f == 600.0 and pred.intrinsics.cv == 705.0
    np.testing.assert_allclose(pred.past_motion.pos_cam, truth["past_p"] + 1.0)
    np.testing.assert_allclose(pred.past_motion.rot_cam, np.broadcast_to(np.eye(3), (5, 2, 3, 3)))


def test_write_round_trip(tmp_path, synthetic):
    record, _ = synthetic
    original = read_predictions(dump([record, record], tmp_path / "p.pkl"))
    out = tmp_path / "written.pkl"
    write_predictions(original, out)
    raw = safe_load_pickle(out)[0]  # also proves it holds only numpy arrays and builtins
    traj = raw[TRAJ]
    assert traj.dtype == np.float32 and traj.shape == (4, 50, 18)
    np.testing.assert_array_equal(traj[:, 23:], np.repeat(traj[:, 22:23], 27, axis=1))  # tail = last step
    assert raw["wrist_pose"].shape == (3, 23) and (raw["wrist_pose"] == -1000).all()
    assert raw["pre_wrist_pose"].shape == (5, 18)
    assert len(raw["pred_end"]) == 19 and all(type(x) is float for x in raw["pred_end"])
    again = read_predictions(out)
    assert len(again) == 2
    for a, b in zip(original, again):
        assert (a.intent, a.acting_hands, a.meta) == (b.intent, b.acting_hands, b.meta)
        assert (a.contact_step, a.end_step) == (b.contact_step, b.end_step)
        np.testing.assert_allclose(b.trajectory.pos_cam, a.trajectory.pos_cam, atol=1e-7)
        np.testing.assert_allclose(b.trajectory.rot_cam, a.trajectory.rot_cam, atol=1e-6)
        for stage in ("start", "contact", "end"):
            np.testing.assert_allclose(b.waypoints[stage].pos_cam, a.waypoints[stage].pos_cam, atol=1e-15)
            np.testing.assert_allclose(b.waypoints[stage].rot_cam, a.waypoints[stage].rot_cam, atol=1e-12)
        np.testing.assert_allclose(b.past_motion.rot_cam, a.past_motion.rot_cam, atol=1e-12)
        np.testing.assert_allclose(b.action_embedding, a.action_embedding)


def test_write_without_past_motion_or_predictions(tmp_path, synthetic):
    record, _ = synthetic
    record["pre_wrist_pose"] = np.zeros((5, 18))
    del record["question"]
    (pred,) = read_predictions(dump([record], tmp_path / "p.pkl"))
    write_predictions([pred], tmp_path / "w.pkl")
    raw = safe_load_pickle(tmp_path / "w.pkl")[0]
    assert raw["question"] == "Where will the hands move to pour water with right hand?<HOI_QUERY>"
    assert not raw["pre_wrist_pose"].any()
    with pytest.raises(EgomanError, match="no predictions"):
        write_predictions([], tmp_path / "none.pkl")


def _past_npy(tmp_path, array):
    path = tmp_path / "x+past_motion.npy"
    np.save(path, array)
    return path


def test_read_past_motion(tmp_path):
    rng = np.random.default_rng(1)
    q = rng.normal(size=(5, 2, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    arr = np.concatenate([rng.normal(size=(5, 2, 3)), q], axis=-1)
    pm = read_past_motion(_past_npy(tmp_path, arr))
    np.testing.assert_allclose(pm.times_s, [-0.5, -0.4, -0.3, -0.2, -0.1])
    np.testing.assert_array_equal(pm.pos_cam, arr[..., :3])
    # Scalar-last: rotating x by the quaternion must match the matrix.
    x, y, z, w = q[2, 1]
    expected_col0 = [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)]
    np.testing.assert_allclose(pm.rot_cam[2, 1][:, 0], expected_col0, atol=1e-12)


@pytest.mark.parametrize(
    ("array", "message"),
    [
        (np.zeros((5, 2, 6)), r"shape \(5, 2, 6\)"),
        (np.concatenate([np.zeros((5, 2, 3)), np.full((5, 2, 4), 0.6)], axis=-1), "unit norm"),
        (np.array([[np.nan] * 7] * 10).reshape(5, 2, 7), "NaN"),
        (np.array([None] * 70, dtype=object).reshape(5, 2, 7), "not a plain numpy array"),
    ],
)
def test_read_past_motion_rejects(tmp_path, array, message):
    with pytest.raises(EgomanError, match=message):
        read_past_motion(_past_npy(tmp_path, array))


def test_values_beyond_the_ceiling_are_refused_where_they_are_used(tmp_path, synthetic):
    record, _ = synthetic
    contact = list(record["pred_contact"])
    contact[2] = 1e300  # squared in a norm, it would overflow
    with pytest.raises(EgomanError, match=r"field 'pred_contact' has values beyond ±1e\+06"):
        read_predictions(dump([{**record, "pred_contact": contact}], tmp_path / "p.pkl"))
    record["ori_pred_wrist_pose"][:, 5, 0] = 1e30  # step 5 is before END
    with pytest.raises(EgomanError, match="'ori_pred_wrist_pose' has values beyond"):
        read_predictions(dump([record], tmp_path / "p.pkl"))


def test_an_image_name_no_file_system_can_hold_is_no_sibling(tmp_path, synthetic):
    record, _ = synthetic
    record["image"] = "x" * 5000 + ".jpg"  # too long for a file name: no sibling, not an OSError
    (pred,) = read_predictions(dump([record], tmp_path / "p.pkl"))
    assert pred.image_path is None and pred.intrinsics is None


def test_a_past_motion_header_claiming_gigabytes_is_refused_unread(tmp_path):
    path = _past_npy(tmp_path, np.zeros((5, 2, 7)))
    path.write_bytes(path.read_bytes().replace(b"'shape': (5, 2, 7)", b"'shape': (10000000000,)"))
    with pytest.raises(EgomanError, match=r"shape \(10000000000,\), expected \(5, 2, 7\)"):
        read_past_motion(path)
    path.write_bytes(b"\x80\x04N.")  # a pickle, not an npy: never unpickled
    with pytest.raises(EgomanError, match="not a plain numpy array"):
        read_past_motion(path)
