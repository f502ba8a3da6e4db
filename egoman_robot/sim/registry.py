"""Simulated tasks by name: TASKS maps a name to a class whose constructor builds an instance
(each class has a class attribute `info`): our MuJoCo tasks (MUJOCO_TASKS: the five
single-object tasks and the kitchen) and the robosuite adapters (sim/robosuite_tasks.py)."""

from __future__ import annotations

from egoman_robot.errors import EgomanError
from egoman_robot.sim.interface import SimTask, TaskInfo
from egoman_robot.sim.mujoco_task import MujocoTask
from egoman_robot.sim.robosuite_tasks import ROBOSUITE_TASKS, _RobosuiteTask
from egoman_robot.sim.tasks.close_laptop import CloseLaptop
from egoman_robot.sim.tasks.kitchen import Kitchen
from egoman_robot.sim.tasks.open_cabinet import OpenCabinet
from egoman_robot.sim.tasks.open_drawer import OpenDrawer
from egoman_robot.sim.tasks.open_fridge import OpenFridge
from egoman_robot.sim.tasks.pick_bottle import PickBottle

TaskClass = type[MujocoTask] | type[_RobosuiteTask]  # a task class: its `info`, and its constructor builds one

# The five single-object tasks, then the kitchen holding all five objects (Kitchen(target=...)).
MUJOCO_TASKS: dict[str, type[MujocoTask]] = {
    task.info.name: task for task in (OpenCabinet, OpenDrawer, CloseLaptop, OpenFridge, PickBottle)
}
MUJOCO_TASKS["kitchen"] = Kitchen
TASKS: dict[str, TaskClass] = {**MUJOCO_TASKS, **ROBOSUITE_TASKS}


def list_tasks() -> list[TaskInfo]:
    return [task.info for task in TASKS.values()]


def make_task(name: str, **kwargs) -> SimTask:
    """A task instance, e.g. make_task("open-drawer", seed=3); kwargs go to the task's constructor."""
    if name not in TASKS:
        raise EgomanError(f"unknown task {name!r}; known tasks: {', '.join(TASKS)}")
    task: SimTask = TASKS[name](**kwargs)
    return task
