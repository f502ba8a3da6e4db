"""`egoman-robot robots`: list the robot specs that ship with the project."""

from __future__ import annotations

import argparse

from egoman_robot.robots.registry import list_robots, load_robot


def run(args: argparse.Namespace) -> int:
    for name in list_robots():
        spec = load_robot(name)
        joints = sum(arm.num_joints for arm in spec.arms)
        print(f"{name:16s} {len(spec.arms)} arm(s), {joints} joints  {spec.description}")
    return 0
