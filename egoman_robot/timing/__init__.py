"""Timing: turn a geometric joint path from IK into a trajectory sampled at the control rate.

- toppra_timing.time_optimal:  TOPP-RA (seidel), fastest rest-to-rest timing within velocity,
  acceleration and optionally torque limits.
- human_pacing.human_paced:  keeps the human timestamps, slows down only where the limits demand it.
- ruckig_motion.move / track_reference:  Ruckig (Community): jerk-limited point-to-point moves and
  online tracking.
- dynamics.ArmDynamics:  Pinocchio RNEA on robosuite arm MJCF, for torque limits.

Everything returns a timed_path.TimedPath sampled every dt with the final time on the grid.
Import the modules themselves: the package imports none of them, so importing one light module
does not load TOPPRA, Ruckig and Pinocchio.
"""
