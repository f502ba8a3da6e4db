"""The one exception type the user sees: the CLI prints it as one line and exits with 2."""


class EgomanError(Exception):
    """An error the user can act on (bad file, unknown robot, nothing reachable, ...). Its message
    names the bad value; only the CLI names its flags."""


class NothingReachableError(EgomanError):
    """No step of any sample is within the IK tolerance: the motion lies outside the arm's reach
    in this calibration."""


class ResumableError(EgomanError):
    """An unfinished run (a training stage, an export) is in the way: resuming it continues it."""


def exit_code(prog: str, run) -> int:
    """Run `run()` as a command named `prog`: its result (None: 0), or an EgomanError printed as
    one line on stderr with exit code 2, or Ctrl-C as 130, never a traceback."""
    import sys

    try:
        return run() or 0
    except EgomanError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
