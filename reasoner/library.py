"""The theory library of the reasoner service: every ``*.dfl`` of a folder, kept hot.

Each theory is named after its file's stem (``theories/pour.dfl`` -> ``pour``) and parsed once.
Its **version** is a content hash over every file it read, includes resolved, so an edit of an
included file gives every theory that includes it a new version. A theory's **status** is ``ok``
or ``error``: ``error`` means the LAST attempt to load it failed; the text of its first diagnostic
(``file:line:col: message``) is kept, and the previous good version, if there was one, keeps
serving ("a failed parse changes nothing").

Hot swap: a new theory is parsed and checked by the caller's thread (the file watcher or a swap
request, never an inference), then published by replacing one immutable :class:`Entry` in a
dict. An inference takes the entry once at its start and reasons with that theory to its end, so a
swap always lands between two inferences and every decision names the version that made it.
The reasoner's API does not promise that one ``Theory`` may reason on two threads at once, so
inferences on one entry are serialised by the entry's lock (under the GIL this costs nothing);
different theories reason concurrently.

Every change is reported to the ``on_event`` callback as a :class:`protocol.TheoryEvent`
(``loaded``, ``swapped``, ``rejected``, ``unloaded``) and in the log.
"""

from __future__ import annotations

import hashlib
import logging
import re
import statistics
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from protocol import TheoryEvent, TheoryInfo
from protocol.keys import BadName, check_name
from reasoner.syntax import TheoryError, check_text, decode_utf8

log = logging.getLogger("kbs.reasoner.library")

#: Length of the hexadecimal version string (a prefix of a SHA-256).
VERSION_CHARS = 12
#: Largest theory file read from disk (bytes), so a stray huge file cannot eat the memory.
MAX_FILE = 8 * 1024 * 1024
#: The period of the control loop's reasoner (ms, 10 Hz): a theory slower than this on its own
#: situations loads with a warning (``kbs reasoner --period-ms``).
PERIOD_MS = 100.0
#: Timed runs of each situation; their median CPU time is the situation's cycle time.
CYCLE_REPS = 3
#: An ``@include "path"`` line (the path is group 2).
_INCLUDE = re.compile(r'^(\s*@include\s+)"([^"]*)"')


@dataclass(frozen=True)
class Entry:
    """One named theory as served now: an immutable snapshot, replaced whole on a swap."""

    name: str
    theory: Any | None  # reasoner.Theory of the serving version, None when nothing loads
    version: str | None
    status: str  # "ok" or "error" (the last load attempt failed)
    error: str | None  # first diagnostic of the last failed attempt, ``file:line:col: msg``
    diagnostics: tuple[str, ...] = ()
    rules: int = 0
    loaded_at: float | None = None
    files: tuple[str, ...] = ()
    source: str | None = None  # text of the main file of the serving version
    stamps: tuple[tuple[str, int, int], ...] = ()  # (file, mtime_ns, size) when last read
    origin: str = "file"  # "file" (from DIR) or "remote" (a swap request)
    lock: threading.Lock = field(default_factory=threading.Lock, compare=False, repr=False)

    def info(self, with_source: bool = False) -> TheoryInfo:
        """The wire description of this entry (``TheoryInfo``), optionally with its source."""
        return TheoryInfo(
            name=self.name,
            version=self.version,
            status=self.status,
            error=self.error,
            rules=self.rules,
            loaded_at=self.loaded_at,
            files=list(self.files),
            source=self.source if with_source else None,
        )


@dataclass
class Outcome:
    """What a load or swap attempt did: ``ok`` with the serving version, or its diagnostics."""

    name: str
    ok: bool
    version: str | None
    diagnostics: list[str] = field(default_factory=list)


def content_version(parts: Iterable[tuple[str, bytes]]) -> str:
    """Hash of (file name, content) pairs: the version of a theory over all the files it read."""
    h = hashlib.sha256()
    for name, data in parts:
        h.update(name.encode("utf-8", "surrogateescape") + b"\0")
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()[:VERSION_CHARS]


def _read_bytes(path: Path) -> bytes:
    """File content for hashing; an unreadable file hashes as empty (its parse reported it)."""
    try:
        return path.read_bytes()
    except OSError:
        return b""


class Library:
    """The named theories of one folder, with atomic hot swap and change events."""

    def __init__(
        self,
        folder: str | Path,
        on_event: Callable[[TheoryEvent], None] | None = None,
        strict: bool = False,
        period_ms: float = PERIOD_MS,
    ) -> None:
        self.folder = Path(folder)
        self.strict = strict
        self.period_ms = period_ms
        self.on_event = on_event or (lambda ev: None)
        self._entries: dict[str, Entry] = {}
        self._write = threading.Lock()  # serialises loads and swaps (never held by inferences)

    # -- reading -------------------------------------------------------------------------------

    def get(self, name: str) -> Entry | None:
        """The entry serving ``name`` now (one dict read: safe from any thread)."""
        return self._entries.get(name)

    def entries(self) -> list[Entry]:
        """Every entry, sorted by name."""
        return [self._entries[k] for k in sorted(self._entries)]

    def names(self) -> list[str]:
        """The names served (ok or in error)."""
        return sorted(self._entries)

    def path_of(self, name: str) -> Path:
        """The file in the folder that holds theory ``name``."""
        return self.folder / f"{name}.dfl"

    # -- loading -------------------------------------------------------------------------------

    def load_all(self) -> list[Outcome]:
        """Load every ``*.dfl`` of the folder (start-up); a broken file does not stop the rest."""
        outcomes = []
        for path in sorted(self.folder.glob("*.dfl")):
            outcomes.append(self.reload_file(path))
        return outcomes

    def reload_file(self, path: str | Path, recheck: bool = False) -> Outcome:
        """Parse and check the theory file ``path``, then swap it in if it parses.

        A file whose stem is not a valid theory name is skipped with a log line. A missing file
        unloads its theory (see :meth:`unload_if_gone`). ``recheck`` (a theory re-read because
        another file changed) reports a rejection only when its errors changed.
        """
        path = Path(path)
        name = path.stem
        try:
            check_name(name, "theory name")
        except BadName as exc:
            log.warning("skipped %s: %s", path, exc)
            return Outcome(name, False, None, [f"{path}:1:1: {exc}"])
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            return self.unload_if_gone(path)
        except OSError as exc:
            diags = [f"{path}:1:1: cannot read: {exc.strerror or exc}"]
            return self._reject(name, diags, "file", recheck)
        if len(raw) > MAX_FILE:
            return self._reject(name, [f"{path}:1:1: file above {MAX_FILE} bytes"], "file", recheck)
        try:
            text = decode_utf8(raw, str(path))
        except TheoryError as err:
            return self._reject(name, [str(d) for d in err.diagnostics], "file", recheck)
        return self._install(name, text, str(path), "file", recheck)

    def swap_source(self, name: str, source: str) -> Outcome:
        """Parse ``source`` as the new text of theory ``name`` (a remote swap) and swap it in.

        Includes resolve from the folder. The text is not written to the folder: the file's next
        change (or a restart) serves the file again. A new name adds a theory.
        """
        check_name(name, "theory name")
        filename = str(self.path_of(name))
        try:
            check_text(source, filename)
        except TheoryError as err:
            return self._reject(name, [str(d) for d in err.diagnostics], "remote")
        outside = self._outside_includes(source, filename)
        if outside:
            return self._reject(name, outside, "remote")
        return self._install(name, source, filename, "remote")

    def _outside_includes(self, source: str, filename: str) -> list[str]:
        """Diagnostics for ``@include`` lines of a remote text that leave the folder.

        A text from the bus may only include files of the theory folder: otherwise a peer could
        make the reasoner read (and quote in its diagnostics) any file of its host.
        """
        root = self.folder.resolve()
        out = []
        for lineno, line in enumerate(source.splitlines(), 1):
            m = _INCLUDE.match(line)
            if m is None:
                continue
            target = (self.folder / m.group(2)).resolve()
            if not target.is_relative_to(root):
                out.append(
                    f"{filename}:{lineno}:{m.start(2)}: a remote source may only include files "
                    f"of the theory folder, not {m.group(2)!r}"
                )
        return out

    def unload_if_gone(self, path: str | Path) -> Outcome:
        """Unload the theory of ``path`` if the file is really gone (not rewritten meanwhile)."""
        path = Path(path)
        name = path.stem
        with self._write:
            if path.exists():  # an editor's delete-and-recreate: the change event reloads it
                cur = self._entries.get(name)
                return Outcome(name, cur is not None and cur.status == "ok", cur and cur.version)
            cur = self._entries.get(name)
            if cur is None or cur.origin != "file":
                return Outcome(name, False, None)
            del self._entries[name]
        log.info("unloaded %s (version %s): %s was deleted", name, cur.version, path)
        self._emit(name, "unloaded", None, cur.version, [])
        return Outcome(name, False, None)

    def stale(self) -> tuple[list[Path], list[Path]]:
        """Files changed since they were read: (theory files to reload, files gone to unload).

        For the catch-up after the watcher is armed: a change between the first load and the
        moment inotify watches the folder would otherwise go unnoticed.
        """
        reload, gone = [], []
        on_disk = {p.stem: p for p in self.folder.glob("*.dfl")}
        for e in self.entries():
            if e.origin != "file":
                continue
            if e.name not in on_disk:
                gone.append(self.path_of(e.name))
            elif any(_stamp(Path(f)) != (m, n) for f, m, n in e.stamps):
                reload.append(self.path_of(e.name))
        reload += [p for name, p in sorted(on_disk.items()) if self.get(name) is None]
        return reload, gone

    def dependents(self, path: str | Path) -> list[str]:
        """Theories that read ``path`` (as main file or include), or are in error (re-check all)."""
        target = _norm(path)
        out = []
        for e in list(self._entries.values()):
            if e.status != "ok" or any(_norm(f) == target for f in e.files):
                if e.origin == "file":
                    out.append(e.name)
        return out

    # -- internals -----------------------------------------------------------------------------

    def _parse(self, text: str, filename: str) -> Any:
        """Parse a theory text whose includes resolve next to ``filename``."""
        from reasoner import parse_theory_text

        return parse_theory_text(
            text, filename=filename, base_dir=Path(filename).parent, strict=self.strict
        )

    def _install(
        self, name: str, text: str, filename: str, origin: str, recheck: bool = False
    ) -> Outcome:
        """Parse and check off the hot path; on success replace the entry in one assignment."""
        from reasoner import TheoryError

        t0 = time.perf_counter()
        try:
            theory = self._parse(text, filename)
        except TheoryError as err:
            return self._reject(name, [str(d) for d in err.diagnostics], origin, recheck)
        except RecursionError:
            diags = [f"{filename}:1:1: theory nested too deeply"]
            return self._reject(name, diags, origin, recheck)
        from reasoner.loader import serving_problems

        refused = serving_problems(theory)
        if refused:
            return self._reject(name, [str(d) for d in refused], origin, recheck)
        files = tuple(theory.files)
        stamps = tuple((f, *_stamp(Path(f))) for f in (files if origin == "file" else files[1:]))
        parts = [(Path(files[0]).name, text.encode("utf-8"))]
        parts += [(Path(f).name, _read_bytes(Path(f))) for f in files[1:]]
        version = content_version(parts)
        parse_ms = (time.perf_counter() - t0) * 1e3
        cur = self._entries.get(name)
        if cur is not None and cur.version == version and cur.status == "ok":
            return Outcome(name, True, version)  # a re-check of the same text: nothing to do
        for w in theory.warnings:
            log.warning("%s: %s", name, w.format())
        slow = self._cycle_warning(name, theory, filename)
        if slow:
            log.warning("%s", slow)
        if cur is not None and cur.theory is not None:
            theory.prepare_like(cur.theory)  # the first cycle after the swap is not the slow one
        with self._write:
            cur = self._entries.get(name)
            if cur is not None and cur.version == version and cur.status == "ok":
                return Outcome(name, True, version)
            self._entries[name] = Entry(
                name=name,
                theory=theory,
                version=version,
                status="ok",
                error=None,
                diagnostics=(slow,) if slow else (),
                rules=theory.rule_count,
                loaded_at=time.time(),
                files=files,
                source=text,
                stamps=stamps,
                origin=origin,
            )
        kind = "loaded" if cur is None or cur.version is None else "swapped"
        previous = cur.version if cur is not None else None
        log.info(
            "%s %s version %s (%d rules, %.1f ms to parse and check%s)",
            kind,
            name,
            version,
            theory.rule_count,
            parse_ms,
            f", was {previous}" if previous else "",
        )
        self._emit(name, kind, version, previous, [slow] if slow else [])
        return Outcome(name, True, version, [slow] if slow else [])

    def _cycle_warning(self, name: str, theory: Any, filename: str) -> str | None:
        """A warning when ``theory`` is slower than the period on its situation file, else None.

        The situation file is ``tests/NAME.toml`` beside the theory (a missing one: no timing).
        Each situation is reasoned on ``CYCLE_REPS`` times with the control loop's options; its
        cycle time is the median CPU time of this thread (other threads' work does not count).
        The first situation over the period stops the timing: the figure is that situation's.
        """
        from reasoner import TheoryError
        from reasoner.situations import SituationFileError, situation_facts

        suite = Path(filename).parent / "tests" / f"{name}.toml"
        if not suite.is_file():
            return None
        try:
            situations = situation_facts(suite)
        except SituationFileError as exc:
            log.warning("%s: situations not timed: %s", name, exc)
            return None
        worst = 0.0
        for _, facts in situations:
            times = []
            for _ in range(CYCLE_REPS):
                c0 = time.thread_time()
                try:
                    theory.reason(facts)
                except (TheoryError, RecursionError):
                    break  # facts this theory cannot take: its situation tests report them
                times.append(time.thread_time() - c0)
            if times:
                worst = max(worst, statistics.median(times) * 1e3)
            if worst > self.period_ms:
                break
        if worst <= self.period_ms:
            return None
        figure = f"{worst:.0f}" if worst >= 10 else f"{worst:.2g}"
        return (
            f"{filename}:1:1: warning: theory {name}: {figure} ms a cycle on its situations, "
            f"slower than the {self.period_ms:g} ms period"
        )

    def _reject(
        self, name: str, diagnostics: list[str], origin: str, recheck: bool = False
    ) -> Outcome:
        """Record a failed attempt: status ``error``, the serving version (if any) unchanged."""
        diagnostics = diagnostics or [f"{name}: theory refused"]
        with self._write:
            cur = self._entries.get(name)
            if recheck and cur is not None and cur.diagnostics == tuple(diagnostics):
                return Outcome(name, False, cur.version, diagnostics)  # nothing new to report
            if cur is None and origin == "remote":
                entry = None  # a refused new name from the bus leaves no trace in the list
            elif cur is None:
                entry = Entry(
                    name=name,
                    theory=None,
                    version=None,
                    status="error",
                    error=diagnostics[0],
                    diagnostics=tuple(diagnostics),
                    files=(str(self.path_of(name)),),
                    origin=origin,
                    stamps=((str(self.path_of(name)), *_stamp(self.path_of(name))),),
                )
            else:
                # same theory object, so the same lock (replace() copies it)
                entry = replace(
                    cur,
                    status="error",
                    error=diagnostics[0],
                    diagnostics=tuple(diagnostics),
                    stamps=tuple((f, *_stamp(Path(f))) for f, _, _ in cur.stamps),
                )
            if entry is not None:
                self._entries[name] = entry
        version = cur.version if cur is not None else None
        log.error(
            "rejected %s (%d error(s), %s): %s",
            name,
            len(diagnostics),
            f"still serving {version}" if version else "nothing served",
            "; ".join(diagnostics[:5]),
        )
        self._emit(name, "rejected", version, version, diagnostics)
        return Outcome(name, False, version, diagnostics)

    def _emit(
        self, name: str, kind: str, version: str | None, previous: str | None, diags: list[str]
    ) -> None:
        """Hand one event to the callback; a failing callback is logged, never raised."""
        ev = TheoryEvent(
            name=name,
            kind=kind,
            version=version,
            previous=previous,
            diagnostics=list(diags[:50]),
            wall_time=time.time(),
        )
        try:
            self.on_event(ev)
        except Exception:  # the library must keep working whatever the listener does
            log.exception("theory event listener failed")


def _stamp(path: Path) -> tuple[int, int]:
    """(mtime_ns, size) of a file, (-1, -1) when it cannot be read."""
    try:
        st = path.stat()
    except OSError:
        return (-1, -1)
    return (st.st_mtime_ns, st.st_size)


def _norm(path: str | Path) -> str:
    """A path in a form two spellings of one file agree on (absolute, normalised)."""
    try:
        return str(Path(path).resolve())
    except OSError:
        return str(Path(path).absolute())
