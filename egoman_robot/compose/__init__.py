"""Composition: the only package where the pipeline's stages meet.

- `planning`: prediction -> retarget -> IK -> timing -> ranked plans (`plan_prediction`).
- `execution`: a plan executed in a simulated task -> a `Rollout`.
- `recording`: the dataset frame stride and the gentle-contact force limit (light to import).
- `force_guard`, `target_noise`: what a rollout does on contact, and the offsets on its targets for recovery data.
- `episodes`: a task scene -> its prediction (given or scripted) -> plans -> a rollout.
- `scene_prediction`: which task an intent names, what the person sees there, one prediction.
- `training_records`: simulated scenes -> EgoMAN-format training records.

The stages below (egoman, robots, retarget, ik, timing, plan, sim, predictor, scripted) never
import this package; cli, envs, export and viz call it (tests/test_layers.py keeps the order).
"""
