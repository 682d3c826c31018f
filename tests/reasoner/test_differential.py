"""Differential test: the engine against the naive reading of the definitions (naive_dl.py).

Thousands of random small propositional theories (strict rules, defeasible rules, defeaters,
facts, superiority), in all eight variants; every literal's +D/-D/+d/-d (and support) must agree.
The theories go through the DFL text, so the parser is exercised too.
"""

from __future__ import annotations

import importlib.util
import itertools
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reasoner import Options, parse_theory_text
from reasoner.engine import MINUS, PLUS
from reasoner.native import available

needs_native = pytest.mark.skipif(not available(), reason="the native engine is not built here")

_spec = importlib.util.spec_from_file_location("naive_dl", Path(__file__).with_name("naive_dl.py"))
naive_dl = importlib.util.module_from_spec(_spec)
sys.modules["naive_dl"] = naive_dl
_spec.loader.exec_module(naive_dl)

ATOMS = ["a", "b", "c", "d"]
ARROW = {"strict": "->", "defeasible": "=>", "defeater": "~>"}
VARIANTS = list(itertools.product(("blocking", "propagating"), (True, False), (True, False)))

literal = st.builds(lambda a, n: ("-" if n else "") + a, st.sampled_from(ATOMS), st.booleans())
rule = st.tuples(
    st.sampled_from(["strict", "defeasible", "defeasible", "defeater"]),
    st.lists(literal, max_size=2, unique=True),
    literal,
)


@st.composite
def theories(draw):
    rules = draw(st.lists(rule, min_size=1, max_size=12))
    facts = draw(st.lists(literal, max_size=2, unique=True))
    n = len(rules)
    # superiority matters only between rules with complementary heads: draw mostly those
    conflicts = [
        (i, j)
        for i in range(n)
        for j in range(n)
        if i != j and rules[i][2] == naive_dl.comp(rules[j][2])
    ]
    pairs = draw(st.lists(st.sampled_from(conflicts), max_size=4)) if conflicts else []
    pairs += draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=2))
    sup = sorted({(f"r{i}", f"r{j}") for i, j in pairs if i != j})
    return rules, facts, sup


def to_dfl(rules, facts, sup) -> str:
    lines = [
        f"r{i}: {', '.join(body)} {ARROW[kind]} {head}"
        for i, (kind, body, head) in enumerate(rules)
    ]
    lines += [f">> {f}" for f in facts]
    lines += [f"{a} > {b}" for a, b in sup]
    return "\n".join(lines) + "\n"


def check(rules, facts, sup, ambiguity, td, wf, engine="python"):
    nrules = [naive_dl.NRule(f"r{i}", k, frozenset(b), h) for i, (k, b, h) in enumerate(rules)]
    nrules += [naive_dl.NRule(f"f{i}", "strict", frozenset(), f) for i, f in enumerate(facts)]
    want = naive_dl.naive_conclusions(nrules, sup, ambiguity, td, wf)
    theory = parse_theory_text(to_dfl(rules, facts, sup), "random.dfl")
    opts = Options(ambiguity=ambiguity, team_defeat=td, well_founded=wf, engine=engine)
    res = theory.reason([], opts)
    assert res.stats()["engine"] == engine
    c = res.concl
    texts = res.texts
    got = {k: set() for k in want}
    for i in res.literal_ids():
        t = texts[i]
        for key, arr in (("D", c.D), ("d", c.d), ("S", c.S)):
            if arr[i] == PLUS:
                got["+" + key].add(t)
            elif arr[i] == MINUS:
                got["-" + key].add(t)
    assert got == want, to_dfl(rules, facts, sup)


#: The engines under test: the pure-Python one always, the compiled core where it is built.
ENGINES = ["python", pytest.param("native", marks=needs_native)]


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize(("ambiguity", "td", "wf"), VARIANTS)
@settings(
    max_examples=700, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(theories())
def test_engine_matches_naive_definitions(engine, ambiguity, td, wf, theory):
    rules, facts, sup = theory
    check(rules, facts, sup, ambiguity, td, wf, engine)
