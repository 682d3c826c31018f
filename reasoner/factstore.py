"""The facts of the last cycle, kept by predicate and indexed, updated by what changed.

Between two 10 Hz cycles of a cluttered scene a few facts of thousands change. Goal-directed
grounding (``reasoner/demand.py``) looks facts up by predicate and bound arguments; this store
keeps those tables from cycle to cycle and applies only the difference of the two fact lists
(two set differences in C), so the per-cycle cost in Python follows the change, not the scene.
Changes are applied in text order and lookups return insertion-ordered dict views, so what a
cycle loads, and in which order, does not depend on string hashing.

With the compiled core the tables themselves live in Rust (``kbs_native.FactStore``,
``native/src/store.rs``): the changes are found, the new texts parsed and the tables updated
there, in the same order, and Python sees only what the grounder looks up. At 58,000 facts a
cycle, ~1,300 of them changed, the Python tables' dict operations and the young objects they
leave for the cyclic collector were most of the cycle. ``update(native=False)`` keeps the
tables in Python, the reference; the two hand their facts over, order kept, when a cycle
switches between them.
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
        compiled: Any = None,
    ):
        """``parse``: a fact as given (text or Literal) -> its entry (cached by the caller).

        ``compiled``: a ``kbs_native.FactStore`` made with the same ``parse`` and ``pids`` (the
        grounder's predicate numbers by signed name and arity), for ``update(native=True)``.
        """
        self._parse = parse
        self._pids = pids if pids is not None else {}
        self._compiled = compiled
        #: the facts of the last update when the Python tables hold them, None when the
        #: compiled store does (each way takes the other's facts over when it runs after it)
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

        ``native``: in the compiled store where there is one; a list it does not take (not all
        exact str) goes the Python way.
        """
        compiled = self._compiled
        if native and compiled is not None:
            if not isinstance(facts, list):
                facts = list(facts)
            if self._given is not None:
                if not all(type(f) is str for f in self._given):
                    compiled = None  # the last facts held a Literal: the Python tables stay
                else:
                    self._to_compiled()
            if compiled is not None and compiled.update(facts):
                return
        if self._given is None:
            self._from_compiled()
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

    def _to_compiled(self) -> None:
        """The Python tables' facts into the compiled store, in their order (then emptied)."""
        at = {t: k for k, t in enumerate(self._texts)}
        entries = sorted(self._entry.items(), key=lambda fe: at[fe[1][0]])
        self._compiled.load(entries, list(self.by_pid))
        for pid, pos in self._index:
            self._compiled.lookup(pid, pos, ("",) * len(pos))  # the same indexes kept
        self._reset()
        self._given = None

    def _from_compiled(self) -> None:
        """The compiled store's facts into the Python tables, in its order."""
        compiled = self._compiled
        specs = compiled.index_specs()
        entries = compiled.entries()
        self._reset()
        self.by_pid = {p: {} for p in compiled.counts()}
        self._change([], [(f, self._parse(f)) for f, _ in entries])
        self._given = {f for f, _ in entries}
        compiled.load([], [])
        for pid, pos in specs:
            self.lookup(pid, tuple(pos), ("",) * len(pos))

    def _reset(self) -> None:
        self._entry = {}
        self._texts = {}
        self.by_pid = {}
        self._index = {}
        self._index_of = {}
        self.loose = {}
        self._loose_goals = {}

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

    def compiled_tables(self) -> Any:
        """The ``kbs_native.FactStore`` when it holds the facts (the last update was native),
        else None (the Python tables hold them)."""
        return self._compiled if self._given is None else None

    def given(self) -> list[Hashable]:
        """The facts of the last update, as given (distinct)."""
        if self._given is None:
            return self._compiled.given()
        return list(self._given)

    def distinct(self) -> int:
        """How many distinct canonical facts the store holds."""
        if self._given is None:
            return self._compiled.distinct()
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
        if self._given is None:
            return self._compiled.lookup(pid, pos, key)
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
        if self._given is None:
            return self._compiled.loose_goals(list(prefixes))
        got = self._loose_goals.get(prefixes)
        if got is None:
            got = {t: None for t in self.loose if t.lstrip("-").startswith(prefixes)}
            self._loose_goals[prefixes] = got
        return list(got)

    def counts(self) -> dict[int, int]:
        """Facts per predicate number (what joins are ordered by)."""
        if self._given is None:
            return self._compiled.counts()
        return {p: len(v) for p, v in self.by_pid.items()}

    def tables(self) -> tuple:
        """Every table, orders included (for tests): (per predicate in the order first taken:
        (number, its facts' arguments), the loose texts, (canonical, count) of every fact in
        order, {(number, positions): {key: arguments}})."""
        if self._given is None:
            by_pid, loose, texts, index = self._compiled.tables()
            return (
                [(p, list(v)) for p, v in by_pid],
                list(loose),
                [tuple(x) for x in texts],
                {(p, tuple(pos)): dict(ix) for (p, pos), ix in index.items()},
            )
        return (
            [(p, list(v)) for p, v in self.by_pid.items()],
            list(self.loose),
            list(self._texts.items()),
            {k: {kk: list(vv) for kk, vv in ix.items()} for k, ix in self._index.items()},
        )
