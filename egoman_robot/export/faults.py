"""A test hook: faults injected into export workers, so tests can prove that a raising, crashing
or hanging worker costs one attempt and not the run. Production runs never set it
(`RunConfig.inject_faults` is empty by default)."""

from __future__ import annotations

import os
import time
from typing import Literal

Fault = Literal["raise", "crash", "hang"]
FAULTS: tuple[Fault, ...] = ("raise", "crash", "hang")
HANG_S = 3600.0  # far past any episode timeout a test sets


def inject(fault: Fault | None) -> None:
    """Act out `fault` in this process: raise, die as a segfaulting simulator would, or hang."""
    if fault == "raise":
        raise RuntimeError("injected fault")
    if fault == "crash":
        os._exit(3)
    if fault == "hang":
        time.sleep(HANG_S)
