"""Rigid-body inverse dynamics of a robosuite arm, for torque-limited timing.

Pinocchio builds the model straight from robosuite's MJCF (robots/<name>/robot.xml): the
arm's bodies, inertias and joints, without gripper (robosuite adds that separately) and
without MuJoCo's joint armature, damping and friction. Checked: Panda (nq 7), UR5e (6) and
IIWA (7) load, with gravity torques of tens of N m at the shoulder (Panda joint 2 at
q2 = 0.5 rad: -23 N m). Torque limits are not in these files (Pinocchio reads inf): they come
from the robot spec (Panda: 87, 87, 87, 87, 12, 12, 12 N m).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pinocchio as pin


def robosuite_robots_dir() -> Path:
    """robosuite's robots asset folder, found without importing robosuite (import is slow
    and prints warnings; we only need its files)."""
    spec = importlib.util.find_spec("robosuite")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("robosuite is not installed: its arm MJCF assets are needed")
    return Path(next(iter(spec.submodule_search_locations))) / "models" / "assets" / "robots"


class ArmDynamics:
    """Inverse dynamics tau = M(q) qdd + C(q, qd) qd + g(q) by Pinocchio's RNEA."""

    def __init__(self, mjcf_path: str | Path) -> None:
        path = Path(mjcf_path)
        if not path.is_file():
            raise FileNotFoundError(f"no MJCF file at {path}")
        self.model = pin.buildModelFromMJCF(str(path))
        if self.model.nq != self.model.nv:
            raise ValueError(f"{path}: nq={self.model.nq} != nv={self.model.nv}; only plain revolute/prismatic arms")
        self.data = self.model.createData()
        self.path = path

    @classmethod
    def from_robosuite(cls, robot_name: str) -> ArmDynamics:
        """E.g. "panda", "ur5e", "iiwa" (robosuite's asset folder names, case-insensitive)."""
        robots = robosuite_robots_dir()
        path = robots / robot_name.lower() / "robot.xml"
        if not path.is_file():
            known = sorted(p.parent.name for p in robots.glob("*/robot.xml"))
            raise ValueError(f"no robosuite arm {robot_name!r}; known: {', '.join(known)}")
        return cls(path)

    @property
    def num_joints(self) -> int:
        return int(self.model.nv)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self.model.names[i] for i in range(1, self.model.njoints))  # 0 is "universe"

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """(n,) joint torques in N m. Matches toppra's JointTorqueConstraint callback."""
        q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
        return pin.rnea(self.model, self.data, q, qd, qdd).copy()

    def gravity(self, q: np.ndarray) -> np.ndarray:
        zeros = np.zeros(self.num_joints)
        return self.inverse_dynamics(q, zeros, zeros)

    def torques(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """(M, n) torques along a sampled trajectory (rows of q, qd, qdd)."""
        return np.array([self.inverse_dynamics(a, b, c) for a, b, c in zip(q, qd, qdd)])
