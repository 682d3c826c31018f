"""``protocol.channels`` on a real Zenoh session: a FIFO keeps every sample in order, a ring only
the newest, and ``recv_within`` waits no longer than told."""

from __future__ import annotations

import time

import zenoh

from protocol.channels import drain, recv_within
from protocol.session import open_session


def test_fifo_keeps_every_sample_in_order_and_ring_the_newest() -> None:
    with open_session() as s:
        fifo = s.declare_subscriber("kbs/test/ch", zenoh.handlers.FifoChannel(64))
        ring = s.declare_subscriber("kbs/test/ch", zenoh.handlers.RingChannel(1))
        pub = s.declare_publisher("kbs/test/ch")
        for i in range(10):
            pub.put(str(i).encode())
        first = recv_within(fifo.handler, 5.0)
        assert first is not None and first.payload.to_bytes() == b"0"
        rest = [x.payload.to_bytes() for x in drain(fifo.handler)]
        assert rest == [str(i).encode() for i in range(1, 10)]
        newest = recv_within(ring.handler, 5.0)
        assert newest is not None and newest.payload.to_bytes() == b"9"
        assert ring.handler.try_recv() is None


def test_recv_within_gives_up_after_its_timeout() -> None:
    with open_session() as s:
        sub = s.declare_subscriber("kbs/test/silent", zenoh.handlers.FifoChannel(4))
        t0 = time.monotonic()
        assert recv_within(sub.handler, 0.2) is None
        assert 0.2 <= time.monotonic() - t0 < 1.0
        assert recv_within(sub.handler, 0.0) is None  # a look, no wait
        assert list(drain(sub.handler)) == []
