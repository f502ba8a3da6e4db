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
