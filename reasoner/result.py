"""The result of reasoning on one set of facts: tags per literal and the questions asked of them.

``Result`` holds the engine's conclusions for one ``Theory.reason`` call and answers from them:
the tags of a literal, the ``P_`` primitives and ``Q_`` queries, the ``kbs reason --json`` object,
pattern questions (``Answer``) and explanations. ``RuleInfo`` says where a rule came from.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace

from . import engine
from .engine import MINUS, PLUS, Options
from .syntax import Literal, literal_from_canonical, parse_literal

TYPE_CHECKING = False  # typing.TYPE_CHECKING without importing typing (~5 ms at every start)
if TYPE_CHECKING:
    from .theory import Theory

TAG_ORDER = ("+D", "-D", "+d", "-d")


@dataclass(frozen=True)
class RuleInfo:
    """Where a rule of the grounded theory comes from (for explanations)."""

    label: str | None
    file: str
    line: int
    template: bool


@dataclass(frozen=True)
class Answer:
    """One ground literal matching a pattern query."""

    literal: str
    bindings: dict[str, str]
    tags: frozenset[str]

    def to_json(self) -> dict:
        return {
            "literal": self.literal,
            "bindings": dict(self.bindings),
            "tags": [t for t in TAG_ORDER if t in self.tags],
        }


@dataclass
class Result:
    """Tagged conclusions of one ``Theory.reason`` call."""

    theory: Theory
    concl: engine.Conclusions
    options: Options
    n_static: int
    n_fact_end: int
    inst_origin: list[int]
    timings: dict[str, float]
    #: text -> id of the literals new in this cycle (None: made from ``extra_texts`` when
    #: first asked for, by :meth:`extra_id_map`)
    extra_ids: dict[str, int] | None = field(default=None, repr=False)
    extra_texts: list[str] = field(default_factory=list, repr=False)
    #: goal-directed reasoning keeps some facts: their 0-based places among the facts given,
    #: found when an explanation first cites one
    fact_places: Callable[[], list[int]] | None = field(default=None, repr=False)
    _fact_pos: list[int] | None = field(default=None, repr=False)
    _used: list[int] | None = field(default=None, repr=False)
    _texts: list[str] | None = field(default=None, repr=False)
    #: the conclusions of the last ``Theory.reason`` call, given again for the same facts
    reused: bool = False
    #: literal -> its explanation, made when first asked for (shared with ``again``'s copies;
    #: an explanation is read, never changed)
    _explained: dict = field(default_factory=dict, repr=False)

    @property
    def texts(self) -> list[str]:
        """Canonical text of every literal id of this result."""
        if self._texts is None:
            static = self.theory.table.texts
            self._texts = static + self.extra_texts if self.extra_texts else static
        return self._texts

    # -- literal universe ----------------------------------------------------------------------

    def literal_ids(self) -> list[int]:
        """Every literal of the grounded theory and its complement (ids, ascending)."""
        if self._used is None:
            n = len(self.concl.D)
            mark = bytearray(n)
            for h in self.concl.heads:
                mark[h & ~1] = 1
            for b in self.concl.bodies:
                for a in b:
                    mark[a & ~1] = 1
            ids = [i for i in range(0, n, 2) if mark[i]]
            self._used = [x for i in ids for x in (i, i + 1)]
        return self._used

    def extra_id_map(self) -> dict[str, int]:
        """Text -> id of every literal new in this cycle (the ids after the theory's)."""
        if self.extra_ids is None:
            first = len(self.theory.table.texts)
            texts = self.extra_texts
            self.extra_ids = dict(zip(texts, range(first, first + len(texts)), strict=True))
        return self.extra_ids

    def _id(self, literal: str | Literal) -> int | None:
        text = literal if isinstance(literal, str) else str(literal)
        ids, extra = self.theory.table.ids, self.extra_id_map()
        i = ids.get(text, extra.get(text))
        if i is None:
            canon = str(parse_literal(text))
            i = ids.get(canon, extra.get(canon))
        if i is None or i >= len(self.concl.D):
            return None
        return i

    def tags_of(self, i: int) -> set[str]:
        c = self.concl
        out = set()
        if c.D[i] == PLUS:
            out.add("+D")
        elif c.D[i] == MINUS:
            out.add("-D")
        if c.d[i] == PLUS:
            out.add("+d")
        elif c.d[i] == MINUS:
            out.add("-d")
        return out

    def tags(self, literal: str | Literal) -> set[str]:
        """Subset of {"+D", "-D", "+d", "-d"}; empty for a literal not in the grounded theory."""
        i = self._id(literal)
        if i is None or i not in self._used_set():
            return set()
        return self.tags_of(i)

    def _used_set(self) -> set[int]:
        if not hasattr(self, "_uset"):
            self._uset = set(self.literal_ids())
        return self._uset

    # -- the decision --------------------------------------------------------------------------

    def _prefixed(self, prefix: str) -> list[str]:
        texts = self.texts
        d = self.concl.d
        n = len(prefix)
        return sorted(
            texts[i][n:] for i in self.literal_ids() if d[i] == PLUS and texts[i].startswith(prefix)
        )

    @property
    def perform(self) -> list[str]:
        """The +d ``P_`` literals (motion primitives), prefix stripped, sorted."""
        return self._prefixed("P_")

    @property
    def query(self) -> list[str]:
        """The +d ``Q_`` literals (perception queries), prefix stripped, sorted."""
        return self._prefixed("Q_")

    def to_json(self, asks: Iterable[str] = ()) -> dict:
        """The object ``kbs reason --json`` prints (``answers`` only when patterns are asked)."""
        texts = self.texts
        c = self.concl
        ids = self.literal_ids()
        D, d = c.D, c.d
        out = {
            "+D": sorted([texts[i] for i in ids if D[i] == PLUS]),
            "-D": sorted([texts[i] for i in ids if D[i] == MINUS]),
            "+d": sorted([texts[i] for i in ids if d[i] == PLUS]),
            "-d": sorted([texts[i] for i in ids if d[i] == MINUS]),
            "perform": self.perform,
            "query": self.query,
            "stats": self.stats(),
        }
        asks = list(asks)
        if asks:
            out["answers"] = [a.to_json() for p in asks for a in self.ask(p)]
        return out

    @staticmethod
    def write_json(obj: dict, fh) -> None:
        """Write ``obj`` as one JSON line, one top-level key at a time: the C encoder's speed
        without holding the text of a million-literal result in memory at once."""
        fh.write("{")
        for k, (key, value) in enumerate(obj.items()):
            fh.write((", " if k else "") + json.dumps(key) + ": " + json.dumps(value))
        fh.write("}\n")

    def again(self) -> Result:
        """This result for a call that repeated its facts (``Theory.reason``): the same
        conclusions and the caches made so far, timings of zero and ``reused`` set."""
        timings = {"parse_ms": self.timings["parse_ms"], "ground_ms": 0.0, "infer_ms": 0.0}
        return replace(self, timings=timings, reused=True)

    def stats(self) -> dict:
        n_rules = len(self.concl.heads)
        out = {
            "rules": self.theory.rule_count,
            "ground_rules": n_rules,
            "facts": self.n_fact_end - self.n_static,
            "literals": len(self.literal_ids()),
            "parse_ms": round(self.timings["parse_ms"], 3),
            "ground_ms": round(self.timings["ground_ms"], 3),
            "infer_ms": round(self.timings["infer_ms"], 3),
            # "goals": only what the P_/Q_ goals depend on was grounded (reasoner/demand.py)
            "grounding": "whole" if self.fact_places is None else "goals",
            "unfounded_rounds": self.concl.rounds,
            "engine": getattr(self.concl, "engine", "python"),
        }
        if self.reused:  # the last call's conclusions again: its facts and settings repeated
            out["reused"] = True
        return out

    # -- questions -----------------------------------------------------------------------------

    def ask(self, pattern: str | Literal) -> list[Answer]:
        """Every ground literal matching the pattern (``?x`` variables), with bindings and tags."""
        pat = pattern if isinstance(pattern, Literal) else parse_literal(pattern, True)
        texts = self.texts
        head = ("-" if pat.neg else "") + pat.pred
        out = []
        for i in self.literal_ids():
            t = texts[i]
            if not t.startswith(head):
                continue
            lit = literal_from_canonical(t)
            if lit.neg != pat.neg or lit.pred != pat.pred or len(lit.args) != len(pat.args):
                continue
            b: dict[str, str] = {}
            ok = True
            for p, a in zip(pat.args, lit.args, strict=True):
                if p.startswith("?"):
                    if b.setdefault(p, a) != a:
                        ok = False
                        break
                elif p != a:
                    ok = False
                    break
            if ok:
                out.append(Answer(t, b, frozenset(self.tags_of(i))))
        out.sort(key=lambda a: a.literal)
        return out

    def rule_info(self, r: int) -> RuleInfo:
        """Label and place of rule r of the grounded theory."""
        if r < self.n_static:
            return self.theory.rule_info(r)
        if r < self.n_fact_end:
            k = r - self.n_static
            if self.fact_places is not None:
                if self._fact_pos is None:
                    self._fact_pos = self.fact_places()
                k = self._fact_pos[k]
            return RuleInfo(None, "<facts>", k + 1, False)
        return self.theory.rule_info(self.inst_origin[r - self.n_fact_end])

    def explain(self, literal: str | Literal):
        """Why the literal has its tags: a proof graph (``to_json``, ``to_dot``, ``to_text``),
        the same object for the same literal."""
        got = self._explained.get(literal)
        if got is None:  # made once: every result given again for the same facts shares them
            from .explain import explain

            got = self._explained[literal] = explain(self, literal)
        return got
