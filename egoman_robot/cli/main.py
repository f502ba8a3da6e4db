"""`egoman-robot`: one sub-command per job. Errors the user can fix print one line, exit 2.

A sub-command is two modules: `cli/options/<name>.py` (its arguments and the checks that need no
simulator or model) and `cli/<name>_cmd.py` (the job). The chosen sub-command's options are
parsed and checked first; only then is its job imported with its heavy imports (torch, MuJoCo,
lerobot, Ray), so `--help` and every argument error answer at once.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from egoman_robot.cli.args import OneLineParser
from egoman_robot.errors import EgomanError, NothingReachableError, ResumableError, exit_code

# sub-command -> (its modules' name: cli/options/<name>.py and cli/<name>_cmd.py, one line of help)
COMMANDS = {
    "retarget": ("retarget",
                  "retarget an EgoMAN prediction into robot plan files"),
    "predict": ("predict",
                 "predict K future wrist trajectories from an ego image, past motion and an intent (official pickle layout)"),
    "train": ("train",
               "train the EgoMAN predictor (reasoning, motion, joint, FM-base stages) on annotation records"),
    "export": ("export",
                "export successful rollouts (scene -> prediction -> plan -> rollout) as a LeRobot v3.0 dataset"),
    "merge": ("merge",
               "merge exports of one task (e.g. a few demonstrations and many predicted episodes) into one dataset"),
    "rollout": ("rollout",
                 "execute a plan in a simulated task (success, tracking error, contact forces, video)"),
    "robots": ("robots",
                "list the built-in robots"),
    "tasks": ("tasks",
               "list the simulated tasks, their intents and success rules"),
    "dataset-info": ("dataset_info",
                      "summarize a LeRobot dataset (episodes, features, tasks, export journal); optionally write preview PNGs"),
}
# What a library error's kind means in this command line's words.
FLAG_HINTS: dict[type[EgomanError], str] = {
    NothingReachableError: "try --fit-workspace or another --calib",
    ResumableError: "--resume continues it",
}


def _options(command: str):
    return importlib.import_module(f"egoman_robot.cli.options.{COMMANDS[command][0]}")


def _job(command: str):
    return importlib.import_module(f"egoman_robot.cli.{COMMANDS[command][0]}_cmd")


def _chosen(argv: list[str]) -> str | None:
    """The sub-command named on the command line (the first word that is one), if any."""
    return next((word for word in argv if word in COMMANDS), None)


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser; only the sub-command that `argv` names gets its arguments (all of them if
    argv is None)."""
    parser = OneLineParser(prog="egoman-robot", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    chosen = _chosen(argv) if argv is not None else None
    for name, (_, help_text) in COMMANDS.items():
        command = sub.add_parser(name, help=help_text, description=help_text)
        if argv is None or name == chosen:
            _options(name).add_arguments(command)
    return parser


def _run(command: str, args: argparse.Namespace) -> int:
    try:
        _options(command).check(args)
        return _job(command).run(args)
    except EgomanError as exc:
        hint = next((h for kind, h in FLAG_HINTS.items() if isinstance(exc, kind)), None)
        if hint is None:
            raise
        raise EgomanError(f"{exc}; {hint}") from None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(argv).parse_args(argv)
    return exit_code(f"egoman-robot {args.command}", lambda: _run(args.command, args))


if __name__ == "__main__":
    sys.exit(main())
