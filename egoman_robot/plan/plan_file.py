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
from egoman_robot.file_limits import MAX_PLAN_BYTES, check_size, parse_json, read_npy, shown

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
    """A plan file, checked as it is read: at most MAX_PLAN_BYTES of arrays (each array's header
    checked before its data is read), a JSON header mapping of this format version, every array
    present, non-empty, of the documented shapes for one M, n and A, times finite and strictly
    increasing, and values finite (NaN only where there is no IK target: the planned tool poses
    and the IK errors). Joint limits are check_executable's (plan/validate.py)."""
    path = Path(path)
    if not path.is_file():
        raise EgomanError(f"plan file {path} not found")
    check_size(path, MAX_PLAN_BYTES, "plan file")
    where = f"plan file {path}"
    try:
        with zipfile.ZipFile(path) as archive:
            members = {info.filename: info for info in archive.infolist()}
            needed = ["header", *ARRAY_FIELDS]
            if missing := [name for name in needed if f"{name}.npy" not in members]:
                raise EgomanError(f"{where}: has no array {missing[0]!r}")
            total = sum(members[f"{name}.npy"].file_size for name in needed)  # what they unpack to, as claimed
            if total > MAX_PLAN_BYTES:
                raise EgomanError(f"{where}: its arrays unpack to {total} bytes, more than the {MAX_PLAN_BYTES} a plan may have")
            loaded = {}
            for name in needed:
                with archive.open(f"{name}.npy") as fh:  # reads stop at the size claimed, and check its CRC
                    loaded[name] = read_npy(fh, f"{where} array {name!r}", MAX_PLAN_BYTES,
                                            kinds="U" if name == "header" else "biuf")
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, NotImplementedError) as exc:
        raise EgomanError(f"{path} is not a readable egoman-robot plan ({type(exc).__name__}: {exc})") from None
    header = _header(loaded.pop("header"), where)
    _check_arrays(loaded, header, where)
    return Plan(header=header, **loaded)


def _header(array: np.ndarray, where: str) -> dict:
    if array.dtype.kind != "U" or array.shape != ():
        raise EgomanError(f"{where}: its header is not a JSON text")
    header = parse_json(str(array), f"{where} header")
    if not isinstance(header, dict):
        raise EgomanError(f"{where}: its header must be a mapping, not a {type(header).__name__}")
    version = header.get("format_version")
    if version != PLAN_FORMAT_VERSION:
        raise EgomanError(f"{where}: plan format version {shown(version)}, this reader knows {PLAN_FORMAT_VERSION}")
    for key, kind in (("robot", str), ("joint_names", list), ("feasibility", dict), ("provenance", dict), ("task", dict)):
        if key in header and not isinstance(header[key], kind):
            raise EgomanError(f"{where}: header {key!r} must be a {kind.__name__}")
    return header


# Array -> its shape with M samples, n joints and A arms; NaN is allowed in the NAN_ALLOWED ones.
_SHAPES = {"t": ("M",), "q": ("M", "n"), "qd": ("M", "n"), "qdd": ("M", "n"), "gripper": ("M", "A"), "segment": ("M",),
           "tool_pos_planned": ("M", "A", 3), "tool_rot_planned": ("M", "A", 3, 3),
           "tool_pos_achieved": ("M", "A", 3), "tool_rot_achieved": ("M", "A", 3, 3),
           "ik_position_error_m": ("M", "A"), "ik_rotation_error_deg": ("M", "A")}
_NAN_ALLOWED = ("tool_pos_planned", "tool_rot_planned", "ik_position_error_m", "ik_rotation_error_deg")


def _check_arrays(arrays: dict[str, np.ndarray], header: dict, where: str) -> None:
    sizes: dict[str, int] = {}
    for name, dims in _SHAPES.items():
        a = arrays[name]
        if a.ndim != len(dims) or a.size == 0:
            raise EgomanError(f"{where}: array {name!r} has shape {a.shape}, expected ({', '.join(map(str, dims))}), non-empty")
        for dim, got in zip(dims, a.shape):
            want = sizes.setdefault(dim, got) if isinstance(dim, str) else dim
            if got != want:
                raise EgomanError(f"{where}: array {name!r} has shape {a.shape}, expected {dim} = {want} "
                                  f"(from the other arrays)")
        if name == "segment":
            if a.dtype.kind not in "iu" or a.min() < 0 or a.max() >= len(SEGMENT_NAMES):
                raise EgomanError(f"{where}: segment codes must be integers 0..{len(SEGMENT_NAMES) - 1}")
            continue
        if a.dtype.kind != "f":
            raise EgomanError(f"{where}: array {name!r} must hold floats, not {a.dtype}")
        bad = np.isinf(a) if name in _NAN_ALLOWED else ~np.isfinite(a)
        if bad.any():
            index = tuple(int(i) for i in np.argwhere(bad)[0])
            raise EgomanError(f"{where}: array {name!r} holds {a[index]} at {index}")
    if not np.all(np.diff(arrays["t"]) > 0):
        step = int(np.argmax(np.diff(arrays["t"]) <= 0)) + 1
        raise EgomanError(f"{where}: times must increase strictly, but step {step} is at {arrays['t'][step]} s "
                          f"after {arrays['t'][step - 1]} s")
    names = header.get("joint_names")
    if names is not None and (len(names) != sizes["n"] or not all(isinstance(x, str) for x in names)):
        raise EgomanError(f"{where}: header joint_names must name the plan's {sizes['n']} joints")
