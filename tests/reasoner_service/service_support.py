"""Helpers of the service tests: real ``kbs reasoner`` processes on free loopback ports.

:class:`Launcher` starts reasoners (``--listen`` on a free port), waits for each one's liveliness
token and returns a :class:`Reasoner` (endpoint, client session, log); :meth:`Launcher.close`
stops every process with SIGTERM (killing the ones that linger) and closes every session.
"""

from __future__ import annotations

import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from protocol import InferReply, InferRequest, TheoryEvent, decode, keys
from protocol.session import free_port, loopback, open_session, payload_bytes, wait_alive

REPO = Path(__file__).resolve().parents[2]
#: The start of a diagnostic: ``file.dfl:line:col: ``.
PLACE = re.compile(r"^\S+\.dfl:\d+:\d+: ")
THEORIES = REPO / "theories"


def situations() -> list[tuple[list[str], list[str]]]:
    """(facts, expected sorted primitives) of every situation of ``theories/tests/pour.toml``."""
    from kbs.theory_tests import load_suite

    suite = load_suite(THEORIES / "tests" / "pour.toml")
    return [(list(s.facts), sorted(s.perform)) for s in suite.situations]


def situation(index: int = 0) -> tuple[list[str], list[str]]:
    """Facts and expected primitives of one situation of ``theories/tests/pour.toml``."""
    return situations()[index]


@dataclass
class Reasoner:
    """A running ``kbs reasoner`` and a client session connected to it."""

    proc: subprocess.Popen
    endpoint: str
    folder: Path
    log_path: Path
    session: Any

    def log(self) -> str:
        """Everything the reasoner wrote to stderr so far."""
        return self.log_path.read_text(errors="replace")

    def get(self, key: str, payload: bytes | None = None, timeout: float = 5.0) -> list[bytes]:
        """Payloads of every ok reply to one get."""
        kwargs: dict[str, Any] = {"timeout": timeout}
        if payload is not None:
            kwargs["payload"] = payload
        return [payload_bytes(r) for r in self.session.get(key, **kwargs) if r.ok is not None]

    def infer(self, theory: str, facts: list[str], **kw: Any) -> InferReply:
        """Remote inference that must succeed."""
        (raw,) = self.get(keys.infer(theory), InferRequest(facts=facts, **kw).encode())
        return decode(raw, InferReply)

    def stop(self, timeout: float = 5.0) -> float:
        """SIGTERM; returns the seconds the process took to exit."""
        t0 = time.monotonic()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            self.proc.wait(timeout=timeout)
        return time.monotonic() - t0


def copy_theories(dest: Path, names: tuple[str, ...] = ("pour", "drain", "scrape")) -> Path:
    """Copy theory files into a fresh folder the test may edit."""
    dest.mkdir(parents=True, exist_ok=True)
    for n in names:
        shutil.copy(THEORIES / f"{n}.dfl", dest / f"{n}.dfl")
    return dest


def wait_for(pred: Callable[[], Any], timeout: float = 10.0, poll: float = 0.02) -> Any:
    """Poll ``pred`` until it returns something truthy; fail the test on timeout."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = pred()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"condition not met within {timeout} s")


class Launcher:
    """Starts reasoner processes into one folder of logs; :meth:`close` stops them all."""

    def __init__(self, logs: Path) -> None:
        self.logs = logs
        self.stack = ExitStack()
        self.procs: list[subprocess.Popen] = []

    def start(self, folder: Path, *args: str) -> Reasoner:
        """Start ``kbs reasoner --theories folder --listen <free port> *args`` and connect."""
        ep = loopback(free_port())
        log_path = self.logs / f"reasoner-{len(self.procs)}.log"
        log_file = self.stack.enter_context(open(log_path, "w"))
        cmd = [sys.executable, "-m", "kbs.cli", "reasoner", "--theories", str(folder)]
        proc = subprocess.Popen(
            [*cmd, "--listen", ep, *args], stdout=subprocess.DEVNULL, stderr=log_file, cwd=REPO
        )
        self.procs.append(proc)
        session = self.stack.enter_context(open_session(connect=[ep]))
        if not wait_alive(session, "reasoner", timeout=20):
            raise AssertionError(f"reasoner did not come up: {log_path.read_text()}")
        return Reasoner(proc, ep, folder, log_path, session)

    def close(self) -> None:
        """SIGTERM every process (kill the ones that linger), then close every session."""
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.stack.close()


def subscribe_events(r: Reasoner) -> tuple[object, list[TheoryEvent]]:
    """A subscriber on the reasoner's theory events and the list it fills (undeclare when done)."""
    got: list[TheoryEvent] = []
    sub = r.session.declare_subscriber(
        keys.EVENTS, lambda s: got.append(decode(payload_bytes(s), TheoryEvent))
    )
    time.sleep(0.3)  # the subscription reaches the reasoner
    return sub, got
