"""Where processed files live (``$KBS_CACHE/robots`` or ``~/.cache/kbs/robots``) and how they
are reused: a file is named by a key of everything its content depends on, a valid existing file
is read and never rewritten, and a new one is written atomically (temp file + ``os.replace``) so
the sim and the controller, which start together, never read a half-written file.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


def cache_dir() -> Path:
    """Directory of processed URDFs: ``$KBS_CACHE/robots`` or ``~/.cache/kbs/robots``."""
    root = os.environ.get("KBS_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "kbs"
    return base / "robots"


def fallback_dir() -> Path:
    """Where files go when :func:`cache_dir` cannot be written (a read-only home in containers)."""
    return Path(tempfile.gettempdir()) / "kbs" / "robots"


def cache_key(*parts: str) -> str:
    """A short hex digest of ``parts`` (each part is separated, so ("ab", "c") != ("a", "bc"))."""
    h = hashlib.sha256()
    for part in parts:
        data = part.encode()
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()[:16]


def cached(filename: str, build: Callable[[], str], load: Callable[[Path, str], T]) -> T:
    """``load(path, text)`` of the cached file ``filename``, built with ``build()`` if needed.

    An existing file that ``load`` accepts is used as it is (not rewritten, not even touched); a
    missing one, or one ``load`` rejects with ValueError, is rebuilt. Falls back to
    :func:`fallback_dir` when the cache directory cannot be written.
    """
    text: str | None = None
    error: OSError | None = None
    for folder in (cache_dir(), fallback_dir()):
        path = folder / filename
        existing = _read(path)
        if existing is not None:
            try:
                return load(path, existing)
            except ValueError:
                pass  # damaged or foreign: rebuild it below
        if text is None:
            text = build()
        try:
            write_atomic(path, text)
        except OSError as exc:
            error = exc
            continue
        return load(path, text)
    assert error is not None
    raise error


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temp file in the same folder and ``os.replace``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; the file is as readable as write_text's
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _read(path: Path) -> str | None:
    """The file's text, or None when it is missing or unreadable."""
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
