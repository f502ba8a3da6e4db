"""Training records in the official EgoMAN annotation layout (egoman-format.md §1.5)."""

import os
import pickle
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from egoman_robot.egoman.camera import Pinhole, upright_pixels
from egoman_robot.egoman.format import ANSWER, MISSING
from egoman_robot.egoman.intent_text import action_phrase
from egoman_robot.egoman.records import (
    FINETUNE_FIELDS,
    RecordWaypoint,
    TrainingRecord,
    read_records,
    record_from_official,
    record_to_official,
    write_records,
)
from egoman_robot.egoman.rotations import R_UPRIGHT_RAW
from egoman_robot.egoman.types import STAGES, PastMotion
from egoman_robot.errors import EgomanError

L, CONTACT = 23, 9  # future frames (steps 0..22) and the contact step
CAMERA = Pinhole.from_fovy(90.0, 64, 48)


def _raw(points_up: np.ndarray) -> np.ndarray:
    """Upright-frame points -> raw Aria frame (p_raw = Rz^T p_up)."""
    return np.asarray(points_up) @ R_UPRIGHT_RAW


def make_record(rng=None, behind_at_start: bool = False, **overrides) -> TrainingRecord:
    """A right-hand record: both wrists in front of the camera, the left one at rest."""
    rng = np.random.default_rng(3) if rng is None else rng
    T = 5 + L
    up = np.empty((T, 2, 3))
    up[:, 0] = [-0.25, 0.2, 0.6] + rng.normal(0, 0.005, (T, 3))  # left wrist, low left
    up[:, 1] = np.linspace([0.2, 0.25, 0.5], [0.05, -0.05, 0.8], T) + rng.normal(0, 0.003, (T, 3))
    if behind_at_start:
        up[5, 0] = [0.0, 0.1, -0.2]  # left wrist behind the image plane at START
    pos = _raw(up)
    rot = Rotation.random(T * 2, random_state=rng).as_matrix().reshape(T, 2, 3, 3)
    steps = {"start": 0, "contact": CONTACT, "end": L - 1}
    waypoints = {s: RecordWaypoint(s, k, pos[5 + k].copy(), upright_pixels(CAMERA, pos[5 + k])) for s, k in steps.items()}
    fields = dict(
        intent="open cabinet with right hand", acting_hands=("right",), image="images/open-cabinet_7.png",
        image_root=Path("/data/sim"), past=PastMotion(np.arange(-5, 0) / 10, pos[:5], rot[:5]),
        future_pos=pos[5:], future_rot=rot[5:], waypoints=waypoints,
        action=action_phrase("open cabinet with right hand", ("right",)), task="open-cabinet", seed=7, split="train",
        sample=1)
    fields.update(overrides)
    return TrainingRecord(**fields)


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    cos = (np.trace(np.swapaxes(Ra, -1, -2) @ Rb, axis1=-2, axis2=-1) - 1) / 2
    return np.arccos(np.clip(cos, -1, 1))


def test_every_official_field_has_its_type_shape_and_rounding():
    rec = make_record()
    d = record_to_official(rec)
    T = 5 + L
    for key in ("image", "video", "intention", "question", "answer"):
        assert isinstance(d[key], str), key
    assert isinstance(d["start_sec"], float) and isinstance(d["end_sec"], float)
    assert d["start_sec"] == 0.5 and d["end_sec"] == pytest.approx(0.5 + (L - 1) / 10)
    assert d["image"] == "images/open-cabinet_7.png"
    assert d["intention"] == "open cabinet"  # the loaders append " with right hand" themselves
    assert d["question"] == ("Given the past wrist motion: " + "<past_motion>" * 5
                             + ". Where will the hands move to open cabinet?<HOI_QUERY>")
    assert d["question"].count("<past_motion>") == 5 and d["question"].endswith("<HOI_QUERY>")
    assert d["intention"] in d["question"]  # the loader's str.replace needs it there
    assert d["answer"] == ANSWER == "<ACT><START><CONTACT><END>"
    assert d["field"] == ["act.phrase", "start.timelr", "contact.timelr", "end.timelr", "past_motion"]
    assert isinstance(d["field"], list)

    v = d["value"]
    assert isinstance(v, list) and len(v) == 5
    assert v[2] == "right hand open cabinet"
    for i, shape in ((0, (3, 11)), (1, (5, 6)), (3, (T, 6)), (4, (T, 8))):
        assert isinstance(v[i], np.ndarray) and v[i].dtype == np.float64 and v[i].shape == shape, i
    assert v[-2] is v[3] and v[-1] is v[4]
    np.testing.assert_array_equal(v[1], np.round(v[1], 3))  # past rounded to 1 mm
    np.testing.assert_array_equal(v[3], np.round(v[3], 3))
    np.testing.assert_array_equal(v[4], np.round(v[4], 4))
    np.testing.assert_array_equal(v[0][:, 1:7], np.round(v[0][:, 1:7], 3))
    np.testing.assert_array_equal(v[1], v[3][:5])  # past motion = the first 5 frames
    uv = v[0][:, 7:]
    assert np.all((uv == MISSING) | ((uv == np.round(uv)) & (uv >= 0)))  # integer pixels or -1000
    # Hands [left, right]: positions [L_xyz, R_xyz], quaternions [L xyzw, R xyzw].
    np.testing.assert_allclose(v[3].reshape(T, 2, 3), rec.full_positions(), atol=5e-4 + 1e-12)
    q = v[4].reshape(T, 2, 4)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=3e-4)
    assert np.all(q[0, :, 3] >= 0) and np.all(np.sum(q[1:] * q[:-1], axis=-1) > 0)  # no sign flips
    angle = rotation_angle(Rotation.from_quat(q.reshape(-1, 4)).as_matrix(), rec.full_rotations().reshape(-1, 3, 3))
    assert angle.max() < 1e-3
    assert d["dataset"] == "egoman-robot-sim"
    assert d["provenance"] == {"task": "open-cabinet", "seed": 7, "sample": 1, "split": "train", "end_cut": False}


def test_tau_is_seconds_over_4_5_and_end_is_the_last_future_index():
    rec = make_record()
    v = record_to_official(rec)["value"]
    tau = v[0][:, 0]
    assert tau[0] == 0.0  # START: tau 0
    assert tau[1] == round(CONTACT / 10 / 4.5, 3) and tau[2] == round((L - 1) / 10 / 4.5, 3)
    for stage, t in zip(STAGES, tau):
        assert t == pytest.approx(rec.waypoints[stage].time_s / 4.5, abs=5e-4)
    T = v[3].shape[0]
    assert round(45 * tau[2]) == L - 1 == T - 6  # END is the last future index
    assert round(45 * tau[1]) == CONTACT
    # What the joint-finetune loader computes (joint_finetune_dataset.py L568-575):
    np.testing.assert_array_equal(np.round(v[0][..., 0] * 4.5 * 10).astype(int), [0, CONTACT, L - 1])
    # START is index 5 of the full arrays (the image frame), CONTACT 5 + its step, END the last.
    np.testing.assert_allclose(v[0][0, 1:7], v[3][5], atol=1e-12)
    np.testing.assert_allclose(v[0][1, 1:7], v[3][5 + CONTACT], atol=1e-12)
    np.testing.assert_allclose(v[0][2, 1:7], v[3][-1], atol=1e-12)


def test_record_dict_record_round_trip_within_rounding(tmp_path):
    rec = make_record(end_cut=True)
    back = record_from_official(record_to_official(rec), "/data/sim")
    assert (back.intent, back.acting_hands, back.action) == (rec.intent, rec.acting_hands, rec.action)
    assert (back.task, back.seed, back.split, back.sample, back.end_cut) == ("open-cabinet", 7, "train", 1, True)
    assert back.image == rec.image and back.image_path == Path("/data/sim/images/open-cabinet_7.png")
    assert back.num_future_steps == L
    np.testing.assert_allclose(back.past.pos_cam, rec.past.pos_cam, atol=5e-4 + 1e-12)
    np.testing.assert_allclose(back.future_pos, rec.future_pos, atol=5e-4 + 1e-12)
    assert rotation_angle(back.future_rot, rec.future_rot).max() < 1e-3
    assert rotation_angle(back.past.rot_cam, rec.past.rot_cam).max() < 1e-3
    for stage in STAGES:
        a, b = back.waypoints[stage], rec.waypoints[stage]
        assert (a.step, a.time_s, a.uv) == (b.step, b.time_s, b.uv)
        np.testing.assert_allclose(a.pos_cam, b.pos_cam, atol=5e-4 + 1e-12)
    # The dict layout is a fixed point after the first rounding.
    d1 = record_to_official(back)
    d0 = record_to_official(rec)
    for i in (0, 1, 3):
        np.testing.assert_array_equal(d1["value"][i], d0["value"][i])
    np.testing.assert_allclose(d1["value"][4], d0["value"][4], atol=3e-4)
    # And through a file.
    path = tmp_path / "records_train.pkl"
    write_records([rec, make_record(np.random.default_rng(4), sample=2)], path)
    read = read_records(path, image_root="/data/sim")
    assert [r.sample for r in read] == [1, 2]
    np.testing.assert_allclose(read[0].future_pos, rec.future_pos, atol=5e-4 + 1e-12)
    assert read_records(path)[0].image_path == tmp_path / "images/open-cabinet_7.png"  # default root: its folder


def test_a_wrist_behind_the_camera_or_outside_the_image_gets_minus_1000():
    rec = make_record(behind_at_start=True)
    assert rec.waypoints["start"].uv[0] is None and rec.waypoints["start"].uv[1] is not None
    row = record_to_official(rec)["value"][0][0]
    assert list(row[7:9]) == [MISSING, MISSING] and np.all(row[9:11] >= 0)
    assert record_from_official(record_to_official(rec), "/x").waypoints["start"].uv[0] is None
    # Behind: z <= 0. Outside: in front but beyond the image border.
    assert upright_pixels(CAMERA, _raw(np.array([[0.0, 0.0, -1.0], [5.0, 0.0, 1.0], [0.0, 0.0, 1.0]]))) == (
        None, None, (32, 24))


def test_pinhole_is_the_upright_image_of_the_raw_frame():
    cam = Pinhole.from_fovy(90.0, 64, 48)
    assert cam.fx == cam.fy == pytest.approx(24.0) and (cam.cx, cam.cy) == (31.5, 23.5)
    (u, v), ok = cam.project_upright(np.array([0.1, 0.0, 1.0]))  # raw +x points down in the upright image
    assert ok and u == pytest.approx(31.5) and v == pytest.approx(23.5 + 2.4)
    (u, v), ok = cam.project_upright(np.array([0.0, 0.1, 1.0]))  # raw +y points left
    assert ok and u == pytest.approx(31.5 - 2.4) and v == pytest.approx(23.5)
    uv, ok = cam.project(np.array([[31.9 / 24, 0.0, 1.0], [32.1 / 24, 0.0, 1.0]]))  # last pixel column is 63
    assert list(ok) == [True, False] and round(uv[0, 0]) == 63


def test_a_real_dataset_record_reads_with_the_hand_from_its_phrase():
    d = record_to_official(make_record())
    for key in ("provenance", "dataset"):
        d.pop(key)
    d.update(dataset="egoexo", take_uid="abc", timestamp=12.0, intention="close the laptop",
             question="Given the past wrist motion: " + "<past_motion>" * 5
                      + ". Where will the hands move to close the laptop?<HOI_QUERY>",
             video="takes/abc/clip.mp4")
    d["value"][2] = "left hand close laptop"
    rec = record_from_official(d, "data/egoman_imgs", split="test")
    assert rec.intent == "close the laptop with left hand" and rec.acting_hands == ("left",)
    assert (rec.task, rec.seed, rec.split, rec.video) == ("egoexo", None, "test", "takes/abc/clip.mp4")
    out = record_to_official(rec)
    assert out["intention"] == "close the laptop" and out["take_uid"] == "abc" and out["dataset"] == "egoexo"
    assert "provenance" not in out
    d["value"][2] = "both hand lift box"
    assert record_from_official(d, ".").intent == "close the laptop with both hands"


def _bad(mutate):
    d = record_to_official(make_record())
    mutate(d)
    return d


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.pop("value"), r"'value' is missing"),
    (lambda d: d.pop("video"), r"'video' is missing"),
    (lambda d: d["value"][3].__setitem__((4, 2), np.nan), r"'value\[-2\]' contains NaN"),
    (lambda d: d["value"][0].__setitem__((1, 3), np.nan), r"'value\[0\]' contains NaN"),
    (lambda d: d["value"].__setitem__(0, d["value"][0][:, :10]), r"'value\[0\]' has shape \(3, 10\), expected \(3, 11\)"),
    (lambda d: d["value"].__setitem__(4, d["value"][4][:-1]), r"'value\[-1\]' has 27 frames but value\[-2\] has 28"),
    (lambda d: d["value"].pop(), r"'value' must be a list of 5"),
    (lambda d: d["value"][0].__setitem__((2, 0), 0.3), r"END tau 0.3 means step 14"),
    (lambda d: d["value"][4].__setitem__((6, slice(0, 4)), 0.0), r"unit norm"),
    (lambda d: d.__setitem__("field", ["contact.timelr"]), r"only finetune/test records"),
    (lambda d: d.__setitem__("intention", 3), r"'intention' must be a string"),
])
def test_malformed_records_are_refused_in_one_line(mutate, message):
    with pytest.raises(EgomanError, match=message) as err:
        record_from_official(_bad(mutate), "/x", where="f.pkl record 0")
    assert "\n" not in str(err.value) and str(err.value).startswith("f.pkl record 0: ")


def test_a_file_with_a_bad_record_names_it(tmp_path):
    path = tmp_path / "r.pkl"
    good = record_to_official(make_record())
    bad = _bad(lambda d: d.pop("value"))
    path.write_bytes(pickle.dumps([good, bad], protocol=4))
    with pytest.raises(EgomanError, match=r"r\.pkl record 1: key 'value' is missing"):
        read_records(path)
    path.write_bytes(pickle.dumps({"not": "a list"}, protocol=4))
    with pytest.raises(EgomanError, match="expected a list of annotation dicts"):
        read_records(path)


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def test_a_foreign_pickle_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "records_train.pkl"
    d = record_to_official(make_record())
    d["extra"] = _Payload(marker)
    path.write_bytes(pickle.dumps([d], protocol=4))
    with pytest.raises(EgomanError, match="refusing to load .*it asks for"):
        read_records(path)
    assert not marker.exists()
    path.write_bytes(pickle.dumps([make_record()], protocol=4))  # our own classes are foreign to it too
    with pytest.raises(EgomanError, match=r"refusing to load .*egoman_robot\.egoman\.records\.TrainingRecord"):
        read_records(path)


def test_written_files_hold_only_builtins_and_arrays_and_appear_atomically(tmp_path):
    path = tmp_path / "records_val.pkl"
    write_records([make_record()], path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["records_val.pkl"]  # no temporary left behind
    data = pickle.loads(path.read_bytes())
    assert isinstance(data, list) and isinstance(data[0], dict)
    assert {"image", "video", "start_sec", "end_sec", "intention", "question", "answer", "field", "value"} <= set(data[0])
    assert pickle.loads(path.read_bytes())[0]["field"] == list(FINETUNE_FIELDS)
    write_records([], tmp_path / "empty.pkl")
    assert read_records(tmp_path / "empty.pkl") == []
    with pytest.raises(EgomanError, match="cannot write"):
        write_records([make_record()], tmp_path / "missing_dir" / "r.pkl")


def test_inconsistent_records_cannot_be_built():
    rec = make_record()
    wps = dict(rec.waypoints)
    wps["end"] = RecordWaypoint("end", L - 2, rec.future_pos[L - 2], (None, None))
    with pytest.raises(EgomanError, match="end 22"):
        make_record(waypoints=wps)
    bad = rec.future_pos.copy()
    bad[3, 1, 0] = np.nan
    with pytest.raises(EgomanError, match="NaN"):
        make_record(future_pos=bad)
