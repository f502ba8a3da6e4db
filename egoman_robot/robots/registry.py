"""Robot specs from YAML: assets/robots/<name>.yaml (see the files for the format).

    load_robot("panda")            # a name: the file's stem under assets/robots
    load_robot("path/to/my.yaml")  # or a path to a YAML file
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import yaml

from egoman_robot.errors import EgomanError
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
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as e:
        raise EgomanError(f"robot file {path}: invalid YAML: {' '.join(str(e).split())}") from None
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
        name=str(raw.get("name", default_name)),
        description=str(raw.get("description", "")),
        arms=tuple(_arm_from_dict(a) for a in arms),
        table_height=float(raw["table_height"]),
    )
    names = [a.name for a in spec.arms]
    if len(set(names)) != len(names) or len(set(spec.joint_names)) != len(spec.joint_names):
        raise ValueError("arm names and joint names must be unique")
    return spec


def _arm_from_dict(raw: Any) -> ArmSpec:
    _check_keys(raw, _ARM_KEYS, required=_ARM_KEYS - {"follows_hand", "hand_to_tool"}, what="arm")
    name = str(raw["name"])
    joints = tuple(str(j) for j in raw["joint_names"])
    per_joint = {k: _vector(raw, k, len(joints)) for k in _PER_JOINT}
    if np.any(per_joint["q_min"] >= per_joint["q_max"]):
        raise ValueError(f"arm {name!r}: q_min must be below q_max")
    if np.any(per_joint["home_q"] < per_joint["q_min"]) or np.any(per_joint["home_q"] > per_joint["q_max"]):
        raise ValueError(f"arm {name!r}: home_q outside [q_min, q_max]")
    for k in ("qd_max", "qdd_max", "qddd_max", "tau_max"):
        if np.any(per_joint[k] <= 0):
            raise ValueError(f"arm {name!r}: {k} must be positive")
    follows = raw.get("follows_hand")
    if follows not in (None, "left", "right"):
        raise ValueError(f"arm {name!r}: follows_hand must be null, 'left' or 'right', not {follows!r}")
    approach, closing = str(raw["tool_approach_axis"]), str(raw["tool_closing_axis"])
    quat = _vector(raw, "base_quat", 4)
    radius = _vector(raw, "reach_radius", 2)
    arm = ArmSpec(
        name=name,
        follows_hand=follows,
        robosuite_robot=str(raw["robosuite_robot"]),
        robosuite_gripper=str(raw["robosuite_gripper"]),
        base_pos=_vector(raw, "base_pos", 3),
        base_quat=quat / np.linalg.norm(quat),
        joint_names=joints,
        tool_site=str(raw["tool_site"]),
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
            raise ValueError(f"unknown hand_to_tool preset {raw!r}; presets: {', '.join(HAND_TO_TOOL_PRESETS)}")
        return HAND_TO_TOOL_PRESETS[raw]
    _check_keys(raw, set(HandToTool.__dataclass_fields__), required=set(), what="hand_to_tool")
    default = HandToTool()
    offset = _vector(raw, "tcp_offset_wrist", 3) if "tcp_offset_wrist" in raw else default.tcp_offset_wrist
    return HandToTool(
        approach_axis_wrist=str(raw.get("approach_axis_wrist", default.approach_axis_wrist)),
        closing_axis_wrist=str(raw.get("closing_axis_wrist", default.closing_axis_wrist)),
        tcp_offset_wrist=(float(offset[0]), float(offset[1]), float(offset[2])),
    )


def _check_keys(raw: Any, allowed: set[str], required: set[str], what: str) -> None:
    if not isinstance(raw, dict):
        raise ValueError(f"{what} must be a mapping, not {type(raw).__name__}")
    if unknown := set(raw) - allowed:
        raise ValueError(f"{what}: unknown keys {sorted(unknown)}")
    if missing := required - set(raw):
        raise ValueError(f"{what}: missing keys {sorted(missing)}")


def _vector(raw: dict, key: str, n: int) -> np.ndarray:
    v = np.asarray(raw[key], dtype=float)
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{key!r} must be {n} finite numbers, got {raw[key]!r}")
    return v
