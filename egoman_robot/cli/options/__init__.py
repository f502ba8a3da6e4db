"""What each sub-command can be asked, and the refusals that need no simulator or model.

One module per sub-command, each with `add_arguments(parser)` and `check(args)`. They import
only light modules (argparse types, configuration dataclasses, names, path checks), so every
argument error answers before torch, MuJoCo, lerobot or Ray load (tests/cli/test_fast_refusals.py
keeps it so). The job itself is `egoman_robot.cli.<command>_cmd.run(args)`, called only with
arguments that passed `check`.
"""
