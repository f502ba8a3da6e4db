"""Ctrl-C and SIGTERM, the two ways a user or a scheduler stops a run.

A stop is remembered as well as raised: `stopping()` turns both signals into a KeyboardInterrupt
and a flag, so a library that swallows the exception (in a destructor, a callback, a solver's own
handler) cannot make a run go on as if nothing had been asked. Loops check `stop_requested()`
between steps.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager

STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}

_requested = False


def stop_requested() -> bool:
    """Whether a stop signal arrived inside `stopping()` (always False outside it)."""
    return _requested


def _stop(signum, frame) -> None:
    global _requested
    _requested = True
    raise KeyboardInterrupt


@contextmanager
def stopping() -> Iterator[None]:
    """Inside the block Ctrl-C and SIGTERM raise KeyboardInterrupt and set `stop_requested()`;
    the previous handlers come back after it."""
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
    place and the record that it happened) finish together, and the stop lands after both."""
    held = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
