"""Timing: turn a geometric joint path from IK into a trajectory sampled at the control rate.

- time_optimal:  TOPP-RA (seidel), fastest rest-to-rest timing within velocity, acceleration
                 and optionally torque limits.
- human_paced:   keeps the human timestamps, slows down only where the limits demand it.
- move / track_reference:  Ruckig (Community): jerk-limited point-to-point moves and online tracking.
- ArmDynamics:   Pinocchio RNEA on robosuite arm MJCF, for torque limits.

Everything returns a TimedPath sampled every dt with the final time on the grid.
"""

from egoman_robot.timing.dynamics import ArmDynamics
from egoman_robot.timing.errors import TimingError
from egoman_robot.timing.human_pacing import Pacing, human_paced
from egoman_robot.timing.limits import JointLimits
from egoman_robot.timing.ruckig_motion import move, track_reference
from egoman_robot.timing.timed_path import LimitUsage, TimedPath, concatenate, covering_grid
from egoman_robot.timing.toppra_timing import time_optimal, time_optimal_with_waypoint_times

__all__ = [
    "ArmDynamics",
    "JointLimits",
    "LimitUsage",
    "Pacing",
    "TimedPath",
    "TimingError",
    "concatenate",
    "covering_grid",
    "human_paced",
    "move",
    "time_optimal",
    "time_optimal_with_waypoint_times",
    "track_reference",
]
