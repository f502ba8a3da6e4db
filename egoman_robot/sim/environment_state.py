"""The object state a low-dimensional policy observes: one layout for every task.

Base frame, metres and radians: the target object's pose (position, then a unit quaternion
w, x, y, z with w >= 0), the task's progress variable (door or lid angle, drawer travel, lift
height: sim.interface.SimTask.progress), and the acting hand's grasp site position.
"""

from __future__ import annotations

import numpy as np

ENVIRONMENT_STATE_NAMES = ("object_x", "object_y", "object_z", "object_qw", "object_qx", "object_qy", "object_qz",
                           "progress", "grasp_x", "grasp_y", "grasp_z")


def environment_state(object_pos: np.ndarray, object_rot: np.ndarray, progress: float, grasp_pos: np.ndarray
                      ) -> np.ndarray:
    """(len(ENVIRONMENT_STATE_NAMES),) float64 from a (3,) position, a (3, 3) R_base_object,
    the progress value and a (3,) grasp site position."""
    import mujoco  # here: this module's names are read by the exporter's light modules

    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(object_rot, dtype=float).reshape(9))
    if quat[0] < 0:  # q and -q are one rotation: keep the one a policy sees change smoothly near identity
        quat = -quat
    return np.concatenate([np.asarray(object_pos, float), quat, [float(progress)], np.asarray(grasp_pos, float)])
