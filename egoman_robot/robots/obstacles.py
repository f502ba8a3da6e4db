"""Scene obstacles for the robot to keep clear of: oriented boxes in the robot base frame.

A simulated scene lists its objects' collision geoms as boxes (their bounding boxes); a real
robot's depth camera gives a point cloud, made into boxes by `Obstacles.from_points` (one per
occupied voxel). The planner measures the robot's clearance to them (RobotModel.obstacle_clearance).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from egoman_robot.errors import EgomanError

VOXEL_M = 0.03  # m, the box size from_points makes


@dataclass(frozen=True, eq=False)
class Obstacles:
    """N oriented boxes, base frame, metres."""

    centers: np.ndarray  # (N, 3)
    rotations: np.ndarray  # (N, 3, 3) R_base_box
    half_sizes: np.ndarray  # (N, 3), >= 0
    names: tuple[str, ...] = field(default=())  # one per box, or none

    def __post_init__(self) -> None:
        n = len(self.centers)
        shapes = {"centers": (n, 3), "rotations": (n, 3, 3), "half_sizes": (n, 3)}
        for name, shape in shapes.items():
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape:
                raise EgomanError(f"obstacle {name} must have shape {shape}, got {value.shape}")
            if not np.all(np.isfinite(value)):
                raise EgomanError(f"obstacle {name} must be finite")
            object.__setattr__(self, name, value)
        if np.any(self.half_sizes < 0):
            raise EgomanError(f"obstacle half sizes must be >= 0, got {self.half_sizes.min()}")
        if self.names and len(self.names) != n:
            raise EgomanError(f"{len(self.names)} obstacle names for {n} boxes")

    def __len__(self) -> int:
        return len(self.centers)

    @classmethod
    def none(cls) -> Obstacles:
        return cls(np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3)))

    @classmethod
    def from_points(cls, points: np.ndarray, voxel_m: float = VOXEL_M) -> Obstacles:
        """One axis-aligned box per voxel (edge voxel_m) holding at least one of the (M, 3) points."""
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise EgomanError(f"obstacle points must have shape (M, 3), got {points.shape}")
        if not np.isfinite(voxel_m) or voxel_m <= 0:
            raise EgomanError(f"voxel size must be a positive number of metres, got {voxel_m}")
        points = points[np.all(np.isfinite(points), axis=1)]
        cells = np.unique(np.floor(points / voxel_m).astype(np.int64), axis=0)
        n = len(cells)
        return cls((cells + 0.5) * voxel_m, np.repeat(np.eye(3)[None], n, axis=0), np.full((n, 3), voxel_m / 2))

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(M,) metres from each of the (M, 3) points to the nearest box; negative inside one
        (inf without boxes)."""
        points = np.asarray(points, dtype=float)
        if not len(self):
            return np.full(len(points), np.inf)
        # Each point in each box's frame: (N, M, 3).
        local = np.einsum("nji,nmj->nmi", self.rotations, points[None] - self.centers[:, None])
        excess = np.abs(local) - self.half_sizes[:, None]
        outside = np.linalg.norm(np.maximum(excess, 0.0), axis=-1)
        inside = np.minimum(excess.max(axis=-1), 0.0)
        return (outside + inside).min(axis=0)
