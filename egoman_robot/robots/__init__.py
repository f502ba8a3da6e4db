"""Robots: specs loaded from assets/robots/*.yaml and their MuJoCo IK models."""
