"""Safe stop and resume over a real bus: the reasoner process is killed and started again.

Three real processes on loopback (free ports): a reasoner, ``kbs controller`` and a sim. The sim
and the reasoner are the test doubles in ``doubles/`` (a kinematic lockstep sim, a reasoner that
always decides ``moveLeft``) so this runs before the real services exist; the second test uses
``kbs reasoner`` itself and skips while that command is not there.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("protocol.session")
from protocol.session import free_port, loopback  # noqa: E402

HERE = Path(__file__).resolve().parent
PY = sys.executable
KBS = [PY, "-m", "kbs.cli"]


class Lines:
    """Collect a process's stdout lines in a thread."""

    def __init__(self, proc: subprocess.Popen):
        self.lines: list[str] = []
        self._t = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._t.start()

    def _read(self, proc):
        for line in proc.stdout:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, pred, start: int = 0, timeout: float = 20.0) -> int:
        """Index of the first line from ``start`` on that satisfies ``pred``."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for i in range(start, len(self.lines)):
                if pred(self.lines[i]):
                    return i
            time.sleep(0.02)
        raise AssertionError(f"no matching line after {start}; last: {self.lines[-5:]}")


def spawn(args, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(args, stdout=subprocess.PIPE, text=True, env=env, **kw)


def moving(line: str) -> bool:
    seq, stop, norm, _ = line.split(maxsplit=3)
    return stop == "0" and float(norm) > 1e-4


def stopped(line: str) -> bool:
    seq, stop, norm, reason = line.split(maxsplit=3)
    return stop == "1" and float(norm) == 0.0 and reason != "-"


def stop_all(*procs):
    for p in procs:
        if p is not None and p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        if p is not None:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def spawn_controller_and_sim(p_reasoner: int, p_controller: int) -> tuple:
    """A real lockstep pour controller connected to the reasoner's port, and the fake sim."""
    controller = spawn(
        [
            *KBS,
            "controller",
            "--task",
            "pour",
            "--robot",
            "pr2",
            "--lockstep",
            "--listen",
            loopback(p_controller),
            "--connect",
            loopback(p_reasoner),
        ],
        stderr=subprocess.PIPE,
    )
    sim = spawn([PY, str(HERE / "doubles" / "fake_sim.py"), "pr2", loopback(p_controller)])
    return controller, sim


def run_kill_restart(start_reasoner):
    """Moving -> reasoner SIGKILLed -> zero velocity with a reason -> restarted -> moving."""
    p_reasoner, p_controller = free_port(), free_port()
    reasoner = controller = sim = None
    try:
        reasoner = start_reasoner(loopback(p_reasoner))
        controller, sim = spawn_controller_and_sim(p_reasoner, p_controller)
        out = Lines(sim)
        i = out.wait_for(moving, timeout=60)
        i = out.wait_for(moving, start=i + 10)  # keeps moving
        at_kill = len(out.lines)
        reasoner.kill()
        reasoner.wait()
        j = out.wait_for(stopped, start=i)
        assert "liveliness" in out.lines[j] or "no decision" in out.lines[j]
        # Soon after the kill (lockstep: the sim only advances on commands, so this counts
        # states, not wall time; the margin covers lines still in the pipe at the kill).
        assert j - at_kill < 100
        reasoner = start_reasoner(loopback(p_reasoner))
        r = out.wait_for(moving, start=j, timeout=30)
        assert all(stopped(s) for s in out.lines[j:r] if not moving(s))
        controller.send_signal(signal.SIGTERM)
        assert controller.wait(timeout=10) == 0
        log = controller.stderr.read()
        assert "safe_stop" in log and "running" in log
        assert "decision" in log and " <- " in log  # decision changes logged with their rules
    finally:
        stop_all(sim, controller, reasoner)


def test_safe_stop_and_resume_with_the_reasoner_killed_and_restarted():
    def start(ep):
        p = spawn([PY, str(HERE / "doubles" / "fake_reasoner.py"), "pr2", ep, "moveLeft(cup)"])
        assert p.stdout.readline().strip() == "ready"
        return p

    run_kill_restart(start)


def _kbs_reasoner_help() -> str:
    try:
        res = subprocess.run(
            [*KBS, "reasoner", "--help"], capture_output=True, text=True, timeout=60
        )
    except subprocess.TimeoutExpired:
        return ""
    return res.stdout if res.returncode == 0 else ""


def test_safe_stop_with_the_real_reasoner():
    help_text = _kbs_reasoner_help()
    if "--theories" not in help_text or "--listen" not in help_text:
        pytest.skip("`kbs reasoner` is not a command yet (or lacks --theories/--listen)")
    root = HERE.parent.parent

    def start(ep):
        return spawn(
            [*KBS, "reasoner", "--theories", str(root / "theories"), "--no-watch", "--listen", ep],
            stderr=subprocess.DEVNULL,
        )

    run_kill_restart(start)
