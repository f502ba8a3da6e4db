"""One depth image with its pinhole intrinsics and camera pose: pixels <-> base-frame points.

The image is the UPRIGHT one (OpenCV camera frame: x right, y down, z forward), its values the
planar depth z in metres, 0 where the sensor has no return. `T_base_cam` maps that camera
frame into the robot base frame (a Calibration's T_base_cam_upright).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from egoman_robot.egoman.camera import Pinhole
from egoman_robot.errors import EgomanError
from egoman_robot.file_limits import MAX_DEPTH_BYTES, finite_number, mapping_problem, read_json, read_npy, shown

MAX_DEPTH_M = 100.0  # metres: a farther value is no reading of a robot's work space, but a unit error
PINHOLE_KEYS = {"fx", "fy", "cx", "cy", "width", "height"}


@dataclass(frozen=True, eq=False)  # eq=False: ndarray fields
class DepthImage:
    depth_m: np.ndarray  # (H, W) float: planar depth z in metres; 0 = no return
    camera: Pinhole  # intrinsics of this image (its width and height are the array's)
    T_base_cam: np.ndarray  # (4, 4): upright camera frame -> robot base frame

    def __post_init__(self) -> None:
        depth = check_depth(self.depth_m, self.camera)
        T = np.asarray(self.T_base_cam, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise EgomanError(f"T_base_cam must be a finite 4x4 matrix, got shape {T.shape}")
        object.__setattr__(self, "depth_m", depth)
        object.__setattr__(self, "T_base_cam", T)

    @property
    def camera_position(self) -> np.ndarray:
        """(3,) the camera centre in the base frame."""
        return self.T_base_cam[:3, 3].copy()

    def to_camera(self, points_base: np.ndarray) -> np.ndarray:
        """(..., 3) base-frame points -> the upright camera frame."""
        R, t = self.T_base_cam[:3, :3], self.T_base_cam[:3, 3]
        return (np.asarray(points_base, dtype=np.float64) - t) @ R

    def project(self, point_base: np.ndarray) -> tuple[np.ndarray, bool]:
        """A base-frame point -> its pixel (u, v) (column, row) and whether it falls in the image
        in front of the camera."""
        uv, valid = self.camera.project(self.to_camera(point_base))
        return uv, bool(valid)

    def points(self, rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Base-frame points of the given pixels, and which of them have a return: (N, 3), (N,)."""
        z = self.depth_m[rows, cols]
        cam = np.stack([(cols - self.camera.cx) / self.camera.fx * z, (rows - self.camera.cy) / self.camera.fy * z, z],
                       axis=-1)
        return cam @ self.T_base_cam[:3, :3].T + self.T_base_cam[:3, 3], z > 0

    def window(self, uv: np.ndarray, half_px: int) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of every pixel within half_px of pixel uv (a square, clipped to the image)."""
        u, v = int(round(uv[0])), int(round(uv[1]))
        r0, r1 = max(0, v - half_px), min(self.camera.height, v + half_px + 1)
        c0, c1 = max(0, u - half_px), min(self.camera.width, u + half_px + 1)
        rows, cols = np.mgrid[r0:r1, c0:c1]
        return rows.ravel(), cols.ravel()


def check_depth(depth_m: np.ndarray, camera: Pinhole | None = None) -> np.ndarray:
    """The depth image as float64 (H, W), refused unless 2-D, finite, within 0..MAX_DEPTH_M and,
    with a camera, of its size."""
    depth = np.asarray(depth_m, dtype=np.float64)
    if depth.ndim != 2 or min(depth.shape, default=0) == 0:
        raise EgomanError(f"a depth image must be a 2-D (H, W) array, got shape {depth.shape}")
    if camera is not None and depth.shape != (camera.height, camera.width):
        raise EgomanError(f"depth image is {depth.shape[1]} x {depth.shape[0]} pixels but its intrinsics are for "
                          f"{camera.width} x {camera.height}")
    if not np.all(np.isfinite(depth)):
        raise EgomanError(f"depth image has {int((~np.isfinite(depth)).sum())} values that are not finite "
                          "(0 marks a pixel without a return)")
    if depth.min() < 0 or depth.max() > MAX_DEPTH_M:
        raise EgomanError(f"depth values must lie in 0..{MAX_DEPTH_M:g} m, got {depth.min():g}..{depth.max():g}")
    return depth


def read_depth(path: str | Path) -> np.ndarray:
    """A depth image file: a .npy of (H, W) floats in metres (0: no return), read with the
    bounded reader (never unpickled; at most MAX_DEPTH_BYTES) and checked (check_depth)."""
    where = f"depth image {path}"
    try:
        with open(path, "rb") as fh:
            depth = read_npy(fh, where, MAX_DEPTH_BYTES, kinds="f")
    except OSError as e:
        raise EgomanError(f"cannot read {where}: {e.strerror or e}") from None
    try:
        return check_depth(depth)
    except EgomanError as e:
        raise EgomanError(f"{where}: {e}") from None


def read_pinhole(path: str | Path) -> Pinhole:
    """Pinhole intrinsics of a depth image from JSON: {"fx", "fy", "cx", "cy" (pixels, pixel
    centres at integer coordinates), "width", "height" (pixels)}."""
    where = f"intrinsics {path}"
    data = read_json(path, "intrinsics file")
    if problem := mapping_problem(data, PINHOLE_KEYS, PINHOLE_KEYS, "the file"):
        raise EgomanError(f"{where}: {problem}")
    values = {k: finite_number(data[k]) for k in ("fx", "fy", "cx", "cy")}
    for key, value in values.items():
        if value is None or (key in ("fx", "fy") and value <= 0):
            raise EgomanError(f"{where}: {key} must be a {'positive' if key in ('fx', 'fy') else 'finite'} number, "
                              f"got {shown(data[key])}")
    sizes = {k: data[k] for k in ("width", "height")}
    for key, size in sizes.items():
        if not (isinstance(size, int) and not isinstance(size, bool) and size > 0):
            raise EgomanError(f"{where}: {key} must be a positive integer, got {shown(size)}")
    return Pinhole(values["fx"], values["fy"], values["cx"], values["cy"], sizes["width"], sizes["height"])  # type: ignore[arg-type]
