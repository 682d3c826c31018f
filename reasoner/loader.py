"""Loading a theory: files (and their ``@include``s) or a text, parsed and checked into a Theory.

The two entry points of the reasoner's API (``from reasoner import load_theory``); both raise
``TheoryError`` listing every error, and time the parse and check into ``Theory.parse_ms``.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from pathlib import Path

from .syntax import Diagnostic, parse_sources
from .theory import Theory, gc_paused

#: Why a theory that cannot conclude a motion primitive is not served (issue 19, O5: an emptied
#: pour.dfl swapped in a 0-rule theory and the pour ended "done (success)" with nothing poured).
NO_PRIMITIVE = (
    "no rule concludes a motion primitive (P_...): a served theory must be able to decide motion"
)


def serving_problems(theory: Theory, severity: str = "error") -> list[Diagnostic]:
    """What keeps ``theory`` from being served: no rule that can conclude a ``P_`` literal.

    At ``file:1:1`` of its main file. The library refuses such a theory at load and swap;
    ``kbs reason`` warns (``--strict``: an error), since a fragment may be reasoned on alone.
    """
    if theory.primitive_rules():
        return []
    main = theory.files[0] if theory.files else "<theory>"
    return [Diagnostic(main, 1, 1, NO_PRIMITIVE, severity)]


def load_theory(paths: Iterable[str | Path] | str | Path, strict: bool = False) -> Theory:
    """Read theory files (and their @includes); TheoryError listing every error.

    ``paths``: the files, or one file (a string is a path, not a list of one-letter names).
    """
    if isinstance(paths, str | Path):
        paths = [paths]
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
