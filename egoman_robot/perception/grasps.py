"""How a parallel gripper takes the structures perception finds; the simulated tasks' grasp
sites follow the same conventions (egoman_robot/sim/tasks), so there is one home for them."""

from __future__ import annotations

import numpy as np

# A bar handle is taken from the front, the gripper pitched this much downwards: pointing
# level, a Panda needs joint 5 within ~0.15 rad of its limit (little room to turn with a door);
# 30 deg down it keeps ~0.6 rad on every joint. The fingers still close across the bar.
FRONT_GRASP_TILT = np.radians(30.0)
# An upright object (a bottle) is taken from above: the tool point this far below its top, so
# the hand clears the top by about 1 cm.
TOP_GRASP_BELOW_M = 0.016
# A thin plate pushed near its free edge (a laptop lid): the fingertips this far inside the edge.
EDGE_PUSH_INSET_M = 0.03
UP = np.array([0.0, 0.0, 1.0])  # base frame


def _unit(v: np.ndarray) -> np.ndarray:
    return np.asarray(v, dtype=np.float64) / np.linalg.norm(v)


def front_bar_grasp(bar_axis: np.ndarray, into_panel: np.ndarray, tilt: float = FRONT_GRASP_TILT
                    ) -> tuple[np.ndarray, np.ndarray]:
    """(approach, closing), unit, base frame, for pinching a bar from its front: the approach
    is the horizontal direction into the panel pitched `tilt` (rad) down, the fingers close
    across the bar (perpendicular to it and to the approach)."""
    level = np.asarray(into_panel, dtype=np.float64) - (np.asarray(into_panel) @ UP) * UP
    approach = np.cos(tilt) * _unit(level) - np.sin(tilt) * UP
    return approach, _unit(np.cross(bar_axis, approach))


def top_grasp(closing_hint: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(approach, closing) for taking an upright object from above: straight down, the fingers
    closing along the horizontal direction nearest closing_hint (3,)."""
    level = np.asarray(closing_hint, dtype=np.float64) - (np.asarray(closing_hint) @ UP) * UP
    if np.linalg.norm(level) < 1e-6:
        level = np.array([0.0, 1.0, 0.0])
    return -UP, _unit(level)
