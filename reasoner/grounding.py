"""Grounding: instantiate rule templates over the constants that can reach their bodies.

The atoms that can reach a body are the least model M of the theory read as Horn clauses (every
rule ``b1, ..., bn => h``, whatever its arrow, read as ``b1 & ... & bn -> h``; a negated literal is
a predicate of its own, ``-p/1`` beside ``p/1``). Ground rules are kept as written; they take part
in M through counters (a ground rule adds its head once all its body atoms are in M). A template
instance is kept for every binding of its body into M.

Semi-naive evaluation: each round joins only the atoms new in the previous round (the delta) with
the whole model, once per body position the delta atom can take. The join plan for (template,
delta position) is fixed by the theory (and generated at its first Python grounding, since the
compiled core grounds without it): the delta literal first, then greedily the
literal with the most bound arguments, each looked up through a hash index on exactly its bound
argument positions (or a membership test when all are bound). Each plan is compiled to a small
Python function of nested loops (generated source, so the per-tuple work is plain local-variable
code). Every instance is produced at most once per body literal it has, so the work is linear in
the size of the output, never quadratic in the number of facts.
"""

from __future__ import annotations

import functools
import threading
import types
from operator import itemgetter

from .factstore import FactStore
from .syntax import Literal, RuleRecord, literal_from_canonical


@functools.lru_cache(maxsize=8192)
def _compiled(src: str, name: str) -> types.CodeType:
    """Compile generated plan/builder source once per process.

    ``compile`` is most of the cost of loading a theory (hundreds of calls for pour.dfl). A hot
    swap re-parses a text that is mostly unchanged, and the generated source of an unchanged
    template is the same string (predicate ids are numbered in order of first appearance), so the
    code object is reused and only ``exec`` of the cheap ``def`` runs again.
    """
    return compile(src, name, "exec")


class _Relation:
    """The atoms of one predicate: a set, a list (for full scans) and the indexes plans need."""

    __slots__ = ("set", "all", "idx", "getters")

    def __init__(self, specs: tuple[tuple[tuple[int, ...], object], ...]):
        """``specs``: (argument positions, itemgetter for them) of every index to keep."""
        self.set: set[tuple] = set()
        self.all: list[tuple] = []
        self.idx: dict[tuple[int, ...], dict] = {}
        self.getters: list[tuple] = []
        for pos, get in specs:
            ix: dict = {}
            self.idx[pos] = ix
            self.getters.append((get, ix))


class _EmptyRelation:
    """Stands for every predicate with no atom yet this cycle (never written to)."""

    __slots__ = ("set", "all", "idx")

    def __init__(self, positions: set[tuple[int, ...]]):
        self.set: frozenset = frozenset()
        self.all: tuple = ()
        self.idx = {pos: {} for pos in positions}


class Grounder:
    """Compiled join plans for a theory's templates; ``ground(facts)`` runs them for one cycle."""

    def __init__(
        self,
        templates: list[RuleRecord],
        static_rules: list[tuple[str, tuple[str, ...]]],
        count_work: bool = False,
        pids: dict[tuple[str, int], int] | None = None,
        build_as: list[RuleRecord | None] | None = None,
        both_signs: bool = False,
    ):
        """``static_rules``: (head text, body texts) of every ground rule of the theory.

        ``pids``: predicate numbers to keep (another grounder's), so atoms made for one are valid
        in the other; new predicates are numbered after them. ``build_as[ti]``: the rule whose
        head and body texts template ``ti``'s instances are reported as (its variables must all
        occur in ``ti``'s body), so a rewritten program can report the original rules.
        ``both_signs``: number each predicate's complement too, so every fact a goal can depend
        on (``-near`` beside ``near``) has an atom.

        ``count_work`` compiles plans that count every tuple they touch in ``self.work[0]``
        (for tests that check the cost is linear, by counting rather than timing).
        """
        self.templates = templates
        self._specs: list | None = None
        self._empty: _EmptyRelation | None = None
        self.work = [0]
        self.count_work = count_work
        self.pids: dict[tuple[str, int], int] = dict(pids or {})
        self.specs: list[set[tuple[int, ...]]] = [set() for _ in self.pids]
        self.triggers: list[list[tuple[int, object]]] = [[] for _ in self.pids]
        self.builders: list[object] = []
        #: what each template's instances are reported as (None: the template itself)
        self.build_as = build_as
        for t in templates:
            for lit in (t.head, *t.body):
                self.pid(lit.signature)
                if both_signs:
                    name, arity = lit.signature
                    self.pid((name[1:] if lit.neg else "-" + name, arity))
        #: templates whose builder and join plans are not generated yet (:meth:`compile`)
        self._uncompiled: list[tuple[int, RuleRecord, RuleRecord | None]] | None = [
            (ti, t, build_as[ti] if build_as else None) for ti, t in enumerate(templates)
        ]
        self._compile_lock = threading.Lock()
        # ground rules read as Horn clauses
        self.static_heads: list[tuple[int, tuple]] = []
        self.waiting: dict[tuple[int, tuple], list[int]] = {}
        self.g_heads: list[tuple[int, tuple]] = []
        self.g_count: list[int] = []
        #: every ground rule as (head atom, distinct body atoms), in order (for the compiled one)
        self.static_atoms: list[tuple[tuple[int, tuple], list[tuple[int, tuple]]]] = []
        for head, body in static_rules:
            h = self.atom(head)
            if not body:
                self.static_heads.append(h)
                self.static_atoms.append((h, []))
                continue
            atoms = list(dict.fromkeys(self.atom(b) for b in body))
            self.static_atoms.append((h, atoms))
            g = len(self.g_heads)
            self.g_heads.append(h)
            self.g_count.append(len(atoms))
            for a in atoms:
                self.waiting.setdefault(a, []).append(g)

    def pid(self, sig: tuple[str, int]) -> int:
        p = self.pids.get(sig)
        if p is None:
            p = self.pids[sig] = len(self.specs)
            self.specs.append(set())
            self.triggers.append([])
        return p

    def atom(self, text_or_lit: str | Literal) -> tuple[int, tuple]:
        lit = literal_from_canonical(text_or_lit) if isinstance(text_or_lit, str) else text_or_lit
        return (self.pid(lit.signature), lit.args)

    # -- compilation ---------------------------------------------------------------------------

    def compile(self) -> None:
        """Generate and compile every template's builder and join plans, once (the first
        :meth:`ground_model` does it if nothing did before).

        Deferred from construction because it is most of a load (Python's ``compile`` for each
        template: 7 of 9.6 s for a 40,000-rule theory) and the compiled core grounds without
        it: the predicate numbers and ground rules, all it reads, are made in ``__init__``.
        """
        if self._uncompiled is None:
            return
        with self._compile_lock:  # the service's threads may ground one theory at once
            pending = self._uncompiled
            if pending is None:
                return
            for ti, t, shown in pending:
                self._compile(ti, t, shown)
            self._uncompiled = None

    def _compile(self, ti: int, t: RuleRecord, shown: RuleRecord | None = None) -> None:
        var_slot: dict[str, int] = {}
        for lit in t.body:
            for a in lit.args:
                if a.startswith("?") and a not in var_slot:
                    var_slot[a] = len(var_slot)
        nv = len(var_slot)

        def term(a: str) -> str:
            return f"v{var_slot[a]}" if a.startswith("?") else repr(a)

        # instance builder: binding tuple -> (head atom, head text, body texts)
        def text_expr(lit: Literal) -> str:
            pre = ("-" if lit.neg else "") + lit.pred
            if not lit.args:
                return repr(pre)
            parts = [repr(pre + "(")]
            for k, a in enumerate(lit.args):
                if k:
                    parts.append("','")
                parts.append(f"b[{var_slot[a]}]" if a.startswith("?") else repr(a))
            parts.append("')'")
            return " + ".join(parts)

        def args_expr(lit: Literal) -> str:
            items = [f"b[{var_slot[a]}]" if a.startswith("?") else repr(a) for a in lit.args]
            return "(" + "".join(x + ", " for x in items) + ")"

        hp = self.pid(t.head.signature)
        rec = shown or t
        body_txt = "(" + "".join(text_expr(b) + ", " for b in rec.body) + ")"
        src = (
            f"def build(b):\n"
            f"    return ({hp}, {args_expr(t.head)}), {text_expr(rec.head)}, {body_txt}\n"
        )
        ns: dict = {}
        exec(_compiled(src, "<template>"), ns)  # noqa: S102
        self.builders.append(ns["build"])

        for i in range(len(t.body)):
            order = self.join_order(t.body, i)
            fn = self._plan(t.body, order, term, var_slot, nv, ti)
            self.triggers[self.pid(t.body[i].signature)].append((ti, fn))

    @staticmethod
    def join_order(body: tuple[Literal, ...], first: int) -> list[int]:
        """Delta literal first, then greedily the literal with most bound (or constant) args."""
        bound = {a for a in body[first].args if a.startswith("?")}
        order = [first]
        rest = [j for j in range(len(body)) if j != first]

        def score(j: int, bound: set[str]) -> tuple[int, int, int, int]:
            args = body[j].args
            keyed = sum(1 for a in args if not a.startswith("?") or a in bound)
            free = len({a for a in args if a.startswith("?") and a not in bound})
            return (0 if free == 0 else 1, -keyed, free, j)

        while rest:
            j = min(rest, key=lambda j: score(j, bound))
            rest.remove(j)
            order.append(j)
            bound |= {a for a in body[j].args if a.startswith("?")}
        return order

    def _plan(self, body, order, term, var_slot, nv, ti):
        """Generate ``plan(delta, rels, out)`` appending every binding tuple found."""
        lines = ["def plan(delta, rels, out):"]
        pre: list[str] = []
        loop: list[str] = []
        bound: set[str] = set()
        ind = "    "
        for step, j in enumerate(order):
            lit = body[j]
            pid = self.pid(lit.signature)
            tv = f"t{step}"
            keyed = [k for k, a in enumerate(lit.args) if not a.startswith("?") or a in bound]
            if step == 0:
                loop.append(f"{ind}for {tv} in delta:")
                checks_from = list(range(len(lit.args)))
            elif len(keyed) == len(lit.args):
                key = "(" + "".join(term(lit.args[k]) + ", " for k in keyed) + ")"
                pre.append(f"    S{step} = rels[{pid}].set")
                loop.append(f"{ind}if {key} in S{step}:")
                ind += "    "
                for a in lit.args:
                    if a.startswith("?"):
                        bound.add(a)
                continue
            elif not keyed:
                pre.append(f"    A{step} = rels[{pid}].all")
                loop.append(f"{ind}for {tv} in A{step}:")
                checks_from = list(range(len(lit.args)))
            else:
                pos = tuple(keyed)
                self.specs[pid].add(pos)
                key = (
                    term(lit.args[pos[0]])
                    if len(pos) == 1
                    else ("(" + ", ".join(term(lit.args[k]) for k in pos) + ")")
                )
                pre.append(f"    I{step} = rels[{pid}].idx[{pos!r}]")
                loop.append(f"{ind}for {tv} in I{step}.get({key}, ()):")
                checks_from = [k for k in range(len(lit.args)) if k not in keyed]
            ind += "    "
            if self.count_work:
                loop.append(f"{ind}WORK[0] += 1")
            conds = []
            for k in checks_from:
                a = lit.args[k]
                if not a.startswith("?"):
                    conds.append(f"{tv}[{k}] == {a!r}")
                elif a in bound:
                    conds.append(f"{tv}[{k}] == v{var_slot[a]}")
                else:
                    loop.append(f"{ind}v{var_slot[a]} = {tv}[{k}]")
                    bound.add(a)
            if conds:
                loop.append(f"{ind}if {' and '.join(conds)}:")
                ind += "    "
        binding = "(" + "".join(f"v{k}, " for k in range(nv)) + ")"
        loop.append(f"{ind}out.append({binding})")
        src = "\n".join(lines + pre + loop) + "\n"
        ns: dict = {"WORK": self.work}
        exec(_compiled(src, "<plan>"), ns)  # noqa: S102
        return ns["plan"]

    # -- one grounding -------------------------------------------------------------------------

    def ground(self, facts: list[tuple[int, tuple]]) -> list[tuple[int, str, tuple[str, ...]]]:
        """Instances (template index, head text, body texts) reachable from the facts (atoms)."""
        return self.ground_model(facts)[0]

    def ground_model(
        self,
        facts: list[tuple[int, tuple]],
        loaders: dict[int, list[tuple[int, tuple[int, ...]]]] | None = None,
        store: FactStore | None = None,
    ) -> tuple[list[tuple[int, str, tuple[str, ...]]], list, set[tuple[int, tuple]]]:
        """:meth:`ground`'s instances, the model (per predicate number, its atoms' ``.set``) and
        the facts taken into it.

        ``loaders`` (magic predicate number -> (fact predicate, argument positions) pairs) loads
        facts on demand from ``store`` (``facts`` is then unused): none is taken up front; an atom
        of a magic predicate takes the facts whose arguments at those positions are its own.
        Without, every fact is taken.
        """
        if self._uncompiled is not None:
            self.compile()
        if self._specs is None:  # index specs are final once every plan is compiled
            self._specs = [
                tuple((pos, itemgetter(*pos)) for pos in sorted(sp)) for sp in self.specs
            ]
            self._empty = _EmptyRelation({pos for sp in self.specs for pos in sp})
        specs = self._specs
        # a relation is made when its first atom arrives; until then plans read the shared empty
        # one (an atom added while a plan runs is in the next delta, so nothing is missed)
        rels: list = [self._empty] * len(specs)
        delta: dict[int, list[tuple]] = {}
        g_count = list(self.g_count)
        waiting = self.waiting
        g_heads = self.g_heads

        empty = self._empty

        def add(pid: int, args: tuple) -> None:
            rel = rels[pid]
            if rel is empty:
                rel = rels[pid] = _Relation(specs[pid])
            elif args in rel.set:
                return
            rel.set.add(args)
            rel.all.append(args)
            for get, ix in rel.getters:
                k = get(args)
                lst = ix.get(k)
                if lst is None:
                    ix[k] = [args]
                else:
                    lst.append(args)
            d = delta.get(pid)
            if d is None:
                delta[pid] = [args]
            else:
                d.append(args)

        taken: set[tuple[int, tuple]] = set()
        for pid, args in self.static_heads:
            add(pid, args)
        if loaders is None:
            for pid, args in facts:
                if pid is not None:
                    add(pid, args)
        else:
            assert store is not None
            lookup = store.lookup
            plain_add = add

            def load(lo: list[tuple[int, tuple[int, ...]]], args: tuple) -> None:
                """Take the facts a new magic atom (its arguments ``args``) asks for."""
                for tp, pos in lo:
                    for a in lookup(tp, pos, args):
                        if (tp, a) not in taken:
                            taken.add((tp, a))
                            plain_add(tp, a)

            def add(pid: int, args: tuple) -> None:  # noqa: F811 (the loading variant)
                lo = loaders.get(pid)
                if lo is None:
                    plain_add(pid, args)
                elif args not in rels[pid].set:
                    plain_add(pid, args)
                    load(lo, args)

            for pid, args in self.static_heads:
                lo = loaders.get(pid)
                if lo is not None:
                    load(lo, args)
        seen: list[set] = [set() for _ in self.templates]
        out: list[tuple[int, str, tuple[str, ...]]] = []
        builders = self.builders
        triggers = self.triggers
        while delta:
            cur = delta
            delta = {}
            for pid, tuples in cur.items():
                if waiting:
                    for args in tuples:
                        for g in waiting.get((pid, args), ()):
                            g_count[g] -= 1
                            if g_count[g] == 0:
                                add(*g_heads[g])
                for ti, plan in triggers[pid]:
                    found: list[tuple] = []
                    plan(tuples, rels, found)
                    if not found:
                        continue
                    st = seen[ti]
                    build = builders[ti]
                    for b in found:
                        if b in st:
                            continue
                        st.add(b)
                        head_atom, head_text, body_texts = build(b)
                        out.append((ti, head_text, body_texts))
                        add(*head_atom)
        return out, rels, taken

    def fact_atom(self, lit: Literal) -> tuple[int | None, tuple]:
        """The atom of a per-cycle fact, or (None, ()) if no template or rule mentions it."""
        return (self.pids.get(lit.signature), lit.args)
