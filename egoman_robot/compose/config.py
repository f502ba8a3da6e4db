"""What an episode is asked for, importable without the simulators: the retargeting modes of
an episode, how a rollout runs, and the name of a scene's ego image file."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from egoman_robot.compose.target_noise import TargetNoise
from egoman_robot.errors import EgomanError
from egoman_robot.sim.interface import Controller

# How the plan meets the object: "rigid" trusts the prediction through the calibration alone;
# "anchored" puts the CONTACT on the task's grasp site; "snap" on the known grasp site nearest the
# predicted CONTACT (the prediction picks the object, the scene its handle); "depth" where the
# robot's own depth frame sees a handle, edge or object at the predicted CONTACT (no scene knowledge).
EpisodeMode = Literal["rigid", "anchored", "snap", "depth"]
EPISODE_MODES: tuple[EpisodeMode, ...] = ("rigid", "anchored", "snap", "depth")


@dataclass(frozen=True)
class RolloutConfig:
    cameras: tuple[str, ...] = ()  # cameras recorded every `image_every` steps (none: fastest)
    image_size: tuple[int, int] = (128, 128)  # (height, width)
    image_every: int = 1  # control steps between recorded frames: the cameras' images and the object state
    # these of `cameras` are rendered only at every `sparse_every`-th recorded frame (a recording's
    # views beside its video; Rollout.image_steps has each camera's steps)
    sparse_cameras: tuple[str, ...] = ()
    sparse_every: int = 1
    settle_s: float = 1.0
    controller: Controller = "stiff"  # how the task's joints follow the targets (sim.interface.Controller)
    # compliant only: above this robot contact force (N) the arm yields and the reference waits,
    # for at most guard_wait_s in all; a reference not finished by then ends the rollout there.
    force_guard_n: float = 100.0
    guard_retry_s: float = 0.1  # held this long before the refused reference step is tried again
    guard_wait_s: float = 3.0
    progress: Callable[[int, int], None] | None = None  # called with (step, total) for long rollouts
    # offsets added to the sent joint targets (the recorded action_q stays the reference's); default none
    target_noise: TargetNoise = TargetNoise()

    def __post_init__(self) -> None:
        if self.image_every < 1 or self.sparse_every < 1:
            raise EgomanError(f"frame strides must be at least 1, not image_every {self.image_every}, "
                              f"sparse_every {self.sparse_every}")
        if not set(self.sparse_cameras) <= set(self.cameras):
            raise EgomanError(f"sparse cameras {', '.join(self.sparse_cameras)} must be among the recorded cameras "
                              f"({', '.join(self.cameras) or 'none'})")


def scene_image_name(task: str, seed: int) -> str:
    """The file name of a scene's ego image beside a prediction made from it."""
    return f"{task}_{seed}.png"
