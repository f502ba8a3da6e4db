"""`egoman-robot merge`: several exports of one task as one LeRobot dataset.

Its options and their checks: cli/options/merge.py."""

from __future__ import annotations

import argparse

from egoman_robot.export.merge import merge_exports


def run(args: argparse.Namespace) -> int:
    report = merge_exports(args.parts, args.out, repo_id=args.repo_id)
    for line in report.lines():
        print(line)
    return 0
