"""Situation tests for theories: a situation's facts in, the expected decision out.

A theory author writes, beside a theory, a TOML file of named situations (snapshots of a task):
the facts SEMINT would send in that situation and the primitives and queries the theory must
conclude. The same files run under pytest (``tests/theories/test_theories.py``) and from the command
line (``kbs test-theory``). The format (all paths relative to the TOML file)::

    theory = "../pour.dfl"            # or a list of files, loaded together
    [options]                          # reasoner Options for every situation (default: the
    ambiguity = "propagating"          # control loop's: propagating, team defeat, well-founded)
    [defaults]
    facts = ["Container(cup)", ...]    # static facts prepended to every situation

    [[situation]]
    name = "pouring slowly"
    doc = "why this situation matters (shown on failure)"
    like = "another situation"         # optional: start from that one's facts
    facts = ["poursTo(cup,bowl)", ...] # with `like`: added, each replacing its complement
    drop = ["slowFlowFrom(cup,bowl)"]  # with `like`: removed
    perform = ["increaseTilting(cup)"] # the exact set of primitives (+d P_ literals)
    query = ["poursTo(cup,bowl)"]      # queries (+d Q_ literals) that must be concluded
    query_match = "subset"             # or "exact": no other query may be concluded
    provable = ["canPourTo(cup,bowl)"] # any literal that must be +d
    unprovable = ["canPourTo(cup,bowl)"]   # any literal that must not be +d
    options = {ambiguity = "blocking"} # optional per-situation override

`perform` is always compared as an exact set: a primitive too many moves the robot as surely as
one too few. `query` defaults to a subset check because queries only steer what SEMINT computes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from reasoner.situations import (  # the reading half lives in the reasoner (it times theories)
    Situation,
    SituationFileError,
    Suite,
    load_suite,
)


@dataclass
class SituationResult:
    """What a situation concluded against what it expected; ``passed`` when nothing differs."""

    suite: Suite
    situation: Situation
    perform: frozenset[str] = frozenset()
    query: frozenset[str] = frozenset()
    failed_provable: list[str] = field(default_factory=list)
    failed_unprovable: list[str] = field(default_factory=list)
    error: str | None = None

    @property
    def perform_missing(self) -> set[str]:
        return set(self.situation.perform - self.perform)

    @property
    def perform_extra(self) -> set[str]:
        return set(self.perform - self.situation.perform)

    @property
    def query_missing(self) -> set[str]:
        return set(self.situation.query - self.query)

    @property
    def query_extra(self) -> set[str]:
        return set(self.query - self.situation.query) if self.situation.query_exact else set()

    @property
    def passed(self) -> bool:
        return self.error is None and not (
            self.perform_missing
            or self.perform_extra
            or self.query_missing
            or self.query_extra
            or self.failed_provable
            or self.failed_unprovable
        )

    @property
    def test_id(self) -> str:
        return f"{self.suite.path.name}::{self.situation.name}"

    def diff(self) -> str:
        """A readable account of every difference (empty when the situation passed)."""
        if self.error:
            return f"  error: {self.error}"
        lines: list[str] = []

        def block(what: str, expected: frozenset[str], got: frozenset[str], missing, extra):
            if not (missing or extra):
                return
            lines.append(f"  {what}: expected {_fmt(expected)}")
            lines.append(f"  {' ' * len(what)}  got      {_fmt(got)}")
            for lit in sorted(missing):
                lines.append(f"  {' ' * len(what)}  - missing {lit}")
            for lit in sorted(extra):
                lines.append(f"  {' ' * len(what)}  + extra   {lit}")

        s = self.situation
        block("perform", s.perform, self.perform, self.perform_missing, self.perform_extra)
        qwhat = "query (exact)" if s.query_exact else "query (subset)"
        block(qwhat, s.query, self.query, self.query_missing, self.query_extra)
        for lit in self.failed_provable:
            lines.append(f"  provable: {lit} is not +d")
        for lit in self.failed_unprovable:
            lines.append(f"  unprovable: {lit} is +d")
        return "\n".join(lines)


def _fmt(lits: frozenset[str] | set[str]) -> str:
    return "{" + ", ".join(sorted(lits)) + "}"


def suites_for_theory(theory: str | Path, search_dirs: list[Path] | None = None) -> list[Path]:
    """The situation files whose ``theory`` list names this theory file.

    Looked for in ``tests/`` beside the theory (the project's layout) and in ``search_dirs``.
    """
    theory = Path(theory).resolve()
    dirs = [theory.parent / "tests", *(search_dirs or [])]
    found: list[Path] = []
    for d in dirs:
        for candidate in sorted(d.glob("*.toml")) if d.is_dir() else []:
            try:
                suite = load_suite(candidate)
            except SituationFileError:
                # Reported when that file itself is run; a broken neighbour must not hide it.
                if candidate.stem == theory.stem:
                    found.append(candidate)
                continue
            if theory in suite.theory and candidate not in found:
                found.append(candidate)
    return found


# ---------------------------------------------------------------------------------------------
# Running


class TheoryCache:
    """Loads each distinct list of theory files once (the theory object is reused per situation)."""

    def __init__(self) -> None:
        self._theories: dict[tuple[Path, ...], Any] = {}

    def get(self, paths: tuple[Path, ...]) -> Any:
        if paths not in self._theories:
            from reasoner import load_theory

            self._theories[paths] = load_theory([str(p) for p in paths])
        return self._theories[paths]


def run_situation(suite: Suite, situation: Situation, cache: TheoryCache) -> SituationResult:
    """Reason on one situation and compare; load and reasoning errors become a failed result."""
    from reasoner import Options, TheoryError

    result = SituationResult(suite, situation)
    try:
        theory = cache.get(suite.theory)
    except TheoryError as exc:
        result.error = "theory refused:\n    " + "\n    ".join(str(d) for d in exc.diagnostics)
        return result
    except OSError as exc:
        result.error = f"cannot load theory: {exc}"
        return result
    try:
        options = Options(**situation.options)
    except (TypeError, ValueError) as exc:
        result.error = f"bad options {situation.options}: {exc}"
        return result
    try:
        res = theory.reason(list(situation.facts), options=options)
    except TheoryError as exc:
        result.error = f"facts refused: {exc}"
        return result
    result.perform = frozenset(res.perform)
    result.query = frozenset(res.query)
    result.failed_provable = [lit for lit in situation.provable if "+d" not in res.tags(lit)]
    result.failed_unprovable = [lit for lit in situation.unprovable if "+d" in res.tags(lit)]
    return result


def run_suite(suite: Suite, cache: TheoryCache | None = None) -> list[SituationResult]:
    """Run every situation of a suite, in file order."""
    cache = cache or TheoryCache()
    return [run_situation(suite, s, cache) for s in suite.situations]


def explain_differences(result: SituationResult, cache: TheoryCache) -> str:
    """The reasoner's own explanation of each primitive or query that differs, as text."""
    from reasoner import Options

    theory = cache.get(result.suite.theory)
    res = theory.reason(list(result.situation.facts), options=Options(**result.situation.options))
    out: list[str] = []
    for prefix, lits in (
        ("P_", result.perform_missing | result.perform_extra),
        ("Q_", result.query_missing | result.query_extra),
    ):
        for lit in sorted(lits):
            target = prefix + lit
            try:
                out.append(f"  why {target} is {sorted(res.tags(target))}:")
                out.extend("    " + ln for ln in res.explain(target).to_text().splitlines())
            except Exception as exc:  # an explanation failure must not hide the test result
                out.append(f"    (no explanation: {exc})")
    return "\n".join(out)
