import json

import numpy as np
import pytest

from egoman_robot.errors import EgomanError
from egoman_robot.plan.plan_file import Plan, read_plan, write_plan


def _plan(m=12, arms=1, n=7) -> Plan:
    rng = np.random.default_rng(3)
    return Plan(
        t=np.arange(m) * 0.01, q=rng.normal(size=(m, n)), qd=rng.normal(size=(m, n)), qdd=rng.normal(size=(m, n)),
        gripper=np.zeros((m, arms)), segment=np.repeat(np.int8([0, 1, 2]), m // 3),
        tool_pos_planned=np.full((m, arms, 3), np.nan), tool_rot_planned=np.full((m, arms, 3, 3), np.nan),
        tool_pos_achieved=rng.normal(size=(m, arms, 3)), tool_rot_achieved=np.repeat(np.eye(3)[None, None], m, 0),
        ik_position_error_m=np.full((m, arms), np.nan), ik_rotation_error_deg=np.full((m, arms), np.nan),
        header={"robot": "panda", "feasibility": {"duration_s": 0.11}, "provenance": {"sample": 2}},
    )


def test_round_trip_keeps_every_array_and_the_header(tmp_path):
    plan = _plan()
    path = write_plan(plan, tmp_path / "sub" / "p")
    assert path.suffix == ".npz" and path.is_file()
    back = read_plan(path)
    for name in ("t", "q", "qd", "qdd", "gripper", "segment", "tool_pos_achieved", "tool_rot_achieved"):
        np.testing.assert_array_equal(getattr(back, name), getattr(plan, name))
    assert np.isnan(back.tool_pos_planned).all()
    assert back.header["robot"] == "panda" and back.header["format_version"] == 1
    assert back.feasibility["duration_s"] == 0.11
    assert list(tmp_path.glob("sub/.plan-*")) == []  # no temporary file left behind


def test_plan_file_never_holds_pickled_objects(tmp_path):
    path = write_plan(_plan(), tmp_path / "p.npz")
    with np.load(path, allow_pickle=False) as data:  # would raise if any array needed pickle
        assert json.loads(str(data["header"]))["robot"] == "panda"


def test_unreadable_plans_give_one_clear_error(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip file")
    with pytest.raises(EgomanError, match="not a readable"):
        read_plan(bad)
    with pytest.raises(EgomanError, match="not found"):
        read_plan(tmp_path / "missing.npz")


def test_a_failed_write_keeps_the_previous_plan(tmp_path, monkeypatch):
    path = write_plan(_plan(), tmp_path / "p.npz")
    before = path.read_bytes()

    def explode(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(np, "savez_compressed", explode)
    with pytest.raises(RuntimeError):
        write_plan(_plan(m=30), path)
    assert path.read_bytes() == before
    assert list(tmp_path.glob(".plan-*")) == []


# ---- checked on read (issue 14): a plan file may come from anywhere

import dataclasses  # noqa: E402
import zipfile  # noqa: E402


def _write_raw(path, header, **arrays):
    np.savez_compressed(path, header=np.array(json.dumps(header)), **arrays)
    return path


def _arrays(plan: Plan) -> dict:
    return {f.name: getattr(plan, f.name) for f in dataclasses.fields(plan) if f.name != "header"}


@pytest.mark.parametrize(("edit", "message"), [
    (lambda h, a: ([1, 2], a), "header must be a mapping, not a list"),
    (lambda h, a: ({**h, "format_version": 7}, a), "plan format version 7"),
    (lambda h, a: ({**h, "task": [3]}, a), "header 'task' must be a dict"),
    (lambda h, a: (h, {**a, "t": a["t"][::-1].copy()}), "times must increase strictly, but step 1"),
    (lambda h, a: (h, {**a, "q": a["q"][:, :3], "qd": a["qd"][:, :3]}),
     r"array 'qdd' has shape \(12, 7\), expected n = 3"),
    (lambda h, a: (h, {**a, "gripper": a["gripper"][:5]}), r"array 'gripper' has shape \(5, 1\), expected M = 12"),
    (lambda h, a: (h, {k: v[:0] for k, v in a.items()}), "non-empty"),
    (lambda h, a: (h, {**a, "qd": np.where(np.eye(12, 7, dtype=bool), np.inf, a["qd"])}), r"array 'qd' holds inf at \(0, 0\)"),
    (lambda h, a: (h, {**a, "tool_pos_planned": np.full_like(a["tool_pos_planned"], np.inf)}), "holds inf"),
    (lambda h, a: (h, {**a, "segment": np.full(12, 9)}), "segment codes must be integers 0..4"),
    (lambda h, a: (h, {**a, "q": a["q"].astype(np.int64)}), "'q' must hold floats, not int64"),
    (lambda h, a: (h, {**a, "q": a["q"].astype(np.complex128)}), "not a plain numpy array of numbers"),
    (lambda h, a: ({**h, "joint_names": ["a"]}, a), "joint_names must name the plan's 7 joints"),
])
def test_bad_plans_are_refused_in_one_line(tmp_path, edit, message):
    plan = _plan()
    header, arrays = edit(dict(plan.header, format_version=1), _arrays(plan))
    path = _write_raw(tmp_path / "bad.npz", header, **arrays)
    with pytest.raises(EgomanError, match=message) as info:
        read_plan(path)
    assert "\n" not in str(info.value)


def test_nan_is_allowed_only_where_there_is_no_ik_target(tmp_path):
    back = read_plan(write_plan(_plan(), tmp_path / "p.npz"))  # planned poses and IK errors all NaN
    assert np.isnan(back.tool_pos_planned).all() and np.isnan(back.ik_position_error_m).all()
    arrays = _arrays(_plan())
    arrays["tool_pos_achieved"] = np.full_like(arrays["tool_pos_achieved"], np.nan)
    with pytest.raises(EgomanError, match="'tool_pos_achieved' holds nan"):
        read_plan(_write_raw(tmp_path / "nan.npz", dict(_plan().header, format_version=1), **arrays))


def test_a_missing_array_and_an_unpickled_one_are_refused(tmp_path):
    arrays = _arrays(_plan())
    arrays.pop("qdd")
    with pytest.raises(EgomanError, match="has no array 'qdd'"):
        read_plan(_write_raw(tmp_path / "a.npz", dict(_plan().header, format_version=1), **arrays))
    arrays = _arrays(_plan())
    arrays["q"] = np.array([None] * 12, dtype=object)
    with pytest.raises(EgomanError, match="not a plain numpy array of numbers"):
        read_plan(_write_raw(tmp_path / "b.npz", dict(_plan().header, format_version=1), **arrays))


def test_a_member_claiming_terabytes_is_refused_before_it_is_read(tmp_path):
    path = write_plan(_plan(), tmp_path / "p.npz")
    with zipfile.ZipFile(path) as z:
        members = {name: z.read(name) for name in z.namelist()}
    q = members["q.npy"]
    members["q.npy"] = q.replace(b"'shape': (12, 7)", b"'shape': (999999999999, 7)")  # 672 bytes claiming 56 TB
    with zipfile.ZipFile(tmp_path / "claim.npz", "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    with pytest.raises(EgomanError, match=r"array 'q': an array of shape \(999999999999, 7\) float64 would take"):
        read_plan(tmp_path / "claim.npz")
