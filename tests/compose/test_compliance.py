"""Compliant execution: a plan that drives the tool into a fixed obstacle (the table) pushes with
a bounded force under the compliant controller and its force guard, and with a far larger one
under the stiff servos; in free space the compliant controller still tracks the plan."""

from __future__ import annotations

import numpy as np
import pytest

from egoman_robot.compose.config import RolloutConfig
from egoman_robot.compose.episodes import EpisodeConfig, plan_for_task
from egoman_robot.compose.execution import execute_plan
from egoman_robot.plan.plan_file import SEGMENT_MOTION, Plan
from egoman_robot.robots.model import build_robot_model
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.environment_state import environment_state
from egoman_robot.sim.registry import make_task
from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.ruckig_motion import move

GUARD_N = RolloutConfig.force_guard_n
GENTLE_MAX_N = 150.0  # the largest peak contact force the suite's plans should reach (README, force table)


def _plan_into_the_table(robot_name: str = "panda") -> Plan:
    """Home, then the shoulder and elbow turned until the tool is 10 cm below the table top."""
    robot = load_robot(robot_name)
    model = build_robot_model(robot)
    home = robot.stacked("home_q")
    target = home.copy()
    for _ in range(200):  # pitch the shoulder forward until the tool is under the table
        if model.fk(target)[0][0][2] < robot.table_height - 0.10:
            break
        target[1] += 0.01
        target[3] += 0.005
    assert model.fk(target)[0][0][2] < robot.table_height - 0.10
    path = move(home, target, JointLimits.from_spec(robot).scaled(0.05), dt=0.01)  # slow: a push, not a blow
    n = len(path.t)
    tool = np.array([[p for p, _ in model.fk(q)] for q in path.q])  # (n, 1, 3)
    rot = np.array([[R for _, R in model.fk(q)] for q in path.q])
    nan = np.full((n, 1), np.nan)
    return Plan(t=path.t, q=path.q, qd=path.qd, qdd=path.qdd, gripper=np.zeros((n, 1)),
                segment=np.full(n, SEGMENT_MOTION), tool_pos_planned=tool, tool_rot_planned=rot,
                tool_pos_achieved=tool, tool_rot_achieved=rot, ik_position_error_m=nan, ik_rotation_error_deg=nan,
                header={"robot": robot.name, "joint_names": list(robot.joint_names)})


@pytest.fixture(scope="module")
def drawer_task():
    task = make_task("open-drawer")
    yield task
    task.close()


def test_a_plan_into_the_table_pushes_gently_only_when_compliant(drawer_task):
    plan = _plan_into_the_table()
    stiff = execute_plan(drawer_task, plan, 0, RolloutConfig(controller="stiff", settle_s=0.5))
    compliant = execute_plan(drawer_task, plan, 0, RolloutConfig(controller="compliant", settle_s=0.5))
    print(f"peak contact force into the table: stiff {stiff.peak_contact_force:.0f} N, "
          f"compliant {compliant.peak_contact_force:.0f} N (guard {GUARD_N:.0f} N, {compliant.guard_steps} guarded steps)")
    assert stiff.peak_contact_force > GENTLE_MAX_N  # the stiff servos press past the suite's goal ...
    assert compliant.peak_contact_force < 0.6 * GENTLE_MAX_N  # ... the capped compliant ones well inside it


def test_compliant_tracking_in_free_space(drawer_task):
    _, ranked = plan_for_task(drawer_task, 3, EpisodeConfig(mode="anchored", samples=4))
    plan = ranked[0].plan
    stiff = execute_plan(drawer_task, plan, 3, RolloutConfig(controller="stiff"))
    compliant = execute_plan(drawer_task, plan, 3, RolloutConfig(controller="compliant"))
    s, c = stiff.free_space_tracking_error(), compliant.free_space_tracking_error()
    print(f"free-space tool tracking error, mean / max: stiff {1000 * s['mean_m']:.1f} / {1000 * s['max_m']:.1f} mm, "
          f"compliant {1000 * c['mean_m']:.1f} / {1000 * c['max_m']:.1f} mm")
    assert compliant.success and stiff.success
    assert c["mean_m"] < 0.01 and c["max_m"] < 0.03
    assert c["mean_m"] <= s["mean_m"] * 1.5  # gentleness does not come from missing the target


class _WallTask:
    """A one-joint stand-in for a SimTask: the joint follows its target exactly, and pressing past
    the wall at q = WALL pushes with 1000 N per rad of target beyond the wall."""

    WALL = 0.5
    info = type("Info", (), {"name": "wall"})()
    control_dt = 0.01

    def __init__(self) -> None:
        self.q, self.force, self.controller = 0.0, 0.0, "stiff"

    def set_controller(self, controller) -> None:
        self.controller = controller

    def reset(self, seed=None) -> None:
        self.q, self.force = 0.0, 0.0

    def step(self, joint_targets, gripper) -> None:
        target = float(joint_targets[0])
        self.q = min(target, self.WALL)
        self.force = 1000.0 * max(0.0, target - self.WALL)

    def joint_positions(self):
        return np.array([self.q])

    def joint_velocities(self):
        return np.zeros(1)

    def gripper_state(self):
        return np.zeros(1)

    def tool_poses(self):
        return [(np.array([self.q, 0.0, 0.0]), np.eye(3))]

    def step_contact_force(self) -> float:
        return self.force

    def peak_contact_force(self) -> float:
        return self.force

    def success(self) -> bool:
        return False

    def progress(self) -> float:
        return self.q

    def environment_state(self):
        return environment_state(np.array([self.WALL, 0.0, 0.0]), np.eye(3), self.progress(), np.zeros(3),
                                 np.array([self.q, 0.0, 0.0]), np.eye(3))


def _ramp_plan(to: float, seconds: float = 1.0) -> Plan:
    t = np.arange(int(seconds / 0.01) + 1) * 0.01
    q = (to * t / t[-1])[:, None]
    n = len(t)
    zeros3 = np.zeros((n, 1, 3))
    return Plan(t=t, q=q, qd=np.gradient(q, t, axis=0), qdd=np.zeros_like(q), gripper=np.zeros((n, 1)),
                segment=np.full(n, SEGMENT_MOTION), tool_pos_planned=zeros3, tool_rot_planned=np.zeros((n, 1, 3, 3)),
                tool_pos_achieved=np.concatenate([q, np.zeros((n, 2))], axis=1)[:, None],
                tool_rot_achieved=np.zeros((n, 1, 3, 3)),
                ik_position_error_m=np.zeros((n, 1)), ik_rotation_error_deg=np.zeros((n, 1)), header={})


def test_the_force_guard_holds_the_reference_at_the_wall():
    from egoman_robot.compose.execution import rollout

    limits = JointLimits(np.array([10.0]), np.array([100.0]), np.array([1000.0]))
    config = RolloutConfig(controller="compliant", settle_s=0.2, guard_wait_s=0.5)
    run = rollout(_WallTask(), _ramp_plan(to=1.0), limits, config=config)  # aims 0.5 rad past the wall
    assert run.contact_force.max() < config.force_guard_n + 1000.0 * 0.01  # at most one step's push past it
    assert run.guard_steps > 0 and not run.completed  # it waited, then gave up on the rest of the plan
    assert len(run.t) == int(round((1.0 + 0.2 + 0.5) / 0.01)) + 1 - 0  # the plan, the settle and the wait, no more
    free = _WallTask()
    free.WALL = 2.0  # no wall in reach: the guard never acts and the plan runs as given
    clear = rollout(free, _ramp_plan(to=1.0), limits, config=config)
    assert clear.guard_steps == 0 and clear.completed and np.isclose(clear.q[-1, 0], 1.0)
