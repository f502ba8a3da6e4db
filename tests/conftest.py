"""Shared fixtures."""

from pathlib import Path

import pytest

# The official EgoMAN examples (CC-BY-NC) live beside the repo, never inside it.
EGOMAN_EXAMPLES_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "egoman_examples"


@pytest.fixture(scope="session")
def egoman_examples_dir() -> Path:
    if not EGOMAN_EXAMPLES_DIR.is_dir():
        pytest.skip(f"official EgoMAN example files not found at {EGOMAN_EXAMPLES_DIR}")
    return EGOMAN_EXAMPLES_DIR
