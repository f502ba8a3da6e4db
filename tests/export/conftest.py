"""An export made once per session: two successful close-laptop episodes from the built-in
predictor (few flow steps, to stay quick), three cameras at 64x64, in this process."""

from pathlib import Path

import pytest

from egoman_robot.export.settings import ExportSettings
from egoman_robot.export.runner import RunConfig, export

SETTINGS = ExportSettings(task="close-laptop", first_seed=3, samples=4, flow_steps=20, image_size=(64, 64),
                          robot_meshes="collision")
EPISODES = 2


@pytest.fixture(scope="session")
def exported(tmp_path_factory) -> tuple[Path, object]:
    """(dataset folder, the ExportReport)."""
    out = tmp_path_factory.mktemp("export") / "laptop"
    report = export(SETTINGS, RunConfig(episodes=EPISODES, workers=0), out, progress=False, log=lambda *a: None)
    return out, report
