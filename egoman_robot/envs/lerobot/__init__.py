"""Our tasks for lerobot's own evaluator, found by its plugin discovery:

    lerobot-eval --policy.path=POLICY --env.discover_packages_path=egoman_robot.envs.lerobot \\
        --env.type=egoman --env.task=open-drawer --seed=5000 --eval.n_episodes=20 --eval.batch_size=1

Importing this package registers the `egoman` EnvConfig (config.py), one gymnasium id per task
(env.py: the task at the dataset's rate, as policies/evaluate_policy.py runs it) and our policy
types (egoman_robot.lerobot_policies: the vision ACT that policies/train_policy.py trains), so one
discovery path serves both: lerobot reads the policy's type before it builds the env.
"""

import egoman_robot.lerobot_policies  # noqa: F401  (registers the policy types)
from egoman_robot.envs.lerobot.config import EgomanEnvConfig
from egoman_robot.envs.lerobot.env import LEROBOT_ENV_IDS, LeRobotTaskEnv

__all__ = ["LEROBOT_ENV_IDS", "EgomanEnvConfig", "LeRobotTaskEnv"]
