"""The one exception type the user sees: the CLI prints it as one line and exits with 2."""


class EgomanError(Exception):
    """An error the user can act on (bad file, unknown robot, nothing reachable, ...)."""
