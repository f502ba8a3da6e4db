"""Robot specs from YAML: assets/robots/<name>.yaml (see the files for the format).

    load_robot("panda")            # a name: the file's stem under assets/robots
    load_robot("path/to/my.yaml")  # or a path to a YAML file
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from egoman_robot.errors import EgomanError
from egoman_robot.file_limits import finite_number, mapping_problem, read_yaml, shown
from egoman_robot.robots.spec import HAND_TO_TOOL_PRESETS, ArmSpec, HandToTool, RobotSpec

# The repository's assets folder (the package is used from a checkout or an editable install).
ROBOTS_DIR = Path(__file__).resolve().parents[2] / "assets" / "robots"

_ROBOT_KEYS = {"name", "description", "table_height", "arms"}
_ARM_KEYS = {f for f in ArmSpec.__dataclass_fields__}
_PER_JOINT = ("home_q", "q_min", "q_max", "qd_max", "qdd_max", "qddd_max", "tau_max")


DEFAULT_ROBOT = "panda"  # the robot of every built-in MuJoCo task


def list_robots() -> list[str]:
    return sorted(p.stem for p in ROBOTS_DIR.glob("*.yaml"))


def load_robot(name_or_path: str | Path) -> RobotSpec:
    """A robot by name (a YAML stem under assets/robots) or by path; EgomanError if unknown or malformed."""
    path = Path(name_or_path)
    if path.suffix not in (".yaml", ".yml"):
        path = ROBOTS_DIR / f"{name_or_path}.yaml"
        if not path.is_file():
            known = ", ".join(list_robots()) or f"none in {ROBOTS_DIR}"
            raise EgomanError(f"unknown robot {str(name_or_path)!r}; known robots: {known}")
    if not path.is_file():
        raise EgomanError(f"robot file {path} not found")
    raw = read_yaml(path, "robot file")  # bounded: size, UTF-8, nesting, values
    try:
        return _robot_from_dict(raw, default_name=path.stem)
    except (KeyError, TypeError, ValueError) as e:
        raise EgomanError(f"robot file {path}: {e}") from None


def _robot_from_dict(raw: Any, default_name: str) -> RobotSpec:
    _check_keys(raw, _ROBOT_KEYS, required={"arms", "table_height"}, what="robot")
    arms = raw["arms"]
    if not isinstance(arms, list) or not arms:
        raise ValueError("'arms' must be a non-empty list")
    spec = RobotSpec(
        name=_text(raw, "name", default_name),
        description=_text(raw, "description", ""),
        arms=tuple(_arm_from_dict(a) for a in arms),
        table_height=_number(raw, "table_height"),
    )
    names = [a.name for a in spec.arms]
    if len(set(names)) != len(names) or len(set(spec.joint_names)) != len(spec.joint_names):
        raise ValueError("arm names and joint names must be unique")
    return spec


def _arm_from_dict(raw: Any) -> ArmSpec:
    _check_keys(raw, _ARM_KEYS, required=_ARM_KEYS - {"follows_hand", "hand_to_tool"}, what="arm")
    name = _text(raw, "name")
    joints = raw["joint_names"]
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) and j for j in joints):
        raise ValueError(f"arm {shown(name)}: 'joint_names' must be a non-empty list of names")
    joints = tuple(joints)
    per_joint = {k: _vector(raw, k, len(joints)) for k in _PER_JOINT}
    if np.any(per_joint["q_min"] >= per_joint["q_max"]):
        raise ValueError(f"arm {shown(name)}: q_min must be below q_max")
    if np.any(per_joint["home_q"] < per_joint["q_min"]) or np.any(per_joint["home_q"] > per_joint["q_max"]):
        raise ValueError(f"arm {shown(name)}: home_q outside [q_min, q_max]")
    for k in ("qd_max", "qdd_max", "qddd_max", "tau_max"):
        if np.any(per_joint[k] <= 0):
            raise ValueError(f"arm {shown(name)}: {k} must be positive")
    follows = raw.get("follows_hand")
    if follows not in (None, "left", "right"):
        raise ValueError(f"arm {shown(name)}: follows_hand must be null, 'left' or 'right', not {shown(follows)}")
    approach, closing = _text(raw, "tool_approach_axis"), _text(raw, "tool_closing_axis")
    quat = _vector(raw, "base_quat", 4)
    if np.linalg.norm(quat) < 1e-6:
        raise ValueError(f"arm {shown(name)}: 'base_quat' must not be zero")
    radius = _vector(raw, "reach_radius", 2)
    if not 0 <= radius[0] < radius[1]:
        raise ValueError(f"arm {shown(name)}: 'reach_radius' must be [min, max] with 0 <= min < max, got {radius.tolist()}")
    arm = ArmSpec(
        name=name,
        follows_hand=follows,
        robosuite_robot=_text(raw, "robosuite_robot"),
        robosuite_gripper=_text(raw, "robosuite_gripper"),
        base_pos=_vector(raw, "base_pos", 3),
        base_quat=quat / np.linalg.norm(quat),
        joint_names=joints,
        tool_site=_text(raw, "tool_site"),
        tool_approach_axis=approach,
        tool_closing_axis=closing,
        hand_to_tool=_hand_to_tool(raw.get("hand_to_tool", "palm")),
        reach_centre=_vector(raw, "reach_centre", 3),
        reach_radius=(float(radius[0]), float(radius[1])),
        **per_joint,
    )
    arm.rotation_wrist_tool()  # ValueError for unknown or non-perpendicular axes (tool and wrist)
    return arm


def _hand_to_tool(raw: Any) -> HandToTool:
    if isinstance(raw, str):
        if raw not in HAND_TO_TOOL_PRESETS:
            raise ValueError(f"unknown hand_to_tool preset {shown(raw)}; presets: {', '.join(HAND_TO_TOOL_PRESETS)}")
        return HAND_TO_TOOL_PRESETS[raw]
    _check_keys(raw, set(HandToTool.__dataclass_fields__), required=set(), what="hand_to_tool")
    default = HandToTool()
    offset = _vector(raw, "tcp_offset_wrist", 3) if "tcp_offset_wrist" in raw else default.tcp_offset_wrist
    return HandToTool(
        approach_axis_wrist=_text(raw, "approach_axis_wrist", default.approach_axis_wrist),
        closing_axis_wrist=_text(raw, "closing_axis_wrist", default.closing_axis_wrist),
        tcp_offset_wrist=(float(offset[0]), float(offset[1]), float(offset[2])),
    )


def _check_keys(raw: Any, allowed: set[str], required: set[str], what: str) -> None:
    if problem := mapping_problem(raw, allowed, required, what):
        raise ValueError(problem)  # load_robot names the file


_NO_VALUE = object()


def _text(raw: dict, key: str, default: object = _NO_VALUE) -> str:
    value = raw.get(key, default)
    if value is _NO_VALUE:
        raise KeyError(key)
    if not isinstance(value, str):
        raise ValueError(f"{key!r} must be a string, got {shown(value)}")
    return value


def _number(raw: dict, key: str) -> float:
    value = finite_number(raw[key])
    if value is None:
        raise ValueError(f"{key!r} must be a finite number, got {shown(raw[key])}")
    return value


def _vector(raw: dict, key: str, n: int) -> np.ndarray:
    """n finite numbers (a YAML int too large for a float, or a bool, is not one)."""
    values = raw[key]
    numbers = [finite_number(x) for x in values] if isinstance(values, list) else []
    if len(numbers) != n or any(x is None for x in numbers):
        raise ValueError(f"{key!r} must be {n} finite numbers, got {shown(values)}")
    return np.asarray(numbers, dtype=float)
