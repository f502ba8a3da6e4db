"""A task as lerobot's evaluator steps it: one action per dataset frame, observations under
lerobot's environment keys (`agent_pos`, `environment_state`, `pixels`), `is_success` in the info.

Each step moves the joint target linearly from the previous action to this one over the control
steps of one frame, as the dataset's actions were recorded (export/frames.py) and as
policies/evaluate_policy.py replays them; images are rendered once per frame. `is_success`: the
task's rule met and, when max_contact_n is set, the episode's peak robot contact force within it.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from egoman_robot.compose.recording import DEFAULT_MAX_CONTACT_N, stride_for
from egoman_robot.envs.task_env import EgomanTaskEnv
from egoman_robot.errors import EgomanError
from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES, select_environment_state
from egoman_robot.sim.interface import DEFAULT_ROBOT_MESHES, RobotMeshes
from egoman_robot.sim.registry import TASKS, make_task
from egoman_robot.sim.render import RenderOptions

NAMESPACE = "egoman_robot_lerobot"
LEROBOT_ENV_IDS = {name: f"{NAMESPACE}/{name}" for name in TASKS}


class LeRobotTaskEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, task: str, fps: int = 20, cameras: tuple[str, ...] = (), image_size: tuple[int, int] = (128, 128),
                 controller: str = "compliant", robot_meshes: RobotMeshes = DEFAULT_ROBOT_MESHES, max_episode_s: float = 12.0,
                 max_contact_n: float | None = DEFAULT_MAX_CONTACT_N, render_mode: str | None = "rgb_array",
                 environment_state_names: tuple[str, ...] | None = None):
        if task not in TASKS:
            raise EgomanError(f"unknown task {task!r}; known tasks: {', '.join(TASKS)}")
        names = ENVIRONMENT_STATE_NAMES if environment_state_names is None else tuple(environment_state_names)
        select_environment_state(names)  # refused before the task is built
        sim = make_task(task, render_options=RenderOptions(robot_meshes=robot_meshes))
        sim.set_controller(controller)  # type: ignore[arg-type]  # checked by set_controller
        height, width = image_size
        self.inner = EgomanTaskEnv(sim, cameras=(), max_episode_s=max_episode_s, render_camera="front",
                                   render_size=(height, width), environment_state_names=names)
        self.stride = stride_for(fps, sim.control_dt)
        self.cameras, self.image_size = tuple(cameras), (height, width)
        self.max_contact_n = max_contact_n
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": fps}
        self.task_description = sim.info.intents[0]
        self.task = self.task_description  # lerobot reads either name
        robot = self.inner.robot
        n = len(robot.joint_names) + len(robot.arms)  # joint positions, then the grippers
        observation: dict[str, spaces.Space] = {
            "agent_pos": spaces.Box(-np.inf, np.inf, (n,), dtype=np.float64),
            "environment_state": spaces.Box(-np.inf, np.inf, (len(names),), dtype=np.float64),
        }
        if self.cameras:
            h, w = self.image_size
            observation["pixels"] = spaces.Dict({c: spaces.Box(0, 255, (h, w, 3), dtype=np.uint8) for c in self.cameras})
        self.observation_space = spaces.Dict(observation)
        self.action_space = self.inner.action_space
        self._previous = np.zeros(n)

    def _observation(self, inner: dict[str, Any]) -> dict[str, Any]:
        observation: dict[str, Any] = {"agent_pos": np.concatenate([inner["qpos"], inner["gripper"]]),
                                       "environment_state": inner["environment_state"]}
        if self.cameras:
            h, w = self.image_size
            observation["pixels"] = {c: self.inner.task.render(c, w, h) for c in self.cameras}
        return observation

    def _success(self, info: dict[str, Any]) -> bool:
        gentle = self.max_contact_n is None or self.inner.task.peak_contact_force() <= self.max_contact_n
        return bool(info["success"] and gentle)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        inner, info = self.inner.reset(seed=seed)
        self._previous = np.concatenate([inner["qpos"], inner["gripper"]])
        return self._observation(inner), {**info, "is_success": False}

    def step(self, action):
        action = np.clip(np.asarray(action, dtype=np.float64), self.action_space.low, self.action_space.high)
        reward, terminated, truncated = 0.0, False, False
        for i in range(1, self.stride + 1):
            target = self._previous + (action - self._previous) * (i / self.stride)
            inner, reward, terminated, truncated, info = self.inner.step(target)
            if terminated or truncated:
                break
        self._previous = action
        info = {**info, "is_success": self._success(info), "peak_contact_force_n": float(self.inner.task.peak_contact_force())}
        return self._observation(inner), reward, terminated, truncated, info

    def render(self):
        return self.inner.render() if self.render_mode == "rgb_array" else None

    def close(self):
        self.inner.close()


for _name, _id in LEROBOT_ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point="egoman_robot.envs.lerobot.env:LeRobotTaskEnv", kwargs={"task": _name})
