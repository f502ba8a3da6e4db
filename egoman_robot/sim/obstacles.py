"""A MuJoCo scene's objects as obstacles for the planner: the bounding box of every collision
geom that is not the robot's and stands on the table (the table, the floor and the room are the
planner's own table)."""

from __future__ import annotations

import mujoco
import numpy as np

from egoman_robot.robots.obstacles import Obstacles

BELOW_TABLE_M = 0.02  # a geom reaching further below the table top is the table, its legs or the room


def scene_obstacles(model: mujoco.MjModel, data: mujoco.MjData, robot_geoms: np.ndarray, T_base_world: np.ndarray,
                    table_height: float) -> Obstacles:
    """The collision geoms outside `robot_geoms` ((ngeom,) bool) as boxes in the base frame
    (T_base_world maps world points into it), at the state in `data` (after kinematics)."""
    collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    solid = model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE
    R_bw, t_bw = T_base_world[:3, :3], T_base_world[:3, 3]
    centers, rotations, halves, names = [], [], [], []
    for g in np.flatnonzero(collides & solid & ~robot_geoms):
        R_wg = data.geom_xmat[g].reshape(3, 3)
        R = R_bw @ R_wg
        center = R_bw @ (data.geom_xpos[g] + R_wg @ model.geom_aabb[g, :3]) + t_bw
        half = model.geom_aabb[g, 3:]
        if center[2] - (np.abs(R) @ half)[2] < table_height - BELOW_TABLE_M:  # its lowest point
            continue
        centers.append(center)
        rotations.append(R)
        halves.append(half)
        names.append(model.geom(g).name or model.body(model.geom_bodyid[g]).name)
    if not centers:
        return Obstacles.none()
    return Obstacles(np.array(centers), np.array(rotations), np.array(halves), tuple(names))
