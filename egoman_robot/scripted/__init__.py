"""Scripted human demonstrations in the EgoMAN format (stand-ins until the predictor exists)."""
