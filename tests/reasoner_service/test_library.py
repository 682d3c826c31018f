"""The theory library and the folder watcher, without Zenoh: versions, status, swaps, events."""

from __future__ import annotations

import re
import time
from pathlib import Path

from service_support import THEORIES, copy_theories, situation, wait_for

from protocol import TheoryEvent
from reasoner import load_theory
from reasoner.library import Library
from reasoner.watch import FolderWatcher

PLACE = re.compile(r"^\S+\.dfl:\d+:\d+: ")


def _library(folder: Path) -> tuple[Library, list[TheoryEvent]]:
    events: list[TheoryEvent] = []
    lib = Library(folder, on_event=events.append)
    return lib, events


def test_loads_every_file_and_a_broken_one_does_not_stop_the_rest(tmp_path: Path) -> None:
    folder = copy_theories(tmp_path, ("pour", "drain"))
    (folder / "broken.dfl").write_text("r1: a(x) => P_b(x\n")
    (folder / "notes.txt").write_text("not a theory")
    lib, events = _library(folder)
    lib.load_all()
    assert lib.names() == ["broken", "drain", "pour"]
    pour, broken = lib.get("pour"), lib.get("broken")
    assert pour.status == "ok" and pour.error is None and pour.rules > 0
    assert re.fullmatch(r"[0-9a-f]{12}", pour.version)
    assert broken.status == "error" and broken.theory is None and broken.version is None
    assert PLACE.match(broken.error) and "broken.dfl:1:" in broken.error
    assert sorted((e.name, e.kind) for e in events) == [
        ("broken", "rejected"),
        ("drain", "loaded"),
        ("pour", "loaded"),
    ]
    facts, perform = situation(0)
    assert pour.theory.reason(facts).perform == perform


def test_version_covers_includes(tmp_path: Path) -> None:
    """drain.dfl includes pour.dfl: editing pour gives both new versions; drain's files list it."""
    folder = copy_theories(tmp_path, ("pour", "drain"))
    lib, _ = _library(folder)
    lib.load_all()
    before = {n: lib.get(n).version for n in ("pour", "drain")}
    assert any(f.endswith("pour.dfl") for f in lib.get("drain").files)
    assert "drain" in lib.dependents(folder / "pour.dfl")
    with open(folder / "pour.dfl", "a") as fh:
        fh.write("\nextra_rule: SourceRole(?s) => extraFact(?s)\n")
    for name in ("pour", "drain"):
        lib.reload_file(folder / f"{name}.dfl")
        assert lib.get(name).version != before[name]
    same = lib.get("pour").version
    lib.reload_file(folder / "pour.dfl")  # unchanged content: same version, no new entry
    assert lib.get("pour").version == same


def test_failed_parse_changes_nothing_but_the_status(tmp_path: Path) -> None:
    folder = copy_theories(tmp_path, ("pour",))
    lib, events = _library(folder)
    lib.load_all()
    good = lib.get("pour")
    (folder / "pour.dfl").write_text("r1: a => P_b(\n")
    out = lib.reload_file(folder / "pour.dfl")
    assert not out.ok and PLACE.match(out.diagnostics[0])
    now = lib.get("pour")
    assert now.theory is good.theory and now.version == good.version and now.lock is good.lock
    assert now.status == "error" and now.error == out.diagnostics[0]
    assert events[-1].kind == "rejected" and events[-1].version == good.version
    assert events[-1].diagnostics == out.diagnostics
    (folder / "pour.dfl").write_text((THEORIES / "pour.dfl").read_text())
    assert lib.reload_file(folder / "pour.dfl").ok
    assert lib.get("pour").status == "ok" and lib.get("pour").version == good.version
    assert [e.kind for e in events] == ["loaded", "rejected", "swapped"]


def test_remote_source_swap_and_new_names(tmp_path: Path) -> None:
    folder = copy_theories(tmp_path, ("pour",))
    lib, events = _library(folder)
    lib.load_all()
    out = lib.swap_source("pour", "r1: SourceRole(?s) => P_moveUp(?s)\n")
    assert out.ok and lib.get("pour").theory.reason(["SourceRole(cup)"]).perform == ["moveUp(cup)"]
    assert lib.get("pour").source.startswith("r1:") and lib.get("pour").origin == "remote"
    # includes resolve from the folder: the file pour.dfl, not the text served as "pour" now
    inc = lib.swap_source("mine", '@include "pour.dfl"\n')
    assert inc.ok and lib.get("mine").rules == load_theory([folder / "pour.dfl"]).rule_count > 1
    # a text from the bus may not make the reasoner read files outside its folder
    (tmp_path.parent / "secret.dfl").write_text("s: => P_leak\n")
    escape = lib.swap_source("pour", '\n@include "../secret.dfl"\n')
    assert not escape.ok and "only include files of the theory folder" in escape.diagnostics[0]
    assert escape.diagnostics[0].startswith(f"{folder / 'pour.dfl'}:2:")
    assert lib.get("pour").version == out.version
    events.pop()
    bad = lib.swap_source("pour", "r1: => => x\n")
    assert not bad.ok and lib.get("pour").version == out.version
    assert [e.kind for e in events] == ["loaded", "swapped", "loaded", "rejected"]
    # a refused text under a new name leaves no entry behind (only the event and the log)
    assert not lib.swap_source("ghost", "g: => => x\n").ok and lib.get("ghost") is None
    assert events[-1].name == "ghost" and events[-1].kind == "rejected"


def test_unload_only_when_the_file_is_really_gone(tmp_path: Path) -> None:
    folder = copy_theories(tmp_path, ("pour", "scrape"))
    lib, events = _library(folder)
    lib.load_all()
    lib.unload_if_gone(folder / "scrape.dfl")  # still there: nothing happens
    assert lib.get("scrape") is not None
    (folder / "scrape.dfl").unlink()
    lib.unload_if_gone(folder / "scrape.dfl")
    assert lib.get("scrape") is None and lib.names() == ["pour"]
    assert events[-1].kind == "unloaded" and events[-1].previous is not None


def test_watcher_applies_writes_rejections_and_deletes(tmp_path: Path) -> None:
    folder = copy_theories(tmp_path, ("pour", "scrape"))
    lib, events = _library(folder)
    lib.load_all()
    watcher = FolderWatcher(lib)
    watcher.start()
    try:
        time.sleep(0.3)  # let inotify arm
        v0 = lib.get("pour").version
        (folder / "pour.dfl").write_text("r1: SourceRole(?s) => P_moveUp(?s)\n")
        wait_for(lambda: lib.get("pour").version != v0)
        v1 = lib.get("pour").version
        (folder / "pour.dfl").write_text("r1: SourceRole(?s) => P_moveUp(?s\n")
        wait_for(lambda: lib.get("pour").status == "error")
        assert lib.get("pour").version == v1
        (folder / "new.dfl").write_text("n1: a => P_b\n")
        wait_for(lambda: lib.get("new") is not None)
        (folder / "scrape.dfl").unlink()
        wait_for(lambda: lib.get("scrape") is None)
    finally:
        watcher.stop()
    kinds = [(e.name, e.kind) for e in events]
    for expected in [("pour", "swapped"), ("pour", "rejected"), ("new", "loaded")]:
        assert expected in kinds
    assert kinds[-1] == ("scrape", "unloaded")


def test_catch_up_on_changes_made_before_the_watcher_was_armed(tmp_path: Path) -> None:
    folder = copy_theories(tmp_path, ("pour", "scrape"))
    lib, events = _library(folder)
    lib.load_all()
    assert lib.stale() == ([], [])
    v0 = lib.get("pour").version
    (folder / "pour.dfl").write_text("r1: SourceRole(?s) => P_moveUp(?s)\n")
    (folder / "late.dfl").write_text("l: => P_moveUp(cup)\n")
    (folder / "scrape.dfl").unlink()
    reload, gone = lib.stale()
    assert sorted(p.name for p in reload) == ["late.dfl", "pour.dfl"]
    assert [p.name for p in gone] == ["scrape.dfl"]
    watcher = FolderWatcher(lib)
    try:
        assert watcher.start()  # arms inotify, then catches up
    finally:
        watcher.stop()
    assert lib.get("pour").version != v0 and lib.get("late") is not None
    assert lib.get("scrape") is None and lib.stale() == ([], [])


def test_a_file_that_is_not_utf8_is_a_rejection_like_any_other(tmp_path: Path) -> None:
    """O6: binary over a served file (or in an include) is refused at its bad byte, no traceback."""
    folder = copy_theories(tmp_path, ("pour", "drain"))
    lib, events = _library(folder)
    lib.load_all()
    good = {n: lib.get(n) for n in ("pour", "drain")}
    (folder / "pour.dfl").write_bytes(b"r1: => P_a\n\x89PNG\r\n\x1a\n\x00\xff")
    out = lib.reload_file(folder / "pour.dfl")
    assert not out.ok
    assert out.diagnostics == [
        f"{folder / 'pour.dfl'}:2:1: not UTF-8 text: byte 0x89 cannot be decoded "
        "(save the file as UTF-8)"
    ]
    now = lib.get("pour")
    assert now.status == "error" and now.error == out.diagnostics[0]
    assert now.theory is good["pour"].theory and now.version == good["pour"].version
    assert events[-1].kind == "rejected" and events[-1].diagnostics == out.diagnostics
    # drain includes pour.dfl: its re-check is refused at the bad byte of the included file
    inc = lib.reload_file(folder / "drain.dfl")
    assert not inc.ok and inc.diagnostics[0] == out.diagnostics[0]
    assert "drain.dfl:" in inc.diagnostics[1] and "not UTF-8 text" in inc.diagnostics[1]
    assert lib.get("drain").version == good["drain"].version
    assert lib.get("drain").theory is good["drain"].theory
    # a remote text that UTF-8 cannot encode (only possible from Python: the wire is strict)
    bad = lib.swap_source("pour", "r1: => P_a\nr2: => P_b\udcff\n")
    assert not bad.ok and bad.diagnostics[0].startswith(f"{folder / 'pour.dfl'}:2:11: not valid")
    assert lib.get("pour").version == good["pour"].version


NO_PRIMITIVE = (
    "1:1: no rule concludes a motion primitive (P_...): "
    "a served theory must be able to decide motion"
)


def test_a_theory_that_cannot_conclude_a_primitive_is_refused(tmp_path: Path) -> None:
    """O5: an emptied pour.dfl was swapped in as a 0-rule theory; it is refused at load and swap."""
    folder = copy_theories(tmp_path, ("pour",))
    (folder / "empty.dfl").write_text("")
    (folder / "nomotion.dfl").write_text("r1: a => Q_x\nr2: a ~> P_go\nr3: a => -P_stop\n")
    lib, events = _library(folder)
    lib.load_all()
    for name in ("empty", "nomotion"):
        e = lib.get(name)
        assert e.status == "error" and e.theory is None
        assert e.error == f"{folder / name}.dfl:{NO_PRIMITIVE}"
    good = lib.get("pour")
    assert good.status == "ok"
    (folder / "pour.dfl").write_text("")
    out = lib.reload_file(folder / "pour.dfl")
    assert not out.ok and out.diagnostics == [f"{folder / 'pour.dfl'}:{NO_PRIMITIVE}"]
    now = lib.get("pour")
    assert now.status == "error" and now.theory is good.theory and now.version == good.version
    assert events[-1].name == "pour" and events[-1].kind == "rejected"
    assert events[-1].version == good.version
    facts, perform = situation(0)
    assert now.theory.reason(facts).perform == perform
    remote = lib.swap_source("pour", "r1: a => b\n")
    assert not remote.ok and remote.diagnostics == [f"{folder / 'pour.dfl'}:{NO_PRIMITIVE}"]
    assert lib.get("pour").version == good.version


SLOW = re.compile(
    r"^(\S+pour\.dfl):1:1: warning: theory pour: ([\d.]+) ms a cycle on its situations, "
    r"slower than the ([\d.e+-]+) ms period$"
)


def _with_situations(folder: Path, extra: str = "") -> Path:
    """pour.dfl (plus ``extra``) and a copy of its situation file beside it, in tests/."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "pour.dfl").write_text((THEORIES / "pour.dfl").read_text() + extra)
    (folder / "tests").mkdir(exist_ok=True)
    (folder / "tests" / "pour.toml").write_bytes((THEORIES / "tests" / "pour.toml").read_bytes())
    return folder


def test_a_theory_slower_than_the_period_on_its_situations_loads_with_a_warning(
    tmp_path: Path, caplog
) -> None:
    """Issue 19 part 4: the cycle time on the theory's own situations, against the period.

    The periods are extreme (1 us, 1e9 ms) so that no machine, however busy, flips the result.
    """
    chain = "\nc0: => q0\n" + "".join(f"c{i}: q{i - 1} => q{i}\n" for i in range(1, 40_000))
    slow = _with_situations(tmp_path / "slow", chain)
    events: list[TheoryEvent] = []
    lib = Library(slow, on_event=events.append, period_ms=0.001)
    with caplog.at_level("WARNING", logger="kbs.reasoner.library"):
        (out,) = lib.load_all()
    e = lib.get("pour")
    assert out.ok and e.status == "ok" and e.rules > 40_000  # still loaded and served
    (warning,) = e.diagnostics
    m = SLOW.match(warning)
    assert m and m.group(1) == str(slow / "pour.dfl") and m.group(3) == "0.001"
    assert float(m.group(2)) > 0.001
    assert out.diagnostics == [warning] and events[-1].kind == "loaded"
    assert events[-1].diagnostics == [warning] and warning in caplog.text
    facts, perform = situation(0)
    assert e.theory.reason(facts).perform == perform
    # at a swap too; and with a period no cycle reaches, no warning
    fast = _with_situations(tmp_path / "fast")
    lib = Library(fast, on_event=events.append, period_ms=0.001)
    lib.load_all()
    (fast / "pour.dfl").write_text((fast / "pour.dfl").read_text() + "\nx1: SourceRole(?s) => x\n")
    out = lib.reload_file(fast / "pour.dfl")
    assert events[-1].kind == "swapped" and SLOW.match(events[-1].diagnostics[0])
    assert out.ok and SLOW.match(lib.get("pour").diagnostics[0])
    lib = Library(fast, on_event=events.append, period_ms=1e9)
    (out,) = lib.load_all()
    assert out.ok and out.diagnostics == [] and lib.get("pour").diagnostics == ()
    assert events[-1].kind == "loaded" and events[-1].diagnostics == []
    # without a situation file beside it a theory is not timed
    (fast / "tests" / "pour.toml").unlink()
    lib = Library(fast, period_ms=0.001)
    (out,) = lib.load_all()
    assert out.ok and out.diagnostics == []


def test_a_remote_source_that_is_not_utf8_never_reaches_the_library(tmp_path: Path) -> None:
    """O6, remote side: the wire's strings are strict UTF-8, so such a swap is a protocol error."""
    from protocol import ErrorReply, SwapRequest
    from reasoner.service_handlers import Handlers

    folder = copy_theories(tmp_path, ("pour",))
    lib, events = _library(folder)
    lib.load_all()
    v0 = lib.get("pour").version
    head = SwapRequest(source="").encode()[:-1]  # drop the empty string, the last field
    bad = head + b"\xa4P_\xff\n"  # a 4-byte msgpack str whose bytes are not UTF-8
    reply = Handlers(lib).swap("pour", bad)
    assert isinstance(reply, ErrorReply) and reply.code == "not_msgpack"
    assert "utf-8" in reply.message and lib.get("pour").version == v0 and len(events) == 1
