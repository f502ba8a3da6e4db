"""Track tool trajectories with mink differential IK under joint, velocity and collision limits.

Per control step: a FrameTask per arm's tool site, a PostureTask towards home, and the
limits ConfigurationLimit, VelocityLimit and CollisionAvoidanceLimit (arm links vs table,
self and arm-arm pairs from the robot model). The IK path is geometric: timing comes later
(TOPPRA), so each step may iterate a few solves to converge; the velocity limit still bounds
every iteration, which keeps the path free of jumps. Every step's position and orientation
error is recorded; steps beyond tolerance are reported with index and reason.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import mink
import numpy as np

from egoman_robot.ik.config import IKConfig
from egoman_robot.ik.interpolate import resample_poses, resample_steps, spanning_grid
from egoman_robot.retarget.tool_trajectory import ToolTrajectory
from egoman_robot.robots.model import RobotModel
from egoman_robot.robots.spec import axis_vector


@dataclass(frozen=True)
class StepFailure:
    step: int  # control-step index into JointPath
    arm: str
    reason: str
    position_error_m: float
    rotation_error_deg: float


@dataclass(frozen=True)
class JointPath:
    """The IK result on the human timeline at the control rate. Arm axis A comes first."""

    times_s: np.ndarray  # (N,) human time of each control step
    q: np.ndarray  # (N, n) joint positions, all arms stacked
    target_pos: np.ndarray  # (A, N, 3) tool targets (after the flip choice)
    target_rot: np.ndarray  # (A, N, 3, 3)
    achieved_pos: np.ndarray  # (A, N, 3) forward kinematics of q
    achieved_rot: np.ndarray  # (A, N, 3, 3)
    position_error_m: np.ndarray  # (A, N)
    rotation_error_deg: np.ndarray  # (A, N)
    gripper: np.ndarray  # (A, N) commands 0 open .. 1 closed
    failures: tuple[StepFailure, ...]
    flipped: tuple[bool, ...]  # per arm


def rotation_angle_deg(R_a: np.ndarray, R_b: np.ndarray) -> np.ndarray:
    cos = (np.einsum("...ij,...ij->...", R_a, R_b) - 1.0) / 2.0
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


class _Solver:
    """mink tasks and limits for one robot, reused across steps."""

    def __init__(self, robot: RobotModel, config: IKConfig):
        self.robot, self.config = robot, config
        spec = robot.spec
        self.configuration = mink.Configuration(robot.model)
        self.frame_tasks = [
            mink.FrameTask(arm.tool_site, "site", position_cost=config.position_cost,
                           orientation_cost=config.orientation_cost, lm_damping=config.lm_damping)
            for arm in spec.arms
        ]
        self.posture = mink.PostureTask(robot.model, cost=config.posture_cost)
        self.home = spec.stacked("home_q")
        self.posture.set_target(self.home)
        velocities = dict(zip(spec.joint_names, spec.stacked("qd_max")))
        self.limits = [mink.ConfigurationLimit(robot.model, min_distance_from_limits=config.joint_limit_margin_rad),
                       mink.VelocityLimit(robot.model, velocities)]
        if robot.collision_pairs:
            self.limits.append(mink.CollisionAvoidanceLimit(
                robot.model, robot.collision_pairs,
                minimum_distance_from_collisions=config.collision_margin_m,
                collision_detection_distance=config.collision_detection_m))
        self.q_min, self.q_max = spec.stacked("q_min"), spec.stacked("q_max")
        self.step_limit = spec.stacked("qd_max") / config.rate_hz

    def set_targets(self, pos: np.ndarray, rot: np.ndarray) -> None:
        for task, p, R in zip(self.frame_tasks, pos, rot):
            task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R), p))

    def tool_poses(self) -> tuple[np.ndarray, np.ndarray]:
        poses = [self.configuration.get_transform_frame_to_world(a.tool_site, "site") for a in self.robot.spec.arms]
        return np.array([p.translation() for p in poses]), np.array([p.rotation().as_matrix() for p in poses])

    def errors(self, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        got_pos, got_rot = self.tool_poses()
        return np.linalg.norm(got_pos - pos, axis=-1), rotation_angle_deg(got_rot, rot)

    def solve(self, dt: float, iterations: int, pos: np.ndarray, rot: np.ndarray, velocity_limited: bool = True) -> bool:
        """Iterate solve+integrate until converged; False if the QP had no solution."""
        limits = self.limits if velocity_limited else [self.limits[0], *self.limits[2:]]
        for _ in range(iterations):
            try:
                v = mink.solve_ik(self.configuration, [*self.frame_tasks, self.posture], dt,
                                  self.config.solver, damping=1e-6, limits=limits)
            except mink.exceptions.NoSolutionFound:
                return False
            self.configuration.integrate_inplace(v, dt)
            pos_err, rot_err = self.errors(pos, rot)
            if pos_err.max() < self.config.converged_position_m and rot_err.max() < self.config.converged_rotation_deg:
                break
        return True


def _flip_rotation(approach_axis: str) -> np.ndarray:
    """180 degrees about the tool's approach axis: a parallel gripper looks the same after it."""
    a = axis_vector(approach_axis)
    return 2.0 * np.outer(a, a) - np.eye(3)


def _failure_reason(solver: _Solver, q: np.ndarray, q_prev: np.ndarray, arm_index: int, target_pos: np.ndarray,
                    qp_ok: bool) -> str:
    arm = solver.robot.spec.arms[arm_index]
    idx = solver.robot.qpos_index[arm_index]
    if not qp_ok:
        return "IK problem infeasible (limits conflict)"
    distance = np.linalg.norm(target_pos - arm.reach_centre)
    if not arm.reach_radius[0] <= distance <= arm.reach_radius[1]:
        return f"out of reach ({distance:.2f} m from the shoulder)"
    if target_pos[2] < solver.robot.spec.table_height:
        return "target below the table"
    near_limit = solver.config.joint_limit_margin_rad + 0.01
    near = np.flatnonzero((q[idx] - solver.q_min[idx] < near_limit) | (solver.q_max[idx] - q[idx] < near_limit))
    if near.size:
        return "joint limit (" + ", ".join(arm.joint_names[j] for j in near) + ")"
    if np.any(np.abs(q[idx] - q_prev[idx]) > 0.95 * solver.step_limit[idx] * solver.config.iterations_per_step):
        return "velocity limit (lagging behind the target)"
    close = solver.robot.check_collisions(q, tolerance=-(solver.config.collision_margin_m + 0.005))
    if close:
        return "collision avoidance (" + close[0].split(":")[0] + ")"
    return "local minimum of the IK"


def _track_once(solver: _Solver, times: np.ndarray, pos: np.ndarray, rot: np.ndarray, q_start: np.ndarray,
                gripper: np.ndarray, flipped: tuple[bool, ...]) -> JointPath:
    cfg = solver.config
    dt = 1.0 / cfg.rate_hz
    num_arms, num_steps = pos.shape[:2]
    solver.configuration.update(q_start)
    q_out = np.empty((num_steps, len(q_start)))
    got_pos, got_rot = np.empty_like(pos), np.empty_like(rot)
    failures = []
    for k in range(num_steps):
        q_prev = solver.configuration.q.copy()
        solver.set_targets(pos[:, k], rot[:, k])
        qp_ok = solver.solve(dt, cfg.iterations_per_step, pos[:, k], rot[:, k])
        q_out[k] = solver.configuration.q
        p, R = solver.tool_poses()
        got_pos[:, k], got_rot[:, k] = p, R
        pos_err = np.linalg.norm(p - pos[:, k], axis=-1)
        rot_err = rotation_angle_deg(R, rot[:, k])
        for a in range(num_arms):
            if pos_err[a] > cfg.position_tolerance_m or rot_err[a] > cfg.rotation_tolerance_deg or not qp_ok:
                reason = _failure_reason(solver, q_out[k], q_prev, a, pos[a, k], qp_ok)
                failures.append(StepFailure(k, solver.robot.spec.arms[a].name, reason, float(pos_err[a]), float(rot_err[a])))
    return JointPath(
        times_s=times, q=q_out, target_pos=pos, target_rot=rot, achieved_pos=got_pos, achieved_rot=got_rot,
        position_error_m=np.linalg.norm(got_pos - pos, axis=-1), rotation_error_deg=rotation_angle_deg(got_rot, rot),
        gripper=gripper, failures=tuple(failures), flipped=flipped,
    )


def _start_seeds(solver: _Solver, rng: np.random.Generator) -> list[np.ndarray]:
    """Home and random perturbations of it. With several arms each random seed moves one arm
    only (in turn), so one arm's good seed is not lost to the other arm's bad draw; with one arm
    this is exactly the plain perturbation (the same random stream)."""
    arm_joints = solver.robot.qpos_index
    seeds = [solver.home]
    for i in range(solver.config.start_seeds - 1):
        noise = rng.normal(0.0, 0.6, solver.home.shape)
        if len(arm_joints) > 1:
            keep = np.zeros_like(noise)
            keep[arm_joints[i % len(arm_joints)]] = 1.0
            noise = noise * keep
        seeds.append(np.clip(solver.home + noise, solver.q_min, solver.q_max))
    return seeds


def _arm_scores(solver: _Solver, q: np.ndarray, pos_err: np.ndarray, rot_err: np.ndarray) -> np.ndarray:
    """(A,) per arm: normalised tool errors + distance from home + worst joint's closeness to a limit."""
    cfg = solver.config
    centre = 0.5 * (solver.q_min + solver.q_max)
    mid_range = np.abs(q - centre) / (solver.q_max - solver.q_min)
    return np.array([pos_err[a] / cfg.position_tolerance_m + rot_err[a] / cfg.rotation_tolerance_deg
                     + 0.1 * np.linalg.norm(q[idx] - solver.home[idx]) + mid_range[idx].max()
                     for a, idx in enumerate(solver.robot.qpos_index)])


def _start_configuration(solver: _Solver, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, float]:
    """Solve the first target from home and a few random seeds; prefer accurate and near home.

    One arm: the best seed. Several arms: each arm takes its joints from the seed that suits it
    best (their IK is independent but for arm-arm collisions, which tracking still avoids), so
    a summed score cannot trade one arm's folded branch for the other's accuracy.
    """
    cfg = solver.config
    rng = np.random.default_rng(cfg.seed)
    solver.set_targets(pos, rot)
    best_q, best_scores = solver.home.copy(), np.full(len(solver.robot.qpos_index), np.inf)
    for seed in _start_seeds(solver, rng):
        solver.configuration.update(seed)
        solver.solve(0.05, cfg.start_iterations, pos, rot, velocity_limited=False)
        q = solver.configuration.q.copy()
        scores = _arm_scores(solver, q, *solver.errors(pos, rot))
        for a, idx in enumerate(solver.robot.qpos_index):
            if scores[a] < best_scores[a]:
                best_q[idx], best_scores[a] = q[idx], scores[a]
    return best_q, float(best_scores.sum())


def track_tool_path(robot: RobotModel, tool_trajectory: ToolTrajectory, config: IKConfig = IKConfig()) -> JointPath:
    """IK for every arm of the robot along the tool trajectory, at the control rate."""
    solver = _Solver(robot, config)
    times = spanning_grid(tool_trajectory.times_s, config.rate_hz)
    resampled = [resample_poses(tool_trajectory.times_s, a.pos_base, a.rot_base, times) for a in tool_trajectory.arms]
    pos = np.array([p for p, _ in resampled])
    rot = np.array([R for _, R in resampled])
    gripper = np.array([resample_steps(tool_trajectory.times_s, a.gripper, times) for a in tool_trajectory.arms])

    arms = robot.spec.arms
    choices = {"none": [False], "flip": [True], "auto": [False, True]}[config.flip]
    best = None
    for flips in itertools.product(choices, repeat=len(arms)):
        flipped_rot = np.array([rot[a] @ _flip_rotation(arm.tool_approach_axis) if f else rot[a]
                                for a, (arm, f) in enumerate(zip(arms, flips))])
        q_start, _ = _start_configuration(solver, pos[:, 0], flipped_rot[:, 0])
        path = _track_once(solver, times, pos, flipped_rot, q_start, gripper, flips)
        score = ik_score(path, config)
        if best is None or score < best[0]:
            best = (score, path)
    assert best is not None  # choices is never empty
    return best[1]


def ik_score(path: JointPath, config: IKConfig) -> float:
    """Lower is better: mean normalised errors plus the share of failing steps."""
    return float(np.mean(path.position_error_m) / config.position_tolerance_m
                 + np.mean(path.rotation_error_deg) / config.rotation_tolerance_deg
                 + 10.0 * len({f.step for f in path.failures}) / max(len(path.times_s), 1))


def track_from(robot: RobotModel, q_start: np.ndarray, times_s: np.ndarray, pos: np.ndarray, rot: np.ndarray,
               config: IKConfig = IKConfig()) -> JointPath:
    """Continue from a known configuration along (A, N, 3)/(A, N, 3, 3) control-rate targets
    (e.g. a retreat after the manipulation): no start search, no flip choice."""
    gripper = np.zeros(pos.shape[:2])
    return _track_once(_Solver(robot, config), times_s, pos, rot, np.asarray(q_start, float), gripper, (False,) * pos.shape[0])
