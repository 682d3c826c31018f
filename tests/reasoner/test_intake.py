"""The compiled fact intake and store (``kbs_native.FactIntake``, ``FactStore``) against the
Python store.

What the fast grammar reads must be what ``syntax.parse_literal`` reads (everything else goes
to Python); the compiled store must hold the same tables, in the same order, and answer every
lookup alike, as the Python one, over any sequence of cycles, engines switched in between (the
facts handed over, order kept), Literal facts and refused facts included; and goal-directed
reasoning on a cluttered scene must come out the same on both engines.
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reasoner import Options, load_theory
from reasoner.bench import clutter_facts, clutter_scene
from reasoner.factstore import FactStore
from reasoner.native import available, fact_intake, fact_store
from reasoner.syntax import Literal, TheoryError, parse_literal

needs_native = pytest.mark.skipif(not available(), reason="the native engine is not built here")
ROOT = Path(__file__).resolve().parents[2]
PIDS = {("p", 2): 0, ("-p", 2): 1, ("q", 1): 2, ("-q", 1): 3, ("r", 0): 4}


def _parse(f: str | Literal) -> tuple[str, tuple]:
    """Theory._fact's shape: (canonical text, (predicate number or None, arguments))."""
    lit = f if isinstance(f, Literal) else parse_literal(f)
    return str(lit), (PIDS.get(lit.signature), lit.args)


def _state(s: FactStore) -> tuple:
    """Everything a store's readers see, orders included."""
    return (
        s.tables(),
        s.counts(),
        list(s.counts()),
        s.distinct(),
        s.loose_goals(("P_",)),
        sorted(map(str, s.given())),
    )


def _store(compiled: bool) -> FactStore:
    pids = dict(PIDS)
    return FactStore(_parse, pids, fact_store(pids, _parse) if compiled else None)


@needs_native
@settings(max_examples=3000, derandomize=True, deadline=None)
@given(st.text(alphabet="pq_aZ09 \t-:.,()?é\n#", max_size=14))
def test_what_the_fast_grammar_reads_python_reads_alike(text: str) -> None:
    intake = fact_intake()
    _, added = intake.update([text])
    assert [f for f, _ in added] == [text]
    parsed = added[0][1]
    if parsed is None:
        return  # Python parses it, diagnostics and all
    canon, name, args = parsed
    lit = parse_literal(text)
    assert (canon, name, args) == (str(lit), lit.signature[0], lit.args)


@needs_native
def test_the_fast_grammar_reads_the_usual_facts() -> None:
    intake = fact_intake()
    _, added = intake.update(["near(c0,c1)", " -near ( c1 , c0 ) ", "Thing", "on(dfl:cup.n-1,t)"])
    assert sorted(p for _, p in added) == [
        ("-near(c1,c0)", "-near", ("c1", "c0")),
        ("Thing", "Thing", ()),
        ("near(c0,c1)", "near", ("c0", "c1")),
        ("on(dfl:cup.n-1,t)", "on", ("dfl:cup.n-1", "t")),
    ]


@needs_native
def test_the_intake_returns_the_changes_in_text_order() -> None:
    intake = fact_intake()
    assert intake.update(["b", "a", "b"]) == ([], [("a", ("a", "a", ())), ("b", ("b", "b", ()))])
    dropped, added = intake.update(["c", "a", "p(?x)"])
    assert dropped == ["b"] and added == [("c", ("c", "c", ())), ("p(?x)", None)]
    assert intake.update([Literal("a")]) is None and len(intake) == 3  # declined, unchanged
    assert intake.update(("a",)) is None  # only a list
    assert sorted(intake.given()) == ["a", "c", "p(?x)"]


FACTS = ["p(a,b)", "p(a, b)", "p(b,a)", "-p(a,b)", "q(a)", "-q(b)", "r", "r()", "x(a)", "P_go"]
FACTS += ["P_go(a)", "-P_x", "p(a,é)", "q(\ta)", Literal("q", ("b",)), Literal("x", ("a",))]
BAD = ["p(?x,a)", "p((", ""]


@needs_native
@settings(
    max_examples=300, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    st.lists(
        st.tuples(
            st.lists(st.sampled_from(FACTS + BAD), max_size=12),
            st.booleans(),
            st.lists(st.sampled_from([(0, (0,)), (0, (1,)), (1, (0, 1)), (2, ())]), max_size=2),
        ),
        min_size=1,
        max_size=12,
    )
)
def test_the_compiled_store_is_the_python_one(cycles) -> None:
    py = _store(False)
    nat = _store(True)
    for facts, compiled, lookups in cycles:
        outcome = []
        answers = []
        for store, native in ((py, False), (nat, compiled)):
            try:
                store.update(list(facts), native=native)
                outcome.append("ok")
            except TheoryError as err:
                outcome.append(str(err))
            keys = [(pid, pos, (a,) * len(pos)) for pid, pos in lookups for a in "ab"]
            answers.append([list(store.lookup(*k)) for k in keys])
        assert outcome[0] == outcome[1]
        assert answers[0] == answers[1]
        assert _state(py) == _state(nat)


def test_a_refused_fact_leaves_the_store_as_it_was() -> None:
    for compiled in (False, True) if available() else (False,):
        s = _store(compiled)
        s.update(["p(a,b)", "q(a)"], native=True)
        before = _state(s)
        with pytest.raises(TheoryError):
            s.update(["q(a)", "q(b)", "p(?x,b)"], native=True)
        assert _state(s) == before
        s.update(["q(b)"], native=True)  # and the next cycle applies from there
        assert s.counts() == {0: 0, 2: 1} and s.distinct() == 1


@needs_native
def test_goal_directed_clutter_cycles_the_same_on_both_engines() -> None:
    """Separate theories per engine, and one theory switching engine every few cycles."""
    py = load_theory([ROOT / "theories" / "pour.dfl"])
    nat = load_theory([ROOT / "theories" / "pour.dfl"])
    both = load_theory([ROOT / "theories" / "pour.dfl"])
    rng = random.Random(3)
    scene = clutter_scene(16, rng)
    goals = ("P_", "Q_")
    for k in range(12):
        facts = clutter_facts(scene, rng)
        a = py.reason(facts, Options(engine="python"), goals=goals)
        b = nat.reason(facts, Options(engine="native"), goals=goals)
        c = both.reason(facts, Options(engine="native" if k % 3 else "python"), goals=goals)
        ja, jb, jc = a.to_json(), b.to_json(), c.to_json()
        for j in (ja, jb, jc):
            j.pop("stats")
        assert ja == jb == jc
        assert list(a.concl.heads) == list(b.concl.heads) == list(c.concl.heads)
        assert bytes(a.concl.d) == bytes(b.concl.d) and list(a.concl.stamp) == list(b.concl.stamp)
        for lit in ja["+d"][:6]:
            assert a.explain(lit).to_text() == b.explain(lit).to_text()
