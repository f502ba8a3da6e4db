"""Differential IK (mink): tool trajectories -> geometric joint paths with per-step errors."""
