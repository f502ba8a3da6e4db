"""`egoman-robot tasks`: the simulated task suite, with intents and success rules."""

from __future__ import annotations

import argparse

from egoman_robot.sim.registry import list_tasks


def run(args: argparse.Namespace) -> int:
    for info in list_tasks():
        print(f"{info.name:24s} [{info.simulator}, {info.robot}]  success: {info.success_rule}")
        print(f"{'':24s} intents: " + " | ".join(info.intents))
    return 0
