import os
import signal

import pytest

from egoman_robot.stop_signals import signals_deferred


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_a_stop_inside_the_block_lands_after_it(signum):
    """The export writer swaps a commit into place and records it inside this block: a stop sent
    in between must not split the two."""
    steps = []

    def stop(*_):
        raise KeyboardInterrupt

    previous = signal.signal(signum, stop)
    try:
        with pytest.raises(KeyboardInterrupt):
            with signals_deferred():
                steps.append("swapped")
                os.kill(os.getpid(), signum)
                steps.append("recorded")
            steps.append("after")  # not reached: the held stop lands as the block ends
        assert steps == ["swapped", "recorded"]
        assert signum not in signal.pthread_sigmask(signal.SIG_BLOCK, set())  # unblocked again
    finally:
        signal.signal(signum, previous)
