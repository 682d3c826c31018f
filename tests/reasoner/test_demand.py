"""Goal-directed grounding (reasoner/demand.py) against grounding everything.

Random first-order theories (templates with variables and constants, strict and defeasible rules,
defeaters, superiority between templates, ground rules, facts of both signs): in all eight
variants, every goal literal's tags (+D/-D/+d/-d and support) must be those of the whole theory,
while the goal-directed program keeps no more rules. Then the pouring theory on a cluttered scene.
"""

from __future__ import annotations

import itertools
import random
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reasoner import Options, load_theory, parse_theory_text
from reasoner.bench import clutter_facts, clutter_scene
from reasoner.demand import rewrite, sips
from reasoner.engine import MINUS, PLUS
from reasoner.syntax import Literal

ROOT = Path(__file__).resolve().parents[2]
VARIANTS = list(itertools.product(("blocking", "propagating"), (True, False), (True, False)))
PREDS = {"P_go": 1, "P_to": 2, "p": 1, "q": 2, "r": 2, "s": 1}
CONSTS = ["a", "b", "c"]
VARS = ["?x", "?y", "?z"]
ARROW = {"strict": "->", "defeasible": "=>", "defeater": "~>"}


def _lit(draw, pred: str, terms) -> str:
    args = [draw(terms) for _ in range(PREDS[pred])]
    neg = "-" if draw(st.integers(0, 3)) == 0 else ""
    return f"{neg}{pred}({','.join(args)})"


@st.composite
def templates(draw):
    """A rule whose head variables all occur in its body."""
    body_terms = st.sampled_from(VARS + CONSTS[:1])
    body = [
        _lit(draw, draw(st.sampled_from(sorted(PREDS))), body_terms)
        for _ in range(draw(st.integers(1, 3)))
    ]
    bound = sorted({a for b in body for a in b[b.index("(") + 1 : -1].split(",") if a in VARS})
    head_terms = st.sampled_from(bound + CONSTS[:1])
    head = _lit(draw, draw(st.sampled_from(sorted(PREDS))), head_terms)
    kind = draw(st.sampled_from(["strict", "defeasible", "defeasible", "defeater"]))
    return kind, body, head


@st.composite
def theories(draw):
    rules = draw(st.lists(templates(), min_size=1, max_size=8))
    ground_terms = st.sampled_from(CONSTS)
    facts = list(
        dict.fromkeys(
            _lit(draw, draw(st.sampled_from(sorted(PREDS))), ground_terms)
            for _ in range(draw(st.integers(0, 10)))
        )
    )
    statics = [
        (
            draw(st.sampled_from(["strict", "defeasible"])),
            [_lit(draw, draw(st.sampled_from(sorted(PREDS))), ground_terms)],
            _lit(draw, draw(st.sampled_from(sorted(PREDS))), ground_terms),
        )
        for _ in range(draw(st.integers(0, 2)))
    ]
    n = len(rules)
    pairs = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=4))
    sup = sorted({(f"t{i}", f"t{j}") for i, j in pairs if i != j})
    return rules, statics, facts, sup


def to_dfl(rules, statics, sup) -> str:
    lines = [f"t{i}: {', '.join(b)} {ARROW[k]} {h}" for i, (k, b, h) in enumerate(rules)]
    lines += [f"g{i}: {', '.join(b)} {ARROW[k]} {h}" for i, (k, b, h) in enumerate(statics)]
    lines += [f"{a} > {b}" for a, b in sup]
    return "\n".join(lines) + "\n"


def goal_tags(res) -> dict[str, set[str]]:
    """Tags of every goal literal the result knows, support included."""
    c = res.concl
    out = {}
    for i in res.literal_ids():
        t = res.texts[i]
        if t.lstrip("-").startswith("P_"):
            tags = res.tags_of(i)
            if c.S[i] == PLUS:
                tags.add("+S")
            elif c.S[i] == MINUS:
                tags.add("-S")
            out[t] = tags
    return out


@pytest.mark.parametrize(("ambiguity", "td", "wf"), VARIANTS)
@settings(
    max_examples=250, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(theories())
def test_goal_tags_match_the_whole_theory(ambiguity, td, wf, theory):
    rules, statics, facts, sup = theory
    th = parse_theory_text(to_dfl(rules, statics, sup), "random.dfl")
    opts = Options(ambiguity=ambiguity, team_defeat=td, well_founded=wf)
    full = th.reason(facts, opts)
    dem = th.reason(facts, opts, goals=("P_",), demand_min_facts=0)
    want, got = goal_tags(full), goal_tags(dem)
    # a goal literal the goal-directed program never meets has no rule either way
    absent = {t: tags for t, tags in want.items() if t not in got}
    for t, tags in absent.items():
        assert "+d" not in tags and "+D" not in tags, (t, to_dfl(rules, statics, sup), facts)
    assert {t: want[t] for t in got} == got, (to_dfl(rules, statics, sup), facts)
    assert len(dem.concl.heads) <= len(full.concl.heads)
    assert dem.perform == full.perform


def test_sips_puts_bound_and_small_literals_first():
    body = (
        Literal("Container", ("?s",)),
        Literal("near", ("?s", "?d")),
        Literal("SourceRole", ("?s",)),
        Literal("DestinationRole", ("?d",)),
    )
    # without sizes: the most bound arguments, in the written order otherwise
    assert sips(body, set()) == [0, 2, 1, 3]
    sizes = {
        ("Container", 1): 40,
        ("near", 2): 500,
        ("SourceRole", 1): 1,
        ("DestinationRole", 1): 1,
    }
    assert sips(body, set(), sizes) == [2, 0, 3, 1]


def test_rewrite_demands_pairs_of_the_roles_only():
    th = load_theory([ROOT / "theories" / "pour.dfl"])
    sizes = {
        ("Container", 1): 40,
        ("near", 2): 500,
        ("SourceRole", 1): 1,
        ("DestinationRole", 1): 1,
    }
    rw = rewrite(th.templates, [], ("P_", "Q_"), sizes)
    # a goal's rule asks for near() with the source bound, never for every pair of objects
    assert "ff" not in rw.demanded[("near", 2)]
    assert rw.demanded[("P_increaseTilting", 1)] == ["f"]


def test_clutter_cycle_same_decision_fewer_rules():
    th = load_theory([ROOT / "theories" / "pour.dfl"])
    rng = random.Random(5)
    scene = clutter_scene(20, rng)
    for _ in range(20):
        facts = clutter_facts(scene, rng)
        full = th.reason(facts)
        dem = th.reason(facts, goals=("P_", "Q_"))
        assert dem.stats()["grounding"] == "goals"
        assert (dem.perform, dem.query) == (full.perform, full.query)
        assert len(dem.concl.heads) * 5 < len(full.concl.heads)
        for p in full.perform:
            a = full.explain("P_" + p).to_text().splitlines()
            b = dem.explain("P_" + p).to_text().splitlines()
            assert a[0].split(":")[0] == b[0].split(":")[0]  # the literal and its tags
            for line in b:  # a fact is cited at its place among the facts given
                if "<facts>:" in line:
                    k, lit = line.split("<facts>:")[1].split(": -> ")
                    assert facts[int(k) - 1] == lit


def test_small_cycles_ground_everything():
    """Below the threshold a goal-directed call is the plain one (the pouring loop's size)."""
    th = load_theory([ROOT / "theories" / "pour.dfl"])
    facts = ["SourceRole(cup)", "DestinationRole(bowl)", "-near(cup,bowl)"]
    a = th.reason(facts)
    b = th.reason(facts, goals=("P_", "Q_"))
    ja, jb = a.to_json(), b.to_json()
    sa, sb = ja.pop("stats"), jb.pop("stats")
    assert ja == jb
    assert (sa["grounding"], sb["grounding"]) == ("whole", "whole")


def test_a_swapped_in_theory_is_prepared_on_the_old_ones_facts():
    old = load_theory([ROOT / "theories" / "pour.dfl"])
    rng = random.Random(9)
    scene = clutter_scene(15, rng)
    facts = clutter_facts(scene, rng)
    before = old.reason(facts, goals=("P_", "Q_"))
    new = load_theory([ROOT / "theories" / "pour.dfl"])
    new.prepare_like(old)
    # the store holds the old theory's last facts and the joins are planned for them
    assert new._store is not None and new._store.distinct() == old._store.distinct()
    assert list(new._demand_grounders) == [("P_", "Q_")]
    planned = new._demand_grounders[("P_", "Q_")]
    after = new.reason(facts, goals=("P_", "Q_"))
    assert new._demand_grounders[("P_", "Q_")] is planned  # not planned again
    assert (after.perform, after.query) == (before.perform, before.query)
    assert after.to_json()["+d"] == before.to_json()["+d"]
