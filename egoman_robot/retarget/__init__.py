"""Retargeting: EgoMAN wrist poses in the camera frame -> robot tool poses in the base frame."""
