"""Write a rerun recording of one retargeting run.

Entities:
  image/                 the upright egocentric image with every sample's projected wrist paths
  camera_frame/          wrist trajectories (all samples) in the upright camera frame
  base_frame/wrists      the chosen sample's wrists in the robot base frame
  base_frame/plan/...    the planned tool path, and the robot's links and tool frames over plan time
  plots/q/<joint>        joint positions over plan time
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np
import rerun as rr

from egoman_robot.egoman.camera import Fisheye624
from egoman_robot.egoman.rotations import raw_to_upright_points
from egoman_robot.egoman.types import HANDS, Prediction
from egoman_robot.file_limits import read_rgb
from egoman_robot.plan.plan_file import SEGMENT_MOTION, Plan
from egoman_robot.retarget.calibration import Calibration
from egoman_robot.robots.model import RobotModel

HAND_COLORS = {"left": (60, 120, 255), "right": (255, 70, 60)}
STAGE_COLORS = {"start": (255, 255, 255), "contact": (255, 230, 0), "end": (0, 220, 90)}
FRAME_STRIDE = 2  # log every 2nd control step of the robot motion (50 Hz is plenty to watch)

if TYPE_CHECKING:
    from egoman_robot.compose.execution import Rollout


def _log_image(rec: rr.RecordingStream, prediction: Prediction) -> None:
    if prediction.image_path is None or not Path(prediction.image_path).is_file():
        return
    image = read_rgb(prediction.image_path)
    rec.log("image", rr.Image(image), static=True)
    camera = prediction.intrinsics or Fisheye624.fallback()
    for h, hand in enumerate(HANDS):
        strips = []
        for k in range(prediction.trajectory.num_samples):
            uv, valid = camera.project_upright(prediction.trajectory.pos_cam[k, :, h])
            if valid.sum() >= 2:
                strips.append(uv[valid])
        if strips:
            rec.log(f"image/{hand}", rr.LineStrips2D(strips, colors=HAND_COLORS[hand], radii=2.0), static=True)
        for stage, wp in prediction.waypoints.items():
            uv, valid = camera.project_upright(wp.pos_cam[h][None])
            if valid[0]:
                rec.log(f"image/{hand}/{stage}", rr.Points2D(uv, colors=STAGE_COLORS[stage], radii=8.0,
                                                            labels=f"{hand} {stage}"), static=True)


def _log_camera_frame(rec: rr.RecordingStream, prediction: Prediction) -> None:
    for h, hand in enumerate(HANDS):
        strips = [raw_to_upright_points(prediction.trajectory.pos_cam[k, :, h]) for k in range(prediction.trajectory.num_samples)]
        rec.log(f"camera_frame/{hand}", rr.LineStrips3D(strips, colors=HAND_COLORS[hand], radii=0.003), static=True)


def _arm_bodies(robot: RobotModel) -> list[list[int]]:
    """Per arm: the chain of body ids from the base to the tool site's body."""
    chains = []
    for site in robot.tool_site_ids:
        body, chain = int(robot.model.site_bodyid[site]), []
        while body > 0:
            chain.append(body)
            body = int(robot.model.body_parentid[body])
        chains.append(chain[::-1])
    return chains


def _open_recording(path: Path, application: str) -> rr.RecordingStream:
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(application)
    rec.save(str(path))
    rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    return rec


def write_recording(path: str | Path, prediction: Prediction, plan: Plan, robot: RobotModel, calibration: Calibration) -> Path:
    path = Path(path)
    rec = _open_recording(path, "egoman-robot")
    _log_image(rec, prediction)
    _log_camera_frame(rec, prediction)

    T = calibration.T_base_cam_upright
    rec.log("base_frame/camera", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]), static=True)
    rec.log("base_frame/camera/pinhole", rr.Pinhole(focal_length=300.0, width=600, height=600, image_plane_distance=0.1),
            static=True)
    sample = int(plan.header["provenance"]["sample"])
    R_raw = calibration.T_base_cam_raw
    for h, hand in enumerate(HANDS):
        pos = prediction.trajectory.pos_cam[sample, :, h] @ R_raw[:3, :3].T + R_raw[:3, 3]
        rec.log(f"base_frame/wrists/{hand}", rr.LineStrips3D([pos], colors=HAND_COLORS[hand], radii=0.004), static=True)
    motion = plan.segment == SEGMENT_MOTION
    for a, arm in enumerate(robot.spec.arms):
        rec.log(f"base_frame/plan/{arm.name}/target",
                rr.LineStrips3D([plan.tool_pos_planned[motion, a]], colors=(255, 200, 0), radii=0.002), static=True)
        rec.log(f"base_frame/plan/{arm.name}/achieved",
                rr.LineStrips3D([plan.tool_pos_achieved[:, a]], colors=(0, 200, 255), radii=0.002), static=True)

    data = mujoco.MjData(robot.model)
    chains = _arm_bodies(robot)
    joint_names = plan.header["joint_names"]
    steps = np.arange(0, len(plan.t), FRAME_STRIDE)  # the robot's links and tool frame at these steps, per arm
    links = np.empty((len(robot.spec.arms), len(steps)), dtype=object)
    origins = np.empty((len(robot.spec.arms), len(steps), 3))
    rotations = np.empty((len(robot.spec.arms), len(steps), 3, 3))
    for n, i in enumerate(steps):
        data.qpos[:] = plan.q[i]
        mujoco.mj_kinematics(robot.model, data)
        for a, chain in enumerate(chains):
            links[a, n] = np.vstack([data.xpos[chain], data.site_xpos[robot.tool_site_ids[a]]])
            origins[a, n] = links[a, n][-1]
            rotations[a, n] = data.site_xmat[robot.tool_site_ids[a]].reshape(3, 3)
    time = [rr.TimeColumn("plan_time", duration=plan.t[steps])]
    for a, arm in enumerate(robot.spec.arms):  # styles once (static), the values per step
        entity = f"base_frame/plan/{arm.name}"
        rec.log(f"{entity}/links", rr.LineStrips3D.from_fields(colors=(200, 200, 200), radii=0.02), static=True)
        rec.send_columns(f"{entity}/links", time, rr.LineStrips3D.columns(strips=list(links[a])))
        rec.log(f"{entity}/tool", rr.Arrows3D.from_fields(colors=[(255, 0, 0), (0, 255, 0), (0, 0, 255)]), static=True)
        vectors = 0.08 * rotations[a].transpose(0, 2, 1).reshape(-1, 3)  # the frame's x, y, z axes per step
        rec.send_columns(f"{entity}/tool", time, rr.Arrows3D.columns(origins=np.repeat(origins[a], 3, axis=0),
                                                                     vectors=vectors).partition([3] * len(steps)))
        rec.send_columns(f"plots/gripper/{arm.name}", time, rr.Scalars.columns(scalars=plan.gripper[steps, a]))
    for j, name in enumerate(joint_names):
        rec.send_columns(f"plots/q/{name}", time, rr.Scalars.columns(scalars=plan.q[steps, j]))
    rec.flush()
    return path


def write_rollout_recording(path: str | Path, rollout: Rollout, joint_names: list[str],
                            image_fps: float | None = None) -> Path:
    """Camera images (at most image_fps per camera: every n-th recorded image), the simulated vs
    planned tool paths, joints and gripper over simulated time."""
    path = Path(path)
    rec = _open_recording(path, "egoman-robot-rollout")
    arms = rollout.tool_pos.shape[1]
    for a in range(arms):
        rec.log(f"world/arm{a}/planned", rr.LineStrips3D([rollout.tool_pos_plan[:, a]], colors=(255, 200, 0), radii=0.002),
                static=True)
    for camera, images in rollout.images.items():
        steps = np.asarray(rollout.image_steps.get(camera, rollout.frame_steps), dtype=int)
        if len(steps):
            period = float(np.median(np.diff(rollout.t[steps]))) if len(steps) > 1 else 1.0
            every = max(1, int(round(1.0 / (image_fps * period)))) if image_fps else 1
            images, steps = np.asarray(images)[::every], steps[::every]
            frames = [rr.TimeColumn("sim_time", duration=rollout.t[steps])]
            height, width = images.shape[1:3]
            rec.log(f"cameras/{camera}", rr.Image.from_fields(
                format=rr.components.ImageFormat(width=width, height=height, color_model="RGB", channel_datatype="U8")),
                static=True)
            rec.send_columns(f"cameras/{camera}", frames, rr.Image.columns(buffer=images.reshape(len(images), -1)))
    steps = np.arange(0, len(rollout.t), FRAME_STRIDE)
    time = [rr.TimeColumn("sim_time", duration=rollout.t[steps])]
    rec.send_columns("plots/contact_force", time, rr.Scalars.columns(scalars=rollout.contact_force[steps]))
    for a in range(arms):
        rec.log(f"world/arm{a}/tool", rr.Points3D.from_fields(colors=(0, 200, 255), radii=0.01), static=True)
        rec.send_columns(f"world/arm{a}/tool", time, rr.Points3D.columns(positions=rollout.tool_pos[steps, a]))
        rec.send_columns(f"plots/gripper/arm{a}", time, rr.Scalars.columns(scalars=rollout.gripper_state[steps, a]))
    for j, name in enumerate(joint_names):
        rec.send_columns(f"plots/q/{name}", time, rr.Scalars.columns(scalars=rollout.q[steps, j]))
        rec.send_columns(f"plots/q_target/{name}", time, rr.Scalars.columns(scalars=rollout.action_q[steps, j]))
    rec.flush()
    return path
