"""gymnasium environments, one id per task: `gymnasium.make("egoman_robot/OpenCabinet-v0")`
after `import egoman_robot.envs` (or `gymnasium.make("egoman_robot.envs:egoman_robot/OpenCabinet-v0")`)."""

from __future__ import annotations

import gymnasium as gym

from egoman_robot.envs.plan_wrapper import PlanFollowingWrapper
from egoman_robot.envs.task_env import EgomanTaskEnv
from egoman_robot.sim.registry import TASKS


def env_id(task_name: str) -> str:
    """"open-cabinet" -> "egoman_robot/OpenCabinet-v0"."""
    return "egoman_robot/" + "".join(part.capitalize() for part in task_name.split("-")) + "-v0"


ENV_IDS = {name: env_id(name) for name in TASKS}

for _name, _id in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(id=_id, entry_point="egoman_robot.envs.task_env:EgomanTaskEnv", kwargs={"task": _name})

__all__ = ["ENV_IDS", "EgomanTaskEnv", "PlanFollowingWrapper", "env_id"]
