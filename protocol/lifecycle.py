"""How a kbs service is told to stop: SIGTERM and SIGINT set one event that its loop watches.

Every service (sim, controller, reasoner) and the launcher end the same way: the signal handler
only sets a ``threading.Event``, so the loop that owns the Zenoh session leaves at its next check
and closes the session itself (closing from a signal handler can hang, see the Zenoh notes).
"""

from __future__ import annotations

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

    ``on_stop(signum)``, when given, runs in the handler after the event is set (keep it short:
    a log line, a flag). Must be called from the main thread, as ``signal.signal`` requires.
    """
    stop = event if event is not None else threading.Event()

    def _handler(signum: int, frame: FrameType | None) -> None:  # noqa: ARG001 - signal API
        stop.set()
        if on_stop is not None:
            on_stop(signum)

    for sig in STOP_SIGNALS:
        signal.signal(sig, _handler)
    return stop
