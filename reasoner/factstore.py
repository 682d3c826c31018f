"""The facts of the last cycle, kept by predicate and indexed, updated by what changed.

Between two 10 Hz cycles of a cluttered scene a few facts of thousands change. Goal-directed
grounding (``reasoner/demand.py``) looks facts up by predicate and bound arguments; this store
keeps those tables from cycle to cycle and applies only the difference of the two fact lists
(two set differences in C), so the per-cycle cost in Python follows the change, not the scene.
Changes are applied in text order and lookups return insertion-ordered dict views, so what a
cycle loads, and in which order, does not depend on string hashing.

With the compiled core (``kbs_native.FactIntake``, ``native/src/intake.rs``) the difference is
found, and the new texts parsed, in Rust: at 40,000 facts a cycle the Python set difference and
the young set it leaves for the cyclic collector cost more than everything else in the cycle.
Both ways apply the same changes in the same order; ``update(native=False)`` is the reference.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable
from typing import Any

#: (canonical text, (predicate number or None, arguments)) of a fact, as ``Theory._fact`` gives
Entry = tuple[str, tuple[int | None, tuple]]


class FactStore:
    """Facts by predicate number, with indexes on argument positions, kept across cycles."""

    def __init__(
        self,
        parse: Callable[[Hashable], Entry],
        pids: dict[tuple[str, int], int] | None = None,
        intake: Any = None,
    ):
        """``parse``: a fact as given (text or Literal) -> its entry (cached by the caller).

        ``intake``: a ``kbs_native.FactIntake`` for ``update(native=True)``, with ``pids`` (the
        grounder's predicate numbers by signed name and arity) to number the facts it parses.
        """
        self._parse = parse
        self._pids = pids if pids is not None else {}
        self._intake = intake
        #: the facts of the last update when the Python path made it, None when the intake holds
        #: them (each way takes the other's state over when it runs after it)
        self._given: set[Hashable] | None = set()
        self._entry: dict[Hashable, Entry] = {}
        #: canonical text -> how many of the given facts read as it
        self._texts: dict[str, int] = {}
        #: predicate number -> its facts' arguments (a dict used as an ordered set)
        self.by_pid: dict[int, dict[tuple, None]] = {}
        #: (predicate number, positions) -> arguments at those positions -> the facts' arguments
        self._index: dict[tuple[int, tuple[int, ...]], dict[tuple, dict[tuple, None]]] = {}
        #: predicate number -> (positions, index) of each index kept for it
        self._index_of: dict[int, list[tuple[tuple[int, ...], dict]]] = {}
        #: canonical texts of the facts no rule mentions (no predicate number)
        self.loose: dict[str, None] = {}
        #: goal prefixes -> the loose facts that are goals, in ``loose``'s order (kept up to date)
        self._loose_goals: dict[tuple[str, ...], dict[str, None]] = {}

    def update(self, facts: Iterable[Hashable], native: bool = False) -> None:
        """Make the store hold exactly ``facts`` (the cycle's list, duplicates allowed).

        ``native``: find the changes with the compiled intake where there is one; a list it
        does not take (not all exact str) goes the Python way.
        """
        intake = self._intake
        if native and intake is not None:
            if self._given is not None and intake.update(list(self._given)) is None:
                intake = None  # the last facts held a Literal: the Python set stays in charge
            if intake is not None:
                if not isinstance(facts, list):
                    facts = list(facts)
                got = intake.update(facts)
                if got is not None:
                    self._given = None
                    self._apply(*got)
                    return
        if self._given is None:
            self._given = set(self._intake.given())
        given = set(facts)
        changed = self._given ^ given
        if changed:
            # in text order, so the tables' order does not depend on string hashing
            changed_in_order = sorted(changed, key=str)
            # every new fact parsed before anything changes: a fact refused (TheoryError)
            # leaves the store as it was, the last cycle's
            new = [(f, self._parse(f)) for f in changed_in_order if f in given]
            self._change([f for f in changed_in_order if f not in given], new)
        self._given = given

    def _apply(self, dropped: list[str], added: list[tuple[str, tuple | None]]) -> None:
        """Apply the intake's changes (each list in text order), as the Python path does."""
        pids = self._pids
        parse = self._parse
        try:
            new = [
                (f, parse(f) if p is None else (p[0], (pids.get((p[1], len(p[2]))), p[2])))
                for f, p in added
            ]  # p None: not the fast grammar, Python parses (and diagnoses) it
        except BaseException:
            # the intake has moved on; the tables have not: the Python set takes over, holding
            # the last cycle's facts again
            gone = {f for f, _ in added}
            self._given = {f for f in self._intake.given() if f not in gone} | set(dropped)
            raise
        self._change(dropped, new)

    def _change(self, dropped: list[Hashable], new: list[tuple[Hashable, Entry]]) -> None:
        """Drop, then take (so a text given in a new spelling is never counted twice)."""
        entry = self._entry
        drop = self._drop
        for f in dropped:
            drop(entry.pop(f))
        take = self._take
        for f, e in new:
            entry[f] = e
            take(e)

    def given(self) -> list[Hashable]:
        """The facts of the last update, as given (distinct)."""
        if self._given is None:
            return self._intake.given()
        return list(self._given)

    def distinct(self) -> int:
        """How many distinct canonical facts the store holds."""
        return len(self._texts)

    def _take(self, e: Entry) -> None:
        text, (pid, args) = e
        n = self._texts.get(text, 0)
        self._texts[text] = n + 1
        if n:
            return
        if pid is None:
            self.loose[text] = None
            for prefixes, goals in self._loose_goals.items():
                if text.lstrip("-").startswith(prefixes):
                    goals[text] = None
            return
        self.by_pid.setdefault(pid, {})[args] = None
        for pos, ix in self._index_of.get(pid, ()):
            ix.setdefault(tuple([args[k] for k in pos]), {})[args] = None

    def _drop(self, e: Entry) -> None:
        text, (pid, args) = e
        n = self._texts[text] - 1
        if n:
            self._texts[text] = n
            return
        del self._texts[text]
        if pid is None:
            del self.loose[text]
            for goals in self._loose_goals.values():
                goals.pop(text, None)
            return
        del self.by_pid[pid][args]
        for pos, ix in self._index_of.get(pid, ()):
            key = tuple([args[k] for k in pos])
            bucket = ix[key]
            del bucket[args]
            if not bucket:
                del ix[key]

    def lookup(self, pid: int, pos: tuple[int, ...], key: tuple) -> Iterable[tuple]:
        """The arguments of the facts of ``pid`` whose values at ``pos`` are ``key``."""
        if not pos:
            return self.by_pid.get(pid, {}).keys()
        ix = self._index.get((pid, pos))
        if ix is None:  # first asked for: made once, then kept up to date by update()
            ix = self._index[(pid, pos)] = {}
            self._index_of.setdefault(pid, []).append((pos, ix))
            for args in self.by_pid.get(pid, ()):
                ix.setdefault(tuple([args[k] for k in pos]), {})[args] = None
        got = ix.get(key)
        return got.keys() if got else ()

    def loose_goals(self, prefixes: tuple[str, ...]) -> list[str]:
        """The facts no rule mentions whose predicate is a goal (they are their own proof)."""
        got = self._loose_goals.get(prefixes)
        if got is None:
            got = {t: None for t in self.loose if t.lstrip("-").startswith(prefixes)}
            self._loose_goals[prefixes] = got
        return list(got)

    def counts(self) -> dict[int, int]:
        """Facts per predicate number (what joins are ordered by)."""
        return {p: len(v) for p, v in self.by_pid.items()}
