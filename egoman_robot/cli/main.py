"""`egoman-robot`: one sub-command per job. Errors the user can fix print one line, exit 2."""

from __future__ import annotations

import argparse
import sys

from egoman_robot.cli import dataset_info_cmd, export_cmd, predict_cmd, retarget_cmd, robots_cmd, rollout_cmd, tasks_cmd, train_cmd
from egoman_robot.errors import exit_code

COMMANDS = {"retarget": retarget_cmd, "predict": predict_cmd, "train": train_cmd, "export": export_cmd,
            "rollout": rollout_cmd, "robots": robots_cmd, "tasks": tasks_cmd, "dataset-info": dataset_info_cmd}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="egoman-robot", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, module in COMMANDS.items():
        module.add_arguments(sub.add_parser(name, help=module.HELP, description=module.HELP))
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return exit_code(f"egoman-robot {args.command}", lambda: COMMANDS[args.command].run(args))


if __name__ == "__main__":
    sys.exit(main())
