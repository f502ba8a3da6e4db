"""Camera calibration: where the egocentric camera was, in the robot base frame, at t0."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from egoman_robot.egoman.rotations import R_UPRIGHT_RAW
from egoman_robot.errors import EgomanError
from egoman_robot.file_limits import finite_number, mapping_problem, read_yaml, shown

CALIBRATION_DIR = Path(__file__).resolve().parents[2] / "assets" / "calibrations"
DEFAULT_CALIBRATION = "head_standing"


@dataclass(frozen=True)
class Calibration:
    name: str
    description: str
    T_base_cam_upright: np.ndarray  # (4, 4): upright OpenCV camera frame -> robot base frame

    @property
    def T_base_cam_raw(self) -> np.ndarray:
        """Raw Aria RGB camera frame (EgoMAN's frame) -> base: upright = Rz(+90) raw."""
        T_up_raw = np.eye(4)
        T_up_raw[:3, :3] = R_UPRIGHT_RAW
        return self.T_base_cam_upright @ T_up_raw

    def to_dict(self) -> dict:
        return {"name": self.name, "description": self.description,
                "T_base_cam_upright": self.T_base_cam_upright.tolist()}


def rotation_from_look(yaw_deg: float, pitch_down_deg: float, roll_deg: float = 0.0) -> np.ndarray:
    """R_base_cam (upright camera) for a camera looking along base +x, turned by yaw, pitched down."""
    yaw, pitch, roll = np.radians([yaw_deg, pitch_down_deg, roll_deg])
    forward = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)])
    right = np.array([np.sin(yaw), -np.cos(yaw), 0.0])
    down = np.cross(forward, right)
    R = np.column_stack([right, down, forward])
    c, s = np.cos(roll), np.sin(roll)  # roll about the optical axis
    return R @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


_KEYS = {"name", "description", "camera_frame", "T_base_cam"}
_POSE_KEYS = {"position", "rotation", "look"}
_LOOK_KEYS = {"yaw_deg", "pitch_down_deg", "roll_deg"}
ROTATION_TOLERANCE = 1e-3  # |R Rᵀ - I| and |det R - 1| of a given rotation matrix (rounded decimals)


def load_calibration(name_or_path: str | Path = DEFAULT_CALIBRATION) -> Calibration:
    """A preset by name (assets/calibrations/NAME.yaml) or a YAML file: T_base_cam's position
    (3 finite numbers, metres) and either rotation (a proper 3x3 rotation matrix) or look
    angles (finite degrees); camera_frame "upright" (default) or "raw"."""
    path = Path(name_or_path)
    if not path.suffix:
        path = CALIBRATION_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in CALIBRATION_DIR.glob("*.yaml"))
        raise EgomanError(f"calibration {str(name_or_path)!r} not found (presets: {', '.join(known)})")
    data = read_yaml(path, "calibration")  # bounded: size, UTF-8, nesting, values
    where = f"calibration {path}"
    _check_mapping(data, _KEYS, {"T_base_cam"}, where, "the file")
    pose = data["T_base_cam"]
    _check_mapping(pose, _POSE_KEYS, {"position"}, where, "T_base_cam")
    position = _numbers(pose["position"], 3, where, "T_base_cam.position")
    if "rotation" in pose:
        rows = pose["rotation"]
        if isinstance(rows, list) and len(rows) == 9:  # the matrix flattened, row by row
            rows = [rows[0:3], rows[3:6], rows[6:9]]
        if not (isinstance(rows, list) and len(rows) == 3):
            raise EgomanError(f"{where}: T_base_cam.rotation must be a 3x3 matrix (three rows of three numbers)")
        R = np.stack([_numbers(row, 3, where, "T_base_cam.rotation row") for row in rows])
        tol = ROTATION_TOLERANCE
        # Entries first: beyond ±1 it is no rotation, and R Rᵀ of huge entries would overflow.
        if np.abs(R).max() > 1.0 + tol or np.abs(R @ R.T - np.eye(3)).max() > tol or abs(np.linalg.det(R) - 1.0) > tol:
            raise EgomanError(f"{where}: T_base_cam.rotation is not a proper rotation matrix (RᵀR = I, det R = 1)")
    elif "look" in pose:
        look = pose["look"]
        _check_mapping(look, _LOOK_KEYS, {"pitch_down_deg"}, where, "T_base_cam.look")
        angles = {k: _numbers([look.get(k, 0.0)], 1, where, f"T_base_cam.look.{k}")[0] for k in _LOOK_KEYS}
        R = rotation_from_look(angles["yaw_deg"], angles["pitch_down_deg"], angles["roll_deg"])
    else:
        raise EgomanError(f"{where}: T_base_cam needs a rotation (3x3) or look angles")
    frame = data.get("camera_frame", "upright")
    if frame not in ("upright", "raw"):
        raise EgomanError(f"{where}: camera_frame must be 'upright' or 'raw', not {shown(frame)}")
    for key in ("name", "description"):
        if not isinstance(data.get(key, ""), str):
            raise EgomanError(f"{where}: {key} must be a string")
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, position
    if frame == "raw":  # stored for the raw sensor frame: convert to upright
        T_raw_up = np.eye(4)
        T_raw_up[:3, :3] = R_UPRIGHT_RAW.T
        T = T @ T_raw_up
    return Calibration(data.get("name", path.stem), data.get("description", ""), T)


def _check_mapping(raw: object, allowed: set[str], required: set[str], where: str, what: str) -> None:
    if problem := mapping_problem(raw, allowed, required, what):
        raise EgomanError(f"{where}: {problem}")


def _numbers(raw: object, n: int, where: str, what: str) -> np.ndarray:
    """n finite numbers (not bools, not ints too large for a float)."""
    numbers = [finite_number(x) for x in raw] if isinstance(raw, list) else []
    if len(numbers) != n or any(x is None for x in numbers):
        raise EgomanError(f"{where}: {what} must be {n} finite number{'s' if n > 1 else ''}, got {shown(raw)}")
    return np.asarray(numbers, dtype=float)


def perturbed(calibration: Calibration, position_m: float, rotation_deg: float, rng: np.random.Generator) -> Calibration:
    """The calibration moved by `position_m` and turned by `rotation_deg` in random directions:
    what a slightly wrong T_base_cam does to retargeting (evaluations use it)."""
    from scipy.spatial.transform import Rotation

    shift = rng.normal(size=3)
    axis = rng.normal(size=3)
    T = calibration.T_base_cam_upright.copy()
    T[:3, 3] += position_m * shift / np.linalg.norm(shift)
    T[:3, :3] = Rotation.from_rotvec(np.radians(rotation_deg) * axis / np.linalg.norm(axis)).as_matrix() @ T[:3, :3]
    return Calibration(f"{calibration.name}+error({position_m * 100:.0f}cm,{rotation_deg:.0f}deg)", calibration.description, T)
