"""Camera models: the Aria FISHEYE624 of the raw RGB sensor (egoman-format.md §1.2) and the
pinhole of our simulated ego camera.

EgoMAN's 3D points live in the raw (unrotated) camera frame, while its JPGs are the
raw image rotated 90° clockwise; project_upright gives pixels in those JPGs, for either model.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from egoman_robot.egoman.rotations import R_UPRIGHT_RAW
from egoman_robot.errors import EgomanError
from egoman_robot.file_limits import finite_number, read_json, shown

_NUM_PARAMS = 15  # f, cu, cv, k0..k5, p0, p1, s0..s3
_ON_AXIS = 1e-9  # below this radius the ray direction is undefined; official code uses (1, 0)
# Ceilings of an intrinsics file: Aria's are f ~ 610 px, c ~ 704 px, |k| < 1, at 1408 x 1408.
_MAX_PARAM = 1e6
_MAX_IMAGE_SIDE = 1 << 16


@dataclass(frozen=True, eq=False)  # eq=False: comparing ndarray fields has no single truth value
class Fisheye624:
    params: np.ndarray  # (15,) [f, cu, cv, k0..k5, p0, p1, s0..s3]
    width: int  # raw image size in pixels
    height: int

    def __post_init__(self) -> None:
        params = np.array(self.params, dtype=np.float64).reshape(-1)
        if params.shape != (_NUM_PARAMS,):
            raise ValueError(f"FISHEYE624 needs {_NUM_PARAMS} parameters, got {params.size}")
        params.setflags(write=False)  # frozen means frozen, numbers included
        object.__setattr__(self, "params", params)

    @classmethod
    def fallback(cls) -> Fisheye624:
        """What the official visualiser uses without a JSON: f=500, c=(704,704), no distortion."""
        return cls(np.array([500.0, 704.0, 704.0] + [0.0] * 12), 1408, 1408)

    @property
    def f(self) -> float:
        return float(self.params[0])

    @property
    def cu(self) -> float:
        return float(self.params[1])

    @property
    def cv(self) -> float:
        return float(self.params[2])

    def project_raw(self, points_raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., 3) raw-frame points -> raw-image pixels (..., 2) and validity (...,).

        Invalid: z <= 0 (uv is NaN there) or outside the raw image (uv kept, for drawing).
        """
        p = np.asarray(points_raw, dtype=np.float64)
        f, cu, cv = self.params[:3]
        k = self.params[3:9]
        p0, p1 = self.params[9:11]
        s0, s1, s2, s3 = self.params[11:15]

        x, y, z = p[..., 0], p[..., 1], p[..., 2]
        in_front = z > 0
        z_safe = np.where(in_front, z, 1.0)
        a, b = x / z_safe, y / z_safe
        r = np.hypot(a, b)
        theta = np.arctan(r)
        # θd = θ + k0 θ³ + ... + k5 θ¹³, evaluated by Horner in θ².
        t2 = theta * theta
        poly = np.zeros_like(theta)
        for ki in k[::-1]:
            poly = (poly + ki) * t2
        theta_d = theta * (1.0 + poly)
        on_axis = r < _ON_AXIS
        r_safe = np.where(on_axis, 1.0, r)
        xr = theta_d * np.where(on_axis, 1.0, a / r_safe)
        yr = theta_d * np.where(on_axis, 0.0, b / r_safe)

        rd2 = xr * xr + yr * yr
        rd4 = rd2 * rd2
        tu = p0 * (2 * xr * xr + rd2) + 2 * p1 * xr * yr
        tv = p1 * (2 * yr * yr + rd2) + 2 * p0 * xr * yr
        u = f * (xr + tu + s0 * rd2 + s1 * rd4) + cu
        v = f * (yr + tv + s2 * rd2 + s3 * rd4) + cv

        uv = np.stack([u, v], axis=-1)
        uv[~in_front] = np.nan
        valid = in_front & (u >= 0) & (u < self.width) & (v >= 0) & (v < self.height)
        return uv, valid

    def project_upright(self, points_raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Like project_raw, but in pixels of the upright JPG: (u', v') = (H-1-v, u)."""
        uv, valid = self.project_raw(points_raw)
        return np.stack([self.height - 1 - uv[..., 1], uv[..., 0]], axis=-1), valid


@dataclass(frozen=True)
class Pinhole:
    """A pinhole camera of an UPRIGHT image (OpenCV: x right, y down, z forward; pixel centres
    at integer coordinates). Our simulated ego camera renders the upright image directly, so
    its 3D frame is Rz(+90°)·raw (egoman_robot/retarget/calibration.py) and project_upright
    takes raw-frame points like Fisheye624.project_upright does."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    @classmethod
    def from_fovy(cls, fovy_deg: float, width: int, height: int) -> Pinhole:
        """A MuJoCo camera: vertical field of view, square pixels, centred principal point."""
        f = (height / 2) / np.tan(np.radians(fovy_deg) / 2)
        return cls(float(f), float(f), (width - 1) / 2, (height - 1) / 2, int(width), int(height))

    def project(self, points_up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., 3) upright-frame points -> pixels (..., 2) and validity (...,).

        Invalid: z <= 0 (uv NaN there) or the point falls outside every pixel of the image.
        """
        p = np.asarray(points_up, dtype=np.float64)
        z = p[..., 2]
        in_front = z > 0
        z_safe = np.where(in_front, z, 1.0)
        uv = np.stack([self.fx * p[..., 0] / z_safe + self.cx, self.fy * p[..., 1] / z_safe + self.cy], axis=-1)
        uv[~in_front] = np.nan
        u, v = uv[..., 0], uv[..., 1]
        with np.errstate(invalid="ignore"):
            inside = (u >= -0.5) & (u < self.width - 0.5) & (v >= -0.5) & (v < self.height - 0.5)
        return uv, in_front & inside

    def project_upright(self, points_raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(..., 3) raw Aria-frame points -> upright-image pixels and validity (as Fisheye624)."""
        return self.project(np.asarray(points_raw, dtype=np.float64) @ R_UPRIGHT_RAW.T)

    def to_dict(self) -> dict:
        return {"model": "pinhole", "fx": self.fx, "fy": self.fy, "cx": self.cx, "cy": self.cy,
                "width": self.width, "height": self.height}


def upright_pixels(camera, points_raw: np.ndarray) -> tuple[tuple[int, int] | None, ...]:
    """(N, 3) raw-frame points -> integer upright pixels (the official np.round), None if not
    visible. `camera` is anything with project_upright (Pinhole, Fisheye624)."""
    uv, valid = camera.project_upright(np.asarray(points_raw, dtype=np.float64).reshape(-1, 3))
    return tuple((int(np.round(u)), int(np.round(v))) if ok else None for (u, v), ok in zip(uv, valid))


def read_intrinsics(path: str | Path) -> Fisheye624:
    """Read an EgoMAN `+cam_intri.json`: [[15 numbers], [W, H]] (at most MAX_CONFIG_BYTES; numbers
    finite and within _MAX_PARAM, sizes within _MAX_IMAGE_SIDE)."""
    data = read_json(path, "intrinsics file")
    expected = "expected [[f, cu, cv, k0..k5, p0, p1, s0..s3], [W, H]]"
    if not (isinstance(data, list) and len(data) == 2 and all(isinstance(d, list) for d in data)):
        raise EgomanError(f"{path}: {expected}")
    raw_params, size = data
    params = [finite_number(x) for x in raw_params]
    if len(params) != _NUM_PARAMS or any(x is None or abs(x) > _MAX_PARAM for x in params):
        raise EgomanError(f"{path}: the first entry must be {_NUM_PARAMS} finite numbers within ±{_MAX_PARAM:g}; {expected}")
    if len(size) != 2 or not all(isinstance(s, int) and not isinstance(s, bool) and 0 < s <= _MAX_IMAGE_SIDE for s in size):
        raise EgomanError(f"{path}: the image size must be two integers [W, H] in 1..{_MAX_IMAGE_SIDE}, got {shown(size)}")
    if raw_params[0] <= 0:
        raise EgomanError(f"{path}: focal length must be positive, got {raw_params[0]}")
    return Fisheye624(np.array(params, dtype=np.float64), size[0], size[1])
