"""Watch the theory folder and re-check changed or deleted files, on a background thread.

``watchfiles`` (inotify) reports changes in batches: after the first change it waits ``STEP_MS``
for more, so an editor's several writes arrive together, and the batch is handled here, never
on an inference thread. Writes spread over more than ``STEP_MS`` can be seen half done, and a
half-written file that happens to parse would be swapped in until the rest arrives: write a new
version atomically (to a temporary file in the folder whose name does not end in ``.dfl``,
then rename it over the old one). A changed file re-checks its own theory and every theory that
includes it (and every theory in error, in case the change fixed one of its includes). A deleted
file is checked again after ``SETTLE_S`` (editors that save by delete-and-rename recreate it at
once) and only then unloads its theory.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

from reasoner.library import Library

log = logging.getLogger("kbs.reasoner.watch")

#: watchfiles grouping window (ms) and longest wait before a batch is handed over (ms).
STEP_MS = 10
DEBOUNCE_MS = 200
#: Idle wake-up of the watch loop (ms): the first one tells that inotify is armed.
ARMED_POLL_MS = 100
#: A deleted file must still be missing after this long before its theory unloads (s).
SETTLE_S = 0.05


class FolderWatcher:
    """A daemon thread applying the folder's file changes to a :class:`Library`."""

    def __init__(self, library: Library) -> None:
        self.library = library
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="theory-watch", daemon=True)
        self._armed = threading.Event()

    def start(self, timeout: float = 2.0) -> bool:
        """Start watching; wait until inotify watches the folder, then catch up on changes made
        since the library read its files. False if arming took longer than ``timeout``."""
        self._thread.start()
        armed = self._armed.wait(timeout)
        if not armed:
            log.warning("the folder watcher is slow to start; changes may be seen late")
        self.catch_up()
        return armed

    def catch_up(self) -> None:
        """Reload theories whose files changed, unload those whose file is gone."""
        reload, gone = self.library.stale()
        for path in gone:
            self.library.unload_if_gone(path)
        for path in reload:
            self.library.reload_file(path)

    def stop(self, timeout: float = 0.5) -> None:
        """Ask the thread to stop and wait a little for it (it is a daemon either way)."""
        self._stop.set()
        self._thread.join(timeout)

    def _run(self) -> None:
        """The thread: one batch of changes at a time, until :meth:`stop`."""
        import watchfiles

        logging.getLogger("watchfiles").setLevel(logging.WARNING)
        folder = self.library.folder
        try:
            for changes in watchfiles.watch(
                folder,
                watch_filter=_theory_file,
                debounce=DEBOUNCE_MS,
                step=STEP_MS,
                stop_event=self._stop,
                rust_timeout=ARMED_POLL_MS,
                yield_on_timeout=True,
                raise_interrupt=False,
            ):
                self._armed.set()  # the first (empty) yield comes once inotify watches
                if not changes:
                    continue
                try:
                    self.apply(changes)
                except Exception:  # a bug here must not end the watching
                    log.exception("failed to apply file changes %s", changes)
        except Exception:
            if not self._stop.is_set():
                log.exception("watching %s stopped", folder)

    def apply(self, changes: set[tuple[object, str]]) -> None:
        """Re-check the theories touched by one batch of (change, path) pairs."""
        import watchfiles

        lib = self.library
        folder = lib.folder.resolve()
        deleted: list[Path] = []
        to_load: dict[str, Path] = {}
        rechecks: set[str] = set()
        for change, raw in sorted(changes, key=lambda c: c[1]):
            path = Path(raw)
            top = path.parent.resolve() == folder and path.suffix == ".dfl"
            if change == watchfiles.Change.deleted and not path.exists():
                if top:
                    deleted.append(path)
            elif top:
                to_load[path.stem] = lib.path_of(path.stem)
                rechecks.discard(path.stem)
            for name in lib.dependents(path):
                if name not in to_load:
                    to_load[name] = lib.path_of(name)
                    rechecks.add(name)
        if deleted:
            time.sleep(SETTLE_S)
        for path in deleted:
            if path.exists():
                to_load[path.stem] = lib.path_of(path.stem)
            else:
                to_load.pop(path.stem, None)
                lib.unload_if_gone(lib.path_of(path.stem))
        for name, path in sorted(to_load.items()):
            if path.exists():
                lib.reload_file(path, recheck=name in rechecks)


def _theory_file(change: object, path: str) -> bool:
    """Only ``.dfl`` files are theories or includes; editor temp files are ignored."""
    name = Path(path).name
    return name.endswith(".dfl") and not name.startswith(".")
