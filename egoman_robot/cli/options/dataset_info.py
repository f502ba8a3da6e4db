"""`egoman-robot dataset-info`'s options, and the refusals of the previews folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from egoman_robot.cli.args import INDEX, PREVIEW_FRAMES
from egoman_robot.errors import EgomanError
from egoman_robot.output_paths import check_paths


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", type=Path, metavar="DIR", help="dataset folder (e.g. the --out of `egoman-robot export`)")
    p.add_argument("--previews", type=Path, metavar="OUT_DIR",
                   help="write PNGs of a few frames (cameras side by side) and a plot of action and state here; "
                        "for an export also a histogram of its attempts' peak contact forces")
    p.add_argument("--episode", type=INDEX, default=0, help="episode the previews show (default 0)")
    p.add_argument("--frames", type=PREVIEW_FRAMES, default=4,
                   help=f"evenly spaced frames previewed, {PREVIEW_FRAMES} (default 4)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def check(args: argparse.Namespace) -> None:
    """--previews writable, and outside the dataset."""
    if args.previews is not None:
        check_paths({"--previews": (args.previews, "folder")}, {"DIR": args.dir})
        if args.previews.resolve().is_relative_to(args.dir.resolve()):
            raise EgomanError(f"--previews {args.previews} is inside the dataset {args.dir}: write them elsewhere")
