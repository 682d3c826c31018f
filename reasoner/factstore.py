"""The facts of the last cycle, kept by predicate and indexed, updated by what changed.

Between two 10 Hz cycles of a cluttered scene a few facts of thousands change. Goal-directed
grounding (``reasoner/demand.py``) looks facts up by predicate and bound arguments; this store
keeps those tables from cycle to cycle and applies only the difference of the two fact lists
(two set differences in C), so the per-cycle cost in Python follows the change, not the scene.
Changes are applied in text order and lookups return insertion-ordered dict views, so what a
cycle loads, and in which order, does not depend on string hashing.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Iterable

#: (canonical text, (predicate number or None, arguments)) of a fact, as ``Theory._fact`` gives
Entry = tuple[str, tuple[int | None, tuple]]


class FactStore:
    """Facts by predicate number, with indexes on argument positions, kept across cycles."""

    def __init__(self, parse: Callable[[Hashable], Entry]):
        """``parse``: a fact as given (text or Literal) -> its entry (cached by the caller)."""
        self._parse = parse
        self._given: set[Hashable] = set()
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
        #: goal prefixes -> the loose facts that are goals (made again when ``loose`` changes)
        self._loose_goals: dict[tuple[str, ...], list[str]] = {}

    def update(self, facts: Iterable[Hashable]) -> None:
        """Make the store hold exactly ``facts`` (the cycle's list, duplicates allowed)."""
        given = set(facts)
        changed = self._given ^ given
        if changed:
            # in text order, so the tables' order does not depend on string hashing; drops first,
            # so a text given in a new spelling is never counted twice
            changed_in_order = sorted(changed, key=str)
            for f in changed_in_order:
                if f not in given:
                    self._drop(self._entry.pop(f))
            for f in changed_in_order:
                if f in given:
                    e = self._parse(f)
                    self._entry[f] = e
                    self._take(e)
        self._given = given

    def given(self) -> list[Hashable]:
        """The facts of the last update, as given (the set is replaced whole, never changed)."""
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
            self._loose_goals.clear()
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
            self._loose_goals.clear()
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
            got = [t for t in self.loose if t.lstrip("-").startswith(prefixes)]
            self._loose_goals[prefixes] = got
        return got

    def counts(self) -> dict[int, int]:
        """Facts per predicate number (what joins are ordered by)."""
        return {p: len(v) for p, v in self.by_pid.items()}
