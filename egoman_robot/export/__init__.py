"""Successful rollouts of predicted human motion as LeRobot v3.0 datasets.

`settings` (what an export asks for, what an attempt returns), `keys` (the feature names),
`frames` (features, a rollout cut into frames), `generate` (one episode in a worker), `writer`
(the dataset, committed by atomic snapshot swaps), `journal` (meta/egoman_export.json),
`runner` (Ray or inline workers, attempt order, the report), `info` (summaries and previews
from the metadata), `faults` (the test hook for worker faults).
"""
