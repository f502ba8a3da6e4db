"""The one place where the stages meet: prediction -> retarget -> IK -> timing -> Plan.

The CLI, benchmarks and (later) rollouts and exports call these functions; no stage imports
another stage's neighbours.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from egoman_robot.egoman.types import HANDS, Prediction
from egoman_robot.errors import EgomanError
from egoman_robot.ik.tracker import IKConfig, JointPath, track
from egoman_robot.plan.feasibility import feasibility_score, summarize
from egoman_robot.plan.plan_file import SEGMENT_APPROACH, SEGMENT_MOTION, SEGMENT_RETURN, Plan
from egoman_robot.retarget.calibration import Calibration
from egoman_robot.retarget.retarget import RetargetConfig, resolve_acting_hands, retarget
from egoman_robot.robots.model import RobotModel, build_robot_model
from egoman_robot.robots.spec import RobotSpec
from egoman_robot.timing import ruckig_motion
from egoman_robot.timing.dynamics import ArmDynamics
from egoman_robot.timing.errors import TimingError
from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.timed_path import TimedPath
from egoman_robot.timing.human_pacing import human_paced
from egoman_robot.timing.toppra_timing import time_optimal

TIMING_MODES = ("optimal", "human")


@dataclass(frozen=True)
class PlanningConfig:
    retarget: RetargetConfig = RetargetConfig()
    ik: IKConfig = IKConfig()
    timing: str = "optimal"  # "optimal": TOPPRA time-optimal; "human": human pace, slowed only where needed
    torque_limits: bool = False  # add Pinocchio RNEA torque limits to TOPPRA
    return_home: bool = True

    def __post_init__(self) -> None:
        if self.timing not in TIMING_MODES:
            raise EgomanError(f"unknown timing mode {self.timing!r} (use one of: {', '.join(TIMING_MODES)})")


@dataclass
class PlannedSample:
    sample: int
    plan: Plan
    score: float
    stage_seconds: dict[str, float] = field(default_factory=dict)


class _Stopwatch:
    """Seconds per stage, summed over repeated laps: `with watch("ik"): ...`."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    @contextmanager
    def __call__(self, stage: str):
        start = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[stage] = self.seconds.get(stage, 0.0) + time.perf_counter() - start


def medoid_sample(prediction: Prediction, hands: tuple[str, ...]) -> int:
    """The sample with the smallest mean distance to all others (acting hands' positions)."""
    idx = [HANDS.index(h) for h in hands]
    pos = prediction.trajectory.pos_cam[:, :, idx].reshape(prediction.trajectory.num_samples, -1, 3)
    dist = np.linalg.norm(pos[:, None] - pos[None, :], axis=-1).mean(axis=-1)
    return int(np.argmin(dist.sum(axis=1)))


def _progress(q_path: np.ndarray, q_samples: np.ndarray) -> np.ndarray:
    """Fractional IK-step index of each timed sample: a monotone nearest-point walk along the path."""
    index, out = 0, np.empty(len(q_samples))
    for i, q in enumerate(q_samples):
        while index + 1 < len(q_path) and np.linalg.norm(q_path[index + 1] - q) <= np.linalg.norm(q_path[index] - q):
            index += 1
        out[i] = index
    return out


def _inverse_dynamics(robot: RobotSpec):
    """Stacked RNEA over all arms (each arm's dynamics is independent)."""
    arms = [ArmDynamics.from_robosuite(arm.robosuite_robot) for arm in robot.arms]
    sizes = np.cumsum([0] + [arm.num_joints for arm in robot.arms])

    def inverse_dynamics(q, qd, qdd):
        return np.concatenate([d.inverse_dynamics(q[a:b], qd[a:b], qdd[a:b]) for d, a, b in zip(arms, sizes[:-1], sizes[1:])])

    return inverse_dynamics


def time_joint_path(path: JointPath, robot: RobotSpec, config: PlanningConfig, watch: _Stopwatch) -> tuple[TimedPath, TimedPath, TimedPath]:
    """(from home, motion, back home), each sampled at the control rate."""
    dt = 1.0 / config.ik.rate_hz
    limits = JointLimits(robot.stacked("qd_max"), robot.stacked("qdd_max"), robot.stacked("qddd_max"), robot.stacked("tau_max"))
    with watch("toppra"):
        if config.timing == "optimal":
            inverse_dynamics = _inverse_dynamics(robot) if config.torque_limits else None
            reference = time_optimal(path.q, limits, dt=dt, inverse_dynamics=inverse_dynamics)
        else:
            reference, _ = human_paced(path.q, path.times_s - path.times_s[0], limits, dt=dt)
    with watch("ruckig"):
        home = robot.stacked("home_q")
        to_start = ruckig_motion.move(home, path.q[0], limits, dt=dt)
        motion = ruckig_motion.track(reference, limits, dt=dt)
        back = ruckig_motion.move(motion.q[-1], home, limits, dt=dt) if config.return_home else TimedPath.hold(motion.q[-1], dt, dt)
    return to_start, motion, back


def build_plan(path: JointPath, tool_header: dict, robot_model: RobotModel, config: PlanningConfig, watch: _Stopwatch) -> Plan:
    robot = robot_model.spec
    to_start, motion, back = time_joint_path(path, robot, config, watch)
    with watch("summary"):
        segments = [to_start, motion, back]
        # Drop the duplicated joint samples where segments meet (each segment ends where the next starts).
        keep = np.concatenate([np.ones(len(to_start.t), bool), np.r_[False, np.ones(len(motion.t) - 1, bool)], np.r_[False, np.ones(len(back.t) - 1, bool)]])
        q = np.concatenate([s.q for s in segments])[keep]
        qd = np.concatenate([s.qd for s in segments])[keep]
        qdd = np.concatenate([s.qdd for s in segments])[keep]
        segment = np.concatenate([np.full(len(s.t), code) for s, code in zip(segments, (SEGMENT_APPROACH, SEGMENT_MOTION, SEGMENT_RETURN))])[keep]
        dt = 1.0 / config.ik.rate_hz
        t = np.arange(len(q)) * dt  # one uniform control grid over the whole plan

        num_arms = len(robot.arms)
        motion_mask = segment == SEGMENT_MOTION
        step = np.round(_progress(path.q, q[motion_mask])).astype(int)
        planned_pos = np.full((len(q), num_arms, 3), np.nan)
        planned_rot = np.full((len(q), num_arms, 3, 3), np.nan)
        ik_pos_err = np.full((len(q), num_arms), np.nan)
        ik_rot_err = np.full((len(q), num_arms), np.nan)
        planned_pos[motion_mask] = path.target_pos[:, step].transpose(1, 0, 2)
        planned_rot[motion_mask] = path.target_rot[:, step].transpose(1, 0, 2, 3)
        ik_pos_err[motion_mask] = path.position_error_m[:, step].T
        ik_rot_err[motion_mask] = path.rotation_error_deg[:, step].T
        gripper = np.zeros((len(q), num_arms))
        gripper[motion_mask] = path.gripper[:, step].T
        after = np.flatnonzero(segment == SEGMENT_RETURN)
        if after.size:  # hold the last command on the way home
            gripper[after] = path.gripper[:, -1]
        achieved = [robot_model.fk(qi) for qi in q]
        achieved_pos = np.array([[p for p, _ in a] for a in achieved])
        achieved_rot = np.array([[R for _, R in a] for a in achieved])
        collisions = sum(1 for qi in q[::5] if robot_model.check_collisions(qi)) * 5
        failing = len({f.step for f in path.failures})
        summary = summarize(t, q, qd, qdd, robot, ik_pos_err, ik_rot_err, failing, collisions,
                            human_duration_s=float(path.times_s[-1] - path.times_s[0]),
                            motion_duration_s=float(motion.duration))
        stage_times = {name: float(t[motion_mask][np.argmax(step >= s)]) if np.any(step >= s) else None
                       for name, s in (("contact", tool_header["contact_control_step"]), ("end", tool_header["end_control_step"]))}
    header = {
        "robot": robot.name,
        "joint_names": list(robot.joint_names),
        "arms": [{"name": arm.name, "follows_hand": h, "tool_site": arm.tool_site, "flipped": bool(f)}
                 for arm, h, f in zip(robot.arms, tool_header["hands"], path.flipped)],
        "control_rate_hz": config.ik.rate_hz,
        "timing_mode": config.timing,
        "torque_limits": config.torque_limits,
        "stage_times_s": stage_times,
        "feasibility": summary,
        "failures": [{"step": f.step, "arm": f.arm, "reason": f.reason, "position_error_m": round(f.position_error_m, 5),
                      "rotation_error_deg": round(f.rotation_error_deg, 3)} for f in path.failures],
        **{k: v for k, v in tool_header.items() if k not in ("hands", "contact_control_step", "end_control_step")},
    }
    return Plan(t, q, qd, qdd, gripper, segment.astype(np.int8), planned_pos, planned_rot, achieved_pos, achieved_rot,
                ik_pos_err, ik_rot_err, header)


def plan_sample(prediction: Prediction, sample: int, robot_model: RobotModel, calibration: Calibration,
                config: PlanningConfig = PlanningConfig()) -> PlannedSample:
    watch = _Stopwatch()
    robot = robot_model.spec
    with watch("retarget"):
        tool = retarget(prediction, sample, robot, calibration, config.retarget)
    with watch("ik"):
        path = track(robot_model, tool, config.ik)
    rate = config.ik.rate_hz
    tool_header = {
        "hands": [a.hand for a in tool.arms],
        "contact_control_step": int(round(tool.times_s[tool.contact_step] * rate)),
        "end_control_step": int(round(tool.times_s[tool.end_step] * rate)),
        "retarget_mode": tool.mode,
        "calibration": calibration.to_dict(),
        "provenance": tool.provenance,
        "workspace": {"inside_fraction": tool.workspace.inside_fraction, "shift_base": tool.workspace.shift_base.tolist(),
                      "outside_steps": tool.workspace.outside_steps},
        "anchors": {h: {"pos_base": a.pos_base.tolist(), "rot_base": None if a.rot_base is None else a.rot_base.tolist()}
                    for h, a in config.retarget.anchors.items()},
        "gripper_schedule": {"close_at": config.retarget.gripper.close_at, "open_at": config.retarget.gripper.open_at,
                             "lead_s": config.retarget.gripper.lead_s},
    }
    try:
        plan = build_plan(path, tool_header, robot_model, config, watch)
    except TimingError as exc:
        raise EgomanError(f"sample {sample}: timing failed: {exc}") from None
    return PlannedSample(sample, plan, feasibility_score(plan.feasibility), watch.seconds)


def select_samples(prediction: Prediction, selection: str, hands: tuple[str, ...]) -> list[int]:
    """Which samples to plan for --sample best|medoid|all|N."""
    k = prediction.trajectory.num_samples
    if selection in ("best", "all"):
        return list(range(k))
    if selection == "medoid":
        return [medoid_sample(prediction, hands)]
    try:
        index = int(selection)
    except ValueError:
        raise EgomanError(f"--sample must be best, medoid, all or a sample index, not {selection!r}") from None
    if not 0 <= index < k:
        raise EgomanError(f"--sample {index} out of range: the prediction has {k} samples (0..{k - 1})")
    return [index]


def plan_prediction(prediction: Prediction, robot: RobotSpec, calibration: Calibration,
                    config: PlanningConfig = PlanningConfig(), selection: str = "best",
                    progress=None) -> list[PlannedSample]:
    """Plan the selected samples; all of them, ranked by feasibility score (best first)."""
    robot_model = build_robot_model(robot)
    hands = resolve_acting_hands(prediction, config.retarget.hand)
    samples = select_samples(prediction, selection, hands)
    planned = []
    for i, sample in enumerate(samples):
        planned.append(plan_sample(prediction, sample, robot_model, calibration, config))
        if progress:
            progress(i + 1, len(samples), planned[-1])
    planned.sort(key=lambda p: p.score)
    if all(p.plan.feasibility["ik_within_tolerance_fraction"] == 0.0 for p in planned):
        reasons = sorted({f["reason"] for p in planned for f in p.plan.header["failures"]})
        raise EgomanError(f"nothing reachable: no step of any sample is within tolerance ({'; '.join(reasons[:3])}); "
                          "try --fit-workspace or another --calib")
    return planned
