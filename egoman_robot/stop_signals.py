"""Ctrl-C and SIGTERM, the two ways a user or a scheduler stops a run.

Inside `stopping()` a stop is first a request: the flag `stop_requested()` is set and the run's
loop ends at its next step boundary (an export after the attempts under way), so no exception is
raised inside library code, where one can be swallowed (a destructor, a callback, a solver's own
handler) or printed as a traceback. A second stop raises KeyboardInterrupt at once.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}

_requested = False


def stop_requested() -> bool:
    """Whether a stop signal arrived inside `stopping()` (always False outside it)."""
    return _requested


def _stop(signum, frame) -> None:
    global _requested
    if _requested:
        raise KeyboardInterrupt
    _requested = True
    print(f"{signal.Signals(signum).name}: stopping after the step under way ({signal.Signals(signum).name} again "
          "stops at once)", file=sys.stderr, flush=True)


@contextmanager
def stopping() -> Iterator[None]:
    """Inside the block a first Ctrl-C or SIGTERM sets `stop_requested()`, a second raises
    KeyboardInterrupt; the previous handlers come back after it."""
    global _requested
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    _requested = False
    for s in STOP_SIGNALS:
        signal.signal(s, _stop)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _requested = False


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM until the block ends: a step and the bookkeeping of it (a swap into
    place and the record that it happened) finish together, and the stop lands after both.

    Inside the block a handler of its own records the signal; after it the previous handlers
    come back and the signal is raised again. (Blocking the signals would not hold them: with
    other threads in the process the kernel hands the signal to one of those, and Python runs
    the handler in the main thread at once.) Outside the main thread nothing is held: only the
    main thread may set handlers, and only it runs them."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    arrived: list[int] = []
    previous = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    for s in STOP_SIGNALS:
        signal.signal(s, lambda signum, frame: arrived.append(signum))
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler if handler is not None else signal.SIG_DFL)
        for signum in dict.fromkeys(arrived):
            signal.raise_signal(signum)
