"""A cycle that repeats the last one's facts gets the last conclusions again (``Theory.reason``).

Differential: two copies of a theory on the same cycles, one reusing (the default) and one
recomputing every cycle (``Theory.reuse = False``), must give the same ground program, tags,
stamps, decisions, places and explanations; the reusing one must reuse exactly on the cycles
that repeat the one before (same facts in the same order, same settings) and nowhere else.
"""

from __future__ import annotations

import importlib.util
import random
import sys
from pathlib import Path

import pytest

from reasoner import Options, load_theory, native, parse_theory_text
from reasoner.bench import clutter_facts, clutter_scene, pouring_facts, pouring_theory
from reasoner.situations import load_suite
from reasoner.syntax import TheoryError

ROOT = Path(__file__).resolve().parents[2]
SUITES = sorted((ROOT / "theories" / "tests").glob("*.toml"))
ENGINES = ["python"] + (["native"] if native.available() else [])


def _program():
    """``program`` of test_native_grounding.py: everything a result says, as plain data."""
    name = "test_native_grounding"
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, mod)
    spec.loader.exec_module(mod)
    return mod.program


program = _program()


def with_repeats(cycles: list[list[str]], rng: random.Random) -> list[list[str]]:
    """The cycles, each given 1-3 times in a row (as fresh lists), and some coming back later."""
    out: list[list[str]] = []
    for facts in cycles:
        for _ in range(rng.randint(1, 3)):
            out.append(list(facts))
        if out and rng.random() < 0.3:
            out.append(list(rng.choice(cycles)))
    return out


def compare(load, cycles, options: Options, **kw) -> int:
    """Both copies on the cycles; returns how many cycles the reusing copy reused."""
    a, b = load(), load()
    b.reuse = False
    reused = 0
    prev = None
    for facts in cycles:
        ra, rb = a.reason(facts, options, **kw), b.reason(facts, options, **kw)
        pa, pb = program(ra), program(rb)
        pa["stats"].pop("reused", None)
        assert pa == pb
        assert ra.reused == (facts == prev)
        assert not rb.reused
        for lit in (ra.perform + ra.query)[:3]:
            assert ra.explain(lit).to_json() == rb.explain(lit).to_json()
        reused += ra.reused
        prev = facts
    return reused


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("suite_path", SUITES, ids=lambda p: p.stem)
def test_shipped_theories_on_repeated_situations(suite_path, engine):
    suite = load_suite(suite_path)
    paths = [str(p) for p in suite.theory]
    cycles = with_repeats([list(s.facts) for s in suite.situations], random.Random(5))
    options = Options(engine=engine)
    assert compare(lambda: load_theory(paths), cycles, options) > 0
    goals = {"goals": ("P_", "Q_"), "demand_min_facts": 0}
    assert compare(lambda: load_theory(paths), cycles, options, **goals) > 0


@pytest.mark.parametrize("engine", ENGINES)
def test_the_control_cycle_bench_with_repeats(engine):
    rng = random.Random(8)
    cycles = with_repeats([pouring_facts(rng) for _ in range(30)], rng)
    text = pouring_theory()
    n = compare(lambda: parse_theory_text(text, "t.dfl"), cycles, Options(engine=engine))
    assert n == sum(x == y for x, y in zip(cycles[1:], cycles, strict=False))


@pytest.mark.parametrize("engine", ENGINES)
def test_a_cluttered_scene_with_repeats(engine):
    pour = [str(ROOT / "theories" / "pour.dfl")]
    rng = random.Random(21)
    scene = clutter_scene(10, rng)
    cycles = with_repeats([clutter_facts(scene, rng) for _ in range(5)], rng)
    kw = {"goals": ("P_", "Q_"), "demand_min_facts": 0}
    assert compare(lambda: load_theory(pour), cycles, Options(engine=engine), **kw) > 0


def test_a_repeat_does_no_work_and_says_so():
    th = parse_theory_text(pouring_theory(), "t.dfl")
    facts = pouring_facts(random.Random(1))
    first = th.reason(facts)
    again = th.reason(list(facts))
    assert not first.reused and "reused" not in first.stats()
    assert again.reused and again.stats()["reused"] is True
    assert again.timings["ground_ms"] == again.timings["infer_ms"] == 0.0
    assert again.concl is first.concl  # nothing grounded or inferred anew
    assert first.timings["ground_ms"] > 0.0  # the first one's timings are left as they were


def test_what_is_not_a_repeat():
    """Another order, other settings or goals, another engine, or the caller's list changed after
    the call: each reasons anew (and agrees with a copy that never reuses)."""
    th = parse_theory_text(pouring_theory(), "t.dfl")
    ref = parse_theory_text(pouring_theory(), "t.dfl")
    ref.reuse = False
    facts = pouring_facts(random.Random(2))
    calls = [
        (facts[::-1], Options(), None),
        (facts, Options(ambiguity="blocking"), None),
        (facts, Options(), ("P_",)),
        (facts, Options(engine="python"), None),
    ]
    for fs, opts, goals in calls:
        kw = {"goals": goals, "demand_min_facts": 0} if goals else {}
        th.reason(facts)  # each variant right after the plain call it differs from
        got = th.reason(fs, opts, **kw)
        assert not got.reused
        assert program(got) == program(ref.reason(fs, opts, **kw))
    mine = list(facts)
    th.reason(mine)
    assert th.reason(list(mine)).reused
    mine[-1] = "-" + mine[-1] if not mine[-1].startswith("-") else mine[-1][1:]
    got = th.reason(mine)
    assert not got.reused
    assert program(got) == program(ref.reason(mine))


def test_a_refused_fact_leaves_the_last_result_reusable():
    th = parse_theory_text(pouring_theory(), "t.dfl")
    facts = pouring_facts(random.Random(3))
    first = th.reason(facts)
    with pytest.raises(TheoryError):
        th.reason([*facts, "bad((fact"])
    assert th.reason(list(facts)).concl is first.concl


def test_reuse_off_recomputes_every_cycle():
    th = parse_theory_text(pouring_theory(), "t.dfl")
    th.reuse = False
    facts = pouring_facts(random.Random(4))
    a, b = th.reason(facts), th.reason(facts)
    assert not b.reused and b.concl is not a.concl


def test_a_long_list_is_not_looked_for_again():
    """Above ``REUSE_MAX_FACTS`` facts (a cluttered scene's list goes to the fact store, which
    takes only what changed) a repeat reasons anew, and nothing of the list is kept."""
    from reasoner.theory import REUSE_MAX_FACTS

    th = load_theory([str(ROOT / "theories" / "pour.dfl")])
    rng = random.Random(6)
    scene = clutter_scene(40, rng)
    facts = clutter_facts(scene, rng)
    assert len(facts) > REUSE_MAX_FACTS
    kw = {"goals": ("P_", "Q_"), "demand_min_facts": 0}
    first = th.reason(facts, **kw)
    again = th.reason(list(facts), **kw)
    assert not again.reused and th._last is None
    assert program(again) == program(first)
    small = facts[:50]
    th.reason(small, **kw)
    assert th.reason(list(small), **kw).reused
