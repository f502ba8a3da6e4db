"""The joint a grasped bar handle most likely moves on, from the same depth image.

A vertical bar on a panel is a door's: the door turns about a vertical axis at the panel's edge
farther from the bar (handles sit near the free edge); the edge is where the panel's points end
along the horizontal at the bar's height. A horizontal bar is a drawer's: it slides out along
the panel's normal, towards the camera. Both open towards the camera (the robot's side).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from egoman_robot.perception.contact import ContactCorrection
from egoman_robot.perception.depth_image import DepthImage
from egoman_robot.perception.grasps import UP


@dataclass(frozen=True)
class ArticulationConfig:
    """How a handle's joint is guessed (metres, degrees)."""

    vertical_deg: float = 30.0  # a bar within this of vertical is a door's, within this of level a drawer's
    face_m: float = 0.01  # the panel's points: within this of its plane
    band_m: float = 0.03  # ... and within this of the grasp's height
    reach_m: float = 0.8  # the panel is looked for this far along the horizontal either side of the bar
    gap_m: float = 0.04  # a gap this wide in the panel's points ends it (the bar's shadow is narrower)
    door_thickness_m: float = 0.02  # the hinge line lies this far behind the panel's seen face


@dataclass(frozen=True, eq=False)
class ArticulationGuess:
    """A joint in the base frame: "arc" about `axis` through `point` (a positive turn opens
    towards the camera), or "line" along `axis` (towards the camera)."""

    kind: Literal["arc", "line"]
    axis: np.ndarray  # (3,) unit
    point: np.ndarray | None  # (3,) on the hinge axis (arc)
    detail: dict

    def to_dict(self) -> dict:
        def listed(v):
            return None if v is None else [round(float(x), 5) for x in v]

        return {"kind": self.kind, "axis": listed(self.axis), "point": listed(self.point), **self.detail}


def _panel_extent(image: DepthImage, grasp: np.ndarray, normal: np.ndarray, side: np.ndarray,
                  config: ArticulationConfig) -> tuple[float, float] | None:
    """The panel's extent (m) along `side` from `grasp` (a point on its face), at its height."""
    uv, inside = image.project(grasp)
    if not inside:
        return None
    z = image.to_camera(grasp)[2]
    half_rows = int(np.ceil(image.camera.fy * config.band_m / z)) + 1
    half_cols = int(np.ceil(image.camera.fx * config.reach_m / z)) + 1
    v, u = int(round(uv[1])), int(round(uv[0]))
    rows, cols = np.mgrid[max(0, v - half_rows):min(image.camera.height, v + half_rows + 1),
                          max(0, u - half_cols):min(image.camera.width, u + half_cols + 1)]
    points, valid = image.points(rows.ravel(), cols.ravel())
    return _runs(points[valid] - grasp, normal, side, config)


def _runs(rel: np.ndarray, normal: np.ndarray, side: np.ndarray, config: ArticulationConfig
          ) -> tuple[float, float] | None:
    """The extent along `side` of the points on the panel's face (rel: points minus the grasp's
    projection onto the face) around 0, allowing gaps narrower than gap_m."""
    on_face = (np.abs(rel @ normal) < config.face_m) & (np.abs(rel[:, 2]) < config.band_m)
    s = np.sort(rel[on_face] @ side)
    s = s[np.abs(s) < config.reach_m]
    if len(s) < 2:
        return None
    breaks = np.flatnonzero(np.diff(s) > config.gap_m)
    starts, ends = np.r_[s[0], s[breaks + 1]], np.r_[s[breaks], s[-1]]
    near = np.abs(np.clip(0.0, starts, ends))  # each run's distance to the bar
    chosen = near < config.gap_m
    if not chosen.any():
        return None
    return float(starts[chosen].min()), float(ends[chosen].max())


def guess_articulation(image: DepthImage, correction: ContactCorrection,
                       config: ArticulationConfig = ArticulationConfig()) -> ArticulationGuess | None:
    """The joint of the bar a correction found (None for any other fit, or a bar neither upright
    nor level, or a door whose panel is not seen)."""
    if correction.fitted != "bar" or correction.detail is None:
        return None
    bar_axis, normal = np.asarray(correction.detail["axis"]), np.asarray(correction.detail["panel_normal"])
    towards = normal - (normal @ UP) * UP
    towards /= np.linalg.norm(towards)  # level, out of the panel towards the camera
    tilt = abs(float(bar_axis @ UP))
    if tilt < np.sin(np.radians(config.vertical_deg)):
        return ArticulationGuess("line", towards, None, {"handle": "level bar: a drawer"})
    if tilt < np.cos(np.radians(config.vertical_deg)):
        return None
    grasp = correction.corrected
    face = grasp - float(correction.detail["standoff_m"]) * towards  # the grasp's foot on the panel
    side = np.cross(UP, towards)
    extent = _panel_extent(image, face, towards, side, config)
    if extent is None:
        return None
    lo, hi = extent
    far = lo if abs(lo) > abs(hi) else hi
    hinge = face + far * side - config.door_thickness_m * towards
    axis = UP if float(np.cross(UP, grasp - hinge) @ towards) > 0 else -UP  # a positive turn opens towards us
    return ArticulationGuess("arc", axis, hinge, {"handle": "upright bar: a door", "panel_m": [round(lo, 4), round(hi, 4)],
                                                  "radius_m": round(float(np.linalg.norm((grasp - hinge)[:2])), 4)})
