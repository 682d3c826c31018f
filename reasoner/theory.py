"""A loaded theory: what does not depend on the facts, parsed once, reasoned on many times.

``Theory`` holds the rules as written, their literals interned to integer ids (complement =
id ^ 1), the superiority pairs between ground rules and the compiled join plans of the templates.
``Theory.reason(facts)`` grounds the templates over the facts, runs the engine and returns a
``Result`` (``reasoner/result.py``). Loading files or text into a Theory: ``reasoner/loader.py``.
"""

from __future__ import annotations

import gc
import graphlib
import threading
import time
from array import array
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from operator import itemgetter

from . import native
from .demand import DemandGrounder
from .engine import Conclusions, Options
from .factstore import FactStore
from .grounding import Grounder
from .interning import LiteralTable
from .result import Result, RuleInfo
from .syntax import (
    BODY,
    DEFEASIBLE,
    DEFEATER,
    FILE_INDEX,
    HEAD,
    KIND,
    LABEL,
    LINE,
    STRICT,
    Diagnostic,
    GroundRule,
    Literal,
    ParsedTheory,
    RuleRecord,
    TheoryError,
    parse_literal,
)

#: distinct facts from which a goal-directed ``reason`` grounds only what the goals need: below it
#: the magic program's own joins cost more than the rules they save (a pouring cycle has ~40)
DEMAND_MIN_FACTS = 200
#: the most facts for which ``reason`` looks for a repeat of the last call: comparing and keeping
#: the list costs ~35 ns a fact (1.4 ms at 40,000 on a changed cycle), and a cluttered scene's
#: large lists go to the fact store, which already takes only what changed
REUSE_MAX_FACTS = 2000


@contextmanager
def gc_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector while building large acyclic structures.

    Loading creates millions of tuples and lists; each generation-0 collection then rescans the
    survivors, which made parsing 1e5 rules 2-3x slower. Nothing built here is cyclic garbage.
    """
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


class Theory:
    """A parsed theory: ``reason(facts, options)`` as often as needed."""

    def __init__(self, parsed: ParsedTheory, strict: bool = False, parse_ms: float = 0.0):
        errors = list(parsed.errors)
        warnings = list(parsed.warnings)
        self.files: list[str] = list(parsed.files)
        self.parse_ms = parse_ms
        file_idx = {f: i for i, f in enumerate(self.files)}
        ground = parsed.ground
        templates = parsed.templates
        n_g = len(ground)

        # -- labels: duplicates kept, renamed label@2, label@3 ... --------------------------------
        # written label -> origin (ground index or n_g + t), a list only for a repeated label
        groups: dict[str, int | list[int]] = {}

        def note(lab: str, o: int) -> None:
            prev = groups.setdefault(lab, o)
            if prev != o:
                if isinstance(prev, list):
                    prev.append(o)
                else:
                    groups[lab] = [prev, o]

        for o, label in enumerate(_column(ground, LABEL)):
            if label is not None:
                note(label, o)
        for k, t in enumerate(templates):
            if t.label is not None:
                note(t.label, n_g + k)

        def members(lab: str) -> list[int]:
            v = groups[lab]
            return v if isinstance(v, list) else [v]

        def place(o: int) -> tuple[int, int]:
            if o < n_g:
                return ground[o][FILE_INDEX], ground[o][LINE]
            t = templates[o - n_g]
            return file_idx.get(t.file, 0), t.line

        for lab, grp in [(lab, grp) for lab, grp in groups.items() if isinstance(grp, list)]:
            grp.sort(key=place)  # the first written keeps the label
            first_f, first_line = self._where(grp[0], ground, templates, self.files)
            for n, o in enumerate(grp[1:], 2):
                new = f"{lab}@{n}"
                f, line = self._where(o, ground, templates, self.files)
                warnings.append(
                    Diagnostic(
                        f,
                        line,
                        1,
                        f"duplicate label '{lab}' (first at {first_f}:{first_line}): both rules "
                        f"kept, this one renamed '{new}'; a superiority naming '{lab}' applies "
                        "to both",
                        "warning",
                    )
                )
                if o < n_g:
                    ground[o] = (new, *ground[o][KIND:])  # the label replaced
                else:
                    templates[o - n_g].label = new
        # a rule written with several heads is split; its label names every part
        for lab in [lab for lab in groups if "@h" in lab]:
            for o in members(lab):
                note(lab.split("@h", 1)[0], o)

        # -- superiority --------------------------------------------------------------------------
        sup_origin_pairs: set[tuple[int, int]] = set()
        beats: list[tuple[str, str]] = []  # label pairs a > b, as written
        for a, b, fi, line, ca, cb in parsed.superiority:
            ok = True
            for name, col in ((a, ca), (b, cb)):
                if name not in groups and name in parsed.skipped_labels:
                    ok = False  # names a rule skipped with a warning: nothing to order
                elif name not in groups:
                    errors.append(
                        Diagnostic(
                            self.files[fi],
                            line,
                            col,
                            f"superiority names an unknown label '{name}'",
                        )
                    )
                    ok = False
            if ok:
                beats.append((a, b))
                for w in members(a):
                    for lo in members(b):
                        sup_origin_pairs.add((w, lo))
        cycle = _cycle(beats)
        if cycle:
            where = {
                (a, b): (self.files[fi], line, ca) for a, b, fi, line, ca, _ in parsed.superiority
            }
            f, line, col = where.get((cycle[-2], cycle[-1]), ("<theory>", 1, 1))
            warnings.append(
                Diagnostic(f, line, col, "superiority has a cycle: " + " > ".join(cycle), "warning")
            )

        if strict and warnings:
            errors += [Diagnostic(w.file, w.line, w.col, w.message, "error") for w in warnings]
            warnings = []
        if errors:
            raise TheoryError(errors)
        self.warnings: list[Diagnostic] = warnings
        self.templates = templates
        self.rule_count = n_g + len(templates)

        # -- static ground rules as integer arrays ------------------------------------------------
        table = LiteralTable()
        self.table = table
        get = table.ids.get
        add = table.add
        g_heads: list[int] = []
        g_bodies: list[tuple[int, ...]] = []
        for _, _, head, body, _, _ in ground:
            h = get(head)
            g_heads.append(add(head) if h is None else h)
            if body:
                ids = []
                for x in body:
                    i = get(x)
                    ids.append(add(x) if i is None else i)
                g_bodies.append(tuple(ids))
            else:
                g_bodies.append(())
        self.g_heads = g_heads
        self.g_kinds = _column(ground, KIND)
        self.g_bodies = g_bodies
        # what explanations need, in flat arrays: the literal texts live in the table, and a
        # tuple per rule holding a second copy of each text would double the memory
        self.n_ground = len(ground)
        self.g_labels: list[str | None] = _column(ground, LABEL)
        self.g_files = array("H", _column(ground, FILE_INDEX))
        self.g_lines = array("I", _column(ground, LINE))
        # superiority between ground rules, complementary heads only
        self.g_sup: list[tuple[int, int]] = []
        self.t_sup: list[tuple[int, int]] = []
        for w, lo in sorted(sup_origin_pairs):
            if w < n_g and lo < n_g:
                if self.g_heads[w] == self.g_heads[lo] ^ 1:
                    self.g_sup.append((w, lo))
            else:
                self.t_sup.append((w, lo))
        self._static_rules = [(g[HEAD], g[BODY]) for g in ground]
        self.grounder = (
            Grounder(templates, self._static_rules, both_signs=True) if templates else None
        )
        if self.grounder is not None and not native.available():
            self.grounder.compile()  # no compiled core: the first cycle must not pay for it
        self._demand_grounders: dict[tuple[str, ...], DemandGrounder] = {}
        #: on the native engine, ground with the compiled grounder (``kbs_native.Grounder``)
        #: where it is built; False keeps the Python one (the reference) beside the native engine
        self.native_grounding = True
        #: the compiled grounder of the whole theory: None until first asked, False if refused;
        #: it keeps its cycle's state, so one call at a time (the service's workers share it)
        self._compiled: object | None = None
        self._compiled_lock = threading.Lock()
        self._store: FactStore | None = None
        self._demand_lock = threading.Lock()
        self._fact_cache: dict[str, tuple[str, tuple]] = {}
        #: reuse the last call's result when a call repeats its facts and settings exactly
        #: (``reason``); False recomputes every cycle (the reference the tests compare with)
        self.reuse = True
        #: (settings, a copy of the facts, result) of the last call
        self._last: tuple[tuple, list, Result] | None = None

    @staticmethod
    def _where(
        o: int, ground: list[GroundRule], templates: list[RuleRecord], files: list[str]
    ) -> tuple[str, int]:
        n_g = len(ground)
        if o < n_g:
            g = ground[o]
            return files[g[FILE_INDEX]], g[LINE]
        t = templates[o - n_g]
        return t.file, t.line

    def primitive_rules(self) -> int:
        """How many rules can conclude a motion primitive: a positive ``P_`` head, not a defeater.

        A theory with none can never decide motion, whatever the facts (the library refuses to
        serve it); a scan of the heads, not kept, since only a load asks.
        """
        texts, first = self.table.texts, self.table.first_id
        n = sum(
            1
            for h, k in zip(self.g_heads, self.g_kinds, strict=True)
            if k != DEFEATER and texts[h - first].startswith("P_")
        )
        return n + sum(
            1 for t in self.templates if t.kind != DEFEATER and not t.head.neg
            and t.head.pred.startswith("P_")
        )  # fmt: skip

    def rule_info(self, origin: int) -> RuleInfo:
        """Label and place of a rule as written (origin: ground index, or n_ground + template)."""
        n_g = self.n_ground
        if origin < n_g:
            return RuleInfo(
                self.g_labels[origin], self.files[self.g_files[origin]], self.g_lines[origin], False
            )
        t = self.templates[origin - n_g]
        return RuleInfo(t.label, t.file, t.line, True)

    def _fact(self, f: str | Literal) -> tuple[str, tuple]:
        """(canonical text, grounding atom) of a per-cycle fact; parsed once per distinct text."""
        if isinstance(f, Literal):
            if f.variables:
                raise TheoryError(
                    [Diagnostic("<fact>", 1, 1, f"a fact cannot have a variable: {f}")]
                )
            return (str(f), self._atom(f))
        entry = self._fact_cache.get(f)
        if entry is None:
            lit = parse_literal(f)
            entry = (str(lit), self._atom(lit))
            if len(self._fact_cache) < 100_000:
                self._fact_cache[f] = entry
        return entry

    def _atom(self, lit: Literal) -> tuple:
        return self.grounder.fact_atom(lit) if self.grounder is not None else (None, ())

    def reason(
        self,
        facts: Iterable[str | Literal] = (),
        options: Options | None = None,
        goals: tuple[str, ...] | None = None,
        demand_min_facts: int = DEMAND_MIN_FACTS,
    ) -> Result:
        """Ground the templates over the theory's and these facts, then tag every literal.

        ``goals`` (predicate name prefixes, e.g. ``("P_", "Q_")``): with at least
        ``demand_min_facts`` distinct facts, tag only the literals those goals depend on
        (``reasoner/demand.py``): each goal's tags are the same as without, and facts no goal can
        reach are not even grounded. Below that size the whole theory is cheaper.

        A call with exactly the facts (the same list, in the same order, at most
        ``REUSE_MAX_FACTS`` of them) and settings of the last call gets that call's conclusions
        again, without grounding or inference (its ``timings`` say so): the answer is a function
        of the theory, the facts and the settings, and a 10 Hz control loop repeats its facts in
        most cycles (78 % of a pour's).
        """
        facts = facts if isinstance(facts, list) else list(facts)
        options = options or Options()
        reuse = self.reuse and len(facts) <= REUSE_MAX_FACTS
        key = (options, goals, demand_min_facts, self.native_grounding)
        last = self._last
        if reuse and last is not None and last[0] == key and last[1] == facts:
            return last[2].again()
        with gc_paused():
            result = self._reason(facts, options, goals, demand_min_facts)
        self._last = (key, facts.copy(), result) if reuse else None
        return result

    def _demand(self, goals: tuple[str, ...], counts: dict[int, int]) -> DemandGrounder:
        """The goal-directed grounder for these goals, planned again when the facts' sizes move."""
        dg = self._demand_grounders.get(goals)
        if dg is None or dg.stale(counts):
            assert self.grounder is not None
            dg = DemandGrounder(self.grounder, self._static_rules, goals, counts)
            self._demand_grounders[goals] = dg
        return dg

    def compiled_grounder(self, dg: DemandGrounder | None = None) -> object | None:
        """The compiled grounder of the whole theory (``dg`` None) or of a goal-directed
        program, made when first asked; None where the core is not built or refuses it."""
        if dg is None:
            if self._compiled is None:
                assert self.grounder is not None
                tkinds = [t.kind for t in self.templates]
                got = native.compiled_grounder(
                    self.grounder, self.table.ids, tkinds, None, None, *self._engine_rules()
                )
                self._compiled = False if got is None else got
            return self._compiled or None
        if dg.compiled is None:
            kinds = [self.templates[o].kind if o >= 0 else 0 for o in dg.origin]
            got = native.compiled_grounder(
                dg.grounder, self.table.ids, kinds, dg.origin, dg.loaders, *self._engine_rules()
            )
            dg.compiled = False if got is None else got
        return dg.compiled or None

    def _engine_rules(self) -> tuple:
        """What the compiled grounder needs of the ground rules: heads, the template
        superiority pairs, kinds, bodies and their own superiority."""
        return (self.g_heads, self.t_sup, self.g_kinds, self.g_bodies, self.g_sup)

    def prepare_like(self, old: Theory) -> None:
        """Make goal-directed reasoning ready for the facts ``old`` saw last (before a swap).

        A hot swap replaces a theory between two cycles; the first cycle of the new one would
        otherwise parse every fact of a cluttered scene and plan its joins (hundreds of ms at 40
        objects). This does that work off the control path, on the old theory's last facts.
        """
        if old._store is None or self.grounder is None:
            return
        with old._demand_lock:
            given = old._store.given()
        with gc_paused():
            store = self._new_store()
            store.update(given, native=native.available())
            self._store = store
            for goals in list(old._demand_grounders):
                dg = self._demand(goals, store.counts())
                if native.available() and self.native_grounding:
                    self.compiled_grounder(dg)

    def _new_store(self) -> FactStore:
        """An empty fact store, with the compiled tables where the core is built."""
        assert self.grounder is not None
        pids = self.grounder.pids
        return FactStore(self._fact, pids, native.fact_store(pids, self._fact))

    def _demanded(
        self,
        facts: list[str | Literal],
        goals: tuple[str, ...],
        compiled: bool,
        fact_kind: int,
        options: Options,
    ) -> tuple[list[tuple[str, tuple]], list[tuple[int, str, tuple[str, ...]]], Callable, tuple]:
        """Goal-directed grounding: (the kept facts, the instances, their places among ``facts``,
        None), or on the compiled grounder ([], [], the places, its ground rules).

        The facts go into the theory's :class:`FactStore`, which applies only what changed since
        the last cycle; the few the goals demand come back out, in the order of their texts. Their
        places (what an explanation cites) are found only if asked for. ``compiled``: the changes
        are found by the compiled intake (the native engine's), else in Python; and where the
        compiled store holds the facts, the compiled grounder loads them from it.
        """
        with self._demand_lock:  # the store is the last cycle's: one goal-directed call at a time
            store = self._store
            if store is None:
                store = self._store = self._new_store()
            store.update(facts, native=compiled)
            dg = self._demand(goals, store.counts())
            cg = None
            if compiled and self.native_grounding and store.compiled_tables() is not None:
                cg = self.compiled_grounder(dg)
            if cg is not None:
                grounded = cg.reason(
                    None,
                    store.compiled_tables(),
                    store.loose_goals(goals),
                    len(self.table.texts),
                    fact_kind,
                    self.n_ground,
                    native.variant(options),
                )
                distinct = store.distinct()
                texts = grounded[0]
                return (
                    [],
                    [],
                    lambda: _places(facts, [(t, None) for t in texts], distinct, self._fact),
                    grounded,
                )
            instances, taken = dg.ground(store)
            distinct = store.distinct()
            loose = store.loose_goals(goals)
        names = dg.names
        kept: list[tuple[str, tuple]] = [(t, (None, ())) for t in loose]
        for pid, args in taken:
            text = names[pid] + "(" + ",".join(args) + ")" if args else names[pid]
            kept.append((text, (pid, args)))
        kept.sort()
        return kept, instances, lambda: _places(facts, kept, distinct, self._fact), None

    def _reason(
        self,
        facts: Iterable[str | Literal],
        options: Options,
        goals: tuple[str, ...] | None,
        demand_min_facts: int,
    ) -> Result:
        t0 = time.perf_counter()
        facts = facts if isinstance(facts, list) else list(facts)
        instances: list[tuple[int, str, tuple[str, ...]]] = []
        fact_places: Callable[[], list[int]] | None = None
        fact_kind = STRICT if options.fact_kind == "strict" else DEFEASIBLE
        compiled = native.chosen(options) == "native"
        # the compiled grounder's answer (Grounder.reason's tuple), if it ran
        grounded: tuple | None = None
        if goals and self.grounder is not None and len(facts) >= demand_min_facts:
            entries, instances, fact_places, grounded = self._demanded(
                facts, goals, compiled, fact_kind, options
            )
        else:
            cg = None
            if compiled and self.native_grounding and self.grounder is not None:
                cg = self.compiled_grounder()
            if cg is not None:  # the facts' entries read and made distinct there too
                with self._compiled_lock:
                    n_entries, grounded = cg.reason_facts(
                        facts, self._fact_cache, self._fact, len(self.table.texts), fact_kind,
                        self.n_ground, native.variant(options),
                    )  # fmt: skip
                return self._result_of(grounded, n_entries, options, None, t0)
            entries = list(dict(self._fact(f) for f in facts).items())  # distinct texts, in order
            if self.grounder is not None:
                instances = self.grounder.ground([atom for _, atom in entries])
        if grounded is not None:
            return self._result_of(grounded, len(entries), options, fact_places, t0)
        # literals new in this cycle get ids after the theory's own, in a table of the cycle's
        # own: the theory is never changed by reasoning, and each cycle's arrays are sized by
        # what the cycle uses, not by every literal ever seen
        extra = LiteralTable(first_id=len(self.table.texts))
        static_get = self.table.ids.get
        extra_get = extra.ids.get
        add = extra.add

        def intern(text: str) -> int:
            i = static_get(text)
            if i is None:
                i = extra_get(text)
                if i is None:
                    i = add(text)
            return i

        heads = list(self.g_heads)
        kinds = list(self.g_kinds)
        bodies = list(self.g_bodies)
        n_static = len(heads)
        for text, _ in entries:
            heads.append(intern(text))
            kinds.append(fact_kind)
            bodies.append(())
        n_fact_end = len(heads)
        inst_origin: list[int] = []
        if instances:
            n_g = self.n_ground
            tkinds = [t.kind for t in self.templates]
            for ti, head_text, body_texts in instances:
                heads.append(intern(head_text))
                kinds.append(tkinds[ti])
                bodies.append(tuple([intern(b) for b in body_texts]))
                inst_origin.append(n_g + ti)
        t1 = time.perf_counter()
        sup = self.g_sup
        if self.t_sup and inst_origin:
            sup = list(sup) + self._template_sup(heads, n_static, n_fact_end, inst_origin)
        concl = native.infer(extra.first_id + len(extra.texts), heads, kinds, bodies, sup, options)
        t2 = time.perf_counter()
        return self._result(
            concl, options, n_static, n_fact_end, inst_origin, (t0, t1, t2), extra.ids,
            extra.texts, fact_places,
        )  # fmt: skip

    def _result_of(
        self,
        grounded: tuple,
        n_entries: int,
        options: Options,
        fact_places: Callable[[], list[int]] | None,
        t0: float,
    ) -> Result:
        """``_reason``'s result from the compiled grounder's ground rules (facts, then instances,
        literal ids already numbered as the Python path numbers them, and the superiority
        between instances as ``_template_sup`` finds it; with the engine's answer when it ran
        there too)."""
        kept, hx, kx, bx, inst_origin, extra_texts, t_sup = grounded[:7]
        n_static = len(self.g_heads)
        n_fact_end = n_static + (len(kept) if kept is not None else n_entries)
        heads = self.g_heads + hx
        kinds = self.g_kinds + kx
        bodies = self.g_bodies + bx
        first = len(self.table.texts)
        sup = self.g_sup + t_sup if t_sup else self.g_sup
        if len(grounded) == 9:  # inferred with the grounding
            concl = native.conclusions(grounded[7], heads, kinds, bodies, sup, options)
            t2 = time.perf_counter()
            t1 = t2 - grounded[8]
        else:
            t1 = time.perf_counter()
            concl = native.infer(first + len(extra_texts), heads, kinds, bodies, sup, options)
            t2 = time.perf_counter()
        # the new literals' ids (None): made from their texts when first asked for
        return self._result(
            concl, options, n_static, n_fact_end, inst_origin, (t0, t1, t2), None, extra_texts,
            fact_places,
        )  # fmt: skip

    def _result(
        self,
        concl: Conclusions,
        options: Options,
        n_static: int,
        n_fact_end: int,
        inst_origin: list[int],
        times: tuple[float, float, float],
        extra_ids: dict | None,
        extra_texts: list[str],
        fact_places: Callable[[], list[int]] | None,
    ) -> Result:
        """A cycle's :class:`Result` with its timings (start, grounded, inferred)."""
        t0, t1, t2 = times
        stats = {"parse_ms": self.parse_ms, "ground_ms": (t1 - t0) * 1e3}
        stats["infer_ms"] = (t2 - t1) * 1e3
        return Result(
            self, concl, options, n_static, n_fact_end, inst_origin, stats, extra_ids,
            extra_texts, fact_places=fact_places,
        )  # fmt: skip

    def _template_sup(self, heads, n_static, n_fact_end, inst_origin) -> list[tuple[int, int]]:
        """Superiority between instances (and ground rules) whose heads are complementary."""
        by_origin: dict[int, list[int]] = {}
        for k, o in enumerate(inst_origin):
            by_origin.setdefault(o, []).append(n_fact_end + k)
        n_g = self.n_ground
        out = []
        for w, lo in self.t_sup:
            ws = by_origin.get(w, ()) if w >= n_g else ([w] if w < n_static else [])
            ls = by_origin.get(lo, ()) if lo >= n_g else ([lo] if lo < n_static else [])
            if not ws or not ls:
                continue
            by_head: dict[int, list[int]] = {}
            for r in ls:
                by_head.setdefault(heads[r], []).append(r)
            for r in ws:
                for s in by_head.get(heads[r] ^ 1, ()):
                    out.append((r, s))
        return out


def _column(rules: list[GroundRule], field: int) -> list:
    """One field of every ground rule (``map(itemgetter)`` loops in C, a comprehension does not)."""
    return list(map(itemgetter(field), rules))


def _cycle(beats: list[tuple[str, str]]) -> list[str] | None:
    """A cycle of the superiority relation, ``[a, b, a]`` for ``a > b, b > a``; None if acyclic.

    Only a label both above and below another can be on a cycle; when none is (the usual case,
    teams of rules included) nothing is searched. Otherwise graphlib searches from the first label
    written, each winner before its losers, so the cycle reported is the first one written.
    """
    above = {a for a, _ in beats}
    if not any(b in above for _, b in beats):
        return None
    order: graphlib.TopologicalSorter[str] = graphlib.TopologicalSorter()
    for a, b in beats:
        order.add(a)
        order.add(b, a)  # a before b, so a cycle reads a > b > ... > a
    try:
        order.prepare()
    except graphlib.CycleError as err:
        return list(err.args[1])
    return None


def _places(
    facts: list[str | Literal], kept: list[tuple[str, tuple]], distinct: int, parse: Callable
) -> list[int]:
    """Each kept fact's place among the distinct facts given (what the whole grounding cites)."""
    if distinct == len(facts):  # no two facts read alike: a fact's place is its index
        at = dict(zip(facts, range(len(facts)), strict=True))
        return [at[t] if t in at else _first_place(facts, t, parse) for t, _ in kept]
    order: dict[str, int] = {}
    for f in facts:
        order.setdefault(parse(f)[0], len(order))
    return [order[t] for t, _ in kept]


def _first_place(facts: list[str | Literal], text: str, parse: Callable) -> int:
    """The index of the fact that reads as ``text`` (given in another spelling, or a Literal)."""
    return next(i for i, f in enumerate(facts) if parse(f)[0] == text)
