"""Helpers shared by the predictor tests."""

import importlib.util
import sys
from pathlib import Path


def _load_by_path(name: str) -> None:
    """Make tests/predictor/<name>.py importable as `name` (the tests are no package)."""
    if name in sys.modules:
        return
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)


_load_by_path("tiny_qwen")
