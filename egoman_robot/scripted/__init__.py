"""Scripted human demonstrations in the EgoMAN format: the ground-truth human wrist motion the
predictor is trained on (compose/training_records.py renders them into training records), and a
source of demonstrations for a task's Interaction or a built-in intent."""
