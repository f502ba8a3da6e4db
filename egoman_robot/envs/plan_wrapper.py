"""Attach a plan (or a prediction, retargeted on every reset) to an EgomanTaskEnv and expose
the plan's reference action for the current step."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from egoman_robot.compose.episodes import EpisodeConfig, plan_for_task
from egoman_robot.compose.execution import reference_for_task
from egoman_robot.egoman.types import Prediction
from egoman_robot.envs.task_env import EgomanTaskEnv
from egoman_robot.errors import EgomanError
from egoman_robot.plan.plan_file import Plan
from egoman_robot.timing.limits import JointLimits


class PlanFollowingWrapper(gym.Wrapper):
    """`reference_action()` -> the action (joint targets + gripper) the plan asks for now.

    With `plan`, that plan is followed after every reset. Without it, each reset plans anew for
    the new scene: from `prediction` if given, else from the task's scripted demonstration.
    """

    def __init__(self, env: gym.Env, plan: Plan | None = None, prediction: Prediction | None = None,
                 episode_config: EpisodeConfig = EpisodeConfig()):
        super().__init__(env)
        self.fixed_plan, self.prediction, self.episode_config = plan, prediction, episode_config
        if not isinstance(env.unwrapped, EgomanTaskEnv):
            raise EgomanError(f"a plan can only be followed in an EgomanTaskEnv, not {type(env.unwrapped).__name__}")
        self.task_env: EgomanTaskEnv = env.unwrapped
        self.limits = JointLimits.from_spec(self.task_env.robot)
        self.plan: Plan | None = None
        self._targets: np.ndarray | None = None  # (M, n) joint targets at the control rate, set by reset
        self._gripper: np.ndarray | None = None  # (M, A)
        self._step = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        task = self.task_env.task
        if self.fixed_plan is not None:
            self.plan = self.fixed_plan
        else:
            scene_seed = seed if seed is not None else int(self.env.unwrapped.np_random.integers(2**31 - 1))
            _, ranked = plan_for_task(task, scene_seed, self.episode_config, self.prediction)
            self.plan = ranked[0].plan
            obs, info = self.env.reset(seed=scene_seed, options=options)  # planning reset the scene: start clean
        reference, self._gripper, _ = reference_for_task(self.plan, task.control_dt, self.limits)
        self._targets = reference.q
        self._step = 0
        info["plan_duration_s"] = self.plan.duration
        return obs, info

    def reference_action(self) -> np.ndarray:
        if self._targets is None or self._gripper is None:
            raise EgomanError("no plan yet: reset() the environment first")
        k = min(self._step, len(self._targets) - 1)  # after the plan: hold its last target
        return np.concatenate([self._targets[k], self._gripper[k]])

    def step(self, action):
        self._step += 1
        return self.env.step(action)
