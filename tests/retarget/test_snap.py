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


def test_each_sample_contacts_at_its_own_pace():
    """Flow samples reach the handle at their own times: a sample running 4 steps late gets its
    CONTACT 4 steps later (the step where its wrist is nearest the CONTACT waypoint)."""
    from dataclasses import replace

    from egoman_robot.egoman.types import WristTrajectory
    from egoman_robot.retarget.retarget import sample_contact_step

    task = make_task("open-cabinet")
    try:
        task.reset(4)
        demo = demonstrate(task.interaction(), task.ego_calibration(), "open cabinet", samples=1, seed=4)
    finally:
        task.close()
    tr = demo.trajectory
    late = lambda a: np.concatenate([np.repeat(a[:, :1], 4, axis=1), a[:, :-4]], axis=1)  # noqa: E731
    two = replace(demo, trajectory=WristTrajectory(tr.times_s, np.concatenate([tr.pos_cam, late(tr.pos_cam)]),
                                                   np.concatenate([tr.rot_cam, late(tr.rot_cam)])))
    on_time, delayed = sample_contact_step(two, 0, "right"), sample_contact_step(two, 1, "right")
    assert abs(on_time - demo.contact_step) <= 1
    assert delayed - on_time == 4
