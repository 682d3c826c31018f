"""How a kbs service is told to stop: SIGTERM and SIGINT set one event that its loop watches.

Every service (sim, controller, reasoner) and the launcher end the same way: the signal handler
only hands the signal to a relay thread, which sets a ``threading.Event``, so the loop that owns
the Zenoh session leaves at its next check and closes the session itself (closing from a signal
handler can hang, see the Zenoh notes).

The handler itself takes no lock: ``Event.set`` takes the event's condition lock, and a handler
runs in the main thread between any two bytecodes, so a second SIGTERM arriving while the first
handler was inside ``set`` (or while the main thread sat in ``stop_event.wait``'s own locking)
deadlocked the process for good (a controller killed by its eval's SIGTERM and then by
``PR_SET_PDEATHSIG`` hung 1 h 41 min, ignoring every later SIGTERM). ``queue.SimpleQueue.put``
is documented as safe to call re-entrantly, from a signal handler.
"""

from __future__ import annotations

import queue
import signal
import threading
from collections.abc import Callable
from types import FrameType

#: The signals a service treats as "stop now, cleanly".
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


def stop_on_signals(
    event: threading.Event | None = None, on_stop: Callable[[int], None] | None = None
) -> threading.Event:
    """Make SIGTERM and SIGINT set ``event`` (a new one if None) and return it.

    ``on_stop(signum)``, when given, runs after the event is set, in the relay thread (keep it
    short: a log line, a flag). Must be called from the main thread, as ``signal.signal``
    requires.
    """
    stop = event if event is not None else threading.Event()

    def _handler(signum: int, frame: FrameType | None) -> None:  # noqa: ARG001 - signal API
        _relay().put((stop, on_stop, signum))  # re-entrant; no lock taken here

    _relay()  # started now, so that a handler never starts a thread
    for sig in STOP_SIGNALS:
        signal.signal(sig, _handler)
    return stop


_RELAY: queue.SimpleQueue | None = None
_RELAY_LOCK = threading.Lock()


def _relay() -> queue.SimpleQueue:
    """The process's one relay: a daemon thread that sets the events the handlers name and runs
    their ``on_stop``, outside any signal handler (started by the first call, from the main
    thread's :func:`stop_on_signals`, before any handler can run)."""
    global _RELAY
    if _RELAY is None:
        with _RELAY_LOCK:
            if _RELAY is None:
                q: queue.SimpleQueue = queue.SimpleQueue()
                threading.Thread(target=_serve, args=(q,), name="kbs-stop", daemon=True).start()
                _RELAY = q
    return _RELAY


def _serve(q: queue.SimpleQueue) -> None:
    """Set each signalled event and run its ``on_stop``, in arrival order, forever."""
    while True:
        stop, on_stop, signum = q.get()
        stop.set()
        if on_stop is not None:
            on_stop(signum)
