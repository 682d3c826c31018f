"""Theories the service refuses while it runs: the old version keeps serving, and it is visible.

A refusal is a status ``error`` with its diagnostic (``kbs theories``), a ``rejected`` event and
a log line, never a traceback; inferences keep getting the previous version.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from service_support import REPO, Reasoner, copy_theories, situation, subscribe_events, wait_for


def _theories(r: Reasoner) -> dict[str, dict]:
    out = subprocess.run(
        [sys.executable, "-m", "kbs.cli", "theories", "--connect", r.endpoint, "--json"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    return {t["name"]: t for t in json.loads(out.stdout)}


def _refused_while_served(r: Reasoner, content: bytes, message: str) -> None:
    """Overwrite pour.dfl with ``content``: refused with ``message``, the old version serves."""
    facts, perform = situation(0)
    before = r.infer("pour", facts)
    assert before.result["perform"] == perform
    sub, events = subscribe_events(r)
    try:
        (r.folder / "pour.dfl").write_bytes(content)
        wait_for(lambda: any(e.kind == "rejected" and e.name == "pour" for e in events))
        ev = next(e for e in events if e.kind == "rejected" and e.name == "pour")
        assert ev.version == before.version and message in ev.diagnostics[0]
        assert ev.diagnostics[0].startswith(f"{r.folder / 'pour.dfl'}:")
        info = _theories(r)["pour"]
        assert info["status"] == "error" and info["version"] == before.version
        assert message in info["error"]
        again = r.infer("pour", facts)
        assert again.version == before.version and again.result["perform"] == perform
        assert "rejected pour" in r.log() and "Traceback" not in r.log()
    finally:
        sub.undeclare()


def test_binary_over_a_served_file_is_refused(start_reasoner, tmp_path: Path) -> None:
    """O6: a binary overwrite logged a traceback, published nothing, and stayed ``ok``."""
    r = start_reasoner(copy_theories(tmp_path / "th", ("pour",)))
    _refused_while_served(r, b"\x89PNG\r\n\x1a\n\x00\x00\xff", "not UTF-8 text: byte 0x89")


def test_a_theory_without_primitives_is_refused_at_start_and_swap(
    start_reasoner, tmp_path: Path
) -> None:
    """O5: an emptied pour.dfl was swapped in with 0 rules; now refused, the old version serves."""
    folder = copy_theories(tmp_path / "th", ("pour",))
    (folder / "empty.dfl").write_text("")
    r = start_reasoner(folder)
    infos = _theories(r)
    assert infos["empty"]["status"] == "error" and infos["empty"]["version"] is None
    assert infos["empty"]["error"].startswith(f"{folder / 'empty.dfl'}:1:1: no rule concludes")
    assert infos["pour"]["status"] == "ok"
    _refused_while_served(r, b"", "no rule concludes a motion primitive (P_...)")


def test_period_ms_sets_the_cycle_time_warning(start_reasoner, tmp_path: Path) -> None:
    """Issue 19 part 4: ``kbs reasoner --period-ms`` is the figure a theory's cycle is held to."""
    folder = copy_theories(tmp_path / "th", ("pour",))
    (folder / "tests").mkdir()
    (folder / "tests" / "pour.toml").write_bytes((REPO / "theories/tests/pour.toml").read_bytes())
    r = start_reasoner(folder, "--period-ms", "0.001")
    wait_for(lambda: "a cycle on its situations, slower than the 0.001 ms period" in r.log())
    assert "theory pour: " in r.log() and _theories(r)["pour"]["status"] == "ok"
