"""Loading a theory: files (and their ``@include``s) or a text, parsed and checked into a Theory.

The two entry points of the reasoner's API (``from reasoner import load_theory``); both raise
``TheoryError`` listing every error, and time the parse and check into ``Theory.parse_ms``.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from pathlib import Path

from .syntax import parse_sources
from .theory import Theory, gc_paused


def load_theory(paths: Iterable[str | Path], strict: bool = False) -> Theory:
    """Read theory files (and their @includes); TheoryError listing every error."""
    with gc_paused():
        t0 = time.perf_counter()
        parsed = parse_sources([(str(p), None, None) for p in paths])
        t1 = time.perf_counter()
        return Theory(parsed, strict=strict, parse_ms=(t1 - t0) * 1e3)


def parse_theory_text(
    source: str,
    filename: str = "<theory>",
    base_dir: Path | str | None = None,
    strict: bool = False,
) -> Theory:
    """Parse a theory given as text; ``@include`` paths resolve from ``base_dir``."""
    with gc_paused():
        t0 = time.perf_counter()
        parsed = parse_sources(
            [(filename, source, Path(base_dir) if base_dir is not None else None)]
        )
        t1 = time.perf_counter()
        return Theory(parsed, strict=strict, parse_ms=(t1 - t0) * 1e3)
