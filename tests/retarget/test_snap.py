"""snap mode: the predicted CONTACT picks the nearest known grasp site."""

import numpy as np
import pytest

from egoman_robot.errors import EgomanError
from egoman_robot.retarget.snap import predicted_contact_point, snap_to_site
from egoman_robot.robots.spec import HandToTool
from egoman_robot.scripted.human_demo import demonstrate
from egoman_robot.sim.registry import make_task


def test_nearest_site_wins():
    sites = {"a": np.array([0.5, 0.0, 0.2]), "b": np.array([0.5, 0.3, 0.2])}
    c = snap_to_site(np.array([0.5, 0.2, 0.2]), sites)
    assert c.site == "b" and c.distance_m == pytest.approx(0.1) and c.distances["a"] == pytest.approx(0.2)
    with pytest.raises(EgomanError):
        snap_to_site(np.zeros(3), {})


def test_the_demonstrations_contact_tool_point_is_the_grasp_site():
    task = make_task("open-drawer")
    try:
        task.reset(3)
        ix = task.interaction()
        demo = demonstrate(ix, task.ego_calibration(), "open drawer", samples=1, seed=3)
        point = predicted_contact_point(demo, ix.hand, task.ego_calibration(), demo.meta["hand_to_tool"])
        assert np.linalg.norm(point - ix.grasp_pos) < 0.005  # the nominal waypoint: exactly at the handle
        off = predicted_contact_point(demo, ix.hand, task.ego_calibration(), HandToTool(tcp_offset_wrist=(0, 0, 0)))
        assert np.linalg.norm(off - point) == pytest.approx(0.08, abs=1e-6)  # the palm preset's 8 cm offset
    finally:
        task.close()
