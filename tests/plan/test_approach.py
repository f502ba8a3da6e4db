"""The move from home to the motion's start keeps clear of the scene's obstacles."""

import numpy as np
import pytest

from egoman_robot.ik.config import IKConfig
from egoman_robot.ik.tracker import JointPath
from egoman_robot.plan.assemble import APPROACH_CLEARANCE_M, approach_pieces
from egoman_robot.robots.model import CLEARANCE_GRID_M, build_robot_model
from egoman_robot.robots.obstacles import Obstacles
from egoman_robot.robots.registry import load_robot
from egoman_robot.timing import ruckig_motion
from egoman_robot.timing.limits import JointLimits


def _start_at(q: np.ndarray) -> JointPath:
    """A motion that only names its first configuration (all approach_pieces reads)."""
    one = np.zeros((1, 1))
    return JointPath(np.zeros(1), q[None], np.zeros((1, 1, 3)), np.repeat(np.eye(3)[None, None], 1, axis=1),
                     np.zeros((1, 1, 3)), np.repeat(np.eye(3)[None, None], 1, axis=1), one, one, one, (), (False,))


@pytest.fixture(scope="module")
def setup():
    robot = build_robot_model(load_robot("panda"))
    home = robot.spec.stacked("home_q")
    goal = home.copy()
    goal[0] += 1.2  # the tool swings round at about the same height
    limits = JointLimits.from_spec(robot.spec)
    direct = ruckig_motion.move(home, goal, limits, dt=0.01)
    (middle, _), = robot.fk(direct.q[len(direct.q) // 2])
    block = Obstacles(middle[None], np.eye(3)[None], np.array([[0.03, 0.03, 0.03]]))  # on the swing's way
    return robot, home, goal, limits, block


def test_a_clear_approach_is_the_direct_move(setup):
    robot, home, goal, limits, _ = setup
    approach = approach_pieces(robot, home, _start_at(goal), limits, IKConfig(), 0.01)
    assert approach.lift_m == 0.0 and len(approach.pieces) == 1
    assert approach.clearance_m >= APPROACH_CLEARANCE_M


def test_an_obstacle_on_the_way_is_passed_over(setup):
    robot, home, goal, limits, block = setup
    direct = ruckig_motion.move(home, goal, limits, dt=0.01)
    assert min(robot.obstacle_clearance(q, block) for q in direct.q) < 0  # the swing runs through it
    approach = approach_pieces(robot, home, _start_at(goal), limits, IKConfig(), 0.01, obstacles=block)
    assert approach.lift_m > 0 and len(approach.pieces) == 3
    q = np.concatenate([p.path.q for p in approach.pieces])
    np.testing.assert_allclose(q[0], home, atol=1e-9)
    np.testing.assert_allclose(q[-1], goal, atol=1e-3)
    # Every control step (not only the checked ones) keeps the clearance, within the sampling grid's error.
    worst = min(robot.obstacle_clearance(qi, block) for qi in q)
    assert worst >= APPROACH_CLEARANCE_M - CLEARANCE_GRID_M * np.sqrt(3) / 2
    assert approach.clearance_m >= APPROACH_CLEARANCE_M
