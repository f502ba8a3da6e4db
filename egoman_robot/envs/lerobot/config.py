"""The `egoman` environment type of lerobot (`--env.type=egoman`): which task, at which rate,
with which cameras, controller and contact-force limit; the features lerobot maps to the
policy's (agent_pos -> observation.state, environment_state -> observation.environment_state,
pixels/<camera> -> observation.images.<camera>)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_ENV_STATE, OBS_IMAGES, OBS_STATE

from egoman_robot.compose.recording import DEFAULT_MAX_CONTACT_N
from egoman_robot.envs.lerobot.env import LEROBOT_ENV_IDS, NAMESPACE
from egoman_robot.errors import EgomanError
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES, select_environment_state
from egoman_robot.sim.interface import DEFAULT_ROBOT_MESHES, RobotMeshes
from egoman_robot.sim.registry import TASKS


@EnvConfig.register_subclass("egoman")
@dataclass
class EgomanEnvConfig(EnvConfig):
    task: str | None = "open-drawer"
    fps: int = 20  # the dataset's rate: one action per frame
    episode_length_s: float = 12.0
    cameras: str = ""  # comma-separated cameras the policy sees; "": none (a low-dimensional policy)
    image_height: int = 128
    image_width: int = 128
    controller: str = "compliant"  # as the export's rollouts
    robot_meshes: RobotMeshes = DEFAULT_ROBOT_MESHES
    max_contact_n: float = DEFAULT_MAX_CONTACT_N  # N; is_success also needs the peak within it; 0: the task rule alone
    # comma-separated object-state values the policy reads (its dataset's names); "": all of today's
    environment_state: str = ""
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise EgomanError(f"unknown task {self.task!r}; known tasks: {', '.join(TASKS)}")
        robot = load_robot(TASKS[self.task].info.robot)
        n = len(robot.joint_names) + len(robot.arms)
        self.features = {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(n,)),
                         "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(n,)),
                         "environment_state": PolicyFeature(type=FeatureType.ENV,
                                                            shape=(len(select_environment_state(self.state_names)),))}
        self.features_map = {ACTION: ACTION, "agent_pos": OBS_STATE, "environment_state": OBS_ENV_STATE}
        for camera in self.camera_names:
            key = f"pixels/{camera}"
            self.features[key] = PolicyFeature(type=FeatureType.VISUAL, shape=(self.image_height, self.image_width, 3))
            self.features_map[key] = f"{OBS_IMAGES}.{camera}"

    @property
    def state_names(self) -> tuple[str, ...]:
        names = tuple(n.strip() for n in self.environment_state.split(",") if n.strip())
        return names or ENVIRONMENT_STATE_NAMES

    @property
    def camera_names(self) -> tuple[str, ...]:
        return tuple(c.strip() for c in self.cameras.split(",") if c.strip())

    @property
    def package_name(self) -> str:
        return "egoman_robot.envs.lerobot"  # importing it registers the gymnasium ids

    @property
    def gym_id(self) -> str:
        return LEROBOT_ENV_IDS.get(self.task or "", f"{NAMESPACE}/{self.task}")

    @property
    def gym_kwargs(self) -> dict:
        return {"fps": self.fps, "cameras": self.camera_names, "image_size": (self.image_height, self.image_width),
                "controller": self.controller, "robot_meshes": self.robot_meshes, "max_episode_s": self.episode_length_s,
                "max_contact_n": self.max_contact_n if self.max_contact_n > 0 else None,
                "environment_state_names": self.state_names,
                "max_episode_steps": int(round(self.episode_length_s * self.fps))}
