"""The simulated tasks' names, importable without a simulator (sim.registry maps each to its class;
tests/sim keeps the two equal)."""

from __future__ import annotations

MUJOCO_TASK_NAMES = ("open-cabinet", "open-drawer", "close-laptop", "open-fridge", "pick-bottle", "kitchen")
ROBOSUITE_TASK_NAMES = ("robosuite-door", "robosuite-lift", "robosuite-two-arm-lift")
TASK_NAMES = MUJOCO_TASK_NAMES + ROBOSUITE_TASK_NAMES
