"""Grounding: least-model reachability, joins, negation as its own predicate, linear work."""

from __future__ import annotations

from reasoner import Options, parse_theory_text
from reasoner.grounding import Grounder
from reasoner.syntax import BODY, HEAD, parse_sources


def grounder(src: str) -> Grounder:
    parsed = parse_sources([("g.dfl", src, None)])
    return Grounder(parsed.templates, [(g[HEAD], g[BODY]) for g in parsed.ground], count_work=True)


def atoms(g: Grounder, *texts: str):
    from reasoner import parse_literal

    return [g.fact_atom(parse_literal(t)) for t in texts]


def test_only_reachable_instances_and_ground_rules_as_horn_clauses():
    g = grounder("r: p(?x), q(?x) => s(?x)\nt: s(?x) => u(?x)\ng1: a => p(k)\n>> q(k)\n")
    inst = g.ground(atoms(g, "p(m)"))
    assert inst == []  # q(m) is unreachable; p(k) needs `a`, which nothing gives
    inst = g.ground(atoms(g, "p(m)", "q(m)", "a"))
    heads = sorted(h for _, h, _ in inst)
    assert heads == ["s(k)", "s(m)", "u(k)", "u(m)"]


def test_repeated_variables_and_constants_in_patterns():
    g = grounder("r: e(?x,?x), f(?x, c) => loop(?x)\n")
    inst = g.ground(atoms(g, "e(a,a)", "e(a,b)", "f(a,c)", "f(b,c)", "e(b,b)", "f(b,d)"))
    assert sorted(h for _, h, _ in inst) == ["loop(a)", "loop(b)"]


def test_instance_bodies_are_canonical_texts():
    g = grounder("r: p(?x, ?y), -q(?y) => P_go(?x)\n")
    inst = g.ground(atoms(g, "p(a,b)", "-q(b)"))
    assert inst == [(0, "P_go(a)", ("p(a,b)", "-q(b)"))]


def test_join_work_is_linear_in_the_facts():
    src = "r: p(?x,?y), q(?y,?z) => r(?x,?z)\n"
    work = []
    for n in (100, 1000, 4000):
        g = grounder(src)
        facts = [f"p(a{i},b{i})" for i in range(n)] + [f"q(b{i},c{i})" for i in range(n)]
        inst = g.ground(atoms(g, *facts))
        assert len(inst) == n
        work.append(g.work[0] / n)
    # a nested-loop join would touch n*n tuples; semi-naive with indexes touches a few per fact
    assert max(work) <= 4 and max(work) - min(work) < 0.5, work


def test_recursive_templates_reach_a_fixpoint_linearly():
    src = "base: edge(?x,?y) => path(?x,?y)\nstep: path(?x,?y), edge(?y,?z) => path(?x,?z)\n"
    g = grounder(src)
    n = 60
    inst = g.ground(atoms(g, *[f"edge(v{i},v{i + 1})" for i in range(n)]))
    paths = {h for _, h, _ in inst}
    assert len(paths) == n * (n + 1) // 2  # every pair i < j
    # each instance is produced once per body literal it has, at most
    assert g.work[0] <= 3 * len(inst)


def test_grounded_theory_reasons_over_instances():
    t = parse_theory_text("r: near(?a,?b) => near(?b,?a)\n", "sym.dfl")
    res = t.reason(["near(cup,bowl)"], Options())
    assert res.tags("near(bowl,cup)") == {"-D", "+d"}


def test_plans_are_generated_at_the_first_grounding_not_at_construction():
    src = "r: p(?x, ?y), q(?y) => s(?x)\nt: s(?x), -q(?x) => u(?x)\n"
    lazy = grounder(src)
    assert lazy.builders == [] and all(not t for t in lazy.triggers)  # nothing compiled yet
    eager = grounder(src)
    eager.compile()
    eager.compile()  # once: a second call changes nothing
    assert len(eager.builders) == 2
    facts = ("p(a,b)", "q(b)", "-q(a)", "p(c,d)")
    assert lazy.ground(atoms(lazy, *facts)) == eager.ground(atoms(eager, *facts))
    assert len(lazy.builders) == 2
