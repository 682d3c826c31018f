"""How every kbs service reads the bus: Zenoh's own channels, received with a deadline.

Every subscription is declared with a Zenoh channel handler, never a Python callback feeding a
queue of ours:

- ``zenoh.handlers.FifoChannel(n)`` where every sample counts, in order (lockstep states and
  commands, decisions, facts, liveliness, a follower that journals the run). A full FIFO blocks
  the Zenoh thread that delivers into it, so each is sized well above what its reader can ever
  leave unread, and the size is said where it is declared;
- ``zenoh.handlers.RingChannel(n)`` where only the newest sample matters (realtime states): a
  slow reader then sees the latest sample and never holds Zenoh up.

Zenoh's ``Handler.recv()`` has no timeout (1.10 wakes every 100 ms only to run Python signal
handlers), but a service loop must also notice its stop event, republish, or give up waiting.
So a loop that waits with a deadline polls ``try_recv()`` every ``POLL_S``; a thread that serves
one channel and nothing else (the reasoner's intakes) blocks in ``recv()`` and ends when the
subscriber is undeclared.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

#: Seconds between two ``try_recv()`` while waiting. Measured on the 2-core machine (loopback
#: ping-pong between two processes): 0.5 ms adds 0.2-0.3 ms to a round trip over a blocking
#: queue and costs about 3 % of a core while waiting; 1 ms adds about 1 ms.
POLL_S = 0.0005


def recv_within(channel: Any, timeout: float) -> Any | None:
    """The next item of a Zenoh channel, waiting at most ``timeout`` seconds (None: nothing)."""
    item = channel.try_recv()
    if item is not None or timeout <= 0:
        return item
    deadline = time.monotonic() + timeout
    while True:
        now = time.monotonic()
        if now >= deadline:
            return None
        time.sleep(min(POLL_S, deadline - now))
        item = channel.try_recv()
        if item is not None:
            return item


def drain(channel: Any) -> Iterator[Any]:
    """Every item waiting in a Zenoh channel now, oldest first, without blocking."""
    while (item := channel.try_recv()) is not None:
        yield item
