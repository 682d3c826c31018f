"""The stop signals: the handler takes no lock, so a second SIGTERM in the middle of the first
(or while the main thread holds the stop event's own lock) cannot deadlock the process."""

from __future__ import annotations

import os
import signal
import threading

import pytest

from protocol.lifecycle import stop_on_signals


@pytest.fixture
def restore_handlers():
    saved = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    yield
    for s, h in saved.items():
        signal.signal(s, h)


def test_the_handler_returns_while_the_event_lock_is_held(restore_handlers):
    """A controller hung 1 h 41 min: its handler's ``Event.set`` waited for the condition lock
    that the handler it had interrupted held. Here the main thread holds that lock and the
    handler runs twice: it must return, and the event is set once the lock is free."""
    seen: list[int] = []
    stop = stop_on_signals(on_stop=seen.append)
    handler = signal.getsignal(signal.SIGTERM)
    with stop._cond:  # what an interrupted Event.set (or Event.wait) holds
        handler(signal.SIGTERM, None)
        handler(signal.SIGTERM, None)
        assert not stop.is_set()  # set by the relay, which waits for the lock
    assert stop.wait(5.0)
    deadline = threading.Event()
    while len(seen) < 2 and not deadline.wait(0.01):
        pass
    assert seen == [signal.SIGTERM, signal.SIGTERM]


def test_a_real_sigterm_sets_the_event_and_runs_on_stop(restore_handlers):
    seen: list[int] = []
    stop = stop_on_signals(on_stop=seen.append)
    os.kill(os.getpid(), signal.SIGTERM)
    assert stop.wait(5.0)
    os.kill(os.getpid(), signal.SIGINT)  # SIGINT too, and a second signal is harmless
    for _ in range(500):
        if len(seen) == 2:
            break
        threading.Event().wait(0.01)
    assert seen == [signal.SIGTERM, signal.SIGINT]
