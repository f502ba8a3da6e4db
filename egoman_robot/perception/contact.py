"""The predicted CONTACT moved onto what the robot's depth camera sees there.

`correct_contact` projects the predicted contact point into one depth image, takes the image's
points within `radius_m` of it (the local cloud) and fits, in this order:

- a support: a near-horizontal plane (the table) is set aside; what stands above it remains;
- a panel: the plane holding most of what remains, if it is wide in both directions;
- `bar`: points standing out of the panel towards the camera that line up (PCA): a bar handle.
  The contact moves onto the bar's axis (a circle fitted to its cross-section) at the point
  nearest the prediction, kept off the bar's ends (its posts); the grasp pinches the bar from
  the front (grasps.front_bar_grasp);
- `edge`: a panel without a bar whose top ends inside the local cloud: a thin plate with a free
  edge (a laptop lid). The contact goes onto the plate's side that the predicted motion pushes
  from, at least EDGE_PUSH_INSET_M below the edge; the predicted orientation is kept;
- `upright`: no panel, and the rest stands up (PCA axis near vertical): an object to take from
  above (a bottle). The contact goes onto its axis (a circle fitted just under its top),
  TOP_GRASP_BELOW_M below the top; the grasp points down (grasps.top_grasp);
- `surface`: none of these: the contact moves along the viewing ray onto the seen surface;
- `none`: the contact projects outside the image, or too few points have a return near it.

Only the depth image, its intrinsics and the camera pose are read.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from egoman_robot.perception.depth_image import DepthImage
from egoman_robot.perception.grasps import (
    EDGE_PUSH_INSET_M,
    FRONT_GRASP_TILT,
    TOP_GRASP_BELOW_M,
    UP,
    front_bar_grasp,
    top_grasp,
)
from egoman_robot.perception.local_geometry import Plane, fit_circle, fit_plane, principal_axes

Fitted = Literal["bar", "edge", "upright", "surface", "none"]
FITS: tuple[Fitted, ...] = ("bar", "edge", "upright", "surface", "none")
GRASPING_FITS: tuple[Fitted, ...] = ("bar", "upright")  # the gripper closes on these; the others are pushed


@dataclass(frozen=True)
class DepthAnchorConfig:
    """How the local geometry is read (metres, degrees, counts)."""

    radius_m: float = 0.12  # the local cloud: image points within this of the predicted contact
    plane_threshold_m: float = 0.004  # a plane's inliers lie within this of it
    ransac_iterations: int = 200
    ransac_seed: int = 0  # the fits are deterministic
    min_points: int = 30  # fewer points with a return near the contact: no correction
    min_panel_extent_m: float = 0.06  # a panel spans at least this in both directions (5..95 percentile)
    support_tilt_deg: float = 30.0  # a plane within this of horizontal is a support (a table)
    protrusion_m: float = 0.012  # a handle's points stand at least this far out of its panel
    min_bar_points: int = 15
    bar_band_m: float = 0.02  # a bar's points: within this of the front-most protruding point
    bar_elongation: float = 3.0  # a bar's spread along its axis over the spread across it, at least
    bar_end_margin_m: float = 0.02  # the grasp stays this far inside the bar's seen ends (its posts)
    bar_radius_m: tuple[float, float] = (0.003, 0.03)  # a fitted bar radius outside this is no bar
    circle_outlier_m: float = 0.003  # points this far off the first circle fit are left out of the second
    upright_tilt_deg: float = 30.0  # an upright object's axis lies within this of vertical
    upright_elongation: float = 1.5
    top_slab_m: tuple[float, float] = (0.004, 0.018)  # its cross-section: this far below the top
    top_grasp_below_m: float = TOP_GRASP_BELOW_M
    grasp_tilt_rad: float = FRONT_GRASP_TILT
    edge_inset_m: float = EDGE_PUSH_INSET_M
    plate_offset_m: float = 0.025  # the tool point behind a pushed plate's seen face (its thickness and the fingers)
    push_offset_m: float = 0.01  # the tool point in front of a plate pushed away from the camera


@dataclass(frozen=True, eq=False)
class ContactCorrection:
    """What the depth image did to one predicted contact (base frame, metres)."""

    fitted: Fitted
    predicted: np.ndarray  # (3,) the predicted contact (tool centre point)
    corrected: np.ndarray  # (3,) where the contact goes
    pixel: tuple[float, float] | None  # (u, v) where the prediction projects; None outside the image
    depth_m: float | None  # the image's depth there (planar z, m); None without a return
    points: int  # points in the local cloud
    approach_dir: np.ndarray | None = None  # (3,) unit: how the tool arrives; None keeps the predicted orientation
    closing_dir: np.ndarray | None = None  # (3,) unit: how the fingers close
    detail: dict | None = None  # the fit's numbers: bar axis and radius, panel normal, edge, top

    @property
    def shift_m(self) -> float:
        """How far the contact moved."""
        return float(np.linalg.norm(self.corrected - self.predicted))

    @property
    def grasps(self) -> bool:
        """Whether the gripper closes on what was fitted (a bar, an upright object)."""
        return self.fitted in GRASPING_FITS

    def to_dict(self) -> dict:
        def listed(v):
            return None if v is None else [round(float(x), 5) for x in v]

        return {"fitted": self.fitted, "pixel": listed(self.pixel), "depth_m": None if self.depth_m is None else
                round(self.depth_m, 5), "shift_m": round(self.shift_m, 5), "points": self.points,
                "predicted": listed(self.predicted), "corrected": listed(self.corrected),
                "approach_dir": listed(self.approach_dir), "closing_dir": listed(self.closing_dir),
                "detail": {k: listed(v) if isinstance(v, np.ndarray) else v for k, v in (self.detail or {}).items()}}


def local_cloud(image: DepthImage, point: np.ndarray, radius_m: float) -> np.ndarray:
    """(N, 3) base-frame points of the image within radius_m of `point` (3,)."""
    z = image.to_camera(point)[2]
    uv, _ = image.project(point)
    half = int(np.ceil(max(image.camera.fx, image.camera.fy) * radius_m / max(z - radius_m, 1e-3)))
    half = min(half, max(image.camera.width, image.camera.height))
    rows, cols = image.window(uv, half)
    pts, valid = image.points(rows, cols)
    pts = pts[valid]
    return pts[np.linalg.norm(pts - point, axis=1) < radius_m]


def _ray_hit(image: DepthImage, uv: np.ndarray) -> tuple[np.ndarray | None, float | None]:
    """The seen surface along the ray through pixel uv: the median depth of the 3 x 3 pixels
    around it with a return."""
    rows, cols = image.window(uv, 1)
    z = image.depth_m[rows, cols]
    z = z[z > 0]
    if not len(z):
        return None, None
    depth = float(np.median(z))
    c = image.camera
    ray = np.array([(uv[0] - c.cx) / c.fx, (uv[1] - c.cy) / c.fy, 1.0]) * depth
    return image.T_base_cam[:3, :3] @ ray + image.T_base_cam[:3, 3], depth


def _extent(points: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """5..95 percentile range (m) of the points along each of the (K, 3) directions."""
    proj = points @ directions.T
    return np.percentile(proj, 95, axis=0) - np.percentile(proj, 5, axis=0)


def _is_panel(plane: Plane, points: np.ndarray, config: DepthAnchorConfig) -> bool:
    inliers = points[plane.inliers]
    if len(inliers) < config.min_points:
        return False
    _, axes, _ = principal_axes(inliers)
    return bool(np.all(_extent(inliers, axes[:2]) >= config.min_panel_extent_m))


def _robust_circle(points_2d: np.ndarray, config: DepthAnchorConfig) -> tuple[np.ndarray, float] | None:
    fit = fit_circle(points_2d)
    if fit is None:
        return None
    keep = np.abs(np.linalg.norm(points_2d - fit[0], axis=1) - fit[1]) < config.circle_outlier_m
    if keep.sum() >= 3:
        fit = fit_circle(points_2d[keep]) or fit
    low, high = config.bar_radius_m
    return fit if low <= fit[1] <= high else None


def _bar(panel: Plane, points: np.ndarray, predicted: np.ndarray, config: DepthAnchorConfig) -> dict | None:
    """The bar standing out of the panel (normal towards the camera): its axis point nearest
    the prediction, axis and radius; None if the protrusions do not line up."""
    height = panel.height(points)
    out = points[height > config.protrusion_m]
    if len(out) < config.min_bar_points:
        return None
    front = height[height > config.protrusion_m].max()
    bar = out[panel.height(out) > front - config.bar_band_m]
    if len(bar) < config.min_bar_points:
        return None
    centroid, axes, spread = principal_axes(bar)
    if spread[0] < config.bar_elongation * max(spread[1], 1e-9):
        return None
    axis = axes[0] - (axes[0] @ panel.normal) * panel.normal  # a handle runs along its panel
    axis /= np.linalg.norm(axis)
    across = np.cross(axis, panel.normal)
    t = (bar - centroid) @ axis
    t_lo, t_hi = t.min(), t.max()
    inner = (t > t_lo + config.bar_end_margin_m) & (t < t_hi - config.bar_end_margin_m)
    section = bar[inner] if inner.sum() >= config.min_bar_points else bar
    rel = section - centroid
    circle = _robust_circle(np.column_stack([rel @ panel.normal, rel @ across]), config)
    if circle is None:
        return None
    (h, w), radius = circle
    lo, hi = t_lo + config.bar_end_margin_m, t_hi - config.bar_end_margin_m
    along = float(np.clip((predicted - centroid) @ axis, lo, hi)) if hi > lo else 0.5 * (t_lo + t_hi)
    point = centroid + h * panel.normal + w * across + along * axis
    return {"point": point, "axis": axis, "radius_m": round(radius, 5), "bar_points": int(len(bar)),
            "standoff_m": round(float(panel.height(point[None])[0]), 5),
            "seen_length_m": round(float(t_hi - t_lo), 4), "panel_normal": panel.normal}


def _edge(panel: Plane, points: np.ndarray, predicted: np.ndarray, motion: np.ndarray,
          config: DepthAnchorConfig) -> dict | None:
    """A free top edge of the panel inside the local cloud, and the pushing contact below it."""
    up = UP - (UP @ panel.normal) * panel.normal
    if np.linalg.norm(up) < 0.5:  # a plane this flat has no top edge to push below
        return None
    up /= np.linalg.norm(up)
    inliers = points[panel.inliers]
    top = float(((inliers - panel.point) @ up).max())
    offset = float(panel.height(predicted[None])[0])
    rel = predicted - panel.point - offset * panel.normal  # the prediction on the plane
    room = np.sqrt(max(config.radius_m ** 2 - offset ** 2, 0.0))  # the cloud's reach above it
    if top > rel @ up + room - 0.01:
        return None  # the plane goes on beyond the cloud: no edge seen
    height = min(float(rel @ up), top - config.edge_inset_m)
    behind = float(np.asarray(motion) @ panel.normal) > 0  # pushed towards the camera: from behind
    normal_offset = -config.plate_offset_m if behind else config.push_offset_m
    point = panel.point + rel - (rel @ up) * up + height * up + normal_offset * panel.normal
    return {"point": point, "panel_normal": panel.normal, "edge_above_m": round(top - float(rel @ up), 4),
            "side": "behind" if behind else "front"}


def _upright(points: np.ndarray, config: DepthAnchorConfig) -> dict | None:
    """An object standing up: its axis under the top and the top's height."""
    if len(points) < config.min_points:
        return None
    _, axes, spread = principal_axes(points)
    if abs(axes[0] @ UP) < np.cos(np.radians(config.upright_tilt_deg)):
        return None
    if spread[0] < config.upright_elongation * max(spread[1], 1e-9):
        return None
    top = float(points[:, 2].max())
    low, high = config.top_slab_m
    slab = points[(points[:, 2] < top - low) & (points[:, 2] > top - high)]
    circle = _robust_circle(slab[:, :2], config) if len(slab) >= config.min_bar_points else None
    if circle is None:
        return None
    (x, y), radius = circle
    return {"point": np.array([x, y, top - config.top_grasp_below_m]), "top_z": round(top, 5),
            "radius_m": round(radius, 5)}


def correct_contact(image: DepthImage, predicted: np.ndarray, motion: np.ndarray, closing_hint: np.ndarray,
                    config: DepthAnchorConfig = DepthAnchorConfig()) -> ContactCorrection:
    """The corrected contact for a predicted one (3,), base frame. `motion` (3,): the predicted
    tool motion from CONTACT to END (which side of a plate it pushes from); `closing_hint` (3,):
    the predicted closing direction (the free turn of a grasp from above, and which way round a
    bar is pinched)."""
    predicted = np.asarray(predicted, dtype=np.float64)
    uv, inside = image.project(predicted)
    if not inside:
        return ContactCorrection("none", predicted, predicted, None, None, 0, detail={"why": "outside the image"})
    pixel = (float(uv[0]), float(uv[1]))
    hit, depth = _ray_hit(image, uv)
    cloud = local_cloud(image, predicted, config.radius_m)
    if hit is None or len(cloud) < config.min_points:
        return ContactCorrection("none", predicted, predicted, pixel, depth, len(cloud),
                                 detail={"why": "too few points with a return"})

    def result(fitted: Fitted, fit: dict, approach=None, closing=None) -> ContactCorrection:
        detail = {k: v for k, v in fit.items() if k != "point"}
        return ContactCorrection(fitted, predicted, np.asarray(fit["point"]), pixel, depth, len(cloud), approach,
                                 closing, detail)

    rng = np.random.default_rng(config.ransac_seed)
    camera = image.camera_position
    rest = cloud
    plane = fit_plane(rest, config.plane_threshold_m, config.ransac_iterations, rng)
    if plane is not None and abs(plane.normal @ UP) > np.cos(np.radians(config.support_tilt_deg)):
        support = plane.oriented_towards(UP * 1e3)
        rest = rest[support.height(rest) > config.protrusion_m]  # what stands on the support
        plane = fit_plane(rest, config.plane_threshold_m, config.ransac_iterations, rng)
        if plane is not None and abs(plane.normal @ UP) > np.cos(np.radians(config.support_tilt_deg)):
            plane = None  # a second level surface (a shelf): no panel
    panel = plane.oriented_towards(camera) if plane is not None and _is_panel(plane, rest, config) else None
    if panel is not None:
        if (bar := _bar(panel, rest, predicted, config)) is not None:
            approach, closing = front_bar_grasp(bar["axis"], -panel.normal, config.grasp_tilt_rad)
            # Either way round pinches the bar; the predicted one keeps the wrist from turning half a turn.
            return result("bar", bar, approach, closing if closing @ closing_hint >= 0 else -closing)
        if (edge := _edge(panel, rest, predicted, motion, config)) is not None:
            return result("edge", edge)
    elif (upright := _upright(rest, config)) is not None:
        approach, closing = top_grasp(closing_hint)
        return result("upright", upright, approach, closing)
    return result("surface", {"point": hit})
