import numpy as np
import pytest

from egoman_robot.errors import EgomanError
from egoman_robot.robots.model import build_robot_model
from egoman_robot.robots.obstacles import Obstacles
from egoman_robot.robots.registry import load_robot


def _box(center, half, yaw=0.0) -> Obstacles:
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Obstacles(np.array([center], float), R[None], np.array([half], float))


def test_signed_distance_outside_inside_and_rotated():
    box = _box([1.0, 0.0, 0.0], [0.1, 0.2, 0.3])
    d = box.signed_distance(np.array([[1.5, 0.0, 0.0], [1.0, 0.0, 0.0], [1.2, 0.3, 0.0], [1.05, 0.0, 0.0]]))
    np.testing.assert_allclose(d, [0.4, -0.1, np.hypot(0.1, 0.1), -0.05], atol=1e-12)
    turned = _box([0.0, 0.0, 0.0], [0.1, 0.5, 0.1], yaw=np.pi / 2)  # its long side now along x
    np.testing.assert_allclose(turned.signed_distance(np.array([[0.45, 0.0, 0.0], [0.0, 0.45, 0.0]])),
                               [-0.05, 0.35], atol=1e-12)
    assert Obstacles.none().signed_distance(np.zeros((2, 3))).tolist() == [np.inf, np.inf]


def test_from_points_fills_the_occupied_voxels():
    points = np.array([[0.01, 0.01, 0.01], [0.02, 0.02, 0.02], [0.10, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    boxes = Obstacles.from_points(points, voxel_m=0.03)
    assert len(boxes) == 2
    assert np.all(boxes.signed_distance(points[:3]) <= 0)
    with pytest.raises(EgomanError, match="voxel"):
        Obstacles.from_points(points, voxel_m=0.0)
    with pytest.raises(EgomanError, match="shape"):
        Obstacles.from_points(np.zeros((4, 2)))


def test_bad_boxes_are_refused():
    with pytest.raises(EgomanError, match="half sizes"):
        _box([0, 0, 0], [-0.1, 0.1, 0.1])
    with pytest.raises(EgomanError, match="finite"):
        _box([np.nan, 0, 0], [0.1, 0.1, 0.1])
    with pytest.raises(EgomanError, match="shape"):
        Obstacles(np.zeros((2, 3)), np.zeros((1, 3, 3)), np.zeros((2, 3)))


def test_robot_clearance_to_a_box_at_the_tool():
    robot = build_robot_model(load_robot("panda"))
    home = robot.spec.stacked("home_q")
    (tool, R), = robot.fk(home)
    far = _box(tool + np.array([0.0, 0.0, 0.5]), [0.02, 0.02, 0.02])
    at_tool = _box(tool, [0.02, 0.02, 0.02])
    assert robot.obstacle_clearance(home, at_tool) < 0  # the fingers reach around the tool point
    clearance = robot.obstacle_clearance(home, far)
    assert 0.0 < clearance < 0.5
    assert robot.obstacle_clearance(home, Obstacles.none()) == np.inf
