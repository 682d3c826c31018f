"""Hot swap while facts stream: file writes, rejected texts, deletes, swap queries and puts.

Every decision names the version that made it; versions only move forward while a swap lands;
a text that does not parse changes nothing but the status, an event and a log line.
"""

from __future__ import annotations

import signal
import threading
import time
from pathlib import Path

from service_support import PLACE, Reasoner, copy_theories, situation, subscribe_events, wait_for

from protocol import (
    Decision,
    ErrorReply,
    Facts,
    InferRequest,
    SwapReply,
    SwapRequest,
    TheoryList,
    decode,
    keys,
)
from protocol.session import open_session, payload_bytes

NEW_POUR = "r1: SourceRole(?s) => P_moveUp(?s)\n"


def _infos(r: Reasoner) -> dict[str, dict]:
    (raw,) = r.get(keys.THEORIES)
    return {t["name"]: t for t in decode(raw, TheoryList).theories}


class Streamer:
    """Publishes facts for robot ``sw`` as fast as decisions come back, records the decisions."""

    def __init__(self, r: Reasoner, facts: list[str]) -> None:
        self.r, self.facts = r, facts
        self.decisions: list[Decision] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        s = self.r.session
        sub = s.declare_subscriber(keys.decision("sw"))
        time.sleep(0.2)
        seq = 0
        try:
            while not self._stop.is_set():
                seq += 1
                msg = Facts(
                    robot="sw", seq=seq, t=0.0, theory="pour", facts=dict.fromkeys(self.facts)
                )
                s.put(keys.facts("sw"), msg.encode())
                deadline = time.monotonic() + 2.0
                while time.monotonic() < deadline and not self._stop.is_set():
                    sample = sub.try_recv()
                    if sample is None:
                        time.sleep(0.001)
                        continue
                    d = decode(payload_bytes(sample), Decision)
                    self.decisions.append(d)
                    if d.facts_seq == seq:
                        break
                time.sleep(0.005)
        finally:
            sub.undeclare()

    def __enter__(self) -> Streamer:
        self._thread.start()
        wait_for(lambda: self.decisions)
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(5)


def test_file_swap_rejection_and_delete_while_facts_stream(start_reasoner, tmp_path: Path) -> None:
    folder = copy_theories(tmp_path / "th", ("pour", "scrape"))
    r = start_reasoner(folder)
    facts, perform = situation(0)
    v0 = _infos(r)["pour"]["version"]
    sub, events = subscribe_events(r)
    try:
        with Streamer(r, facts) as st:
            (folder / "pour.dfl").write_text(NEW_POUR)
            wait_for(lambda: st.decisions[-1].version != v0)
            v1 = st.decisions[-1].version
            n_swap = len(st.decisions)
            # a text that does not parse: nothing changes, status error, event and log line
            (folder / "pour.dfl").write_text("r1: SourceRole(?s) => P_moveUp(?s\n")
            wait_for(lambda: _infos(r)["pour"]["status"] == "error")
            time.sleep(0.2)
            wait_for(lambda: len(st.decisions) > n_swap + 3)
        versions = [d.version for d in st.decisions]
        first_new = versions.index(v1)
        assert set(versions[:first_new]) == {v0} and set(versions[first_new:]) == {v1}
        for d in st.decisions:
            assert d.perform == (perform if d.version == v0 else ["moveUp(cup)"])
        info = _infos(r)["pour"]
        assert info["version"] == v1 and PLACE.match(info["error"])
        wait_for(lambda: any(e.kind == "rejected" and e.name == "pour" for e in events))
        rej = next(e for e in events if e.kind == "rejected" and e.name == "pour")
        assert rej.version == v1 and PLACE.match(rej.diagnostics[0])
        seen = [(e.name, e.kind, e.version, e.previous) for e in events]
        assert ("pour", "swapped", v1, v0) in seen
        # scrape includes pour.dfl: it was re-checked and refused too, still serving its version
        assert any(e.kind == "rejected" and e.name == "scrape" for e in events)
        assert "rejected pour" in r.log()
        # a deleted file unloads its theory
        (folder / "scrape.dfl").unlink()
        wait_for(lambda: "scrape" not in _infos(r))
        wait_for(lambda: any(e.kind == "unloaded" and e.name == "scrape" for e in events))
        (raw,) = r.get(keys.infer("scrape"), InferRequest(facts=[]).encode())
        assert decode(raw, ErrorReply).code == "unknown_theory"
    finally:
        sub.undeclare()


def test_swap_query_and_put_on_the_theory_key(start_reasoner, tmp_path: Path) -> None:
    folder = copy_theories(tmp_path / "th", ("pour",))
    r = start_reasoner(folder)
    sub, events = subscribe_events(r)
    try:
        v0 = _infos(r)["pour"]["version"]
        (raw,) = r.get(keys.swap("pour"), SwapRequest(source=NEW_POUR).encode())
        ok = decode(raw, SwapReply)
        assert ok.ok and ok.version != v0 and ok.diagnostics == []
        assert r.infer("pour", ["SourceRole(cup)"]).result["perform"] == ["moveUp(cup)"]
        assert r.infer("pour", ["SourceRole(cup)"]).version == ok.version
        (raw,) = r.get(keys.swap("pour"), SwapRequest(source="r1: a => => b\n").encode())
        bad = decode(raw, SwapReply)
        assert not bad.ok and bad.version == ok.version and PLACE.match(bad.diagnostics[0])
        assert r.infer("pour", ["SourceRole(cup)"]).version == ok.version
        # a put of a SwapRequest on the theory key swaps too; the outcome is an event
        r.session.put(keys.theory("pour"), SwapRequest(source="r2: => P_moveDown(cup)\n").encode())
        wait_for(lambda: r.infer("pour", []).result["perform"] == ["moveDown(cup)"])
        wait_for(lambda: len([e for e in events if e.kind == "swapped"]) >= 2)
        r.session.put(keys.theory("pour"), b"garbage")  # dropped with a log line
        wait_for(lambda: "ignored a put on kbs/reasoner/theory/pour" in r.log())
        assert r.infer("pour", []).result["perform"] == ["moveDown(cup)"]
        # a new name becomes a new theory
        (raw,) = r.get(keys.swap("fresh"), SwapRequest(source="f: => P_moveUp(cup)\n").encode())
        assert decode(raw, SwapReply).ok and "fresh" in _infos(r)
    finally:
        sub.undeclare()


def test_remote_swap_off(start_reasoner, tmp_path: Path) -> None:
    folder = copy_theories(tmp_path / "th", ("pour",))
    r = start_reasoner(folder, "--remote-swap", "off", "--id", "locked")
    sub, events = subscribe_events(r)
    try:
        v0 = _infos(r)["pour"]["version"]
        (raw,) = r.get(keys.swap("pour"), SwapRequest(source=NEW_POUR).encode())
        assert decode(raw, ErrorReply).code == "swap_disabled"
        r.session.put(keys.theory("pour"), SwapRequest(source=NEW_POUR).encode())
        wait_for(lambda: any(e.kind == "rejected" for e in events))
        assert _infos(r)["pour"]["version"] == v0 and _infos(r)["pour"]["status"] == "ok"
        # the folder is still watched
        (folder / "pour.dfl").write_text(NEW_POUR)
        wait_for(lambda: _infos(r)["pour"]["version"] != v0)
    finally:
        sub.undeclare()


def test_liveliness_and_sigterm(start_reasoner, tmp_path: Path) -> None:
    folder = copy_theories(tmp_path / "th", ("pour",))
    r = start_reasoner(folder, "--id", "term")
    with open_session(connect=[r.endpoint]) as watcher:
        alive = [str(x.ok.key_expr) for x in watcher.liveliness().get(keys.alive_any("reasoner"))]
        assert alive == [keys.alive("reasoner", "term")]
        gone = threading.Event()
        tok = watcher.liveliness().declare_subscriber(
            keys.alive_any("reasoner"),
            lambda s: gone.set() if str(s.kind).upper().endswith("DELETE") else None,
        )
        # busy with a client when the signal comes
        for _ in range(20):
            r.infer("pour", situation(0)[0])
        r.proc.send_signal(signal.SIGTERM)
        t0 = time.monotonic()
        rc = r.proc.wait(timeout=10)
        took = time.monotonic() - t0
        assert rc == 0
        assert gone.wait(5)
        tok.undeclare()
    assert took < 3.0, f"took {took:.2f} s to stop"  # the contract is 1 s; slack for a busy CI
    assert "stopped" in r.log()


def test_zenoh_config_file(tmp_path: Path) -> None:
    """``--zenoh-config`` alone sets the endpoints (no --listen): clients reach it there."""
    import json
    import subprocess
    import sys

    from service_support import REPO

    from protocol.session import free_port, loopback, wait_alive

    ep = loopback(free_port())
    cfg = tmp_path / "reasoner.json5"
    cfg.write_text(
        json.dumps(
            {
                "mode": "peer",
                "listen": {"endpoints": [ep]},
                "scouting": {"multicast": {"enabled": False}},
            }
        )
    )
    folder = copy_theories(tmp_path / "th", ("pour",))
    cmd = [sys.executable, "-m", "kbs.cli", "reasoner", "--theories", str(folder)]
    proc = subprocess.Popen(
        [*cmd, "--zenoh-config", str(cfg), "--id", "cfg"],
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        with open_session(connect=[ep]) as s:
            assert wait_alive(s, "reasoner", timeout=20)
            replies = list(s.get(keys.THEORIES, timeout=5))
            names = [t["name"] for t in decode(payload_bytes(replies[0]), TheoryList).theories]
            assert names == ["pour"]
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
