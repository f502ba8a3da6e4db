"""A test hook: faults injected into export workers, so tests can prove that a raising, crashing
or hanging worker costs one attempt and not the run, and that a stop a library swallows still
stops it. Production runs never set it
(`RunConfig.inject_faults` is empty by default)."""

from __future__ import annotations

import os
import signal
import time
from typing import Literal

Fault = Literal["raise", "crash", "hang", "swallowed-stop"]
FAULTS: tuple[Fault, ...] = ("raise", "crash", "hang", "swallowed-stop")
HANG_S = 3600.0  # far past any episode timeout a test sets


def inject(fault: Fault | None) -> None:
    """Act out `fault` in this process: raise, die as a segfaulting simulator would, hang, or
    receive Ctrl-C inside code that swallows the KeyboardInterrupt and fails instead."""
    if fault == "raise":
        raise RuntimeError("injected fault")
    if fault == "crash":
        os._exit(3)
    if fault == "hang":
        time.sleep(HANG_S)
    if fault == "swallowed-stop":
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)  # the handler runs here
        except KeyboardInterrupt:
            pass
        raise RuntimeError("injected fault: the solver was interrupted")
