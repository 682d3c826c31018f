r"""The proof conditions of defeasible logic, computed by one linear worklist over integer ids.

Notation (Antoniou, Billington, Governatori, Maher 2000; Billington et al. 2010). A ground theory is
a set of rules r with a body A(r) and a head; facts are strict rules with an empty body. For a
literal q, ~q is its complement; R[q] the rules with head q (strict, defeasible and defeaters),
Rs[q] the strict ones, Rsd[q] the strict and defeasible ones; > the superiority relation (only
pairs with complementary heads matter). Tags: +D/-D (definite), +d/-d (defeasible), and for
ambiguity propagation the auxiliary support +S/-S (sigma).

Definite part (the same in every variant)::

    +D q  iff  exists r in Rs[q]: for all a in A(r): +D a
    -D q  iff  for all r in Rs[q]: exists a in A(r): -D a
              (well-founded on: -D q iff q is not in the least fixpoint of +D, so strict loops
               are refuted; off: only finite refutations, loops stay undecided)

A rule r is *applicable* if all a in A(r) are +d, *discarded* if some a in A(r) is -d. In the
ambiguity-propagating variant it is *supported* if all a in A(r) are +S, *unsupported* if some
a in A(r) is -S.
An attacker s in R[~q] is *out* if it is discarded (blocking) or unsupported (propagating), and
*live* if it is applicable (blocking) or supported (propagating).

Team defeat on (the standard d, and its ambiguity-propagating form)::

    +d q  iff  +D q, or
               (1) exists r in Rsd[q] applicable, (2) -D ~q, and
               (3) for all s in R[~q]: s is out, or exists t in Rsd[q] applicable with t > s
    -d q  iff  -D q, and
               (1) all r in Rsd[q] are discarded, or (2) +D ~q, or
               (3) exists s in R[~q] live such that every t in Rsd[q] is discarded or not t > s

Team defeat off (d*): the rule that applies must beat every attacker by itself::

    +d q  iff  +D q, or exists r in Rsd[q] applicable with -D ~q and
               for all s in R[~q]: s is out, or r > s
    -d q  iff  -D q, and for all r in Rsd[q]: r is discarded, or +D ~q, or
               exists s in R[~q] live with not r > s

Support, used only by ambiguity propagation (a literal is supported if a chain of rules reaches it
that no applicable superior rule overrules; support ignores ambiguity)::

    +S q  iff  +D q, or exists r in Rsd[q] supported such that
               for all s in R[~q]: s is discarded, or not s > r
    -S q  iff  -D q, and for all r in Rsd[q]: r is unsupported, or
               exists s in R[~q] applicable with s > r

Ambiguity blocking uses "out = discarded, live = applicable" in the d conditions; ambiguity
propagation uses "out = unsupported, live = supported": a literal that is ambiguous (-d but +S)
still lets its supported consequences attack, so the ambiguity propagates.

Well-founded (loop detection) on: besides the finite refutations above, the greatest *unfounded
set* is refuted at once (Maher & Governatori 1999; Billington et al. 2010): a set S of undecided
literals is unfounded if every q in S meets the -d condition when every member of S is taken as -d
(a rule with a body literal in S counts as discarded). Its complement is a least fixpoint, computed
here by counters like the rest: q is *founded* if some r in Rsd[q] has all body literals founded
(or +d), +D ~q does not hold, and every live attacker of q is overruled by such a rule (with team
defeat: by some founded rule of q; without: by that same rule). The unfounded literals become -d,
propagation resumes, and the two steps alternate until nothing changes; the same is done for -S.
Without it, -d needs a finite refutation and literals on positive loops stay undecided.

Algorithm (Maher 2001, "Propositional defeasible logic has linear complexity", done by counters
rather than theory transformations, so rules, superiority and defeaters stay as written and the
explanations can name them): each literal gets its tag once; each tag event visits the rules where
the literal occurs in the body once; each rule changes state (applicable, discarded, supported,
unsupported, beaten) at most once and then visits its superiority pairs once. Per-literal counters
answer the "for all" conditions in O(1): attackers not yet beaten (team defeat); for d* a table per
literal counting its applicable rules by how many not-yet-out attackers each dominates, so "some
applicable rule dominates every attacker that is not out" is one lookup (at the key = the number
of attackers not out). The inductive part is thus linear in the size of the
grounded theory (rules + body literals + superiority pairs). Each well-founded round is linear too;
the number of rounds is the number of times a refuted loop unblocks new conclusions, 1-2 on the
benchmark families (the general well-founded problem is not known to be linear).
"""

from __future__ import annotations

from dataclasses import dataclass

from .syntax import DEFEATER, STRICT

UNDEC, PLUS, MINUS = 0, 1, 2


@dataclass(frozen=True)
class Options:
    """The semantics variant; defaults are the authors' (propagating, team defeat, well-founded)."""

    ambiguity: str = "propagating"
    team_defeat: bool = True
    well_founded: bool = True
    fact_kind: str = "strict"
    #: ``auto`` (the compiled core where it is built, else Python), ``python`` or ``native``
    engine: str = "auto"

    def __post_init__(self) -> None:
        if self.ambiguity not in ("propagating", "blocking"):
            raise ValueError(
                f"ambiguity must be 'propagating' or 'blocking', not {self.ambiguity!r}"
            )
        if self.fact_kind not in ("strict", "defeasible"):
            raise ValueError(f"fact_kind must be 'strict' or 'defeasible', not {self.fact_kind!r}")
        if self.engine not in ("auto", "python", "native"):
            raise ValueError(f"engine must be 'auto', 'python' or 'native', not {self.engine!r}")
        if self.engine == "native":
            from .native import available

            if not available():
                raise ValueError(
                    "engine 'native': the compiled core is not built here (scripts/setup.sh "
                    "builds it where Rust is present); use 'auto' or 'python'"
                )


class Conclusions:
    """Tags per literal id (UNDEC/PLUS/MINUS for D, d and S) plus what explanations need."""

    __slots__ = (
        "D",
        "d",
        "S",
        "stamp",
        "dstamp",
        "unfounded",
        "heads",
        "kinds",
        "bodies",
        "sup_over",
        "sup_under",
        "rules_for",
        "propagating",
        "team_defeat",
        "well_founded",
        "rounds",
        "engine",
    )


def superiority_index(heads: list[int], sup_pairs: list[tuple[int, int]]) -> tuple[list, list]:
    """``sup_over[r]``: the rules s with r > s; ``sup_under[s]``: the rules r with r > s. Only
    pairs with complementary heads count (s attacks head(r)'s complement); ``()`` where none."""
    sup_over: list = [()] * len(heads)
    sup_under: list = [()] * len(heads)
    for w, lo in sup_pairs:
        if heads[w] != heads[lo] ^ 1:
            continue
        if sup_over[w] == ():
            sup_over[w] = []
        sup_over[w].append(lo)
        if sup_under[lo] == ():
            sup_under[lo] = []
        sup_under[lo].append(w)
    return sup_over, sup_under


def infer(
    n_lits: int,
    heads: list[int],
    kinds: list[int],
    bodies: list[tuple[int, ...]],
    sup_pairs: list[tuple[int, int]],
    options: Options,
) -> Conclusions:
    """Tag every literal id in ``range(n_lits)`` (complement of id = id ^ 1)."""
    n_rules = len(heads)
    AP = options.ambiguity == "propagating"
    TD = options.team_defeat
    WF = options.well_founded

    # ---- indexes ---------------------------------------------------------------------------
    occ: list = [None] * n_lits
    rules_for: list = [None] * n_lits
    for r in range(n_rules):
        h = heads[r]
        x = rules_for[h]
        if x is None:
            rules_for[h] = [r]
        else:
            x.append(r)
        for a in bodies[r]:
            x = occ[a]
            if x is None:
                occ[a] = [r]
            else:
                x.append(r)
    sup_over, sup_under = superiority_index(heads, sup_pairs)
    n_body = [len(b) for b in bodies]

    # ---- definite part -----------------------------------------------------------------------
    D = bytearray(n_lits)
    dstamp = [0] * n_lits  # order of +D proofs, so explanations cite earlier steps only
    stack: list[int] = []
    cnt = list(n_body)
    for r in range(n_rules):
        if kinds[r] == STRICT and n_body[r] == 0 and D[heads[r]] == UNDEC:
            D[heads[r]] = PLUS
            dstamp[heads[r]] = len(stack) + 1
            stack.append(heads[r])
    tick = len(stack)
    while stack:
        a = stack.pop()
        for r in occ[a] or ():
            if kinds[r] == STRICT:
                c = cnt[r] - 1
                cnt[r] = c
                if c == 0:
                    h = heads[r]
                    if D[h] == UNDEC:
                        D[h] = PLUS
                        tick += 1
                        dstamp[h] = tick
                        stack.append(h)
    if WF:
        for q in range(n_lits):
            if D[q] == UNDEC:
                D[q] = MINUS
    else:
        alive = [0] * n_lits
        for r in range(n_rules):
            if kinds[r] == STRICT:
                alive[heads[r]] += 1
        dead = bytearray(n_rules)
        for q in range(n_lits):
            if D[q] == UNDEC and alive[q] == 0:
                D[q] = MINUS
                stack.append(q)
        while stack:
            a = stack.pop()
            for r in occ[a] or ():
                if kinds[r] == STRICT and not dead[r]:
                    dead[r] = 1
                    h = heads[r]
                    alive[h] -= 1
                    if alive[h] == 0 and D[h] == UNDEC:
                        D[h] = MINUS
                        stack.append(h)

    # ---- defeasible part ---------------------------------------------------------------------
    d = bytearray(n_lits)
    S = bytearray(n_lits)
    stamp = [0] * n_lits
    order: list[int] = [-1]  # literals in the order they got their d tag (stamp = position)
    unfounded = bytearray(n_lits)
    acnt = list(n_body)  # body literals not yet +d
    disc = bytearray(n_rules)  # some body literal -d
    scnt = list(n_body) if AP else acnt  # body literals not yet +S
    unsup = bytearray(n_rules) if AP else disc
    n_rsd = [0] * n_lits
    n_all = [0] * n_lits
    for r in range(n_rules):
        n_all[heads[r]] += 1
    for r in range(n_rules):
        if kinds[r] != DEFEATER:
            n_rsd[heads[r]] += 1
    attackers = [0] * n_lits  # attackers of q = rules for q ^ 1 (ids come in pairs)
    attackers[0::2] = n_all[1::2]
    attackers[1::2] = n_all[0::2]
    # team defeat (the structures of the other variants stay empty)
    has_app = bytearray(n_lits)
    unbeaten = attackers if TD else []
    beaten = bytearray(n_rules) if TD else b""
    rsd_alive = list(n_rsd) if TD else []
    dom_alive = [0] * n_rules if TD else []  # attacker s: Rsd dominators t > s not discarded
    if TD and sup_pairs:
        for s in range(n_rules):
            if sup_under[s]:
                dom_alive[s] = sum(1 for t in sup_under[s] if kinds[t] != DEFEATER)
    unanswered = bytearray(n_lits)
    # no team defeat
    alive_att = attackers if not TD else []  # attackers of q not out
    domo = [len(x) for x in sup_over] if not TD else []  # attackers r dominates, not out
    buckets: dict[int, dict[int, int]] = {}
    refuted = bytearray(n_rules) if not TD else b""
    unref = list(n_rsd) if not TD else []
    unref_list: dict[int, list[int]] = {}
    # support
    sdom = [len(x) for x in sup_under] if AP else []  # superior attackers of r not discarded
    sref = bytearray(n_rules) if AP else b""
    salive = list(n_rsd) if AP else []

    pending: list[int] = []  # events: lit*4 + code (0 +d, 1 -d, 2 +S, 3 -S)
    push = pending.append

    def set_d(q: int, v: int) -> None:
        d[q] = v
        stamp[q] = len(order)
        order.append(q)
        push(q * 4 + (0 if v == PLUS else 1))

    def set_s(q: int, v: int) -> None:
        S[q] = v
        push(q * 4 + (2 if v == PLUS else 3))

    def check(q: int) -> None:
        """Tag q +d or -d if its condition now holds (set_d inlined: the hottest call)."""
        if d[q]:
            return
        nq = q ^ 1
        if D[q] == PLUS:
            v = PLUS
        elif D[nq] == MINUS and (
            (has_app[q] and unbeaten[q] == 0)
            if TD
            else ((b := buckets.get(q)) is not None and b.get(alive_att[q], 0) > 0)
        ):
            v = PLUS
        elif D[q] == MINUS and (
            D[nq] == PLUS or ((rsd_alive[q] == 0 or unanswered[q]) if TD else unref[q] == 0)
        ):
            v = MINUS
        else:
            return
        d[q] = v
        stamp[q] = len(order)
        order.append(q)
        push(q * 4 + (0 if v == PLUS else 1))

    def check_s(q: int) -> None:
        if S[q] == UNDEC and D[q] == MINUS and salive[q] == 0:
            set_s(q, MINUS)

    def beat(s: int) -> None:
        if not beaten[s]:
            beaten[s] = 1
            q = heads[s] ^ 1
            unbeaten[q] -= 1
            if unbeaten[q] == 0:
                check(q)

    def refute(r: int) -> None:
        if not refuted[r]:
            refuted[r] = 1
            q = heads[r]
            unref[q] -= 1
            if unref[q] == 0:
                check(q)

    def sigma_refute(r: int) -> None:
        if kinds[r] != DEFEATER and not sref[r]:
            sref[r] = 1
            q = heads[r]
            salive[q] -= 1
            if salive[q] == 0:
                check_s(q)

    # Every rule event below only serves the check of one literal; once that literal has its
    # d tag the bookkeeping for it is skipped (nothing else reads it).

    def rule_live(s: int) -> None:
        q = heads[s] ^ 1  # s attacks q
        if d[q]:
            return
        if TD:
            if dom_alive[s] == 0 and not unanswered[q]:
                unanswered[q] = 1
                check(q)
        else:
            lst = unref_list.get(q)
            if lst is None:
                lst = [r for r in rules_for[q] or () if kinds[r] != DEFEATER]
            keep = []
            for r in lst:
                if refuted[r]:
                    continue
                if s in sup_over[r]:
                    keep.append(r)
                else:
                    refute(r)
            unref_list[q] = keep

    def rule_out(s: int) -> None:
        q = heads[s] ^ 1
        if d[q]:
            return
        if TD:
            beat(s)
        else:
            alive_att[q] -= 1
            for r in sup_under[s]:
                domo[r] -= 1
                if acnt[r] == 0 and kinds[r] != DEFEATER:
                    b = buckets[q]
                    b[domo[r] + 1] -= 1
                    b[domo[r]] = b.get(domo[r], 0) + 1
            check(q)

    def rule_applicable(r: int) -> None:
        q = heads[r]
        if kinds[r] != DEFEATER and not d[q]:
            if TD:
                for s in sup_over[r]:
                    beat(s)
                if not has_app[q]:
                    has_app[q] = 1
                    check(q)
            else:
                b = buckets.get(q)
                if b is None:
                    b = buckets[q] = {}
                b[domo[r]] = b.get(domo[r], 0) + 1
                check(q)
        if AP:
            for t in sup_over[r]:
                sigma_refute(t)
        else:
            rule_live(r)

    def rule_discarded(r: int) -> None:
        q = heads[r]
        if kinds[r] != DEFEATER and not d[q]:
            if TD:
                rsd_alive[q] -= 1
                if rsd_alive[q] == 0:
                    check(q)
                for s in sup_over[r]:
                    dom_alive[s] -= 1
                    if dom_alive[s] == 0 and (scnt[s] == 0 if AP else acnt[s] == 0):
                        if not unanswered[q]:
                            unanswered[q] = 1
                            check(q)
            else:
                refute(r)
        if AP:
            for t in sup_over[r]:
                sdom[t] -= 1
                if sdom[t] == 0 and scnt[t] == 0 and kinds[t] != DEFEATER:
                    h = heads[t]
                    if S[h] == UNDEC:
                        set_s(h, PLUS)
        else:
            rule_out(r)

    def rule_supported(r: int) -> None:
        if kinds[r] != DEFEATER and sdom[r] == 0:
            h = heads[r]
            if S[h] == UNDEC:
                set_s(h, PLUS)
        rule_live(r)

    def rule_unsupported(r: int) -> None:
        sigma_refute(r)
        rule_out(r)

    def drain() -> None:
        while pending:
            ev = pending.pop()
            a = ev >> 2
            code = ev & 3
            rs = occ[a]
            if rs is None:
                continue
            if code == 0:
                for r in rs:
                    c = acnt[r] - 1
                    acnt[r] = c
                    if c == 0:
                        rule_applicable(r)
            elif code == 1:
                for r in rs:
                    if not disc[r]:
                        disc[r] = 1
                        rule_discarded(r)
            elif code == 2:
                for r in rs:
                    c = scnt[r] - 1
                    scnt[r] = c
                    if c == 0:
                        rule_supported(r)
            else:
                for r in rs:
                    if not unsup[r]:
                        unsup[r] = 1
                        rule_unsupported(r)

    # initial events
    for q in range(n_lits):
        if D[q] == PLUS:
            set_d(q, PLUS)
            if AP:
                set_s(q, PLUS)
    for r in range(n_rules):
        if n_body[r] == 0:
            rule_applicable(r)
            if AP:
                rule_supported(r)
    # a literal whose condition can hold before any rule event: definite, or without rules
    for q in range(n_lits):
        if n_rsd[q] == 0 or D[q] == PLUS or D[q ^ 1] == PLUS:
            check(q)
            if AP:
                check_s(q)
    drain()

    rounds = 0
    if WF:
        while True:
            new = _unfounded_d(
                n_lits, d, D, heads, kinds, bodies, occ, rules_for, sup_over, acnt, scnt, TD, AP
            )
            new_s = (
                _unfounded_s(n_lits, S, D, heads, kinds, bodies, occ, rules_for, sup_under, acnt)
                if AP
                else []
            )
            if not new and not new_s:
                break
            rounds += 1
            for q in new:
                if not d[q]:
                    unfounded[q] = 1
                    set_d(q, MINUS)
            for q in new_s:
                if not S[q]:
                    set_s(q, MINUS)
            drain()

    out = Conclusions()
    out.D, out.d, out.S = D, d, (S if AP else d)
    out.stamp, out.dstamp, out.unfounded = stamp, dstamp, unfounded
    out.heads, out.kinds, out.bodies = heads, kinds, bodies
    out.sup_over, out.sup_under = sup_over, sup_under
    out.rules_for = rules_for  # occ is not kept: freed before the output is built
    out.propagating, out.team_defeat, out.well_founded = AP, TD, WF
    out.rounds = rounds
    return out


def _unfounded_d(n_lits, d, D, heads, kinds, bodies, occ, rules_for, sup_over, acnt, scnt, TD, AP):
    """Undecided literals outside the least fixpoint of "founded" (see the module docstring)."""
    undecided = [q for q in range(n_lits) if d[q] == UNDEC and D[q] == MINUS]
    if not undecided:
        return []
    live_cnt = acnt if not AP else scnt
    founded = bytearray(n_lits)
    fcnt: dict[int, int] = {}
    has_frule = bytearray(n_lits)
    uncovered = [0] * n_lits
    covered: set[int] = set()
    stack: list[int] = []
    for q in undecided:
        uncovered[q] = sum(1 for s in rules_for[q ^ 1] or () if live_cnt[s] == 0)

    def body_founded(r: int) -> None:
        if kinds[r] == DEFEATER:
            return
        q = heads[r]
        if d[q] != UNDEC or D[q ^ 1] == PLUS:
            return
        if TD:
            has_frule[q] = 1
            for s in sup_over[r]:
                if live_cnt[s] == 0 and s not in covered:
                    covered.add(s)
                    uncovered[q] -= 1
            ok = uncovered[q] == 0
        else:
            dom_live = sum(1 for s in sup_over[r] if live_cnt[s] == 0)
            ok = dom_live == uncovered[q]
        if ok and not founded[q]:
            founded[q] = 1
            stack.append(q)

    def start(r: int) -> None:
        c = 0
        for a in bodies[r]:
            if d[a] == MINUS:
                return
            if d[a] == UNDEC:
                c += 1
        if c == 0:
            body_founded(r)
        else:
            fcnt[r] = c

    for q in undecided:
        for r in rules_for[q] or ():
            start(r)
    # rules whose heads are decided can still be team members only for undecided heads: done above
    while stack:
        a = stack.pop()
        for r in occ[a] or ():
            c = fcnt.get(r)
            if c is None:
                continue
            c -= 1
            fcnt[r] = c
            if c == 0:
                body_founded(r)
    return [q for q in undecided if not founded[q]]


def _unfounded_s(n_lits, S, D, heads, kinds, bodies, occ, rules_for, sup_under, acnt):
    """Literals with undecided support that no founded chain of rules can support."""
    undecided = [q for q in range(n_lits) if S[q] == UNDEC and D[q] == MINUS]
    if not undecided:
        return []
    founded = bytearray(n_lits)
    fcnt: dict[int, int] = {}
    stack: list[int] = []

    def ok_rule(r: int) -> None:
        if kinds[r] == DEFEATER:
            return
        if any(acnt[s] == 0 for s in sup_under[r]):
            return
        q = heads[r]
        if S[q] == UNDEC and not founded[q]:
            founded[q] = 1
            stack.append(q)

    for q in undecided:
        for r in rules_for[q] or ():
            c = 0
            bad = False
            for a in bodies[r]:
                if S[a] == MINUS:
                    bad = True
                    break
                if S[a] == UNDEC:
                    c += 1
            if bad:
                continue
            if c == 0:
                ok_rule(r)
            else:
                fcnt[r] = c
    while stack:
        a = stack.pop()
        for r in occ[a] or ():
            c = fcnt.get(r)
            if c is None:
                continue
            c -= 1
            fcnt[r] = c
            if c == 0:
                ok_rule(r)
    return [q for q in undecided if not founded[q]]
