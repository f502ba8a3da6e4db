"""The dataset's features, and a rollout cut into frames at the dataset's rate.

Frame j is the robot after control step j * stride (stride = control steps per frame):
`observation.state` = measured joint positions and gripper states, the cameras' images of that
moment, and `action` = the absolute joint targets and gripper commands of step (j + 1) * stride,
the target the next `stride` control steps lead to. A policy that replays the actions, moving
its target linearly from one to the next over `stride` steps (policies/evaluate_policy.py),
reproduces the rollout's reference. `observation.contact_force` = the largest robot contact
normal force (N) over the control steps frame j stands for, j * stride ... (j + 1) * stride - 1
(the last frame: up to the rollout's end). `observation.environment_state` = the object's state
(sim.environment_state) of that moment, as the state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from egoman_robot.errors import EgomanError
from egoman_robot.export.keys import ACTION, CONTACT_FORCE, ENVIRONMENT_STATE, IMAGE_PREFIX, PROVENANCE, STATE
from egoman_robot.robots.spec import RobotSpec
from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES

if TYPE_CHECKING:  # frames only read a rollout's arrays; no simulator import here
    from egoman_robot.compose.execution import Rollout



def state_names(robot: RobotSpec) -> list[str]:
    grippers = ["gripper"] if len(robot.arms) == 1 else [f"{arm.name}_gripper" for arm in robot.arms]
    return list(robot.joint_names) + grippers


def dataset_features(robot: RobotSpec, cameras: tuple[str, ...], image_size: tuple[int, int]) -> dict[str, dict]:
    """lerobot feature specs: state and action vectors, the object's state, the contact force, one
    video per camera, provenance."""
    names = state_names(robot)
    features: dict[str, dict] = {
        STATE: {"dtype": "float32", "shape": (len(names),), "names": names},
        ACTION: {"dtype": "float32", "shape": (len(names),), "names": names},
        ENVIRONMENT_STATE: {"dtype": "float32", "shape": (len(ENVIRONMENT_STATE_NAMES),),
                            "names": list(ENVIRONMENT_STATE_NAMES)},
        CONTACT_FORCE: {"dtype": "float32", "shape": (1,), "names": ["contact_force_n"]},
    }
    for camera in cameras:
        features[IMAGE_PREFIX + camera] = {"dtype": "video", "shape": (image_size[0], image_size[1], 3),
                                           "names": ["height", "width", "channels"]}
    for key in PROVENANCE:
        features[key] = {"dtype": "int64", "shape": (1,), "names": None}
    return features


@dataclass(frozen=True)
class EpisodeFrames:
    """One episode at the dataset's rate: what the writer turns into lerobot frames."""

    state: np.ndarray  # (F, n + A) float32
    action: np.ndarray  # (F, n + A) float32
    images: dict[str, np.ndarray]  # camera -> (F, H, W, 3) uint8
    contact_force: np.ndarray  # (F, 1) float32, N: the largest robot contact normal force over each frame's steps
    environment_state: np.ndarray  # (F, E) float32, the object's state at each frame

    def __len__(self) -> int:
        return len(self.state)


def frames_from_rollout(rollout: Rollout, stride: int) -> EpisodeFrames:
    """Subsample a rollout recorded with image_every=stride into dataset frames."""
    steps = len(rollout.t)
    at = np.arange(0, steps, stride)
    if not np.array_equal(rollout.frame_steps, at):
        raise EgomanError("rollout frames (images, object state) were not recorded every `stride` steps")
    target = np.minimum(at + stride, steps - 1)
    state = np.hstack([rollout.q[at], rollout.gripper_state[at]]).astype(np.float32)
    action = np.hstack([rollout.action_q[target], rollout.action_gripper[target]]).astype(np.float32)
    force = np.maximum.reduceat(rollout.contact_force, at) if steps else np.zeros(0)  # steps at[j] .. at[j + 1] - 1
    return EpisodeFrames(state, action, dict(rollout.images), force.reshape(-1, 1).astype(np.float32),
                         rollout.environment_state.astype(np.float32))
