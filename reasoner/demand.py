"""Goal-directed grounding: only the rules the goals' conclusions depend on (magic sets).

A defeasible conclusion about a literal ``L`` depends only on the rules for ``L`` and its
complement, the superiority between them, and, recursively, the conclusions about their body
literals (every variant of the engine has this *relevance* property, well-founded loop detection
included). A control cycle needs only the ``P_``/``Q_`` goals and their proofs, so in a cluttered
scene most pairs of objects, and every rule instance over them, can be left out without changing
one goal's tags.

The cut is the magic-sets rewrite (Bancilhon, Maier, Sagiv and Ullman 1986; Beeri and
Ramakrishnan 1991) of the theory read as Horn clauses, run by the ordinary semi-naive
:class:`~reasoner.grounding.Grounder`. An *adornment* says which argument positions of a literal
are bound when it is demanded (``bf``: the first). A literal and its complement share their
demand (both sides' rules decide its tag). For a template ``h :- b1, ..., bn`` and an adornment
``a`` of its head, with the body ordered by sideways information passing (bound literals first):

- the modified rule ``h :- m_h^a(bound args of h), b1, ..., bn`` has exactly the instances of the
  template whose head is demanded;
- for each body literal ``bk`` in that order, the magic rule
  ``m_bk^c(bound args of bk) :- m_h^a(...), b_o1, ..., b_o(k-1)`` demands it with the bindings
  the earlier literals allow.

Goals seed all-free demand (``m_P_x^ff()``); every literal of the theory's ground rules is demanded
fully bound, so a ground rule's cone is always complete. After grounding, a modified rule's
instance is the original template's (magic literal dropped, duplicates across adornments merged),
magic instances are dropped, and a fact is kept only when its literal is demanded.
"""

from __future__ import annotations

from dataclasses import dataclass

from .factstore import FactStore
from .grounding import Grounder
from .syntax import Literal, RuleRecord, literal_from_canonical

#: prefix of a magic predicate's name; ``%`` cannot start a predicate in a theory file
MAGIC = "%m:"


def base(sig: tuple[str, int]) -> tuple[str, int]:
    """The predicate a literal shares its demand with: the positive one."""
    name, arity = sig
    return (name[1:], arity) if name.startswith("-") else sig


def is_goal(pred: str, prefixes: tuple[str, ...]) -> bool:
    """Whether a (positive) predicate name is a goal: it starts with one of ``prefixes``."""
    return pred.startswith(prefixes)


def _is_var(a: str) -> bool:
    return a.startswith("?")


def adornment(lit: Literal, bound: set[str]) -> str:
    """``b`` for every constant or bound-variable position of ``lit``, ``f`` for the others."""
    return "".join("b" if not _is_var(a) or a in bound else "f" for a in lit.args)


def magic_literal(sig: tuple[str, int], adorn: str, args: tuple[str, ...]) -> Literal:
    """The magic literal of a predicate's demand: the arguments at the bound positions."""
    name, arity = base(sig)
    kept = tuple(a for a, m in zip(args, adorn, strict=True) if m == "b")
    return Literal(f"{MAGIC}{name}/{arity}/{adorn}", kept)


#: an unbound literal of a predicate some rule derives counts as this many atoms (besides facts)
DERIVED = 16
#: each bound argument is taken to keep this fraction of a literal's atoms
SELECTIVITY = 0.1


def sips(
    body: tuple[Literal, ...],
    bound: set[str],
    sizes: dict[tuple[str, int], int] | None = None,
    derived: set[tuple[str, int]] | None = None,
) -> list[int]:
    """Body order for passing bindings: fully bound literals first, then the smallest estimate.

    The estimate of a literal is its predicate's facts this cycle (both signs), plus
    :data:`DERIVED` if a rule derives it, times :data:`SELECTIVITY` per bound argument; without
    sizes, most bound arguments first. Ties keep the written order.
    """
    bound = set(bound)
    rest = list(range(len(body)))
    order = []
    sizes = sizes or {}
    derived = derived or set()

    def score(j: int) -> tuple[int, float, int, int, int]:
        lit = body[j]
        keyed = sum(1 for a in lit.args if not _is_var(a) or a in bound)
        free = len({a for a in lit.args if _is_var(a) and a not in bound})
        sig = base(lit.signature)
        est = (sizes.get(sig, 0) + (DERIVED if sig in derived else 0)) * SELECTIVITY**keyed
        return (0 if free == 0 else 1, est if sizes else 0.0, -keyed, free, j)

    while rest:
        j = min(rest, key=score)
        rest.remove(j)
        order.append(j)
        bound |= {a for a in body[j].args if _is_var(a)}
    return order


def _sup(ti: int, adorn: str, k: int, variables: list[str]) -> Literal:
    """The supplementary literal after ``k`` body literals: the bindings found so far."""
    return Literal(f"{MAGIC}s{ti}/{adorn}/{k}", tuple(variables))


@dataclass(frozen=True)
class Rewrite:
    """The rewritten program: its templates, and what each rewritten template stands for."""

    templates: list[RuleRecord]
    #: per rewritten template: the original template it reports, or None for a magic rule
    shown: list[RuleRecord | None]
    #: per rewritten template: the original template index, or -1 for a magic rule
    origin: list[int]
    #: seeds: the canonical texts of the magic atoms that hold before any fact
    seeds: list[str]
    #: demanded adornments per base predicate signature
    demanded: dict[tuple[str, int], list[str]]


def rewrite(
    templates: list[RuleRecord],
    static_literals: list[str],
    prefixes: tuple[str, ...],
    sizes: dict[tuple[str, int], int] | None = None,
) -> Rewrite:
    """The magic-sets rewrite of ``templates`` for the goal predicates named by ``prefixes``.

    Supplementary form: for a head adornment and the sips order ``o1, ..., on`` of the body,
    ``s_0`` is the head's magic literal, ``s_k(vars bound) :- s_(k-1), b_ok`` carries the bindings,
    ``m_b_ok :- s_(k-1)`` demands each literal, and ``h :- s_(n-1), b_on`` is reported as the
    original rule (every variable is bound by then). Each join is of two literals, so no prefix
    is joined twice.
    """
    by_head: dict[tuple[str, int], list[int]] = {}
    for ti, t in enumerate(templates):
        by_head.setdefault(base(t.head.signature), []).append(ti)
    derived = set(by_head)
    demanded: dict[tuple[str, int], list[str]] = {}
    work: list[tuple[tuple[str, int], str]] = []
    seeds: list[str] = []

    def demand(sig: tuple[str, int], adorn: str) -> None:
        got = demanded.setdefault(sig, [])
        if adorn not in got:
            got.append(adorn)
            work.append((sig, adorn))

    sigs = {base(lit.signature) for t in templates for lit in (t.head, *t.body)}
    sigs |= {base(literal_from_canonical(x).signature) for x in static_literals}
    for sig in sorted(sigs):
        if is_goal(sig[0], prefixes):
            demand(sig, "f" * sig[1])
            seeds.append(str(magic_literal(sig, "f" * sig[1], ("",) * sig[1])))
    for text in static_literals:
        lit = literal_from_canonical(text)
        sig = base(lit.signature)
        demand(sig, "b" * sig[1])
        seeds.append(str(magic_literal(sig, "b" * sig[1], lit.args)))

    out: list[RuleRecord] = []
    shown: list[RuleRecord | None] = []
    origin: list[int] = []

    def emit(rule: RuleRecord, orig: RuleRecord | None, ti: int) -> None:
        out.append(rule)
        shown.append(orig)
        origin.append(ti)

    while work:
        sig, adorn = work.pop(0)
        for ti in by_head.get(sig, ()):
            t = templates[ti]
            bound = [a for a, m in zip(t.head.args, adorn, strict=True) if m == "b" and _is_var(a)]
            prev = magic_literal(sig, adorn, t.head.args)
            seen = list(dict.fromkeys(bound))
            order = sips(t.body, set(seen), sizes, derived)
            for k, j in enumerate(order):
                b = t.body[j]
                c = adornment(b, set(seen))
                bsig = base(b.signature)
                demand(bsig, c)
                m_b = magic_literal(bsig, c, b.args)
                emit(RuleRecord(None, t.kind, m_b, (prev,), t.file, t.line), None, -1)
                seen += [a for a in dict.fromkeys(b.args) if _is_var(a) and a not in seen]
                if k == len(order) - 1:
                    emit(RuleRecord(t.label, t.kind, t.head, (prev, b), t.file, t.line), t, ti)
                else:
                    nxt = _sup(ti, adorn, k + 1, seen)
                    emit(RuleRecord(None, t.kind, nxt, (prev, b), t.file, t.line), None, -1)
                    prev = nxt
    return Rewrite(out, shown, origin, seeds, demanded)


class DemandGrounder:
    """Grounds only what the goals need, planned for the facts' sizes of one cycle."""

    def __init__(
        self,
        base_grounder: Grounder,
        static_rules: list[tuple[str, tuple[str, ...]]],
        prefixes: tuple[str, ...],
        counts: dict[int, int] | None = None,
    ):
        """``counts``: facts per predicate number (the base grounder's) to order joins by."""
        self.counts = dict(counts or {})
        by_number = {p: sig for sig, p in base_grounder.pids.items()}
        sizes: dict[tuple[str, int], int] = {}
        for p, c in self.counts.items():
            if p in by_number:
                sig = base(by_number[p])
                sizes[sig] = sizes.get(sig, 0) + c
        static_literals = list(dict.fromkeys(x for h, b in static_rules for x in (h, *b)))
        rw = rewrite(base_grounder.templates, static_literals, prefixes, sizes)
        self.rewrite = rw
        seeds = [(s, ()) for s in rw.seeds]
        # the base grounder's predicate numbers are kept, so a fact's cached atom works here too
        g = Grounder(rw.templates, static_rules + seeds, pids=base_grounder.pids, build_as=rw.shown)
        self.grounder = g
        self.origin = rw.origin
        # magic predicate number -> (fact predicate, bound positions) of the facts it loads
        self.loaders: dict[int, list[tuple[int, tuple[int, ...]]]] = {}
        for sig, adorns in rw.demanded.items():
            for a in adorns:
                mp = g.pids.get(magic_literal(sig, a, ("",) * len(a)).signature)
                if mp is None:
                    continue
                pos = tuple(k for k, c in enumerate(a) if c == "b")
                for fsig in (sig, ("-" + sig[0], sig[1])):
                    fp = base_grounder.pids.get(fsig)
                    if fp is not None:
                        self.loaders.setdefault(mp, []).append((fp, pos))
        #: predicate number -> name with its sign (``-near``): a fact's text from its atom
        self.names = {p: sig[0] for sig, p in base_grounder.pids.items()}
        #: the compiled grounder of this program (``Theory.compiled_grounder``): None until
        #: made, False when the core is absent or refuses it
        self.compiled: object | None = None

    def stale(self, counts: dict[int, int]) -> bool:
        """Whether some predicate's facts grew or shrank past the plan (4x and by more than 16)."""
        old = self.counts
        for p in old.keys() | counts.keys():
            a, b = old.get(p, 0), counts.get(p, 0)
            if max(a, b) > 16 and max(a, b) > 4 * max(min(a, b), 1):
                return True
        return False

    def ground(
        self, store: FactStore
    ) -> tuple[list[tuple[int, str, tuple[str, ...]]], set[tuple[int, tuple]]]:
        """(instances as (template index, head text, body texts), sorted; the facts taken).

        Instances are sorted by template and body, so what an explanation shows first does not
        depend on the plan or on the order of the facts.
        """
        raw, _, taken = self.grounder.ground_model([], self.loaders, store)
        origin = self.origin
        found: dict[tuple[int, tuple[str, ...]], str] = {}
        for ti, head, body in raw:
            o = origin[ti]
            if o >= 0:  # the same instance may come under two adornments of its head
                found.setdefault((o, body), head)
        return [(o, head, body) for (o, body), head in sorted(found.items())], taken
