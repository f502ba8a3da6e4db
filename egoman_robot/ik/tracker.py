"""Track tool trajectories with mink differential IK under joint, velocity and collision limits.

Per solved step: a FrameTask per arm's tool site, a PostureTask towards home, and the
limits ConfigurationLimit, VelocityLimit and CollisionAvoidanceLimit (arm links vs table,
self and arm-arm pairs from the robot model). The IK path is geometric: timing comes later
(TOPPRA), so each solved step may iterate a few solves to converge; the velocity limit still
bounds every iteration (by the control steps it covers), which keeps the path free of jumps.
Every `solve_every`-th control step (and the last) is solved; where such a solve does not
converge or ends within the collision detection distance of the table, the steps since the
last solved one are solved one by one instead. The steps between
are a cubic spline in joint space through the solved ones, and any of them whose forward
kinematics misses its target by more than the converged tolerances is solved too. Every step's position and
orientation error is recorded; steps beyond tolerance are reported with index and reason.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import mink
import numpy as np
from scipy.interpolate import CubicSpline

from egoman_robot.ik.config import IKConfig
from egoman_robot.ik.interpolate import resample_poses, resample_steps, spanning_grid
from egoman_robot.retarget.tool_trajectory import ToolTrajectory
from egoman_robot.robots.model import TABLE, RobotModel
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


# A start seed whose error is above this fraction of its error `start_stall` iterations before
# has stalled (measured: converging seeds fall by orders of magnitude, stalled ones stay flat).
STALL_GAIN = 0.9


class _TableCulledCollisionLimit(mink.CollisionAvoidanceLimit):
    """mink's limit with one more exact pre-filter: a pair with the table whose robot geom's
    bounding sphere lies wholly above the table top plus the detection distance cannot produce a
    constraint, so its narrow-phase distance is not computed (the constraint is unchanged)."""

    def __init__(self, model, geom_pairs, table_geom: int, table_top: float, **kwargs):
        super().__init__(model, geom_pairs, **kwargs)
        pairs = np.array(self.geom_id_pairs, dtype=int).reshape(-1, 2)
        self._table_pair = (pairs == table_geom).any(axis=1)
        self._other = np.where(pairs[:, 0] == table_geom, pairs[:, 1], pairs[:, 0])
        self._clear_z = table_top + self.collision_detection_distance + model.geom_rbound[self._other]

    def _broadphase_survivors(self, data) -> np.ndarray:
        survivors = super()._broadphase_survivors(data)
        clear = self._table_pair[survivors] & (data.geom_xpos[self._other[survivors], 2] > self._clear_z[survivors])
        return survivors[~clear]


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
            options: dict[str, Any] = dict(minimum_distance_from_collisions=config.collision_margin_m,
                                           collision_detection_distance=config.collision_detection_m)
            if config.prune_collisions:
                self.limits.append(_TableCulledCollisionLimit(robot.model, robot.collision_pairs, robot.model.geom(TABLE).id,
                                                              spec.table_height, **options))
            else:
                self.limits.append(mink.CollisionAvoidanceLimit(robot.model, robot.collision_pairs, **options))
        self.q_min, self.q_max = spec.stacked("q_min"), spec.stacked("q_max")
        self.step_limit = spec.stacked("qd_max") / config.rate_hz

    def set_targets(self, pos: np.ndarray, rot: np.ndarray) -> None:
        for task, p, R in zip(self.frame_tasks, pos, rot):
            task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R), p))

    def tool_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, 3) positions and (A, 3, 3) rotations of the tool sites at the current configuration
        (the configuration's kinematics, kept current by mink's update and integrate)."""
        data, sites = self.configuration.data, list(self.robot.tool_site_ids)
        return data.site_xpos[sites].copy(), data.site_xmat[sites].reshape(-1, 3, 3).copy()

    def errors(self, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        got_pos, got_rot = self.tool_poses()
        return np.linalg.norm(got_pos - pos, axis=-1), rotation_angle_deg(got_rot, rot)

    def converged(self, pos: np.ndarray, rot: np.ndarray) -> bool:
        """Both tool errors below the converged tolerances."""
        pos_err, rot_err = self.errors(pos, rot)
        return bool(pos_err.max() < self.config.converged_position_m and rot_err.max() < self.config.converged_rotation_deg)

    def solve(self, dt: float, iterations: int, pos: np.ndarray, rot: np.ndarray, velocity_limited: bool = True,
              stall: int | None = None) -> bool:
        """Iterate solve+integrate until converged (each iteration moves each joint by at most
        qd_max * dt), or, given `stall`, until the error has not fallen by STALL_GAIN over the
        last `stall` iterations (from iteration 2 * stall on); False if the QP had no solution."""
        limits = self.limits if velocity_limited else [self.limits[0], *self.limits[2:]]
        history = []
        for i in range(iterations):
            try:
                v = mink.solve_ik(self.configuration, [*self.frame_tasks, self.posture], dt,
                                  self.config.solver, damping=1e-6, limits=limits)
            except mink.exceptions.NoSolutionFound:
                return False
            self.configuration.integrate_inplace(v, dt)
            pos_err, rot_err = self.errors(pos, rot)
            error = max(pos_err.max() / self.config.converged_position_m, rot_err.max() / self.config.converged_rotation_deg)
            if error < 1.0:
                break
            history.append(error)
            if stall and i >= 2 * stall and error > STALL_GAIN * history[-1 - stall]:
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


def _solved_steps(num_steps: int, every: int) -> np.ndarray:
    """Every `every`-th control step and the last one."""
    return np.unique(np.append(np.arange(0, num_steps, every), num_steps - 1))


def _track_once(solver: _Solver, times: np.ndarray, pos: np.ndarray, rot: np.ndarray, q_start: np.ndarray,
                gripper: np.ndarray, flipped: tuple[bool, ...]) -> JointPath:
    cfg = solver.config
    dt = 1.0 / cfg.rate_hz
    num_arms, num_steps = pos.shape[:2]
    solver.configuration.update(q_start)
    q_at: dict[int, np.ndarray] = {}  # solved step -> its configuration
    qp_ok = np.ones(num_steps, dtype=bool)

    def solve_at(k: int, steps: int) -> None:  # the velocity limit per iteration covers `steps` control steps
        solver.set_targets(pos[:, k], rot[:, k])
        qp_ok[k] = solver.solve(steps * dt, cfg.iterations_per_step, pos[:, k], rot[:, k])
        q_at[k] = solver.configuration.q.copy()

    previous = 0
    for k in _solved_steps(num_steps, cfg.solve_every):
        q_before = solver.configuration.q.copy()
        solve_at(k, max(k - previous, 1))
        if k - previous > 1 and not (solver.converged(pos[:, k], rot[:, k])
                                     and solver.robot.table_clearance(q_at[k]) > cfg.collision_detection_m):
            # A hard stretch (limits, reach) or one near the table, where mink's linearised
            # collision limit needs short steps: step by step instead.
            solver.configuration.update(q_before)
            for j in range(previous + 1, k + 1):
                solve_at(j, 1)
        previous = k
    solved = np.array(sorted(q_at))
    q_solved = np.array([q_at[k] for k in solved])
    if len(solved) == num_steps:
        q_out = q_solved
    else:
        margin = cfg.joint_limit_margin_rad  # as far inside the limits as the solves keep
        q_out = np.clip(CubicSpline(solved, q_solved, axis=0)(np.arange(num_steps)), solver.q_min + margin,
                        solver.q_max - margin)
        q_out[solved] = q_solved
        for k in np.setdiff1d(np.arange(num_steps), solved):
            solver.configuration.update(q_out[k])
            if solver.converged(pos[:, k], rot[:, k]):
                continue
            solve_at(k, 1)
            q_out[k] = q_at[k]
    got_pos, got_rot = np.empty_like(pos), np.empty_like(rot)
    for k in range(num_steps):
        for a, (p, R) in enumerate(solver.robot.fk(q_out[k])):
            got_pos[a, k], got_rot[a, k] = p, R
    pos_err = np.linalg.norm(got_pos - pos, axis=-1)
    rot_err = rotation_angle_deg(got_rot, rot)
    bad = (pos_err > cfg.position_tolerance_m) | (rot_err > cfg.rotation_tolerance_deg) | ~qp_ok
    failures = []
    for k in np.flatnonzero(bad.any(axis=0)):
        for a in np.flatnonzero(bad[:, k]):
            reason = _failure_reason(solver, q_out[k], q_out[max(k - 1, 0)], a, pos[a, k], bool(qp_ok[k]))
            failures.append(StepFailure(int(k), solver.robot.spec.arms[a].name, reason, float(pos_err[a, k]),
                                        float(rot_err[a, k])))
    return JointPath(
        times_s=times, q=q_out, target_pos=pos, target_rot=rot, achieved_pos=got_pos, achieved_rot=got_rot,
        position_error_m=pos_err, rotation_error_deg=rot_err, gripper=gripper, failures=tuple(failures), flipped=flipped,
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
        solver.solve(0.05, cfg.start_iterations, pos, rot, velocity_limited=False, stall=cfg.start_stall)
        q = solver.configuration.q.copy()
        scores = _arm_scores(solver, q, *solver.errors(pos, rot))
        for a, idx in enumerate(solver.robot.qpos_index):
            if scores[a] < best_scores[a]:
                best_q[idx], best_scores[a] = q[idx], scores[a]
    return best_q, float(best_scores.sum())


def _flip_candidates(config: IKConfig, num_arms: int) -> list[tuple[bool, ...]]:
    """The gripper turns to consider: the one forced, or every combination over the arms (the
    unturned first)."""
    if config.flip != "auto":
        return [(config.flip == "flip",) * num_arms]
    return list(itertools.product([False, True], repeat=num_arms))


def track_tool_path(robot: RobotModel, tool_trajectory: ToolTrajectory, config: IKConfig = IKConfig()) -> JointPath:
    """IK for every arm of the robot along the tool trajectory, at the control rate. Of the
    gripper turns considered (the unturned first), flip_test "clean" keeps the first whose path has
    no failing step (else the best-scoring one); "plan" tracks them all and keeps the best."""
    solver = _Solver(robot, config)
    times = spanning_grid(tool_trajectory.times_s, config.rate_hz)
    resampled = [resample_poses(tool_trajectory.times_s, a.pos_base, a.rot_base, times) for a in tool_trajectory.arms]
    pos = np.array([p for p, _ in resampled])
    rot = np.array([R for _, R in resampled])
    gripper = np.array([resample_steps(tool_trajectory.times_s, a.gripper, times) for a in tool_trajectory.arms])

    arms = robot.spec.arms
    best = None
    for flips in _flip_candidates(config, len(arms)):
        flipped_rot = np.array([rot[a] @ _flip_rotation(arm.tool_approach_axis) if f else rot[a]
                                for a, (arm, f) in enumerate(zip(arms, flips))])
        q_start, _ = _start_configuration(solver, pos[:, 0], flipped_rot[:, 0])
        path = _track_once(solver, times, pos, flipped_rot, q_start, gripper, flips)
        score = ik_score(path, config)
        if best is None or score < best[0]:
            best = (score, path)
        if config.flip_test == "clean" and not path.failures:
            break
    assert best is not None  # there is always a candidate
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
