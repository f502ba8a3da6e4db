"""Human-like wrist trajectories for known geometry, written as EgoMAN predictions.

The acting wrist reaches the grasp point with a minimum-jerk speed profile, then follows the
object's articulation (an arc about a vertical hinge, a line, or a lift); the other wrist
stays near its rest pose. K samples vary timing, grasp point and add small noise. All poses
are generated in the robot base frame and expressed in EgoMAN's raw camera frame through
the calibration, so they read like real predictions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from egoman_robot.egoman.types import FPS, HANDS, PastMotion, Prediction, Waypoint, WristTrajectory
from egoman_robot.retarget.calibration import Calibration


@dataclass(frozen=True)
class ScriptedTask:
    """Where and how the acting hand manipulates, in the robot base frame."""

    intent: str
    hand: str
    grasp_pos: np.ndarray  # (3,) contact point
    palm_normal: np.ndarray  # (3,) wrist +X at contact (points at the object)
    fingers: np.ndarray  # (3,) wrist -Y at contact
    motion: str  # "arc" | "line" | "lift"
    motion_axis: np.ndarray  # arc: hinge point; line: direction; lift: unused
    amount: float  # arc: radians; line/lift: metres
    approach_s: float = 1.0
    manipulate_s: float = 1.2


SCRIPTED_TASKS = {
    "open cabinet": ScriptedTask(
        intent="open cabinet with right hand", hand="right",
        grasp_pos=np.array([0.65, -0.05, 0.35]), palm_normal=np.array([1.0, 0.0, 0.0]),
        fingers=np.array([0.0, 0.0, 1.0]), motion="arc", motion_axis=np.array([0.65, 0.20, 0.35]),
        amount=np.radians(-40.0)),  # a door hinged on its left, 25 cm wide, opened 40 degrees
}

REST_POS = {"left": np.array([0.25, 0.30, 0.20]), "right": np.array([0.25, -0.30, 0.20])}


def _min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def _wrist_rotation(palm_normal: np.ndarray, fingers: np.ndarray) -> np.ndarray:
    x = palm_normal / np.linalg.norm(palm_normal)
    y = -(fingers - (fingers @ x) * x)
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def _acting_path(task: ScriptedTask, grasp: np.ndarray, times: np.ndarray, t_contact: float, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """(T,3) positions and (T,3,3) R_base_wrist of the acting hand."""
    R_contact = _wrist_rotation(task.palm_normal, task.fingers)
    start = grasp + np.array([-0.22, -0.08, 0.08])  # the hand arrives from the front-right, 25 cm away
    R_start = Rotation.from_rotvec([0.0, 0.5, 0.0]).as_matrix() @ R_contact
    reach = _min_jerk(times / t_contact)
    manip = _min_jerk((times - t_contact) / (t_end - t_contact))
    pos = start + reach[:, None] * (grasp - start)
    rots = Rotation.from_matrix([R_start, R_contact])
    key = Rotation.concatenate(rots)
    rot = np.array([(key[0] * Rotation.from_rotvec(w * (key[0].inv() * key[1]).as_rotvec())).as_matrix() for w in reach])
    after = times > t_contact
    if task.motion == "arc":
        turn = Rotation.from_rotvec(np.outer(manip[after] * task.amount, [0.0, 0.0, 1.0]))
        pos[after] = task.motion_axis + turn.apply(grasp - task.motion_axis)
        rot[after] = turn.as_matrix() @ R_contact
    elif task.motion == "line":
        pos[after] = grasp + np.outer(manip[after] * task.amount, task.motion_axis)
    else:  # lift
        pos[after] = grasp + np.outer(manip[after] * task.amount, [0.0, 0.0, 1.0])
    return pos, rot


def scripted_prediction(intent: str, calibration: Calibration, samples: int = 10, seed: int = 0) -> Prediction:
    """A K-sample prediction of a scripted demonstration for a known intent."""
    key = next((k for k in SCRIPTED_TASKS if k in intent.lower()), None)
    if key is None:
        from egoman_robot.errors import EgomanError
        raise EgomanError(f"no built-in demonstration for intent {intent!r} (known: {', '.join(SCRIPTED_TASKS)})")
    task = SCRIPTED_TASKS[key]
    rng = np.random.default_rng(seed)
    h = HANDS.index(task.hand)
    t_contact_n = round(task.approach_s * FPS) / FPS
    t_end_n = round((task.approach_s + task.manipulate_s) * FPS) / FPS
    times = np.arange(int(round(t_end_n * FPS)) + 1) / FPS
    T_cam_base = np.linalg.inv(calibration.T_base_cam_raw)
    R_cb, p_cb = T_cam_base[:3, :3], T_cam_base[:3, 3]

    pos = np.empty((samples, len(times), 2, 3))
    rot = np.empty((samples, len(times), 2, 3, 3))
    for k in range(samples):
        speed = rng.uniform(0.9, 1.1)  # timing variability, stages stay on their steps
        grasp = task.grasp_pos + rng.normal(0.0, 0.01, 3)
        p_act, R_act = _acting_path(task, grasp, times, t_contact_n * speed, t_end_n * speed)
        p_act += rng.normal(0.0, 0.002, p_act.shape)
        other = REST_POS[HANDS[1 - h]] + rng.normal(0.0, 0.003, (len(times), 3))
        R_other = np.repeat(_wrist_rotation(np.array([0.0, 0.0, -1.0]), np.array([1.0, 0.0, 0.0]))[None], len(times), 0)
        for hand, (p, R) in ((h, (p_act, R_act)), (1 - h, (other, R_other))):
            pos[k, :, hand] = p @ R_cb.T + p_cb
            rot[k, :, hand] = R_cb @ R

    mean_pos, mean_rot = pos.mean(axis=0), rot[0]
    contact_step, end_step = int(round(t_contact_n * FPS)), len(times) - 1
    waypoints = {name: Waypoint(name, step / FPS, step, mean_pos[step], mean_rot[step])
                 for name, step in (("start", 0), ("contact", contact_step), ("end", end_step))}
    past_times = np.arange(-5, 0) / FPS
    past = PastMotion(past_times, np.repeat(pos[0, :1], 5, axis=0), np.repeat(rot[0, :1], 5, axis=0))
    return Prediction(
        intent=task.intent, acting_hands=(task.hand,), trajectory=WristTrajectory(times, pos, rot),
        waypoints=waypoints, past_motion=past, source=f"scripted:{key}#seed{seed}",
        meta={"scripted": True, "calibration": calibration.name},
    )
