"""Execute a plan in a simulated task and record what happened (a `Rollout`).

The plan's joint reference is re-tracked with Ruckig at the task's control period (the same
online algorithm the planner uses, so a 100 Hz plan on a 100 Hz task is followed as is, and a
20 Hz robosuite controller gets a jerk-limited resampling); each control step sends absolute
joint targets and the plan's gripper command to the task. After the plan ends the last target
is held for `settle_s` so the objects come to rest before success is judged.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from egoman_robot.compose.config import RolloutConfig
from egoman_robot.compose.force_guard import guard_limit, rollout_guard
from egoman_robot.errors import EgomanError
from egoman_robot.plan.plan_file import SEGMENT_MOTION, Plan
from egoman_robot.plan.validate import check_executable
from egoman_robot.robots.registry import load_robot
from egoman_robot.sim.environment_state import ENVIRONMENT_STATE_NAMES
from egoman_robot.sim.interface import SimTask
from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.ruckig_motion import track_reference
from egoman_robot.timing.timed_path import TimedPath

FREE_SPACE_FORCE_N = 1.0  # below this the robot counts as touching nothing


@dataclass(frozen=True)
class Rollout:
    task: str
    seed: int | None
    success: bool
    progress: float  # the task's own variable at the end (door angle, drawer travel, ...)
    t: np.ndarray  # (M,) simulated seconds
    q: np.ndarray  # (M, n) measured joint positions
    qd: np.ndarray  # (M, n)
    gripper_state: np.ndarray  # (M, A) measured, 0 open .. 1 closed
    action_q: np.ndarray  # (M, n) absolute joint targets of the reference (sent with target_noise added)
    action_gripper: np.ndarray  # (M, A) gripper commands sent
    tool_pos: np.ndarray  # (M, A, 3) simulated tool centre points
    tool_pos_plan: np.ndarray  # (M, A, 3) the plan's forward-kinematics tool path at the same times
    segment: np.ndarray  # (M,) plan segment of each step (motion = 1); settle steps repeat the last
    contact_force: np.ndarray  # (M,) N, largest robot contact normal force during each step
    # (F, E) the object's state (sim.environment_state) after each frame's step, frame_steps
    environment_state: np.ndarray
    images: dict[str, np.ndarray] = field(default_factory=dict)  # camera -> (F_c, H, W, 3) uint8
    # (F,) the step index of each recorded frame: every image_every steps (with or without cameras)
    frame_steps: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    # camera -> (F_c,) the step index of each of its images: frame_steps, or every sparse_every-th of them
    image_steps: dict[str, np.ndarray] = field(default_factory=dict)
    peak_contact_force: float = 0.0
    wall_s: float = 0.0
    render_s: float = 0.0  # of wall_s, the time spent rendering camera images
    guard_steps: int = 0  # control steps the force guard held the reference back
    completed: bool = True  # the whole reference was executed (False: the guard ran out of time)
    # (M, n) rad added to each step's target when it was sent (compose.target_noise); None: none
    target_noise: np.ndarray | None = None

    @property
    def sim_s(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def free_space_tracking_error(self) -> dict[str, float]:
        """Distance between the planned and the simulated tool path (m) where the robot moves
        free: gripper open and touching nothing (contact force below FREE_SPACE_FORCE_N)."""
        return self._gap((self.action_gripper.max(axis=1) < 0.5) & (self.contact_force < FREE_SPACE_FORCE_N))

    def tracking_error(self) -> dict[str, float]:
        """Distance between the planned and the simulated tool path during the motion (m)."""
        return self._gap(self.segment == SEGMENT_MOTION)

    def _gap(self, steps: np.ndarray) -> dict[str, float]:
        gap = np.linalg.norm(self.tool_pos[steps] - self.tool_pos_plan[steps], axis=-1)
        return {"mean_m": float(gap.mean()) if gap.size else 0.0, "max_m": float(gap.max()) if gap.size else 0.0}

    def summary(self) -> dict:
        return {"task": self.task, "seed": self.seed, "success": bool(self.success), "progress": self.progress,
                "tracking_error": self.tracking_error(), "peak_contact_force_n": self.peak_contact_force,
                "sim_s": self.sim_s, "wall_s": self.wall_s}


def video_stride(control_dt: float, fps: float) -> int:
    """Control steps between recorded frames for about `fps` frames per second (at least 1)."""
    return max(1, int(round(1.0 / (fps * control_dt))))


def _plan_index(plan: Plan, times: np.ndarray) -> np.ndarray:
    """Index of the plan sample in force at each time (the last one at or before it)."""
    return np.clip(np.searchsorted(plan.t, times + 1e-9, side="right") - 1, 0, len(plan.t) - 1)


def reference_for_task(plan: Plan, control_dt: float, limits: JointLimits) -> tuple[TimedPath, np.ndarray, np.ndarray]:
    """The joint reference, gripper commands and segments at the task's control period."""
    reference = TimedPath(plan.t, plan.q, plan.qd, plan.qdd)
    tracked = track_reference(reference, limits, dt=control_dt) if abs(control_dt - (plan.t[1] - plan.t[0])) > 1e-9 else reference
    index = _plan_index(plan, tracked.t)
    return tracked, plan.gripper[index], plan.segment[index]


def execute_plan(task: SimTask, plan: Plan, seed: int | None = None, config: RolloutConfig = RolloutConfig()) -> Rollout:
    """Reset the task (seed) and execute the plan in it, within the limits of the task's robot
    (a plan it cannot execute is refused first: plan.validate.check_executable)."""
    robot = load_robot(task.info.robot)
    check_executable(plan, robot)
    return rollout(task, plan, JointLimits.from_spec(robot), seed=seed, config=config)


def rollout(task: SimTask, plan: Plan, limits: JointLimits, seed: int | None = None,
            config: RolloutConfig = RolloutConfig()) -> Rollout:
    """Reset the task (seed) and execute the plan in it."""
    joints = len(task.joint_positions())
    if plan.q.shape[1] != joints:
        raise EgomanError(f"plan is for {plan.header.get('robot')} with {plan.q.shape[1]} joints; "
                          f"task {task.info.name} drives {joints}")
    start = time.perf_counter()
    task.set_controller(config.controller)
    task.reset(seed)
    reference, gripper, segment = reference_for_task(plan, task.control_dt, limits)
    settle = int(round(config.settle_s / task.control_dt))
    targets = np.vstack([reference.q, np.repeat(reference.q[-1:], settle, axis=0)])
    gripper = np.vstack([gripper, np.repeat(gripper[-1:], settle, axis=0)])
    segment = np.concatenate([segment, np.repeat(segment[-1:], settle)])
    plan_tool = np.concatenate([plan.tool_pos_achieved[_plan_index(plan, reference.t)],
                                np.repeat(plan.tool_pos_achieved[-1:], settle, axis=0)])
    noise = config.target_noise.offsets(gripper, plan_tool, joints, task.control_dt, seed)  # per reference step

    guard = rollout_guard(guard_limit(config.controller, config), config.guard_retry_s, task.control_dt)
    limit = len(targets) + (int(round(config.guard_wait_s / task.control_dt)) if guard is not None else 0)
    arms = gripper.shape[1]
    q, qd, g_state, tool = (np.empty((limit,) + shape) for shape in ((joints,), (joints,), (arms,), (arms, 3)))
    force, sent, sent_gripper = np.empty(limit), np.empty((limit, joints)), np.empty((limit, arms))
    at = np.empty(limit, dtype=int)  # the reference step each control step followed
    frames: dict[str, list[np.ndarray]] = {c: [] for c in config.cameras}
    frame_steps, objects = [], []
    render_s = 0.0
    cursor, k = 0, 0
    while cursor < len(targets) and k < limit:
        # The guard: a reference step that pushes harder than force_guard_n is not taken; the arm
        # goes back to the last step it took and, every guard_retry_s, tries that step again.
        on_reference = guard is None or guard.trying()
        sent[k] = targets[cursor] if on_reference else targets[max(cursor - 1, 0)]
        sent_gripper[k], at[k] = gripper[cursor], cursor
        task.step(sent[k] + noise[at[k]], sent_gripper[k])
        q[k], qd[k], g_state[k] = task.joint_positions(), task.joint_velocities(), task.gripper_state()
        tool[k] = np.array([p for p, _ in task.tool_poses()])
        force[k] = task.step_contact_force()
        if guard is None or guard.after_step(force[k], on_reference):
            cursor += 1
        if k % config.image_every == 0:  # a recorded frame; the object state costs up to a third of a step
            frame_steps.append(k)
            objects.append(task.environment_state())
            t_render = time.perf_counter()
            for camera in config.cameras:
                if camera not in config.sparse_cameras or (len(frame_steps) - 1) % config.sparse_every == 0:
                    frames[camera].append(task.render(camera, config.image_size[1], config.image_size[0]))
            render_s += time.perf_counter() - t_render
        k += 1
        if config.progress:
            config.progress(cursor, len(targets))
    steps = k
    return Rollout(
        task=task.info.name, seed=seed, success=bool(task.success()), progress=float(task.progress()),
        t=(np.arange(steps) + 1) * task.control_dt, q=q[:steps], qd=qd[:steps], gripper_state=g_state[:steps],
        action_q=sent[:steps], action_gripper=sent_gripper[:steps], tool_pos=tool[:steps],
        tool_pos_plan=plan_tool[at[:steps]], segment=segment[at[:steps]], contact_force=force[:steps],
        environment_state=np.array(objects).reshape(-1, len(ENVIRONMENT_STATE_NAMES)),
        guard_steps=steps - cursor, target_noise=noise[at[:steps]] if config.target_noise.sigma_rad else None,
        completed=cursor >= len(targets),
        images={c: np.array(f) for c, f in frames.items()}, frame_steps=np.array(frame_steps, dtype=int),
        image_steps={c: np.array(frame_steps[::config.sparse_every] if c in config.sparse_cameras else frame_steps,
                                 dtype=int) for c in config.cameras},
        peak_contact_force=float(task.peak_contact_force()), wall_s=time.perf_counter() - start, render_s=render_s,
    )
