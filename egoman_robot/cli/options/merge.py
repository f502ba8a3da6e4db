"""`egoman-robot merge`'s options, and the checks of its parts and output folder."""

from __future__ import annotations

import argparse
from pathlib import Path

from egoman_robot.errors import EgomanError
from egoman_robot.export.merge import check_parts
from egoman_robot.output_paths import check_paths


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("parts", type=Path, nargs="+", metavar="EXPORT",
                   help="export folders (`egoman-robot export --out`), merged in this order")
    p.add_argument("--out", type=Path, required=True, help="the merged dataset's folder (must not exist)")
    p.add_argument("--repo-id", help="the merged dataset's repo id (default egoman/TASK-merged)")


def check(args: argparse.Namespace) -> None:
    """--out a new folder outside the parts; the parts exports of the same kind of episode."""
    if args.out.exists():
        raise EgomanError(f"--out {args.out} exists: a merge writes a new folder")
    check_paths({"--out": (args.out, "folder")}, {f"EXPORT {p}": p for p in args.parts})
    for part in args.parts:
        if args.out.resolve().is_relative_to(part.resolve()):
            raise EgomanError(f"--out {args.out} is inside the export {part}: write it elsewhere")
    check_parts(args.parts)
