"""Robot specs from assets/robots/*.yaml: loading, validation, hand-to-tool rotations."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from egoman_robot.errors import EgomanError
from egoman_robot.robots.registry import ROBOTS_DIR, list_robots, load_robot
from egoman_robot.robots.spec import HAND_TO_TOOL_PRESETS, HandToTool, axis_vector

ROBOTS = {"panda": 7, "ur5e": 6, "panda_bimanual": 14}


def test_list_robots():
    assert set(ROBOTS) <= set(list_robots())


@pytest.mark.parametrize("name", ROBOTS)
def test_each_robot_loads(name):
    spec = load_robot(name)
    assert spec.name == name and spec.description
    assert len(spec.joint_names) == ROBOTS[name]
    assert spec.table_height == 0.0
    for arm in spec.arms:
        n = arm.num_joints
        for key in ("home_q", "q_min", "q_max", "qd_max", "qdd_max", "qddd_max", "tau_max"):
            assert getattr(arm, key).shape == (n,), key
        assert np.all(arm.q_min < arm.home_q) and np.all(arm.home_q < arm.q_max)
        assert arm.hand_to_tool == HAND_TO_TOOL_PRESETS["palm"]
        assert arm.tool_approach_axis == "+Z"
        assert np.isclose(np.linalg.norm(arm.base_quat), 1.0)
        assert 0 < arm.reach_radius[0] < arm.reach_radius[1] < 1.2
    assert spec.stacked("qd_max").shape == (ROBOTS[name],)


def test_panda_datasheet_limits():
    arm = load_robot("panda").arms[0]
    np.testing.assert_allclose(arm.qd_max, [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61])
    np.testing.assert_allclose(arm.qdd_max, [15, 7.5, 10, 12.5, 15, 20, 20])
    np.testing.assert_allclose(arm.qddd_max, [7500, 3750, 5000, 6250, 7500, 10000, 10000])
    np.testing.assert_allclose(arm.tau_max, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(arm.reach_centre, [0, 0, 0.333])


def test_ur5e_limits():
    arm = load_robot("ur5e").arms[0]
    np.testing.assert_allclose(arm.qd_max, np.full(6, np.pi), atol=1e-4)
    np.testing.assert_allclose(arm.tau_max, [150, 150, 150, 28, 28, 28])
    assert arm.tool_closing_axis == "-X"


def test_bimanual_arms():
    spec = load_robot("panda_bimanual")
    left, right = spec.arms
    assert spec.is_bimanual
    assert (left.name, left.follows_hand, right.name, right.follows_hand) == ("left", "left", "right", "right")
    np.testing.assert_allclose(left.base_pos, [0, 0.35, 0])
    np.testing.assert_allclose(right.base_pos, [0, -0.35, 0])
    assert np.linalg.norm(left.base_pos - right.base_pos) == pytest.approx(0.7)
    np.testing.assert_allclose(left.base_quat, right.base_quat)  # both face +x
    assert right.joint_names[0] == "right_joint1" and right.tool_site == "right_gripper_grip_site"
    np.testing.assert_allclose(right.reach_centre - left.reach_centre, right.base_pos - left.base_pos)
    np.testing.assert_allclose(right.qd_max, left.qd_max)  # merged from the left arm


def test_unknown_robot_lists_the_known_ones():
    with pytest.raises(EgomanError) as info:
        load_robot("nao")
    message = str(info.value)
    assert "\n" not in message and "nao" in message
    assert all(name in message for name in ROBOTS)


def _write(tmp_path: Path, raw) -> Path:
    path = tmp_path / "custom.yaml"
    path.write_text(raw if isinstance(raw, str) else yaml.safe_dump(raw))
    return path


def _panda_raw() -> dict:
    return yaml.safe_load((ROBOTS_DIR / "panda.yaml").read_text())


def test_load_by_path_and_explicit_hand_to_tool(tmp_path):
    raw = _panda_raw()
    raw.pop("name")
    raw["arms"][0]["hand_to_tool"] = {"approach_axis_wrist": "-Y", "closing_axis_wrist": "+X", "tcp_offset_wrist": [0, -0.1, 0]}
    spec = load_robot(_write(tmp_path, raw))
    assert spec.name == "custom"  # the file stem
    assert spec.arms[0].hand_to_tool == HandToTool("-Y", "+X", (0.0, -0.1, 0.0))


@pytest.mark.parametrize(
    "edit",
    [
        lambda r: r["arms"][0].pop("tool_site"),
        lambda r: r["arms"][0].update(qd_max=[1.0, 2.0]),
        lambda r: r["arms"][0].update(hand_to_tool="elbow"),
        lambda r: r["arms"][0].update(tool_closing_axis="+Z"),  # parallel to the approach
        lambda r: r["arms"][0].update(home_q=[0, 0, 0, 0, 0, 0, 0]),  # joint 4 above its max
        lambda r: r["arms"][0].update(follows_hand="middle"),
        lambda r: r.update(colour="red"),
        lambda r: r.update(arms=[]),
    ],
)
def test_malformed_robot_file(tmp_path, edit):
    raw = _panda_raw()
    edit(raw)
    with pytest.raises(EgomanError) as info:
        load_robot(_write(tmp_path, raw))
    assert "\n" not in str(info.value)


def test_invalid_yaml_and_missing_file(tmp_path):
    with pytest.raises(EgomanError, match="invalid YAML"):
        load_robot(_write(tmp_path, "arms: [unclosed"))
    with pytest.raises(EgomanError, match="not found"):
        load_robot(tmp_path / "absent.yaml")


@pytest.mark.parametrize("preset", HAND_TO_TOOL_PRESETS)
@pytest.mark.parametrize("tool_axes", [("+Z", "+X"), ("+Z", "-X"), ("+Z", "+Y")])
def test_hand_to_tool_rotations(preset, tool_axes):
    mapping = HAND_TO_TOOL_PRESETS[preset]
    R = mapping.rotation_wrist_tool(*tool_axes)  # tool vectors -> wrist coordinates
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R @ axis_vector(tool_axes[0]), axis_vector(mapping.approach_axis_wrist))
    np.testing.assert_allclose(R @ axis_vector(tool_axes[1]), axis_vector(mapping.closing_axis_wrist))


def test_palm_preset():
    palm = HAND_TO_TOOL_PRESETS["palm"]
    assert (palm.approach_axis_wrist, palm.closing_axis_wrist) == ("+X", "+Z")
    assert palm.tcp_offset_wrist == (0.0, -0.08, 0.0)
    for name in ROBOTS:
        for arm in load_robot(name).arms:
            R = arm.rotation_wrist_tool()
            np.testing.assert_allclose(R @ axis_vector(arm.tool_approach_axis), [1, 0, 0])


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda r: r.update(table_height=float("nan")), "'table_height' must be a finite number"),
        (lambda r: r.update(table_height=10**400), "'table_height' must be a finite number"),
        (lambda r: r["arms"][0].update(q_min=[-1e999] * 7), "'q_min' must be 7 finite numbers"),
        (lambda r: r["arms"][0].update(q_max=[True] * 7), "'q_max' must be 7 finite numbers"),
        (lambda r: r["arms"][0].update(q_min=r["arms"][0]["q_max"]), "q_min must be below q_max"),
        (lambda r: r["arms"][0].update(joint_names=[]), "'joint_names' must be a non-empty list"),
        (lambda r: r["arms"][0].update(joint_names=[1, 2, 3, 4, 5, 6, 7]), "'joint_names' must be a non-empty list"),
        (lambda r: r["arms"][0].update(tool_site=["site"]), "'tool_site' must be a string"),
        (lambda r: r["arms"][0].update(base_quat=[0, 0, 0, 0]), "'base_quat' must not be zero"),
        (lambda r: r["arms"][0].update(reach_radius=[0.9, 0.1]), "'reach_radius' must be \\[min, max\\]"),
        (lambda r: r.update(arms={"arm": 1}), "'arms' must be a non-empty list"),
        (lambda r: r["arms"].__setitem__(0, ["not", "a", "mapping"]), "arm must be a mapping"),
    ],
)
def test_malformed_values_are_refused_naming_the_key(tmp_path, edit, message):
    raw = _panda_raw()
    edit(raw)
    with pytest.raises(EgomanError, match=message) as info:
        load_robot(_write(tmp_path, raw))
    assert "\n" not in str(info.value)


def test_hostile_robot_files_are_refused_quickly(tmp_path):
    import time

    text = (ROBOTS_DIR / "panda.yaml").read_text()
    bomb = "x: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))
    cases = {"bomb.yaml": (text + bomb).encode(), "deep.yaml": ("a: " + "[" * 500 + "]" * 500).encode(),
             "latin1.yaml": text.encode().replace(b"Panda", b"Pand\xe4"), "big.yaml": b"# padding\n" * 10_000}
    for name, data in cases.items():
        (tmp_path / name).write_bytes(data)
        start = time.perf_counter()
        with pytest.raises(EgomanError) as info:
            load_robot(tmp_path / name)
        assert time.perf_counter() - start < 2.0 and "\n" not in str(info.value), name
