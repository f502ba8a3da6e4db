"""Feasibility summary of a plan, and the score that ranks the K samples' plans."""

from __future__ import annotations

import numpy as np

from egoman_robot.robots.spec import RobotSpec
from egoman_robot.timing.timed_path import LIMIT_ROUNDING, LimitUsage

# Ranking weights: 1 unit = one tolerance of IK error, one 10% of limit overshoot, ...
TOLERANCE_POSITION_M = 0.01
TOLERANCE_ROTATION_DEG = 5.0
PEAK_FRACTIONS = ("peak_velocity_fraction", "peak_acceleration_fraction", "peak_jerk_fraction")


def summarize(t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, robot: RobotSpec,
              ik_position_error_m: np.ndarray, ik_rotation_error_deg: np.ndarray, failing_steps: int,
              collision_samples: int, human_duration_s: float, motion_duration_s: float) -> dict:
    """Peaks as fractions of the limits, margins, errors and durations (JSON-ready floats)."""
    dt = np.diff(t)
    jerk = np.diff(qdd, axis=0) / dt[:, None] if len(t) > 1 else np.zeros_like(qdd)
    margin = np.minimum(q - robot.stacked("q_min"), robot.stacked("q_max") - q)
    pos_err = ik_position_error_m[np.isfinite(ik_position_error_m)]
    rot_err = ik_rotation_error_deg[np.isfinite(ik_rotation_error_deg)]
    within = (pos_err <= TOLERANCE_POSITION_M) & (rot_err <= TOLERANCE_ROTATION_DEG)
    return {
        "duration_s": float(t[-1] - t[0]),
        "motion_duration_s": float(motion_duration_s),
        "human_duration_s": float(human_duration_s),
        "slowdown": float(motion_duration_s / human_duration_s) if human_duration_s > 0 else 1.0,
        "peak_velocity_fraction": float(np.max(np.abs(qd) / robot.stacked("qd_max"))),
        "peak_acceleration_fraction": float(np.max(np.abs(qdd) / robot.stacked("qdd_max"))),
        "peak_jerk_fraction": float(np.max(np.abs(jerk) / robot.stacked("qddd_max"))) if len(jerk) else 0.0,
        "min_joint_limit_margin_rad": float(margin.min()),
        "collision_samples": int(collision_samples),
        "ik_position_error_mean_m": float(pos_err.mean()) if pos_err.size else 0.0,
        "ik_position_error_max_m": float(pos_err.max()) if pos_err.size else 0.0,
        "ik_rotation_error_mean_deg": float(rot_err.mean()) if rot_err.size else 0.0,
        "ik_rotation_error_max_deg": float(rot_err.max()) if rot_err.size else 0.0,
        "ik_within_tolerance_fraction": float(within.mean()) if within.size else 1.0,
        "ik_failing_steps": int(failing_steps),
    }


def within_limits(summary: dict) -> bool:
    """Every peak velocity, acceleration and jerk at or below its limit (up to rounding)."""
    return LimitUsage(*(summary[k] for k in PEAK_FRACTIONS)).within(jerk=True)


def feasibility_score(summary: dict) -> float:
    """Lower is better. IK accuracy dominates; limit overshoot, collisions, thin joint margins,
    jerkiness and slowness add. A plan with no failures inside all limits scores near 0-3."""
    over = sum(max(0.0, summary[k] - 1.0 - LIMIT_ROUNDING) for k in PEAK_FRACTIONS)
    return float(
        summary["ik_position_error_mean_m"] / TOLERANCE_POSITION_M
        + summary["ik_rotation_error_mean_deg"] / TOLERANCE_ROTATION_DEG
        + 10.0 * (1.0 - summary["ik_within_tolerance_fraction"])
        + 10.0 * over
        + 5.0 * min(summary["collision_samples"], 10) / 10
        + max(0.0, 0.05 - summary["min_joint_limit_margin_rad"]) * 20.0
        + 0.5 * summary["peak_jerk_fraction"]
        + 0.2 * max(0.0, summary["slowdown"] - 1.0)
    )
