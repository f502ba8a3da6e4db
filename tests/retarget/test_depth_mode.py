"""`depth` mode in a real MuJoCo scene: the robot's own depth frame corrects the predicted
CONTACT, and nothing of the scene's privileged geometry is read."""

from dataclasses import replace

import numpy as np
import pytest

from egoman_robot.compose.depth_anchoring import DepthViewConfig, scene_depth_image
from egoman_robot.compose.episodes import EpisodeConfig, demonstrate_task, plan_for_task
from egoman_robot.sim.tasks.open_cabinet import OpenCabinet

SEED = 3
OFFSET_CAM = np.array([0.02, -0.015, 0.02])  # m, raw camera frame: the prediction 3.3 cm off the handle


class BlindCabinet(OpenCabinet):
    """open-cabinet whose grasp-site, body-pose, joint, obstacle and segmentation accessors
    raise while `blind` is set."""

    blind = False

    def _check(self, what: str) -> None:
        if self.blind:
            raise AssertionError(f"depth mode read the scene's {what}")

    def grasp_sites(self):
        self._check("grasp sites")
        return super().grasp_sites()

    def site_pose(self, name):
        self._check(f"site {name}")
        return super().site_pose(name)

    def interaction(self):
        self._check("interaction")
        return super().interaction()

    def joint_frame(self, name):
        self._check(f"joint {name}")
        return super().joint_frame(name)

    def environment_state(self):
        self._check("body pose")
        return super().environment_state()

    def obstacles(self):
        self._check("collision geoms")
        return super().obstacles()

    def segmentation(self, camera, width, height):
        self._check("segmentation")
        return super().segmentation(camera, width, height)


def _shifted(prediction, offset):
    """The prediction with every wrist position moved by offset (3,), camera frame."""
    trajectory = replace(prediction.trajectory, pos_cam=prediction.trajectory.pos_cam + offset)
    waypoints = {k: replace(w, pos_cam=w.pos_cam + offset) for k, w in prediction.waypoints.items()}
    return replace(prediction, trajectory=trajectory, waypoints=waypoints)


@pytest.fixture(scope="module")
def cabinet():
    task = BlindCabinet()
    task.reset(SEED)
    yield task
    task.close()


def test_depth_mode_plans_without_reading_the_scene(cabinet):
    cabinet.blind = False
    cabinet.reset(SEED)
    site = cabinet.interaction().grasp_pos.copy()
    prediction = _shifted(demonstrate_task(cabinet, cabinet.ego_calibration(), 4, SEED), OFFSET_CAM)
    cabinet.blind = True
    try:
        _, ranked = plan_for_task(cabinet, SEED, EpisodeConfig(mode="depth", samples=4, selection="first"), prediction)
        with pytest.raises(AssertionError, match="grasp sites"):  # the accessors do raise
            cabinet.grasp_sites()
    finally:
        cabinet.blind = False
    plan = ranked[0].plan
    record = plan.header["depth"]["contacts"]["right"]
    assert record["fitted"] == "bar"
    # The cabinet's bar is vertical: off its axis is the horizontal distance to the site (which lies on it).
    before = np.linalg.norm(np.asarray(record["predicted"])[:2] - site[:2])
    after = np.linalg.norm(np.asarray(record["corrected"])[:2] - site[:2])
    assert before > 0.015 and after < 0.01  # the handle's axis, found in the depth image
    assert record["shift_m"] == pytest.approx(np.linalg.norm(np.subtract(record["corrected"], record["predicted"])), abs=1e-4)
    assert plan.header["anchors"]["right"]["pos_base"] == pytest.approx(record["corrected"], abs=1e-4)
    assert plan.header["gripper_schedule"]["close_at"] == "contact"  # a bar is grasped
    assert plan.feasibility["ik_within_tolerance_fraction"] > 0.9


def test_the_rendered_depth_sees_the_handle_where_it_is(cabinet):
    """The depth at the grasp site's pixel is the handle's front, a bar radius or so before the
    site (the bar's axis) along the ray."""
    cabinet.reset(SEED)
    view = DepthViewConfig()
    image = scene_depth_image(cabinet, cabinet.ego_calibration(), view)
    site = cabinet.interaction().grasp_pos
    uv, inside = image.project(site)
    assert inside and image.depth_m.shape == (view.height, view.width)
    seen = image.depth_m[int(round(uv[1])), int(round(uv[0]))]
    radius = cabinet.layout["bar_radius"]
    assert image.to_camera(site)[2] - seen == pytest.approx(radius, abs=0.006)
