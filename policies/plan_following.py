"""The plan-following policy: the baseline every learned policy is compared against.

It acts with the PlanFollowingWrapper's reference action: the retargeted EgoMAN plan for the
current scene, executed open loop.

    python policies/plan_following.py --task open-cabinet --episodes 10
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import egoman_robot.envs  # noqa: F401  (registers the environments)
from egoman_robot.envs import ENV_IDS, PlanFollowingWrapper


class PlanFollowingPolicy:
    def __init__(self, env: PlanFollowingWrapper):
        self.env = env

    def __call__(self, observation) -> np.ndarray:
        return self.env.reference_action()


def evaluate(task: str, episodes: int, first_seed: int = 1000, cameras: tuple[str, ...] = ()) -> float:
    env = PlanFollowingWrapper(gym.make(ENV_IDS[task], cameras=cameras))
    policy, successes = PlanFollowingPolicy(env), 0
    for episode in range(episodes):
        obs, info = env.reset(seed=first_seed + episode)
        terminated = truncated = False
        while not (terminated or truncated):
            obs, reward, terminated, truncated, info = env.step(policy(obs))
        successes += int(info["success"])
        print(f"episode {episode + 1}/{episodes} seed {first_seed + episode}: {'success' if info['success'] else 'failure'}",
              flush=True)
    env.close()
    return successes / episodes


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--task", default="open-cabinet", choices=sorted(ENV_IDS))
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=1000)
    args = parser.parse_args()
    rate = evaluate(args.task, args.episodes, args.first_seed)
    print(f"plan-following success rate on {args.task}: {rate:.0%} over {args.episodes} episodes")


if __name__ == "__main__":
    main()
