"""Camera calibration: where the egocentric camera was, in the robot base frame, at t0."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from egoman_robot.egoman.rotations import R_UPRIGHT_RAW
from egoman_robot.errors import EgomanError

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


def load_calibration(name_or_path: str | Path = DEFAULT_CALIBRATION) -> Calibration:
    path = Path(name_or_path)
    if not path.suffix:
        path = CALIBRATION_DIR / f"{name_or_path}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in CALIBRATION_DIR.glob("*.yaml"))
        raise EgomanError(f"calibration {str(name_or_path)!r} not found (presets: {', '.join(known)})")
    try:
        data = yaml.safe_load(path.read_text())
        pose = data["T_base_cam"]
        position = np.asarray(pose["position"], dtype=float).reshape(3)
        if "rotation" in pose:
            R = np.asarray(pose["rotation"], dtype=float).reshape(3, 3)
        else:
            look = pose["look"]
            R = rotation_from_look(look.get("yaw_deg", 0.0), look["pitch_down_deg"], look.get("roll_deg", 0.0))
        frame = data.get("camera_frame", "upright")
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise EgomanError(f"calibration {path}: malformed ({type(exc).__name__}: {exc})") from None
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(position))):
        raise EgomanError(f"calibration {path}: non-finite values")
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-3 or np.linalg.det(R) < 0:
        raise EgomanError(f"calibration {path}: rotation is not a proper rotation matrix")
    if frame not in ("upright", "raw"):
        raise EgomanError(f"calibration {path}: camera_frame must be 'upright' or 'raw', not {frame!r}")
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, position
    if frame == "raw":  # stored for the raw sensor frame: convert to upright
        T_raw_up = np.eye(4)
        T_raw_up[:3, :3] = R_UPRIGHT_RAW.T
        T = T @ T_raw_up
    return Calibration(data.get("name", path.stem), data.get("description", ""), T)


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
