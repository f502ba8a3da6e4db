"""A gymnasium environment around any SimTask.

Observation (a Dict): "qpos" and "qvel" of the arm joints, "gripper" state (0 open .. 1 closed
per arm), and "images": one uint8 (H, W, 3) image per requested camera (ego, front, wrist).
Action: absolute joint targets (within the joint limits) followed by one gripper command per
arm in [0, 1]. The intent text is in `info["intent"]`. `terminated` when the task succeeds,
`truncated` at the time limit. `render()` returns the `render_camera` image. `controller`
("stiff" | "compliant", see SimTask.set_controller) chooses how the joints follow the actions.
`force_guard_n`: under the compliant controller, the plan rollouts' force guard
(compose.force_guard): a joint target after which the robot's contact force exceeds it is taken
back, and the latest action's target is tried again after `guard_retry_s`. None: no guard.
`environment_state_names`: the object-state values to observe, by name, in that order (a
policy's dataset layout); None: all of sim.environment_state.ENVIRONMENT_STATE_NAMES.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from egoman_robot.compose.config import RolloutConfig
from egoman_robot.compose.force_guard import rollout_guard
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES, select_environment_state
from egoman_robot.sim.interface import CAMERAS, Controller, SimTask
from egoman_robot.sim.registry import make_task


class EgomanTaskEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 25}

    def __init__(self, task: str | SimTask, cameras: tuple[str, ...] = CAMERAS, image_size: tuple[int, int] = (128, 128),
                 max_episode_s: float = 12.0, render_mode: str | None = "rgb_array", render_camera: str = "front",
                 render_size: tuple[int, int] | None = None, controller: Controller | None = None,
                 force_guard_n: float | None = None, guard_retry_s: float = RolloutConfig.guard_retry_s,
                 environment_state_names: tuple[str, ...] | None = None):
        names = ENVIRONMENT_STATE_NAMES if environment_state_names is None else tuple(environment_state_names)
        self.environment_state_index = select_environment_state(names)  # checked before the task is built
        self.environment_state_names = names
        self.task = make_task(task) if isinstance(task, str) else task
        if controller is not None:  # else the task's own (a new task's: "stiff")
            self.task.set_controller(controller)
        self.force_guard = rollout_guard(force_guard_n, guard_retry_s, self.task.control_dt)
        self._accepted = np.zeros(0)  # the last joint target the guard accepted
        self.cameras, self.image_size = tuple(cameras), tuple(image_size)
        self.render_mode, self.render_camera = render_mode, render_camera
        self.render_size = tuple(render_size or image_size)
        self.max_steps = int(round(max_episode_s / self.task.control_dt))
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.task.control_dt))}
        robot = load_robot(self.task.info.robot)
        self.robot = robot
        arms = len(robot.arms)
        h, w = self.image_size
        observation: dict[str, spaces.Space] = {
            "qpos": spaces.Box(robot.stacked("q_min"), robot.stacked("q_max"), dtype=np.float64),
            "qvel": spaces.Box(-4.0 * robot.stacked("qd_max"), 4.0 * robot.stacked("qd_max"), dtype=np.float64),
            "gripper": spaces.Box(0.0, 1.0, (arms,), dtype=np.float64),
            # the object's pose, progress, grasp site and the tool (environment_state_names)
            "environment_state": spaces.Box(-np.inf, np.inf, (len(names),), dtype=np.float64),
        }
        if self.cameras:  # gymnasium has no empty Dict space: without cameras there is no "images" key
            observation["images"] = spaces.Dict({c: spaces.Box(0, 255, (h, w, 3), dtype=np.uint8) for c in self.cameras})
        self.observation_space: spaces.Dict = spaces.Dict(observation)
        self.action_space = spaces.Box(np.concatenate([robot.stacked("q_min"), np.zeros(arms)]),
                                       np.concatenate([robot.stacked("q_max"), np.ones(arms)]), dtype=np.float64)
        self._steps = 0

    @property
    def intent(self) -> str:
        return self.task.info.intents[0]

    def _observation(self) -> dict[str, Any]:
        qpos, qvel = self.observation_space["qpos"], self.observation_space["qvel"]
        assert isinstance(qpos, spaces.Box) and isinstance(qvel, spaces.Box)
        low, high, vlim = qpos.low, qpos.high, qvel.high
        h, w = self.image_size
        observation: dict[str, Any] = {
            # Clipped into the declared space: physics may sit a hair outside a joint limit.
            "qpos": np.clip(self.task.joint_positions(), low, high),
            "qvel": np.clip(self.task.joint_velocities(), -vlim, vlim),
            "gripper": np.clip(self.task.gripper_state(), 0.0, 1.0).astype(np.float64),
            "environment_state": self.task.environment_state()[self.environment_state_index],
        }
        if self.cameras:
            observation["images"] = {c: self.task.render(c, w, h) for c in self.cameras}
        return observation

    def _info(self) -> dict[str, Any]:
        return {"intent": self.intent, "task": self.task.info.name, "success": bool(self.task.success()),
                "progress": float(self.task.progress()), "sim_time": float(self.task.sim_time)}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        task_seed = int(self.np_random.integers(2**31 - 1)) if seed is None else seed
        self.task.reset(task_seed)
        self._steps = 0
        self._accepted = self.task.joint_positions()
        if self.force_guard is not None:
            self.force_guard.reset()
        return self._observation(), self._info()

    def step(self, action):
        action = np.clip(np.asarray(action, dtype=np.float64), self.action_space.low, self.action_space.high)
        n = len(self.robot.joint_names)
        guard = self.force_guard
        tried = guard is None or guard.trying()
        self.task.step(action[:n] if tried else self._accepted, action[n:])
        if guard is None or guard.after_step(self.task.step_contact_force(), tried):
            self._accepted = action[:n]
        self._steps += 1
        info = self._info()
        terminated = info["success"]
        truncated = self._steps >= self.max_steps and not terminated
        return self._observation(), float(terminated), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        h, w = self.render_size
        return self.task.render(self.render_camera, w, h)

    def close(self):
        self.task.close()
