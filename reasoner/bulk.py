"""The compiled bulk path of ``kbs reason FILES --json``: no Python object per rule.

``kbs_native`` (``native/src/bulk.rs``) reads the files' bytes, scans each line with the
fast-path grammar of ``reasoner/syntax.py``, interns the literals in ``Theory``'s order, runs the
compiled inference and writes the JSON object of ``Result.to_json`` as ``Result.write_json``
writes it. It answers only what it is sure of: whenever the Python path could read the files
otherwise (a template, an ``@include``, any line the fast grammar rejects, a byte that is not
printable ASCII, a duplicate label, a superiority naming an unknown label or on a cycle, a file
given twice), :func:`load` returns the reason instead and the caller runs the Python path, which
has the diagnostics and warnings. ``tests/reasoner/test_bulk.py`` compares the two.
"""

from __future__ import annotations

import io
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from . import native
from .engine import Options
from .syntax import DEFEASIBLE, STRICT


@dataclass
class BulkTheory:
    """Theory files read by the compiled bulk path: reason on them once, then write the JSON."""

    core: Any  # kbs_native.BulkTheory
    files: list[str]

    @property
    def rule_count(self) -> int:
        """Rules as written (``Theory.rule_count``)."""
        return int(self.core.rule_count)

    @property
    def primitive_rules(self) -> int:
        """Rules that can conclude a motion primitive (``Theory.primitive_rules()``)."""
        return int(self.core.primitive_rules)

    def reason(self, facts: Sequence[str], options: Options) -> str | None:
        """Tag every literal with these facts (canonical texts) added as ``Theory.reason`` adds
        them; None when done, else why this path cannot (the Python path then runs)."""
        try:
            self.core.reason(
                list(dict.fromkeys(facts)),  # distinct, in order, as Theory.reason keeps them
                options.ambiguity == "propagating",
                options.team_defeat,
                options.well_founded,
                STRICT if options.fact_kind == "strict" else DEFEASIBLE,
            )
        except ValueError as err:
            return str(err)
        return None

    def counts(self) -> tuple[int, int, int, int]:
        """(ground rules, literals, +d literals, -d literals) after :meth:`reason`."""
        rules, literals, plus_d, minus_d = self.core.counts()
        return int(rules), int(literals), int(plus_d), int(minus_d)

    def timings(self) -> dict[str, float]:
        """``parse_ms``, ``ground_ms``, ``infer_ms`` as ``Result.timings`` has them."""
        c = self.core
        return {"parse_ms": c.parse_ms, "ground_ms": c.ground_ms, "infer_ms": c.infer_ms}

    def write_json(self, fh: IO[str] | IO[bytes]) -> None:
        """Write the ``kbs reason --json`` line to ``fh``: straight to its file descriptor when it
        has one (the text of a million-literal result never held in Python), else as text."""
        try:
            fd = fh.fileno()
        except (AttributeError, OSError, ValueError):
            fd = None
        if fd is not None:
            fh.flush()
            self.core.write_json(fd)
            return
        data: bytes = self.core.write_json(None)
        if isinstance(fh, io.TextIOBase):
            fh.write(data.decode("ascii"))
        else:
            fh.write(data)  # type: ignore[arg-type]


def usable(options: Options) -> bool:
    """Whether the bulk path may run for these options: the native engine chosen and built."""
    return native.chosen(options) == "native" and hasattr(native.module(), "bulk_load")


def load(paths: Sequence[str | os.PathLike[str]]) -> BulkTheory | str:
    """The files read by the bulk path, or why not (then the Python path reads them)."""
    core = native.module()
    if core is None:
        return "the compiled core is not built here"
    names = [str(p) for p in paths]
    try:
        if len({Path(p).resolve() for p in names}) < len(names):
            return "a file is given twice (the Python path reads it once)"
    except (OSError, RuntimeError) as err:
        return f"a path does not resolve: {err}"
    theory, why = core.bulk_load(names)
    if theory is None:
        return str(why)
    return BulkTheory(theory, names)


def reason_json(
    paths: Sequence[str | os.PathLike[str]],
    options: Options,
    facts: Sequence[str] = (),
    fh: IO[str] | None = None,
) -> BulkTheory | str:
    """Load, reason and write the ``--json`` line to ``fh`` (stdout) in one call; the theory
    (for its counts) or why the bulk path declined, before anything was written."""
    theory = load(paths)
    if isinstance(theory, str):
        return theory
    why = theory.reason(facts, options)
    if why is not None:
        return why
    theory.write_json(fh if fh is not None else sys.stdout)
    return theory
