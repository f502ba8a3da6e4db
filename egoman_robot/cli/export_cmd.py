"""`egoman-robot export`: successful rollouts of predicted human motion as a LeRobot dataset.

Its options and their checks: cli/options/export.py."""

from __future__ import annotations

import argparse

from egoman_robot.cli.options.export import run_config, settings_from
from egoman_robot.export.runner import export
from egoman_robot.stop_signals import stopping


def run(args: argparse.Namespace) -> int:
    with stopping():  # a scheduler's SIGTERM stops the export as Ctrl-C does: what is done is kept
        report = export(settings_from(args), run_config(args), args.out, resume=args.resume)
    for line in report.lines():
        print(line)
    if report.interrupted:
        print(f"interrupted: {report.episodes} episodes are saved in {report.path}; --resume continues the export")
        return 130
    return 0 if report.episodes >= args.episodes else 1
