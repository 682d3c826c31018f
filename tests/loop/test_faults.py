"""Faults in a real `kbs up` (issue 19): a child killed mid-run is reported within a second and
the others are stopped (O4); a refused hot swap and the run's log folder are in the trace (O7).
`kbs up` runs as a subprocess with its three services, on a free loopback port; no session of
the test's own (the launcher's trace is what is checked)."""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from kbs.launcher import REPO


class Up:
    """A `kbs up` subprocess whose output lines are read as they come, each with its time."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "kbs.cli", "up", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        self.lines: list[tuple[float, str]] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append((time.monotonic(), line.rstrip("\n")))

    def text(self) -> str:
        return "\n".join(line for _, line in self.lines)

    def wait_for(self, pattern: str, timeout: float) -> tuple[float, re.Match[str]]:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for t, line in list(self.lines):
                if m := re.search(pattern, line):
                    return t, m
            if self.proc.poll() is not None and not self._reader.is_alive():
                break
            time.sleep(0.05)
        raise AssertionError(f"no line matching {pattern!r}:\n{self.text()}")

    def children(self) -> dict[str, int]:
        """The launcher's child processes by role (their command lines name it)."""
        found: dict[str, int] = {}
        pid = self.proc.pid
        kids = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
        for kid in kids:
            argv = Path(f"/proc/{kid}/cmdline").read_bytes().split(b"\0")
            if b"kbs.cli" in argv:
                found[argv[argv.index(b"kbs.cli") + 1].decode()] = int(kid)
        return found

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)  # stops its children; they also die with it
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._reader.join(timeout=5)


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.timeout(120)
def test_a_reasoner_killed_mid_run_is_reported_within_a_second_and_the_others_stopped() -> None:
    up = Up("pour", "--seed", "4")
    try:
        up.wait_for(r"decision\s+perform", 90)
        kids = up.children()
        assert set(kids) == {"reasoner", "sim", "controller"}, kids
        os.kill(kids["reasoner"], signal.SIGKILL)
        killed = time.monotonic()
        reported, _ = up.wait_for(r"crashed\s+reasoner was killed by signal 9", 10)
        print(f"\nkill -9 of the reasoner reported after {(reported - killed) * 1000:.0f} ms")
        assert reported - killed < 1.0, f"reported {reported - killed:.2f} s after the kill"
        up.proc.wait(timeout=15)
        up._reader.join(timeout=5)
        assert "outcome: crashed (reasoner)" in up.text(), up.text()
        assert up.proc.returncode != 0
        assert all(_gone(kids[role]) for role in ("sim", "controller"))
    finally:
        up.close()


@pytest.mark.timeout(150)
def test_a_refused_hot_swap_and_the_log_folder_are_in_the_trace(tmp_path: Path) -> None:
    theories = tmp_path / "theories"
    shutil.copytree(REPO / "theories", theories, ignore=shutil.ignore_patterns("tests", "*.py"))
    pour = theories / "pour.dfl"
    original = pour.read_text()
    up = Up("pour", "--seed", "4", "--theories", str(theories))
    try:
        _, logs = up.wait_for(r"logs\s+(\S+)", 30)
        first = up.text().splitlines()
        # at start: the header, then the log folder, before any service is up
        assert re.search(r"logs\s", first[1]), first[:3]
        folder = Path(logs.group(1))
        assert folder.is_dir() and (folder / "reasoner.log").exists()
        up.wait_for(r"decision\s+perform", 90)
        broken_line = original.count("\n") + 2
        pour.write_text(original + "\nbroken: SourceRole(?s => P_moveUp(?s)\n")
        up.wait_for(r"theory\s+pour refused", 30)
        up.wait_for(rf"theory\s+\S*pour\.dfl:{broken_line}:\d+: ", 5)
        pour.write_text(original + "\nswap_test: SourceRole(?s) => P_moveUp(?s)\n")
        up.wait_for(r"theory\s+pour swapped: \w+ -> \w+", 30)
    finally:
        up.close()


@pytest.mark.timeout(120)
def test_a_stalled_controller_in_realtime_is_met_by_the_sims_watchdog_in_the_trace() -> None:
    """SIGSTOP of the controller (no command comes, nobody died): the sim holds the robot
    still and the trace says so; SIGCONT: commands again, and the run goes on."""
    up = Up("pour", "--seed", "4", "--realtime")
    try:
        up.wait_for(r"decision\s+perform", 90)
        ctl = up.children()["controller"]
        os.kill(ctl, signal.SIGSTOP)
        try:
            up.wait_for(r"watchdog\s+sim: no command for 0\.10 s: robot held still", 10)
        finally:
            os.kill(ctl, signal.SIGCONT)
        up.wait_for(r"watchdog\s+sim: commands again", 10)
        assert up.proc.poll() is None, up.text()  # a stalled child is no crash
    finally:
        up.close()
