"""Test double of the reasoner service: answers every Facts with a fixed Decision.

Holds a liveliness token ``kbs/alive/reasoner/<id>`` like the real one, so killing this process
is what the controller's safe stop must notice. Usage: fake_reasoner.py ROBOT LISTEN_EP PRIMITIVE...
"""

from __future__ import annotations

import signal
import sys
import threading

import zenoh

from protocol import Decision, Facts, keys, try_decode
from protocol.channels import recv_within
from protocol.session import encoding, open_session, payload_bytes


def main() -> int:
    robot, endpoint, *perform = sys.argv[1:]
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with open_session(listen=[endpoint]) as s:
        token = s.liveliness().declare_token(keys.alive("reasoner", "fake"))  # noqa: F841 (kept)
        pub = s.declare_publisher(keys.decision(robot))
        # every facts is answered, in order (a FIFO channel, read the way the services read)
        sub = s.declare_subscriber(keys.facts(robot), zenoh.handlers.FifoChannel(256))
        print("ready", flush=True)
        seq = 0
        while not stop.is_set():
            sample = recv_within(sub.handler, 0.1)
            if sample is None:
                continue
            facts = try_decode(payload_bytes(sample), Facts)
            if not isinstance(facts, Facts):
                continue
            seq += 1
            msg = Decision(
                robot=robot,
                seq=seq,
                t=facts.t,
                facts_seq=facts.seq,
                theory=facts.theory,
                version="fake",
                perform=perform,
                query=[],
                rules={p: ["fake"] for p in perform},
                epoch=facts.epoch,
            )
            pub.put(msg.encode(), encoding=encoding(msg.SCHEMA))
    return 0


if __name__ == "__main__":
    sys.exit(main())
