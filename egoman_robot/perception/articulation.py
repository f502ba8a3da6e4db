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

LINE_SAMPLES = 33  # points along the panel's line that set the pixel window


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
    # The pixels around the panel's line at the grasp's height: seen at a slant and from above,
    # that line crosses the image rows, so the window spans the rows its projection covers.
    line = grasp + np.linspace(-config.reach_m, config.reach_m, LINE_SAMPLES)[:, None] * side
    cam = image.to_camera(line)
    ahead = cam[:, 2] > 1e-3
    u = image.camera.fx * cam[ahead, 0] / cam[ahead, 2] + image.camera.cx
    v = image.camera.fy * cam[ahead, 1] / cam[ahead, 2] + image.camera.cy
    margin = int(np.ceil(image.camera.fy * config.band_m / image.to_camera(grasp)[2])) + 1
    r0, r1 = int(np.floor(v.min())) - margin, int(np.ceil(v.max())) + margin
    c0, c1 = int(np.floor(u.min())), int(np.ceil(u.max()))
    rows, cols = np.mgrid[max(0, r0):min(image.camera.height, r1 + 1), max(0, c0):min(image.camera.width, c1 + 1)]
    points, valid = image.points(rows.ravel(), cols.ravel())
    return _runs(points[valid], image.camera_position, grasp, normal, side, config)


def _runs(points: np.ndarray, camera: np.ndarray, face: np.ndarray, normal: np.ndarray, side: np.ndarray,
          config: ArticulationConfig) -> tuple[float, float] | None:
    """The extent along `side` of the panel through `face` (normal `normal`, towards the camera)
    around the bar, allowing gaps narrower than gap_m. Each pixel counts where its ray meets the
    panel's plane: a point on the plane is the panel; a point in front of it (another object,
    the bar) hides the panel without ending it, so the gaps it fills are bridged; a point behind
    the plane, or none, is beyond the panel. Only the panel's own points set the extent."""
    ray = points - camera
    along = ray @ normal
    usable = np.abs(along) > 1e-9
    t = np.where(usable, ((face - camera) @ normal) / np.where(usable, along, 1.0), -1.0)
    hit = camera + t[:, None] * ray  # where each pixel's ray meets the panel's plane
    rel = hit - face
    in_band = usable & (t > 0) & (np.abs(rel[:, 2]) < config.band_m) & (np.abs(rel @ side) < config.reach_m)
    offset = (points - hit) @ normal  # > 0: nearer the camera than the plane
    on_face = in_band & (np.abs(offset) < config.face_m)
    if on_face.sum() < 2:
        return None
    s = np.sort(rel[on_face | (in_band & (offset >= config.face_m))] @ side)  # the panel and what hides it
    breaks = np.flatnonzero(np.diff(s) > config.gap_m)
    starts, ends = np.r_[s[0], s[breaks + 1]], np.r_[s[breaks], s[-1]]
    near = np.abs(np.clip(0.0, starts, ends))  # each run's distance to the bar
    chosen = near < config.gap_m
    if not chosen.any():
        return None
    lo, hi = starts[chosen].min(), ends[chosen].max()
    panel = rel[on_face] @ side
    panel = panel[(panel >= lo) & (panel <= hi)]  # the run ends where the panel's own points do
    if len(panel) < 2:
        return None
    return float(panel.min()), float(panel.max())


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
