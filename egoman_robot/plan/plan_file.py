"""One self-describing file per plan: a `.npz` of arrays plus a JSON header.

Loaded with `allow_pickle=False`, so a plan file can never run code. Written to a temporary
file and renamed into place, so a crash never leaves a half-written plan behind.

Arrays (M control samples, A arms, n joints over all arms):
  t (M,) s; q, qd, qdd (M, n) rad, rad/s, rad/s^2; gripper (M, A) 0 open .. 1 closed;
  segment (M,) 0 from home to the start, 1 the retargeted motion (and its gripper dwells),
    2 release dwell, 3 retreat along the tool axis, 4 back home;
  tool_pos_planned (M, A, 3), tool_rot_planned (M, A, 3, 3): IK targets (NaN where there is none);
  tool_pos_achieved, tool_rot_achieved: forward kinematics of q;
  ik_position_error_m, ik_rotation_error_deg (M, A): per-step IK errors (NaN where there is no IK target).
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from egoman_robot.atomic_write import atomic_write
from egoman_robot.errors import EgomanError

PLAN_FORMAT_VERSION = 1
# Plan segments: from home to the start, the retargeted motion (with its gripper dwells), the
# release dwell after the last step, the retreat along the tool axis, and back home.
SEGMENT_APPROACH, SEGMENT_MOTION, SEGMENT_RELEASE, SEGMENT_RETREAT, SEGMENT_RETURN = 0, 1, 2, 3, 4
SEGMENT_NAMES = ("approach", "motion", "release", "retreat", "return")  # by code


@dataclass(frozen=True)
class Plan:
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    gripper: np.ndarray
    segment: np.ndarray
    tool_pos_planned: np.ndarray
    tool_rot_planned: np.ndarray
    tool_pos_achieved: np.ndarray
    tool_rot_achieved: np.ndarray
    ik_position_error_m: np.ndarray
    ik_rotation_error_deg: np.ndarray
    header: dict  # robot, joint names, arms, calibration, mode, provenance, timing, feasibility, failures

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def feasibility(self) -> dict:
        return self.header["feasibility"]


ARRAY_FIELDS = tuple(f.name for f in fields(Plan) if f.name != "header")


def write_plan(plan: Plan, path: str | Path) -> Path:
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    header = dict(plan.header, format_version=PLAN_FORMAT_VERSION)
    arrays = {name: np.asarray(getattr(plan, name)) for name in ARRAY_FIELDS}
    with atomic_write(path) as handle:
        # numpy's stub reads **arrays as if it could name allow_pickle; the keys are ARRAY_FIELDS
        np.savez_compressed(handle, header=np.array(json.dumps(header)), **arrays)  # type: ignore[arg-type]
    return path


def read_plan(path: str | Path) -> Plan:
    path = Path(path)
    if not path.is_file():
        raise EgomanError(f"plan file {path} not found")
    try:
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(str(data["header"]))
            arrays = {name: data[name] for name in ARRAY_FIELDS}
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as exc:
        raise EgomanError(f"{path} is not a readable egoman-robot plan ({type(exc).__name__}: {exc})") from None
    version = header.get("format_version")
    if version != PLAN_FORMAT_VERSION:
        raise EgomanError(f"{path}: plan format version {version}, this reader knows {PLAN_FORMAT_VERSION}")
    m = len(arrays["t"])
    if any(len(arrays[name]) != m for name in ARRAY_FIELDS):
        raise EgomanError(f"{path}: arrays of different lengths")
    return Plan(header=header, **arrays)
