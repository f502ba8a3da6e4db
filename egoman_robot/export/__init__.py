"""Stage 6: successful rollouts of predicted human motion as LeRobot datasets (issue 5)."""
