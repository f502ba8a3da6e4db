"""Small geometric fits to a local point cloud (numpy least squares and PCA; metres).

`fit_plane`: the plane holding the most points (RANSAC on point triples, then a least-squares
refit to its inliers). `principal_axes`: PCA directions and spreads. `fit_circle`: the
algebraic least-squares circle through 2-D points (a cylinder's cross-section).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Plane:
    point: np.ndarray  # (3,) the inliers' centroid, metres
    normal: np.ndarray  # (3,) unit
    inliers: np.ndarray  # (N,) bool over the points it was fitted to

    def height(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) of (M, 3) points from the plane along its normal."""
        return (np.asarray(points) - self.point) @ self.normal

    def oriented_towards(self, viewpoint: np.ndarray) -> Plane:
        """The same plane with its normal pointing to the side `viewpoint` (3,) is on."""
        if self.height(viewpoint[None])[0] >= 0:
            return self
        return Plane(self.point, -self.normal, self.inliers)


def _refit(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centroid and unit normal (the direction of least spread) of (N, 3) points."""
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    return centroid, vt[2]


def fit_plane(points: np.ndarray, threshold_m: float, iterations: int, rng: np.random.Generator) -> Plane | None:
    """The plane within threshold_m of the most of the (N, 3) points; None for fewer than 3."""
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    if n < 3:
        return None
    best, best_count = np.zeros(n, dtype=bool), 0
    triples = rng.integers(0, n, size=(iterations, 3))
    for i, j, k in triples:
        normal = np.cross(points[j] - points[i], points[k] - points[i])
        norm = np.linalg.norm(normal)
        if norm < 1e-12:
            continue
        inliers = np.abs((points - points[i]) @ (normal / norm)) < threshold_m
        count = int(inliers.sum())
        if count > best_count:
            best, best_count = inliers, count
    if best_count < 3:
        return None
    centroid, normal = _refit(points[best])
    inliers = np.abs((points - centroid) @ normal) < threshold_m
    if inliers.sum() >= 3:
        centroid, normal = _refit(points[inliers])
    return Plane(centroid, normal, inliers)


def principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid (3,), principal directions (3, 3) as rows, largest spread first, and the
    standard deviations (3,) along them (m)."""
    points = np.asarray(points, dtype=np.float64)
    centroid = points.mean(axis=0)
    _, s, vt = np.linalg.svd(points - centroid, full_matrices=False)
    spread = np.zeros(3)
    spread[: len(s)] = s / np.sqrt(max(len(points), 1))
    return centroid, vt, spread


def fit_circle(points_2d: np.ndarray) -> tuple[np.ndarray, float] | None:
    """Centre (2,) and radius (m) of the least-squares circle x² + y² + D x + E y + F = 0
    through (N, 2) points (an arc is enough); None when they are too few or collinear."""
    p = np.asarray(points_2d, dtype=np.float64)
    if len(p) < 3:
        return None
    offset = p.mean(axis=0)  # centred for conditioning
    q = p - offset
    A = np.column_stack([q, np.ones(len(q))])
    b = -(q ** 2).sum(axis=1)
    solution, _, rank, _ = np.linalg.lstsq(A, b, rcond=None)
    if rank < 3:
        return None
    D, E, F = solution
    centre = np.array([-D / 2, -E / 2])
    r2 = centre @ centre - F
    if not np.isfinite(r2) or r2 <= 0:
        return None
    return centre + offset, float(np.sqrt(r2))
