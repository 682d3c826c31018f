"""Two real Zenoh sessions in two processes on a free loopback port: pub/sub, get, liveliness."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time

import protocol as p
from protocol import keys
from protocol.session import free_port, loopback, open_session, wait_alive

PEER = textwrap.dedent(
    """
    import signal, sys, threading
    import numpy as np
    import protocol as p
    from protocol import keys
    from protocol.session import open_session
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *a: stop.set())
    with open_session(listen=[sys.argv[1]]) as s:
        token = s.liveliness().declare_token(keys.alive("sim", "test"))
        qbl = s.declare_queryable(keys.infer("t"))  # a channel: replies from this thread only
        def serve(q):
            with q:
                req = p.try_decode(q.payload.to_bytes() if q.payload else b"", p.InferRequest)
                if isinstance(req, p.ProtocolError):
                    q.reply(q.key_expr, p.ErrorReply(code=req.code, message=str(req)).encode())
                else:
                    q.reply(q.key_expr, p.InferReply(theory="t", version="v",
                            result={"n": len(req.facts)}).encode())
        pub = s.declare_publisher(keys.state("r"))
        seq = 0
        while not stop.wait(0.01):
            while (q := qbl.try_recv()) is not None:
                serve(q)
            seq += 1
            pub.put(p.State(robot="r", seq=seq, t=seq * 0.02, joint_names=["j"],
                    q=np.zeros(1), qd=np.zeros(1)).encode())
        token.undeclare()
    """
)


def test_pubsub_get_and_liveliness_between_processes() -> None:
    ep = loopback(free_port())
    proc = subprocess.Popen([sys.executable, "-c", PEER, ep])
    try:
        with open_session(connect=[ep]) as s:
            assert wait_alive(s, "sim", timeout=10)
            sub = s.declare_subscriber(keys.state("r"))
            sample = sub.recv()
            st = p.decode(sample.payload.to_bytes(), p.State)
            assert st.robot == "r" and st.seq >= 1
            replies = list(
                s.get(keys.infer("t"), payload=p.InferRequest(facts=["a", "b"]).encode(), timeout=5)
            )
            ans = p.decode(replies[0].ok.payload.to_bytes(), p.InferReply)
            assert ans.result == {"n": 2}
            bad = list(s.get(keys.infer("t"), payload=b"junk", timeout=5))
            assert bad[0].ok is not None, bad[0].err.payload.to_bytes()
            err = p.decode(bad[0].ok.payload.to_bytes(), p.ErrorReply)
            assert err.code == "not_msgpack"
            proc.terminate()
            proc.wait(timeout=10)
            time.sleep(0.2)
            assert not wait_alive(s, "sim", timeout=0.5)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0


def test_two_peers_connected_to_a_third_see_each_other() -> None:
    """Gossip links peers that listen; the default config listens on an ephemeral port."""
    ep = loopback(free_port())
    got: list[bytes] = []
    with (
        open_session(listen=[ep]),
        open_session(connect=[ep]) as a,
        open_session(connect=[ep]) as b,
    ):
        sub = b.declare_subscriber("kbs/test/gossip", lambda s: got.append(s.payload.to_bytes()))
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:
            a.put("kbs/test/gossip", b"hello")
            time.sleep(0.1)
        sub.undeclare()
    assert got and got[0] == b"hello"


def _zenoh_shm_maps(pid: int) -> list[str]:
    """The Zenoh shared-memory segments (``/dev/shm/*.zenoh``) process ``pid`` has mapped."""
    with open(f"/proc/{pid}/maps") as f:
        return [line.split()[-1] for line in f if line.rstrip().endswith(".zenoh")]


def test_large_payloads_go_without_shared_memory() -> None:
    """A payload above Zenoh's 3 KiB threshold made a 16 MiB pool in /dev/shm, mapped by the
    receiver for good: a step of 16 MiB in a long-lived reasoner's resident memory for each
    peer that ever sent it a theory (found by the chaos soak). kbs peers turn it off."""
    ep = loopback(free_port())
    proc = subprocess.Popen([sys.executable, "-c", PEER, ep])
    try:
        with open_session(connect=[ep]) as s:
            assert wait_alive(s, "sim", timeout=10)
            facts = [f"fact{i}(a,b)" for i in range(5000)]  # about 60 KB
            for _ in range(3):
                replies = list(
                    s.get(keys.infer("t"), payload=p.InferRequest(facts=facts).encode(), timeout=5)
                )
                assert p.decode(replies[0].ok.payload.to_bytes(), p.InferReply).result == {
                    "n": 5000
                }
            assert _zenoh_shm_maps(proc.pid) == [] and _zenoh_shm_maps(os.getpid()) == []
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def test_free_port_is_below_the_ephemeral_range_and_bindable(monkeypatch) -> None:
    import socket

    import protocol.session as ps

    ports = {free_port() for _ in range(20)}
    low = ps._ephemeral_low()
    assert all(ps.FREE_PORT_RANGE[0] <= p < min(ps.FREE_PORT_RANGE[1], low) for p in ports)
    p = ports.pop()
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", p))  # free, as promised
        # the range taken: the kernel's pick, still a free port
        monkeypatch.setattr(ps, "FREE_PORT_RANGE", (p, p + 1))
        q = free_port()
        assert q != p and q > 0
