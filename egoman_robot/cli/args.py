"""Argument parsing shared by several sub-commands."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import NoReturn

from egoman_robot.compose.target_noise import MAX_SIGMA_RAD
from egoman_robot.errors import EgomanError
from egoman_robot.predictor.sampling import SOLVERS, Solver

NO_CAMERAS = "none"  # --cameras none: no cameras (low-dimensional datasets and policies)


def camera_list(text: str, flag: str = "--cameras") -> tuple[str, ...]:
    """'front,wrist' -> ("front", "wrist"); NO_CAMERAS -> (); naming nothing is an error."""
    if text.strip() == NO_CAMERAS:
        return ()
    cameras = tuple(c.strip() for c in text.split(",") if c.strip())
    if not cameras:
        raise EgomanError(f"{flag} must name cameras or be {NO_CAMERAS!r}, not {text!r}")
    return cameras


def image_size(text: str, flag: str, max_hw: tuple[int, int], example: str = "128x128") -> tuple[int, int]:
    """'HxW' -> (height, width), each from 16 up to max_hw."""
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise EgomanError(f"{flag} must be HxW, e.g. {example}, not {text!r}") from None
    if not (16 <= h <= max_hw[0] and 16 <= w <= max_hw[1]):
        raise EgomanError(f"{flag} {text}: height must be 16..{max_hw[0]} and width 16..{max_hw[1]}")
    return h, w


def require_suffix(path: Path, suffix: str, flag: str, kind: str) -> Path:
    """`path` if it ends in `suffix` (the writers pick the format by the name), else an error."""
    if path.suffix != suffix:
        raise EgomanError(f"{flag} must name {kind} file, not {path}")
    return path



def add_solver_option(group, default: Solver) -> None:
    """--solver: how the predictor's flow is integrated (predictor.sampling.Solver)."""
    group.add_argument("--solver", default=default, choices=SOLVERS,
                       help="the flow's ODE solver: euler (the official sampler, one network evaluation a step), "
                            "midpoint or heun (two a step), rk4 (four) (default %(default)s)")


class OneLineParser(argparse.ArgumentParser):
    """An argument error is one line on stderr and exit code 2 (the usage is in --help)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())} (see --help)\n")


class Ranged:
    """An argparse type: an integer or a finite number within [low, high] (`above`: strictly
    greater than low). `str()` is the range in words, for --help."""

    def __init__(self, kind: type[int] | type[float], low: float | None = None, high: float | None = None,
                 above: bool = False):
        self.kind, self.low, self.high, self.above = kind, low, high, above
        self.__name__ = "integer" if kind is int else "number"  # argparse's word for the type

    def __str__(self) -> str:
        word = "an integer" if self.kind is int else "a number"
        if self.low is not None and self.high is not None and not self.above:
            return f"{word} from {self.low:g} to {self.high:g}"
        parts = []
        if self.low is not None:
            parts.append(f"{'>' if self.above else '>='} {self.low:g}")
        if self.high is not None:
            parts.append(f"<= {self.high:g}")
        return f"{word} {' and '.join(parts)}" if parts else word

    def __call__(self, text: str) -> int | float:
        try:
            value: int | float = int(text) if self.kind is int else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {self}, not {text!r}") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be {self}, not {text!r}")
        low_ok = self.low is None or (value > self.low if self.above else value >= self.low)
        if not low_ok or (self.high is not None and value > self.high):
            raise argparse.ArgumentTypeError(f"must be {self}, not {text!r}")
        return value


# What the program can do on a normal machine; anything beyond is refused, not attempted.
SEED = Ranged(int, 0, 2**31 - 1)
SAMPLES = Ranged(int, 1, 256)  # K trajectories per prediction
FLOW_STEPS = Ranged(int, 1, 1000)  # steps of the flow
RATE_HZ = Ranged(float, 10, 1000)  # a plan's control rate
THREADS = Ranged(int, 1, 256)
WORKERS = Ranged(int, 0, 4096)
EPISODES = Ranged(int, 1, 10**6)
ATTEMPTS = Ranged(int, 1, 10**7)
FPS = Ranged(int, 1, 100)  # a dataset's frame rate (at most the 100 Hz control rate)
TIMEOUT_S = Ranged(float, 0, 7 * 24 * 3600, above=True)
INTERVAL_S = Ranged(float, 0, 24 * 3600)
BATCH_SIZE = Ranged(int, 1, 65536)
STEPS = Ranged(int, 1, 10**8)  # training steps of a stage
LEARNING_RATE = Ranged(float, 0, 10, above=True)
TRAIN_IMAGE_SIZE = Ranged(int, 16, 1024)  # px, the square image the predictor's CNN sees
INDEX = Ranged(int, 0, 10**9)  # a record or an episode
PREVIEW_FRAMES = Ranged(int, 1, 64)
TARGET_NOISE_RAD = Ranged(float, 0, MAX_SIGMA_RAD)  # std of the offsets on executed joint targets
