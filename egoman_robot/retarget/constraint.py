"""Articulation constraints for `snap` retargeting: from CONTACT on, the tool follows the
object's own degree of freedom (a hinge's circle or a slide's line) as far along it as the
predicted manipulation goes. The prediction decides which object, when and how far; the scene's
known joint decides the exact path, as its grasp site decides the exact handle.

Without this, a few centimetres of error in a predicted door arc make a stiff arm fight the
hinge (hundreds of newtons) and slip off the handle.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class Articulation:
    kind: str  # "arc" (about a hinge) | "line" (a slide or a lift)
    axis: np.ndarray  # (3,) unit: the hinge axis (arc, right-hand rule), or the direction of motion (line)
    point: np.ndarray | None = None  # (3,) a point on the hinge axis (arc)
    amount: float = 0.0  # the object's intended travel (rad / m): its sign says which way is forward

    def __post_init__(self) -> None:
        if self.kind not in ("arc", "line"):
            raise ValueError(f"articulation kind must be 'arc' or 'line', not {self.kind!r}")
        if self.kind == "arc" and self.point is None:
            raise ValueError("an arc needs a point on its hinge axis")


def _signed_angle(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """Angle from a (3,) to each b (T, 3) about axis, all perpendicular to it."""
    return np.arctan2(np.cross(a, b) @ axis, b @ a)


def constrain_tool_path(pos: np.ndarray, rot: np.ndarray, contact: int, end: int,
                        art: Articulation) -> tuple[np.ndarray, np.ndarray]:
    """Steps contact..end of a (T, 3)/(T, 3, 3) tool path moved onto the articulation, which starts
    at the tool's CONTACT pose. Progress along it is the predicted one, made monotone (never back)
    in the forward direction."""
    pos, rot = pos.copy(), rot.copy()
    steps = np.arange(contact, min(end, len(pos) - 1) + 1)
    g, R0 = pos[contact].copy(), rot[contact].copy()
    axis = art.axis / np.linalg.norm(art.axis)
    forward = 1.0 if art.amount >= 0 else -1.0
    if art.kind == "arc":
        rel = g - art.point
        radial0 = rel - (rel @ axis) * axis
        v = pos[steps] - art.point
        radial = v - (v @ axis)[:, None] * axis
        theta = forward * np.maximum.accumulate(np.maximum(forward * _signed_angle(radial0, radial, axis), 0.0))
        turns = Rotation.from_rotvec(theta[:, None] * axis[None, :])
        pos[steps] = art.point + (rel @ axis) * axis + turns.apply(radial0)
        rot[steps] = turns.as_matrix() @ R0
    else:
        s = forward * np.maximum.accumulate(np.maximum(forward * ((pos[steps] - g) @ axis), 0.0))
        pos[steps] = g + s[:, None] * axis
        rot[steps] = R0
    return pos, rot
