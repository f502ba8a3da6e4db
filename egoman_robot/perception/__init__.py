"""Perception: what the robot's own RGB-D camera says about the scene near a predicted contact
(depth image -> base-frame points; local plane, bar and edge fits; the corrected contact)."""
