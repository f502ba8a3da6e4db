"""Evaluation of EgoMAN-style wrist-trajectory predictions (the paper's metrics)."""
