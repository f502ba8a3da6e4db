"""Retargeting modes: `rigid` (calibration only) and `anchored` (CONTACT lands on a target).

Wrist poses go raw camera -> upright camera -> robot base (calibration), then wrist -> tool
(the arm's HandToTool offset and rotation). Anchoring moves the tool path so that the
acting tool reaches the anchor at CONTACT, blending in over the approach with a minimum-jerk
weight and carrying the manipulation segment rigidly with it. An anchor that knows its approach
direction also straightens the last PREGRASP_M before CONTACT onto the line along it: the human
hand may arrive from any side of a handle, the gripper's fingers must arrive around it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from egoman_robot.egoman.types import HANDS, Prediction
from egoman_robot.errors import EgomanError
from egoman_robot.retarget.calibration import Calibration
from egoman_robot.retarget.constraint import Articulation, constrain_tool_path
from egoman_robot.retarget.gripper import GripperSchedule
from egoman_robot.retarget.tool_trajectory import ArmToolTrajectory, ToolTrajectory
from egoman_robot.retarget.workspace import check_workspace, fit_workspace
from egoman_robot.robots.spec import RobotSpec

MODES = ("rigid", "anchored")
PREGRASP_M = 0.05  # m: the straight final approach along an anchor's approach direction


@dataclass(frozen=True)
class Anchor:
    """Where the acting tool should be at CONTACT, in the robot base frame (a handle, a grasp site)."""

    pos_base: np.ndarray  # (3,)
    rot_base: np.ndarray | None = None  # (3, 3) R_base_tool at contact; None keeps the predicted one
    # (3,) unit, base frame: the direction the tool moves in when it arrives; None: the predicted path's
    approach_dir: np.ndarray | None = None
    pregrasp_m: float = PREGRASP_M  # length of the straight final approach along approach_dir


@dataclass(frozen=True)
class RetargetConfig:
    mode: str = "rigid"
    anchors: dict[str, Anchor] = field(default_factory=dict)  # per human hand ("left"/"right")
    fit_workspace: bool = False  # shift the trajectory into the reachable shell if needed
    hand: str | None = None  # override the acting hand: "left" | "right" | "both"
    gripper: GripperSchedule = GripperSchedule()
    # Which step is CONTACT for a sample (anchoring and the gripper's close time): "waypoint" (the
    # shared CONTACT waypoint's step) or "sample" (the step, near that one, where the sample's
    # acting wrist comes closest to the CONTACT waypoint: flow samples keep their own pace, and
    # anchoring a sample that is still on its way would push the tool on through the handle).
    contact_from: str = "waypoint"
    # Per hand: the grasped object's joint; from CONTACT to END the tool follows it (snap mode).
    articulations: dict[str, Articulation] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise EgomanError(f"unknown retargeting mode {self.mode!r} (use one of: {', '.join(MODES)})")
        if self.mode == "anchored" and not self.anchors:
            raise EgomanError("anchored mode needs an anchor: the base-frame point for the acting hand's CONTACT")
        if self.contact_from not in ("waypoint", "sample"):
            raise EgomanError(f"contact_from must be 'waypoint' or 'sample', not {self.contact_from!r}")
        if self.hand not in (None, "left", "right", "both"):
            raise EgomanError(f"hand must be left, right or both, not {self.hand!r}")


def resolve_acting_hands(prediction: Prediction, override: str | None) -> tuple[str, ...]:
    """The hands that perform the intent: `override`, else the intent text, else the right hand."""
    if override == "both":
        return HANDS
    if override:
        return (override,)
    return prediction.acting_hands or ("right",)


def wrist_poses_in_base(prediction: Prediction, sample: int, calibration: Calibration) -> tuple[np.ndarray, np.ndarray]:
    """(T, 2, 3) positions and (T, 2, 3, 3) R_base_wrist of one sample."""
    T = calibration.T_base_cam_raw
    traj = prediction.trajectory
    pos = traj.pos_cam[sample] @ T[:3, :3].T + T[:3, 3]
    rot = np.einsum("ij,thjk->thik", T[:3, :3], traj.rot_cam[sample])
    return pos, rot


CONTACT_SEARCH_STEPS = 10  # 1 s either side of the waypoint's step


def sample_contact_step(prediction: Prediction, sample: int, hand: str, window: int = CONTACT_SEARCH_STEPS) -> int:
    """The step within `window` of the CONTACT waypoint's where sample's `hand` wrist is nearest
    the waypoint's position (kept before END)."""
    wp = prediction.waypoints["contact"]
    h = HANDS.index(hand)
    pos = prediction.trajectory.pos_cam[sample, :, h]
    last = max(0, prediction.end_step - 1)
    lo, hi = max(0, wp.step - window), min(last, wp.step + window)
    if hi < lo:
        return min(wp.step, last)
    d = np.linalg.norm(pos[lo: hi + 1] - wp.pos_cam[h], axis=-1)
    return lo + int(np.argmin(d))


def minimum_jerk_weight(num_steps: int, contact_step: int) -> np.ndarray:
    """0 at START rising smoothly to 1 at CONTACT, 1 after it (1 everywhere if no approach)."""
    if contact_step <= 0:
        return np.ones(num_steps)
    s = np.clip(np.arange(num_steps) / contact_step, 0.0, 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def anchor_tool_path(pos: np.ndarray, rot: np.ndarray, contact_step: int, anchor: Anchor) -> tuple[np.ndarray, np.ndarray]:
    """Move a (T,3)/(T,3,3) tool path so that step `contact_step` lands on the anchor.

    p'(t) = c + w(t) d + R_d^w(t) (p(t) - c): the approach blends in, and from CONTACT on the
    whole manipulation segment moves rigidly (translated, and rotated about the contact point).
    """
    weights = minimum_jerk_weight(len(pos), contact_step)
    contact_pos, contact_rot = pos[contact_step], rot[contact_step]
    offset = anchor.pos_base - contact_pos
    delta = Rotation.identity() if anchor.rot_base is None else Rotation.from_matrix(anchor.rot_base @ contact_rot.T)
    partial = Rotation.from_rotvec(weights[:, None] * delta.as_rotvec()[None, :])  # R_d^w
    new_pos = contact_pos + weights[:, None] * offset + partial.apply(pos - contact_pos)
    new_rot = partial.as_matrix() @ rot
    if anchor.approach_dir is not None and anchor.pregrasp_m > 0 and contact_step > 0:
        new_pos = straight_final_approach(new_pos, contact_step, anchor.approach_dir, anchor.pregrasp_m)
    return new_pos, new_rot


def straight_final_approach(pos: np.ndarray, contact_step: int, approach_dir: np.ndarray, length: float) -> np.ndarray:
    """The (T, 3) path with its arrival at pos[contact_step] made straight along approach_dir.

    Over the steps before CONTACT that lie within 2 * length of it, the path blends (minimum
    jerk) into the line that ends at the contact point along approach_dir, spaced evenly from
    2 * length out; the last 40% of those steps lie on the line (its last 0.8 * length)."""
    goal = pos[contact_step]
    direction = np.asarray(approach_dir, dtype=float)
    norm = float(np.linalg.norm(direction))
    if not np.isfinite(norm) or norm < 1e-9:
        raise EgomanError(f"approach direction {direction.tolist()} has no length")
    direction = direction / norm
    far = np.flatnonzero(np.linalg.norm(pos[:contact_step] - goal, axis=1) > 2 * length)
    first = int(far[-1]) if far.size else 0
    if contact_step - first < 2:
        return pos
    u = (np.arange(first, contact_step + 1) - first) / (contact_step - first)  # 0 .. 1 over the window
    line = goal - direction * (2 * length * (1 - u))[:, None]
    line_from = 0.6  # the window's share that blends; the rest is the line
    w = minimum_jerk_weight(len(u), int(round(line_from * (len(u) - 1))))
    out = pos.copy()
    window = pos[first: contact_step + 1]
    out[first: contact_step + 1] = (1 - w[:, None]) * window + w[:, None] * line
    return out


def retarget(prediction: Prediction, sample: int, robot: RobotSpec, calibration: Calibration,
             config: RetargetConfig = RetargetConfig()) -> ToolTrajectory:
    """One EgoMAN sample -> tool poses for every arm of the robot."""
    if not 0 <= sample < prediction.trajectory.num_samples:
        raise EgomanError(f"sample {sample} out of range: the prediction has {prediction.trajectory.num_samples}")
    acting = resolve_acting_hands(prediction, config.hand)
    wrist_pos, wrist_rot = wrist_poses_in_base(prediction, sample, calibration)
    times = prediction.trajectory.times_s
    contact, end = prediction.contact_step, prediction.end_step
    if config.contact_from == "sample":
        contact = sample_contact_step(prediction, sample, acting[-1])
    stage_times = {"start": 0.0, "contact": float(times[contact]), "end": float(times[end])}
    gripper_acting = config.gripper.commands(times, stage_times)

    arms = []
    for arm in robot.arms:
        hand = arm.follows_hand or acting[-1]  # single arm: the acting hand (the right one of "both")
        h = HANDS.index(hand)
        offset = arm.hand_to_tool.tcp_offset_wrist
        pos = wrist_pos[:, h] + wrist_rot[:, h] @ np.asarray(offset)
        rot = wrist_rot[:, h] @ arm.rotation_wrist_tool()
        is_acting = hand in acting
        gripper = gripper_acting if is_acting else np.zeros(len(times))
        arms.append(ArmToolTrajectory(arm.name, hand, is_acting, pos, rot, gripper))

    if config.mode == "anchored":
        arms = _anchor_arms(arms, contact, config.anchors)
    arms = [_follow_articulation(a, contact, end, config.articulations[a.hand])
            if a.acting and a.hand in config.articulations else a for a in arms]

    workspace = check_workspace(robot, arms)
    if config.fit_workspace and workspace.inside_fraction < 1.0:
        arms, workspace = fit_workspace(robot, arms)
    return ToolTrajectory(
        times_s=times, arms=tuple(arms), contact_step=contact, end_step=end, sample_index=sample,
        mode=config.mode, workspace=workspace,
        provenance={"prediction": prediction.source, "intent": prediction.intent, "acting_hands": list(acting),
                    "calibration": calibration.name, "sample": sample},
    )


def _follow_articulation(arm: ArmToolTrajectory, contact: int, end: int, art: Articulation) -> ArmToolTrajectory:
    pos, rot = constrain_tool_path(arm.pos_base, arm.rot_base, contact, end, art)
    return ArmToolTrajectory(arm.arm, arm.hand, arm.acting, pos, rot, arm.gripper)


def _anchor_arms(arms: list[ArmToolTrajectory], contact: int, anchors: dict[str, Anchor]) -> list[ArmToolTrajectory]:
    """Each anchored hand's arm lands on its anchor; other arms follow the first anchored arm's motion."""
    anchored = [a for a in arms if a.hand in anchors]
    if not anchored:
        raise EgomanError(f"anchor given for {sorted(anchors)} but the robot's arms follow {[a.hand for a in arms]}")
    lead = anchored[0]
    lead_pos, _ = anchor_tool_path(lead.pos_base, lead.rot_base, contact, anchors[lead.hand])
    lead_shift = lead_pos - lead.pos_base  # per-step translation, applied to unanchored arms
    out = []
    for arm in arms:
        if arm.hand in anchors:
            pos, rot = anchor_tool_path(arm.pos_base, arm.rot_base, contact, anchors[arm.hand])
        else:
            pos, rot = arm.pos_base + lead_shift, arm.rot_base
        out.append(ArmToolTrajectory(arm.arm, arm.hand, arm.acting, pos, rot, arm.gripper))
    return out
