from egoman_robot.sim.registry import MUJOCO_TASKS, TASKS
from egoman_robot.sim.robosuite_tasks import ROBOSUITE_TASKS
from egoman_robot.sim.task_names import MUJOCO_TASK_NAMES, ROBOSUITE_TASK_NAMES, TASK_NAMES


def test_the_light_names_are_the_registrys():
    """The CLI's --task choices come from sim.task_names, which imports no simulator: they must be
    the registry's names, in its order, each its class's own."""
    assert tuple(MUJOCO_TASKS) == MUJOCO_TASK_NAMES and tuple(ROBOSUITE_TASKS) == ROBOSUITE_TASK_NAMES
    assert tuple(TASKS) == TASK_NAMES
    assert all(cls.info.name == name for name, cls in TASKS.items())
