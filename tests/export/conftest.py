"""Exports made once per session: two successful close-laptop episodes from the built-in
predictor (few flow steps, to stay quick), three cameras at 64x64, in this process; and a
scripted one whose first attempt presses harder than its contact force limit."""

from pathlib import Path

import pytest

from egoman_robot.export.runner import export
from egoman_robot.export.settings import ExportSettings, RunConfig

SETTINGS = ExportSettings(task="close-laptop", first_seed=3, samples=4, flow_steps=20, image_size=(64, 64),
                          robot_meshes="collision")
EPISODES = 2

# Scripted close-laptop peaks, measured with no limit: seed 3 about 22.5 N, seed 4 about 19.5 N.
# With a limit of 20.0 N attempt 0 (seed 3) presses too hard and attempt 1 is kept.
FORCEFUL = ExportSettings(task="close-laptop", source="scripted", samples=3, image_size=(32, 32), cameras=("front",),
                          robot_meshes="collision", first_seed=3, max_contact_n=20.0, controller="stiff")


@pytest.fixture(scope="session")
def exported(tmp_path_factory) -> tuple[Path, object]:
    """(dataset folder, the ExportReport)."""
    out = tmp_path_factory.mktemp("export") / "laptop"
    report = export(SETTINGS, RunConfig(episodes=EPISODES, workers=0), out, progress=False, log=lambda *a: None)
    return out, report


@pytest.fixture(scope="session")
def forceful(tmp_path_factory) -> tuple[Path, object]:
    """(dataset folder, the ExportReport) of one scripted episode under FORCEFUL's contact force
    limit: its first attempt closes the lid too forcefully, a later one is kept."""
    out = tmp_path_factory.mktemp("forceful") / "laptop"
    report = export(FORCEFUL, RunConfig(episodes=1, workers=0, max_attempts=4), out, progress=False, log=lambda *a: None)
    return out, report
