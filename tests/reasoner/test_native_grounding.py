"""The compiled grounder (``kbs_native.Grounder``, native/src/ground.rs) against the Python one.

Differential: on the same inputs both grounders must give the same instances in the same order
(the order decides rule numbers, proofs and explanations downstream), the same model (every
predicate's atoms, in order) and take the same facts; and ``Theory.reason`` with each must give
the same ground program (heads, kinds, bodies, literal ids and texts, rule origins), the same
tags and the same places of the facts. Inputs: random first-order theories (those of
``test_demand.py``), the propositional theories of ``test_differential.py`` lifted so that their
ground rules feed templates, the shipped theories on their situation files, and cluttered
scenes, both whole and goal-directed.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import random
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from reasoner import Options, load_theory, native, parse_theory_text
from reasoner.bench import clutter_facts, clutter_scene, pouring_facts, pouring_theory
from reasoner.demand import DemandGrounder
from reasoner.situations import load_suite
from reasoner.syntax import TheoryError, parse_literal

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(not native.available(), reason="kbs_native is not built here")


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault(name, mod)
    spec.loader.exec_module(mod)
    return mod


demand_tests = _module("test_demand")
naive_dl = _module("naive_dl")
diff_tests = _module("test_differential")


# -- comparing ---------------------------------------------------------------------------------


def python_model(rels) -> dict[int, list[tuple]]:
    return {p: list(r.all) for p, r in enumerate(rels) if r.all}


def same_grounding(theory, facts) -> None:
    """The whole theory's grounding by both grounders on these facts."""
    g = theory.grounder
    atoms = [theory._fact(f)[1] for f in dict.fromkeys(facts)]
    want_out, rels, want_taken = g.ground_model(atoms)
    got_out, got_model, got_taken = theory.compiled_grounder().ground_model(atoms)
    assert got_out == want_out
    assert got_model == python_model(rels)
    assert got_taken == [] and want_taken == set()


def same_demand_grounding(theory, facts, goals=("P_",)) -> None:
    """A goal-directed program's grounding by both, loading from one compiled store."""
    store = theory._new_store()
    store.update(list(facts), native=True)
    assert store.compiled_tables() is not None
    dg = DemandGrounder(theory.grounder, theory._static_rules, goals, store.counts())
    want_out, rels, want_taken = dg.grounder.ground_model([], dg.loaders, store)
    got_out, got_model, got_taken = theory.compiled_grounder(dg).ground_model(
        None, store.compiled_tables()
    )
    assert got_out == want_out
    assert got_model == python_model(rels)
    assert set(got_taken) == want_taken and len(got_taken) == len(want_taken)


def program(res) -> dict:
    c = res.concl
    stats = {k: v for k, v in res.stats().items() if not k.endswith("_ms")}
    return {
        "heads": list(c.heads),
        "kinds": list(c.kinds),
        "bodies": [tuple(b) for b in c.bodies],
        "n": (res.n_static, res.n_fact_end),
        "origin": list(res.inst_origin),
        "texts": list(res.texts[: len(c.D)]),
        "extra": res.extra_id_map(),
        "tags": (bytes(c.D), bytes(c.d), bytes(c.S), bytes(c.unfounded)),
        "stamps": (list(c.stamp), list(c.dstamp)),
        "perform": res.perform,
        "query": res.query,
        "stats": stats,
        "places": res.fact_places() if res.fact_places is not None else None,
        "rules": [dataclasses.astuple(res.rule_info(r)) for r in range(len(c.heads))],
    }


def same_reasoning(text_or_paths, cycles, options=None, goals=None, demand_min_facts=0) -> list:
    """Two copies of a theory, one grounding natively, one in Python, on the same cycles."""

    def load():
        if isinstance(text_or_paths, str):
            return parse_theory_text(text_or_paths, "t.dfl")
        return load_theory(text_or_paths)

    a, b = load(), load()
    b.native_grounding = False
    opts = options or Options()
    out = []
    for facts in cycles:
        kw = {"goals": goals, "demand_min_facts": demand_min_facts} if goals else {}
        ra, rb = a.reason(facts, opts, **kw), b.reason(facts, opts, **kw)
        pa, pb = program(ra), program(rb)
        assert pa == pb
        out.append(ra)
    # the native copy did ground natively (else this compares the Python grounder with itself)
    if a.grounder is not None:
        if goals:
            assert a._demand_grounders[goals].compiled
            assert b._demand_grounders[goals].compiled is None
        else:
            assert a._compiled
            assert b._compiled is None
    return out


# -- random first-order theories ---------------------------------------------------------------


@settings(
    max_examples=300, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(demand_tests.theories())
def test_random_theories_ground_alike(theory):
    rules, statics, facts, sup = theory
    th = parse_theory_text(demand_tests.to_dfl(rules, statics, sup), "random.dfl")
    same_grounding(th, facts)
    same_demand_grounding(th, facts)


@pytest.mark.parametrize(("ambiguity", "td", "wf"), demand_tests.VARIANTS[::3])
@settings(
    max_examples=120, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(demand_tests.theories(), st.randoms(use_true_random=False))
def test_random_theories_reason_alike(ambiguity, td, wf, theory, rnd):
    rules, statics, facts, sup = theory
    text = demand_tests.to_dfl(rules, statics, sup)
    opts = Options(ambiguity=ambiguity, team_defeat=td, well_founded=wf)
    # three cycles: the facts, a shuffled subset, the facts again (state kept between cycles)
    sub = [f for f in facts if rnd.random() < 0.6]
    rnd.shuffle(sub)
    cycles = [facts, sub, facts]
    same_reasoning(text, cycles, opts)
    same_reasoning(text, cycles, opts, goals=("P_",))


@st.composite
def lifted(draw):
    """A theory of ``test_differential.py`` with some rules lifted into templates over
    ``z(?v)``, so that ground rules (counted down) and templates feed each other."""
    rules, facts, sup = draw(diff_tests.theories())
    lift = [draw(st.booleans()) for _ in rules]
    lines = []
    for i, ((kind, body, head), up) in enumerate(zip(rules, lift, strict=True)):
        b = (["z(?v)"] if up else []) + list(body)
        lines.append(f"r{i}: {', '.join(b)} {diff_tests.ARROW[kind]} {head}")
    lines += [f">> {f}" for f in facts]
    lines += [f"{a} > {b}" for a, b in sup]
    zs = draw(st.lists(st.sampled_from(["z(k1)", "z(k2)", "z(k3)", "-z(k1)"]), unique=True))
    return "\n".join(lines) + "\n", zs


@settings(
    max_examples=300, derandomize=True, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(lifted())
def test_propositional_theories_lifted_ground_alike(case):
    text, zs = case
    th = parse_theory_text(text, "lifted.dfl")
    if th.grounder is None:
        return  # nothing lifted: no template
    same_grounding(th, zs)
    same_reasoning(text, [zs, zs[:1], zs])


# -- the shipped theories, the bench, cluttered scenes -----------------------------------------


SUITES = sorted((ROOT / "theories" / "tests").glob("*.toml"))


@pytest.mark.parametrize("suite_path", SUITES, ids=lambda p: p.stem)
def test_shipped_theories_on_their_situations(suite_path):
    suite = load_suite(suite_path)
    cycles = [list(s.facts) for s in suite.situations]
    paths = [str(p) for p in suite.theory]
    th = load_theory(paths)
    for facts in cycles:
        same_grounding(th, facts)
        same_demand_grounding(th, facts, ("P_", "Q_"))
    same_reasoning(paths, cycles)
    same_reasoning(paths, cycles, goals=("P_", "Q_"))


def test_the_control_cycle_bench():
    rng = random.Random(3)
    cycles = [pouring_facts(rng) for _ in range(60)]
    same_reasoning(pouring_theory(), cycles)


@pytest.mark.parametrize("n", [2, 10, 20, 40])
def test_cluttered_scenes(n):
    pour = [str(ROOT / "theories" / "pour.dfl")]
    rng = random.Random(11 + n)
    scene = clutter_scene(n, rng)
    cycles = [clutter_facts(scene, rng) for _ in range(6 if n < 40 else 4)]
    res = same_reasoning(pour, cycles, goals=("P_", "Q_"), demand_min_facts=0)
    assert all(r.stats()["grounding"] == "goals" for r in res)
    th = load_theory(pour)
    for facts in cycles[:2]:
        same_demand_grounding(th, facts, ("P_", "Q_"))
    if n <= 20:
        same_reasoning(pour, cycles[:3])
        same_grounding(th, cycles[0])


def test_switching_engines_between_cycles_keeps_the_program():
    """The store and the grounders follow an engine switched from cycle to cycle."""
    pour = [str(ROOT / "theories" / "pour.dfl")]
    rng = random.Random(5)
    scene = clutter_scene(12, rng)
    a, b = load_theory(pour), load_theory(pour)
    b.native_grounding = False
    for k in range(8):
        facts = clutter_facts(scene, rng)
        opts = Options(engine="python" if k % 3 == 1 else "native")
        ra = a.reason(facts, opts, goals=("P_", "Q_"), demand_min_facts=0)
        rb = b.reason(facts, Options(), goals=("P_", "Q_"), demand_min_facts=0)
        pa, pb = program(ra), program(rb)
        pa["stats"].pop("engine"), pb["stats"].pop("engine")
        assert pa == pb, k


# -- where the compiled grounder does not run ---------------------------------------------------


def test_a_literal_too_long_for_the_compiled_plans_grounds_in_python():
    args = ",".join(f"?x{i}" for i in range(17))
    consts = ",".join(f"c{i}" for i in range(17))
    th = parse_theory_text(f"p({args}) => q({args})\n", "long.dfl")
    assert th.compiled_grounder() is None
    res = th.reason([f"p({consts})"])
    assert "+d" in res.tags(f"q({consts})")


def test_without_the_core_the_python_grounder_runs(monkeypatch):
    th = parse_theory_text(pouring_theory(), "pour_bench.dfl")
    facts = pouring_facts(random.Random(1))
    want = program(th.reason(facts))
    monkeypatch.setattr(native, "module", lambda: None)
    th2 = parse_theory_text(pouring_theory(), "pour_bench.dfl")
    got = th2.reason(facts)
    assert got.stats()["engine"] == "python"
    assert th2.compiled_grounder() is None
    assert got.perform == want["perform"] and got.query == want["query"]


def test_the_compiled_work_is_linear_in_the_output():
    """A chain of n edges closed transitively: tuples touched grow as the instances do."""
    th = parse_theory_text("e(?x,?y) -> t(?x,?y)\nt(?x,?y), e(?y,?z) -> t(?x,?z)\n", "chain.dfl")
    cg = th.compiled_grounder()
    per = []
    for n in (20, 40, 80):
        facts = [f"e(n{i},n{i + 1})" for i in range(n)]
        before = cg.work
        out, _, _ = cg.ground_model([th._fact(f)[1] for f in facts])
        assert len(out) == n + n * (n - 1) // 2
        per.append((cg.work - before) / len(out))
    assert max(per) < 4 * min(per)


def test_facts_in_two_spellings_as_literals_and_refused():
    """The compiled path reads the facts as given as ``_reason`` does: distinct canonical texts
    in the order first given, a Literal parsed, a bad fact refused with the same error."""
    text = pouring_theory()
    facts = pouring_facts(random.Random(2))
    respelled = [f.replace(",", ", ") for f in facts if "," in f][:3]
    given = respelled + facts + [parse_literal(facts[-1]), facts[0]]
    same_reasoning(text, [given, facts, given])
    native_th, python_th = parse_theory_text(text, "t.dfl"), parse_theory_text(text, "t.dfl")
    python_th.native_grounding = False
    for bad in ("near(a", "p(?x)", parse_literal("q(?y)", True)):
        errors = []
        for th in (native_th, python_th):
            with pytest.raises(TheoryError) as err:
                th.reason([*facts, bad])
            errors.append(str(err.value))
        assert errors[0] == errors[1]
    # a refused cycle leaves nothing behind: the next one is as it would have been
    assert program(native_th.reason(facts)) == program(python_th.reason(facts))
    assert native_th._compiled


def test_threads_reasoning_on_one_theory_share_its_compiled_grounder():
    """The service's workers call one theory's ``reason`` at once; the compiled grounder keeps
    its cycle's state, so calls take turns (a fact read by Python in the middle of one, where
    the interpreter may switch threads, must not let another in)."""
    import threading

    th = parse_theory_text(pouring_theory(), "t.dfl")
    ref = parse_theory_text(pouring_theory(), "t.dfl")
    ref.native_grounding = False
    rng = random.Random(9)
    # new spellings every cycle, so every fact is read by Python (no cache hit)
    cycles = [
        [f.replace(",", "," + " " * (k % 7 + 1)) for f in pouring_facts(rng)] for k in range(120)
    ]
    want = [program(ref.reason(c)) for c in cycles]
    got: dict[int, dict] = {}
    errors: list[BaseException] = []

    def work(ks):
        try:
            for k in ks:
                got[k] = program(th.reason(cycles[k]))
        except BaseException as e:  # noqa: BLE001 (reported below)
            errors.append(e)

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        threads = [threading.Thread(target=work, args=(range(i, 120, 4),)) for i in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(old)
    assert not errors, errors
    assert [got[k] for k in range(120)] == want
