"""Turn a geometric IK path into the timed pieces of a plan and stitch them together.

A plan is: Ruckig move home -> start; the IK path cut where the gripper command changes, each
piece timed rest-to-rest (TOPPRA, or the human pace) and followed by Ruckig online tracking,
with a dwell after each cut so the fingers close (or open) before the arm moves on; a short
retreat along the tool's approach axis after the release (so opening fingers do not drag the
object back); and a Ruckig move back home.
"""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

from egoman_robot.ik.config import IKConfig
from egoman_robot.ik.tracker import JointPath, track_from
from egoman_robot.plan.config import TimingConfig
from egoman_robot.plan.plan_file import SEGMENT_APPROACH, SEGMENT_MOTION, SEGMENT_RELEASE, SEGMENT_RETREAT, SEGMENT_RETURN
from egoman_robot.robots.model import RobotModel
from egoman_robot.robots.obstacles import Obstacles
from egoman_robot.robots.spec import axis_vector
from egoman_robot.timing import ruckig_motion
from egoman_robot.timing.human_pacing import human_paced
from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.timed_path import TimedPath
from egoman_robot.timing.toppra_timing import time_optimal_with_waypoint_times

# The move from home keeps this far from the table and the obstacles (m); closer, it goes via lifted poses.
APPROACH_CLEARANCE_M = 0.03
APPROACH_SLACK_M = 0.005  # below the clearance home or the start has, where that is less
APPROACH_LIFTS_M = (0.08, 0.15, 0.25)  # lifts tried, lowest first
APPROACH_VERTICAL_S = 0.5  # the straight rise from home and descent onto the start (IK time base)
APPROACH_CHECK_EVERY = 3  # control steps between clearance checks
# Before a grasp the tool covers its last FINAL_APPROACH_M (m) at FINAL_APPROACH_SPEED times the
# joint limits: it arrives at the handle slowly, so touching it is a push, not an impact.
FINAL_APPROACH_M = 0.04
FINAL_APPROACH_SPEED = 0.15


@dataclass(frozen=True)
class Piece:
    """One timed stretch of the plan at the control rate."""

    segment: int  # SEGMENT_* code
    path: TimedPath
    gripper: np.ndarray  # (A,) command held during the piece
    ik_index: np.ndarray  # (M,) fractional index into the JointPath it follows (NaN: no IK target)
    source: JointPath | None = None  # the JointPath ik_index refers to


def _timed(q: np.ndarray, times_s: np.ndarray, limits: JointLimits, mode: str, dt: float,
           inverse_dynamics, grid_points: int | None = None) -> tuple[TimedPath, np.ndarray]:
    """A rest-to-rest timing of q (N, n) and the robot time of each of its samples."""
    if mode == "human":
        timed, pacing = human_paced(q, times_s - times_s[0], limits, dt=dt)
        return timed, np.asarray(pacing.waypoint_times)
    return time_optimal_with_waypoint_times(q, limits, dt=dt, grid_points=grid_points, inverse_dynamics=inverse_dynamics)


def _no_watch(stage: str):
    return nullcontext()


def _tracked_piece(segment: int, path: JointPath, lo: int, hi: int, gripper: np.ndarray, limits: JointLimits,
                   mode: str, dt: float, inverse_dynamics, watch=_no_watch, speed: float = 1.0,
                   grid_points: int | None = None) -> Piece:
    """IK steps lo..hi timed (TOPP-RA on `grid_points`, default sized to the piece) and tracked by
    Ruckig within `speed` times the limits."""
    slowed = limits.scaled(speed)
    with watch("toppra"):
        reference, waypoint_times = _timed(path.q[lo:hi + 1], path.times_s[lo:hi + 1], slowed, mode, dt, inverse_dynamics,
                                           grid_points)
    with watch("ruckig"):
        tracked = ruckig_motion.track_reference(reference, slowed, dt=dt)
    index = np.interp(tracked.t, waypoint_times, np.arange(lo, hi + 1, dtype=float))
    return Piece(segment, tracked, gripper, index, path)


def _hold(segment: int, q: np.ndarray, gripper: np.ndarray, seconds: float, dt: float,
          source: JointPath | None = None, index: float = np.nan) -> Piece:
    """Stand still (at IK step `index` of `source`, if any) while the gripper acts."""
    hold = TimedPath.hold(q, max(seconds, dt), dt)
    return Piece(segment, hold, gripper, np.full(len(hold.t), index), source)


def _final_approach_start(path: JointPath, lo: int, hi: int) -> int:
    """The IK step from which every tool is within FINAL_APPROACH_M of where it grasps at step hi
    (hi itself when that stretch is too short to time on its own)."""
    gap = np.linalg.norm(path.target_pos[:, lo:hi + 1] - path.target_pos[:, hi:hi + 1], axis=-1).max(axis=0)
    outside = np.flatnonzero(gap > FINAL_APPROACH_M)
    start = lo + int(outside[-1]) + 1 if outside.size else lo
    return start if hi - start >= 2 and start - lo >= 2 else hi


def motion_pieces(path: JointPath, limits: JointLimits, config: TimingConfig, dt: float, inverse_dynamics=None,
                  watch=_no_watch) -> list[Piece]:
    """The IK path cut at every gripper change, each piece timed and tracked, dwells between; the
    last FINAL_APPROACH_M before a grasp is a piece of its own, timed at FINAL_APPROACH_SPEED."""
    changes = [k for k in range(1, path.gripper.shape[1]) if np.any(path.gripper[:, k] != path.gripper[:, k - 1])]
    bounds = [0, *changes, path.gripper.shape[1] - 1]
    pieces = []
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        closing = hi in changes and bool(np.any(path.gripper[:, hi] > path.gripper[:, hi - 1]))
        final = _final_approach_start(path, lo, hi) if closing else hi
        if final > lo:
            pieces.append(_tracked_piece(SEGMENT_MOTION, path, lo, final, path.gripper[:, lo], limits, config.mode, dt,
                                         inverse_dynamics, watch, grid_points=config.toppra_grid_points))
        if hi > final:  # the last centimetres before a grasp, slowly: a touch, not a blow
            pieces.append(_tracked_piece(SEGMENT_MOTION, path, final, hi, path.gripper[:, lo], limits, config.mode, dt,
                                         inverse_dynamics, watch, speed=FINAL_APPROACH_SPEED,
                                         grid_points=config.toppra_grid_points))
        if hi in changes:  # the command changes here: let the fingers act before moving on
            last = hi == path.gripper.shape[1] - 1  # a change on the final step: the release
            q_here = pieces[-1].path.q[-1] if pieces else path.q[hi]
            pieces.append(_hold(SEGMENT_RELEASE if last else SEGMENT_MOTION, q_here, path.gripper[:, hi],
                                config.gripper_dwell_s, dt, path, float(hi)))
    return pieces


def retreat_piece(robot: RobotModel, q_end: np.ndarray, gripper: np.ndarray, config: TimingConfig, ik: IKConfig,
                  limits: JointLimits, dt: float, watch=_no_watch) -> tuple[Piece, JointPath]:
    """Back every tool off along its approach axis by retreat_m, orientation kept."""
    steps = max(2, int(round(0.4 * ik.rate_hz)))
    poses = robot.fk(q_end)
    s = np.linspace(0.0, 1.0, steps)
    pos = np.array([p - config.retreat_m * s[:, None] * (R @ axis_vector(arm.tool_approach_axis))
                    for (p, R), arm in zip(poses, robot.spec.arms)])
    rot = np.array([np.repeat(R[None], steps, axis=0) for _, R in poses])
    with watch("ik"):
        retreat = track_from(robot, q_end, s * 0.4, pos, rot, ik)
    piece = _tracked_piece(SEGMENT_RETREAT, retreat, 0, steps - 1, gripper, limits, "optimal", dt, None, watch,
                           grid_points=config.toppra_grid_points)
    return piece, retreat


def _lowest_clearance(robot: RobotModel, q: np.ndarray, obstacles: Obstacles) -> float:
    """The least clearance (m) to the table and the obstacles along a joint path (every few steps, and its end)."""
    checked = np.vstack([q[::APPROACH_CHECK_EVERY], q[-1:]])
    return min(_clearance(robot, qi, obstacles) for qi in checked)


def _clearance(robot: RobotModel, q: np.ndarray, obstacles: Obstacles) -> float:
    return min(robot.table_clearance(q), robot.obstacle_clearance(q, obstacles))


def _vertical(robot: RobotModel, q: np.ndarray, lift: float, ik: IKConfig) -> JointPath:
    """The tools moved straight up by `lift` (m) from configuration q, orientation kept."""
    poses = robot.fk(q)
    steps = max(2, int(round(APPROACH_VERTICAL_S * ik.rate_hz)))
    s = np.linspace(0.0, 1.0, steps)[:, None]
    pos = np.array([p + lift * s * np.array([0.0, 0.0, 1.0]) for p, _ in poses])
    rot = np.array([np.repeat(R[None], steps, axis=0) for _, R in poses])
    up = track_from(robot, q, s[:, 0] * APPROACH_VERTICAL_S, pos, rot, ik)
    q_up = up.q.copy()
    q_up[0] = q  # starts exactly at q
    return JointPath(up.times_s, q_up, up.target_pos, up.target_rot, up.achieved_pos, up.achieved_rot,
                     up.position_error_m, up.rotation_error_deg, up.gripper, up.failures, up.flipped)


def _reversed(path: JointPath) -> JointPath:
    def rev(a: np.ndarray) -> np.ndarray:
        return a[:, ::-1].copy()

    return JointPath(path.times_s, path.q[::-1].copy(), rev(path.target_pos), rev(path.target_rot), rev(path.achieved_pos),
                     rev(path.achieved_rot), rev(path.position_error_m), rev(path.rotation_error_deg), path.gripper,
                     path.failures, path.flipped)


@dataclass(frozen=True)
class Approach:
    """The move from home to the motion's start and how it keeps clear of the scene."""

    pieces: list[Piece]
    lift_m: float  # 0: the direct joint-space move; else the lift of its via poses
    clearance_m: float  # the least clearance to the table and the obstacles along it
    required_m: float  # what it had to keep (APPROACH_CLEARANCE_M, or less where home or the start is closer)

    def to_dict(self) -> dict:
        return {"lift_m": self.lift_m, "clearance_m": round(self.clearance_m, 4), "required_m": round(self.required_m, 4)}


def approach_pieces(robot: RobotModel, home: np.ndarray, path: JointPath, limits: JointLimits, ik: IKConfig,
                    dt: float, obstacles: Obstacles | None = None, watch=_no_watch) -> Approach:
    """From home to the motion's first configuration. A joint-space move, unless it passes closer
    than APPROACH_CLEARANCE_M to the table or an obstacle (the arm would brush it, or lagging,
    strike it): then up from home, a joint-space move between the two poses lifted by the first
    of APPROACH_LIFTS_M that keeps the clearance, and straight down onto the start. Where home or
    the start itself is closer than that (a start beside a handle), the approach must keep
    their clearance less APPROACH_SLACK_M."""
    gripper = path.gripper[:, 0]
    obstacles = obstacles if obstacles is not None else Obstacles.none()
    ends = min(_clearance(robot, home, obstacles), _clearance(robot, path.q[0], obstacles))
    required = min(APPROACH_CLEARANCE_M, ends - APPROACH_SLACK_M)

    def joint_move(a: np.ndarray, b: np.ndarray) -> Piece:
        with watch("ruckig"):
            move = ruckig_motion.move(a, b, limits, dt=dt)
        return Piece(SEGMENT_APPROACH, move, gripper, np.full(len(move.t), np.nan))

    def vertical(p: JointPath) -> Piece:
        timed = _tracked_piece(SEGMENT_APPROACH, p, 0, len(p.q) - 1, gripper, limits, "optimal", dt, None, watch)
        return Piece(SEGMENT_APPROACH, timed.path, gripper, np.full(len(timed.path.t), np.nan))

    direct = joint_move(home, path.q[0])
    clearance = _lowest_clearance(robot, direct.path.q, obstacles)
    if clearance >= required:
        return Approach([direct], 0.0, clearance, required)
    best = Approach([direct], 0.0, clearance, required)
    for lift in APPROACH_LIFTS_M:
        with watch("ik"):
            rise, descent = _vertical(robot, home, lift, ik), _reversed(_vertical(robot, path.q[0], lift, ik))
        across = joint_move(rise.q[-1], descent.q[0])
        clearance = min(_lowest_clearance(robot, p, obstacles) for p in (rise.q, across.path.q, descent.q))
        if clearance > best.clearance_m:
            best = Approach([vertical(rise), across, vertical(descent)], lift, clearance, required)
        if clearance >= required:
            break
    return best


def plan_pieces(path: JointPath, robot: RobotModel, limits: JointLimits, config: TimingConfig, ik: IKConfig,
                inverse_dynamics=None, obstacles: Obstacles | None = None, watch=_no_watch
                ) -> tuple[list[Piece], Approach]:
    """Every piece of the plan, home to home (or home to the end of the motion), and how its
    approach keeps clear of the table and the obstacles (base frame).
    `watch(stage)` is an optional context manager that times the "toppra", "ruckig" and "ik" work."""
    dt = 1.0 / ik.rate_hz
    home = robot.spec.stacked("home_q")
    approach = approach_pieces(robot, home, path, limits, ik, dt, obstacles, watch)
    pieces = approach.pieces + motion_pieces(path, limits, config, dt, inverse_dynamics, watch)
    last = pieces[-1]
    if config.retreat_m > 0 and not np.any(last.gripper):  # released (or never grasped): back off first
        retreat, _ = retreat_piece(robot, last.path.q[-1], last.gripper, config, ik, limits, dt, watch)
        pieces.append(retreat)
    if config.return_home:
        with watch("ruckig"):
            back = ruckig_motion.move(pieces[-1].path.q[-1], home, limits, dt=dt)
        pieces.append(Piece(SEGMENT_RETURN, back, last.gripper, np.full(len(back.t), np.nan)))
    return pieces, approach


def stitch(pieces: list[Piece], dt: float) -> dict[str, np.ndarray]:
    """One uniform control grid: each piece starts where the previous ended, so its first sample is dropped."""
    parts = [slice(None)] + [slice(1, None)] * (len(pieces) - 1)
    q = np.concatenate([p.path.q[s] for p, s in zip(pieces, parts)])
    out = {
        "q": q,
        "qd": np.concatenate([p.path.qd[s] for p, s in zip(pieces, parts)]),
        "qdd": np.concatenate([p.path.qdd[s] for p, s in zip(pieces, parts)]),
        "segment": np.concatenate([np.full(len(p.path.t), p.segment)[s] for p, s in zip(pieces, parts)]).astype(np.int8),
        "gripper": np.concatenate([np.repeat(p.gripper[None], len(p.path.t), axis=0)[s] for p, s in zip(pieces, parts)]),
    }
    out["t"] = np.arange(len(q)) * dt
    return out
