"""Explanations: the rule that applied, attackers and how they lost, refutations, loops."""

from __future__ import annotations

from reasoner import Options, parse_theory_text

TWEETY = """
r1: bird(?x) => flies(?x)
r2: penguin(?x) => -flies(?x)
r2 > r1
r3: penguin(?x) -> bird(?x)
"""


def res(src, facts=(), **opts):
    return parse_theory_text(src, "x.dfl").reason(facts, options=Options(**opts))


def test_proven_literal_names_rule_body_and_beaten_attacker():
    ex = res(TWEETY, ["penguin(tweety)"]).explain("-flies(tweety)")
    text = ex.to_text()
    assert text.splitlines()[0].startswith("-flies(tweety) [-D +d]: proven by rule r2:")
    assert "penguin(tweety) [+D +d]: strictly proven" in text
    assert "attacker r1: bird(tweety) => flies(tweety)" in text
    assert "overruled by the applied rule" in text
    j = ex.to_json()
    rels = {(e["from"], e["to"], e["relation"]) for e in j["edges"]}
    assert any(r == "overrules" for _, _, r in rels) and any(r == "attacks" for _, _, r in rels)
    kinds = {n["label"]: n["kind"] for n in j["nodes"]}
    assert kinds["-flies(tweety)"] == "literal"
    assert any(k == "rule" and lab.startswith("r2:") for lab, k in kinds.items())


def test_refuted_literal_says_which_attacker_nobody_overrules():
    text = res(TWEETY, ["penguin(tweety)"]).explain("flies(tweety)").to_text()
    assert "every rule for it fails" in text
    assert "attacked by r2" in text


def test_team_defeat_is_named():
    src = "r1: => p\nr2: => p\nr3: => -p\nr4: => -p\nr1 > r3\nr2 > r4\n"
    text = res(src).explain("p").to_text()
    assert "overruled by the applied rule" in text and "beaten by the team: r2" in text
    assert text.count("attacker") == 2


def test_refuted_body_literal_and_unfounded_loop():
    src = "r1: a => b\nr2: b => a\nr3: b => c\nr4: => -d\nr5: d => e\n"
    r = res(src)
    assert "unfounded" in r.explain("a").to_text()
    text = r.explain("e").to_text()
    assert "body literal d is refuted" in text and "no rule concludes it" in text


def test_undecided_literal_without_loop_detection():
    r = res("r1: a => b\nr2: b => a\n", well_founded=False)
    text = r.explain("a").to_text()
    assert "neither proven nor refuted" in text and "waits on b" in text


def test_dot_and_unknown_literal():
    r = res(TWEETY, ["penguin(tweety)"])
    dot = r.explain("-flies(tweety)").to_dot()
    assert dot.startswith("digraph proof {") and dot.rstrip().endswith("}")
    assert dot.count("shape=box") >= 2 and dot.count("shape=diamond") >= 2
    assert "not a literal of the grounded theory" in r.explain("nothing(here)").to_text()


def test_dot_carries_a_legend_of_the_tags_and_node_shapes():
    dot = res(TWEETY, ["penguin(tweety)"]).explain("-flies(tweety)").to_dot()
    assert "subgraph cluster_legend" in dot
    for tag in ("+D", "-D", "+d", "-d", "box", "green diamond", "red diamond"):
        assert f">{tag}</TD>" in dot
