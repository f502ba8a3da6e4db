import os
import signal
import threading

import pytest

from egoman_robot.stop_signals import signals_deferred


@pytest.mark.parametrize("other_thread", [False, True], ids=["alone", "beside-a-thread"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_a_stop_inside_the_block_lands_after_it(signum, other_thread):
    """The export writer swaps a commit into place and records it inside this block: a stop sent
    in between must not split the two, also with other threads in the process (an export has
    torch's and lerobot's), to which the kernel may hand the signal."""
    steps = []

    def stop(*_):
        raise KeyboardInterrupt

    done = threading.Event()
    worker = threading.Thread(target=done.wait, daemon=True)
    if other_thread:
        worker.start()
    previous = signal.signal(signum, stop)
    try:
        with pytest.raises(KeyboardInterrupt):
            with signals_deferred():
                steps.append("swapped")
                os.kill(os.getpid(), signum)
                for _ in range(1000):  # bytecode boundaries, where a handler would run
                    pass
                steps.append("recorded")
            steps.append("after")  # not reached: the held stop lands as the block ends
        assert steps == ["swapped", "recorded"]
        assert signal.getsignal(signum) is stop  # the handler is back
    finally:
        done.set()
        signal.signal(signum, previous)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_a_first_stop_is_a_request_and_a_second_stops_at_once(signum, capsys):
    from egoman_robot.stop_signals import stop_requested, stopping

    before = signal.getsignal(signum)
    with stopping():
        os.kill(os.getpid(), signum)
        for _ in range(1000):  # bytecode boundaries: the handler runs, and raises nothing
            pass
        assert stop_requested()
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signum)
            for _ in range(1000):
                pass
    assert not stop_requested() and signal.getsignal(signum) is before
    assert "again stops at once" in capsys.readouterr().err
