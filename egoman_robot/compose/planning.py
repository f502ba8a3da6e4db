"""Planning a prediction: prediction -> retarget -> IK -> timing -> Plan, one per sample, ranked
by feasibility (`plan_prediction`); each plan's header records how it was made."""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from egoman_robot.egoman.types import HANDS, Prediction
from egoman_robot.errors import EgomanError, NothingReachableError
from egoman_robot.ik.config import IKConfig
from egoman_robot.ik.tracker import JointPath, track_tool_path
from egoman_robot.plan.assemble import Piece, plan_pieces, stitch
from egoman_robot.plan.config import TimingConfig
from egoman_robot.plan.feasibility import feasibility_score, summarize, within_limits
from egoman_robot.plan.plan_file import SEGMENT_MOTION, SEGMENT_RETREAT, Plan
from egoman_robot.retarget.calibration import Calibration
from egoman_robot.retarget.retarget import RetargetConfig, resolve_acting_hands, retarget
from egoman_robot.robots.model import RobotModel, build_robot_model
from egoman_robot.robots.obstacles import Obstacles
from egoman_robot.robots.spec import RobotSpec
from egoman_robot.timing.dynamics import ArmDynamics
from egoman_robot.timing.errors import TimingError
from egoman_robot.timing.limits import JointLimits


@dataclass(frozen=True)
class PlanningConfig:
    retarget: RetargetConfig = RetargetConfig()
    ik: IKConfig = IKConfig()
    timing: TimingConfig = TimingConfig()  # mode, gripper dwell, retreat, return home
    torque_limits: bool = False  # add Pinocchio RNEA torque limits to TOPPRA (optimal timing only)
    obstacles: Obstacles | None = None  # the scene's objects (base frame) that the approach keeps clear of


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


def samples_by_centrality(prediction: Prediction, hands: tuple[str, ...]) -> list[int]:
    """Samples ordered by their summed mean distance to all others (acting hands' positions),
    the medoid first."""
    idx = [HANDS.index(h) for h in hands]
    pos = prediction.trajectory.pos_cam[:, :, idx].reshape(prediction.trajectory.num_samples, -1, 3)
    dist = np.linalg.norm(pos[:, None] - pos[None, :], axis=-1).mean(axis=-1)
    return [int(i) for i in np.argsort(dist.sum(axis=1), kind="stable")]


def medoid_sample(prediction: Prediction, hands: tuple[str, ...]) -> int:
    """The sample with the smallest mean distance to all others (acting hands' positions)."""
    return samples_by_centrality(prediction, hands)[0]


def is_clean(plan: Plan) -> bool:
    """Every step tracked within tolerance, no collision, inside every limit."""
    f = plan.feasibility
    return f["ik_failing_steps"] == 0 and f["collision_samples"] == 0 and within_limits(f)


def _inverse_dynamics(robot: RobotSpec):
    """Stacked RNEA over all arms (each arm's dynamics is independent)."""
    arms = [ArmDynamics.from_robosuite(arm.robosuite_robot) for arm in robot.arms]
    sizes = np.cumsum([0] + [arm.num_joints for arm in robot.arms])

    def inverse_dynamics(q, qd, qdd):
        return np.concatenate([d.inverse_dynamics(q[a:b], qd[a:b], qdd[a:b]) for d, a, b in zip(arms, sizes[:-1], sizes[1:])])

    return inverse_dynamics


def _planned_arrays(pieces: list[Piece], num_arms: int) -> dict[str, np.ndarray]:
    """IK targets and IK errors on the plan's grid (NaN where a piece has no IK target)."""
    parts = []
    for i, piece in enumerate(pieces):
        m = len(piece.path.t) - (1 if i else 0)  # stitch() drops each later piece's first sample
        index = piece.ik_index[-m:]
        arrays = {"tool_pos_planned": np.full((m, num_arms, 3), np.nan), "tool_rot_planned": np.full((m, num_arms, 3, 3), np.nan),
                  "ik_position_error_m": np.full((m, num_arms), np.nan), "ik_rotation_error_deg": np.full((m, num_arms), np.nan)}
        known = np.isfinite(index)
        if piece.source is not None and known.any():
            k = np.round(index[known]).astype(int)
            src = piece.source
            arrays["tool_pos_planned"][known] = src.target_pos[:, k].transpose(1, 0, 2)
            arrays["tool_rot_planned"][known] = src.target_rot[:, k].transpose(1, 0, 2, 3)
            arrays["ik_position_error_m"][known] = src.position_error_m[:, k].T
            arrays["ik_rotation_error_deg"][known] = src.rotation_error_deg[:, k].T
        parts.append(arrays)
    return {name: np.concatenate([a[name] for a in parts]) for name in parts[0]}


def _stage_times(pieces: list[Piece], dt: float, steps: dict[str, int]) -> dict[str, float | None]:
    """Plan time at which the motion reaches each IK step (e.g. the CONTACT and END steps)."""
    t0 = 0.0
    out: dict[str, float | None] = {name: None for name in steps}
    for piece in pieces:
        if piece.segment == SEGMENT_MOTION and piece.source is not None:
            for name, step in steps.items():
                hit = np.flatnonzero(piece.ik_index >= step - 1e-6)
                if out[name] is None and hit.size:
                    out[name] = round(t0 + hit[0] * dt, 6)
        t0 += piece.path.duration
    return out


def build_plan(path: JointPath, tool_header: dict, robot_model: RobotModel, config: PlanningConfig, watch: _Stopwatch) -> Plan:
    robot = robot_model.spec
    dt = 1.0 / config.ik.rate_hz
    limits = JointLimits.from_spec(robot)
    timing = config.timing
    inverse_dynamics = _inverse_dynamics(robot) if config.torque_limits and timing.mode == "optimal" else None
    pieces, approach = plan_pieces(path, robot_model, limits, timing, config.ik, inverse_dynamics, config.obstacles,
                                   watch)
    with watch("summary"):
        grid = stitch(pieces, dt)
        t, q = grid["t"], grid["q"]
        planned = _planned_arrays(pieces, len(robot.arms))
        achieved = [robot_model.fk(qi) for qi in q]
        achieved_pos = np.array([[p for p, _ in a] for a in achieved])
        achieved_rot = np.array([[R for _, R in a] for a in achieved])
        collisions = sum(1 for qi in q[::5] if robot_model.check_collisions(qi)) * 5
        motion = grid["segment"] == SEGMENT_MOTION
        summary = summarize(t, q, grid["qd"], grid["qdd"], robot, planned["ik_position_error_m"][motion],
                            planned["ik_rotation_error_deg"][motion], len({f.step for f in path.failures}), collisions,
                            human_duration_s=float(path.times_s[-1] - path.times_s[0]),
                            motion_duration_s=float(motion.sum() * dt))
        retreats = [p.source for p in pieces if p.segment == SEGMENT_RETREAT and p.source is not None]
        summary["retreat_failing_steps"] = len({f.step for r in retreats for f in r.failures})
        stage_times = _stage_times(pieces, dt, {"contact": tool_header["contact_control_step"],
                                                "end": tool_header["end_control_step"]})
    header = {
        "robot": robot.name,
        "joint_names": list(robot.joint_names),
        "arms": [{"name": arm.name, "follows_hand": h, "tool_site": arm.tool_site, "flipped": bool(f)}
                 for arm, h, f in zip(robot.arms, tool_header["hands"], path.flipped)],
        "control_rate_hz": config.ik.rate_hz,
        "timing_mode": timing.mode,
        "torque_limits": config.torque_limits,
        "gripper_dwell_s": timing.gripper_dwell_s,
        "retreat_m": timing.retreat_m,
        "return_home": timing.return_home,
        "stage_times_s": stage_times,
        "approach": {**approach.to_dict(), "obstacles": len(config.obstacles) if config.obstacles is not None else 0},
        "feasibility": summary,
        "failures": [{"step": f.step, "arm": f.arm, "reason": f.reason, "position_error_m": round(f.position_error_m, 5),
                      "rotation_error_deg": round(f.rotation_error_deg, 3)} for f in path.failures],
        **{k: v for k, v in tool_header.items() if k not in ("hands", "contact_control_step", "end_control_step")},
    }
    return Plan(t=t, q=q, qd=grid["qd"], qdd=grid["qdd"], gripper=grid["gripper"], segment=grid["segment"],
                tool_pos_achieved=achieved_pos, tool_rot_achieved=achieved_rot, header=header, **planned)


def plan_sample(prediction: Prediction, sample: int, robot_model: RobotModel, calibration: Calibration,
                config: PlanningConfig = PlanningConfig()) -> PlannedSample:
    watch = _Stopwatch()
    robot = robot_model.spec
    with watch("retarget"):
        tool = retarget(prediction, sample, robot, calibration, config.retarget)
    with watch("ik"):
        path = track_tool_path(robot_model, tool, config.ik)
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
    """Which samples to plan for a selection best|first|medoid|all|N ("first": in the order tried)."""
    k = prediction.trajectory.num_samples
    if selection in ("best", "all"):
        return list(range(k))
    if selection == "first":
        return samples_by_centrality(prediction, hands)
    if selection == "medoid":
        return [medoid_sample(prediction, hands)]
    try:
        index = int(selection)
    except ValueError:
        raise EgomanError(f"sample selection must be best, first, medoid, all or a sample index, not {selection!r}") from None
    if not 0 <= index < k:
        raise EgomanError(f"sample {index} out of range: the prediction has {k} samples (0..{k - 1})")
    return [index]


def plan_prediction(prediction: Prediction, robot: RobotSpec, calibration: Calibration,
                    config: PlanningConfig = PlanningConfig(), selection: str = "best",
                    progress=None) -> list[PlannedSample]:
    """Plan the selected samples, ranked by feasibility score (best first). "first" tries the
    samples medoid first and stops at the first clean plan (is_clean): ~K times cheaper than
    "best" when the typical sample is feasible; without a clean one it has planned them all."""
    robot_model = build_robot_model(robot)
    hands = resolve_acting_hands(prediction, config.retarget.hand)
    samples = select_samples(prediction, selection, hands)
    planned, unplannable = [], []
    for i, sample in enumerate(samples):
        try:
            planned.append(plan_sample(prediction, sample, robot_model, calibration, config))
        except EgomanError as e:  # one sample that cannot be timed or tracked costs that sample only
            if len(samples) == 1:
                raise
            unplannable.append({"sample": int(sample), "reason": str(e)})
            continue
        if progress:
            progress(i + 1, len(samples), planned[-1])
        if selection == "first" and is_clean(planned[-1].plan):
            break
    if not planned:
        first = unplannable[0]
        raise EgomanError(f"no sample could be planned (sample {first['sample']}: {first['reason']})")
    planned.sort(key=lambda p: p.score)
    for p in planned:
        p.plan.header["unplannable_samples"] = unplannable
    if all(p.plan.feasibility["ik_within_tolerance_fraction"] == 0.0 for p in planned):
        reasons = sorted({f["reason"] for p in planned for f in p.plan.header["failures"]})
        raise NothingReachableError(f"nothing reachable: no step of any sample is within tolerance "
                                    f"({'; '.join(reasons[:3])})")
    return planned
