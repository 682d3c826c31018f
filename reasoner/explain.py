"""Explanations: why a literal is +d, -d or undecided, as a proof graph (the paper's Figure 3).

Rules are boxes, literals are diamonds. For a proven literal: the rule that applied (one whose body
was proven before the literal, so the proof is well-founded), the proofs of its body, and every
attacker with how it was beaten (a body literal refuted, overruled by a superior rule, or beaten by
a team of rules). For a refuted literal: each of its rules and why it fails (a refuted body
literal, the complement strictly proven, an attacker nobody overrules, or an unfounded loop). For an
undecided literal: what it still waits for. Exported as JSON, Graphviz DOT and indented text.
"""

from __future__ import annotations

import json

from .engine import MINUS, PLUS, UNDEC
from .syntax import DEFEATER, KIND_ARROW, STRICT, Literal

MAX_NODES = 400


#: What the tags and the node shapes and edges of a proof graph mean, drawn beside the graph.
_LEGEND_ROWS = (
    ('BGCOLOR="#c6dbef"', "box", "a rule: label: body =&gt; head (or file:line)"),
    ('BGCOLOR="#c7e9c0"', "green diamond", "a literal that is +d (proven defeasibly)"),
    ('BGCOLOR="#fcbba1"', "red diamond", "a literal that is not +d"),
    ("", "+D", "definitely provable: by strict rules and facts alone"),
    ("", "-D", "definitely not provable: strict rules and facts cannot give it"),
    ("", "+d", "defeasibly provable: a rule for it applies and every attack is beaten"),
    ("", "-d", "defeasibly refuted: no applicable rule survives"),
    ("", "edges", "solid: supports, concludes; dashed: attacks, opposes;"),
    ("", "", "bold: overrules, team; dotted: refutes"),
)
DOT_LEGEND = [
    "  subgraph cluster_legend {",
    '    label="legend"; fontname="Helvetica"; fontsize=10; style=rounded; color="#999999";',
    '    legend [shape=plaintext, fontname="Helvetica", fontsize=10, label=<'
    '<TABLE BORDER="0" CELLBORDER="1" CELLSPACING="0" CELLPADDING="3">'
    + "".join(f'<TR><TD {bg}>{k}</TD><TD ALIGN="LEFT">{v}</TD></TR>' for bg, k, v in _LEGEND_ROWS)
    + "</TABLE>>];",
    "  }",
]


class Explanation:
    """A proof graph for one literal: nodes, labelled edges and an indented text rendering."""

    def __init__(self, literal: str, tags: list[str]):
        self.literal = literal
        self.tags = tags
        self.nodes: dict[str, dict] = {}
        self.edges: list[dict] = []
        self.lines: list[str] = []

    def to_json(self) -> dict:
        return {
            "literal": self.literal,
            "tags": self.tags,
            "nodes": list(self.nodes.values()),
            "edges": self.edges,
            "text": self.to_text(),
        }

    def to_text(self) -> str:
        return "\n".join(self.lines)

    def to_dot(self) -> str:
        out = ["digraph proof {", "  rankdir=BT;", '  node [fontname="Helvetica"];']
        for n in self.nodes.values():
            label = json.dumps(n["label"] + ("\\n" + " ".join(n["tags"]) if n.get("tags") else ""))
            label = label.replace("\\\\n", "\\n")
            if n["kind"] == "rule":
                out.append(
                    f'  "{n["id"]}" [shape=box, style=filled, fillcolor="#c6dbef", label={label}];'
                )
            else:
                good = "+d" in n.get("tags", ())
                color = "#fcbba1" if not good else "#c7e9c0"
                out.append(
                    f'  "{n["id"]}" [shape=diamond, style=filled, fillcolor="{color}", '
                    f"label={label}];"
                )
        styles = {
            "supports": "solid",
            "concludes": "solid",
            "attacks": "dashed",
            "overrules": "bold",
            "refutes": "dotted",
            "team": "bold",
            "opposes": "dashed",
        }
        for e in self.edges:
            out.append(
                f'  "{e["from"]}" -> "{e["to"]}" [label="{e["relation"]}", '
                f"style={styles.get(e['relation'], 'solid')}];"
            )
        out.extend(DOT_LEGEND)
        out.append("}")
        return "\n".join(out) + "\n"


class _Builder:
    def __init__(self, result):
        self.res = result
        c = result.concl
        self.c = c
        self.texts = result.texts
        self.ex: Explanation | None = None
        self.done: set[int] = set()

    # -- naming --------------------------------------------------------------------------------

    def tags(self, q: int) -> list[str]:
        order = ("+D", "-D", "+d", "-d")
        t = self.res.tags_of(q)
        return [x for x in order if x in t]

    def rule_text(self, r: int) -> str:
        c = self.c
        info = self.res.rule_info(r)
        body = ", ".join(self.texts[a] for a in c.bodies[r])
        lab = info.label or f"{info.file}:{info.line}"
        return (
            f"{lab}: {body}{' ' if body else ''}{KIND_ARROW[c.kinds[r]]} {self.texts[c.heads[r]]}"
        )

    def lit_node(self, q: int) -> str:
        nid = f"L{q}"
        if nid not in self.ex.nodes:
            self.ex.nodes[nid] = {
                "id": nid,
                "kind": "literal",
                "label": self.texts[q],
                "tags": self.tags(q),
            }
        return nid

    def rule_node(self, r: int) -> str:
        nid = f"R{r}"
        if nid not in self.ex.nodes:
            info = self.res.rule_info(r)
            self.ex.nodes[nid] = {
                "id": nid,
                "kind": "rule",
                "label": self.rule_text(r),
                "rule": info.label,
                "file": info.file,
                "line": info.line,
            }
        return nid

    def edge(self, a: str, b: str, rel: str) -> None:
        e = {"from": a, "to": b, "relation": rel}
        if e not in self.ex.edges:
            self.ex.edges.append(e)

    def say(self, depth: int, text: str) -> None:
        self.ex.lines.append("  " * depth + text)

    # -- the three cases -----------------------------------------------------------------------

    def explain(self, q: int, depth: int) -> None:
        c = self.c
        self.lit_node(q)
        label = f"{self.texts[q]} [{' '.join(self.tags(q)) or 'undecided'}]"
        if q in self.done or len(self.ex.nodes) > MAX_NODES:
            self.say(depth, label + " (see above)")
            return
        self.done.add(q)
        if c.d[q] == PLUS:
            self.proven(q, depth, label)
        elif c.d[q] == MINUS:
            self.refuted(q, depth, label)
        else:
            self.undecided(q, depth, label)

    def applied_rule(self, q: int) -> int | None:
        c = self.c
        if c.D[q] == PLUS:
            for r in c.rules_for[q] or ():
                if c.kinds[r] == STRICT and all(
                    c.D[a] == PLUS and c.dstamp[a] < c.dstamp[q] for a in c.bodies[r]
                ):
                    return r
        for r in c.rules_for[q] or ():
            if c.kinds[r] != DEFEATER and all(
                c.d[a] == PLUS and c.stamp[a] < c.stamp[q] for a in c.bodies[r]
            ):
                return r
        return None

    def proven(self, q: int, depth: int, label: str) -> None:
        c = self.c
        r = self.applied_rule(q)
        definite = c.D[q] == PLUS
        self.say(
            depth,
            f"{label}: {'strictly ' if definite else ''}proven by rule {self.rule_text(r)}"
            if r is not None
            else f"{label}: proven",
        )
        if r is None:
            return
        self.edge(self.rule_node(r), self.lit_node(q), "concludes")
        for a in c.bodies[r]:
            self.edge(self.lit_node(a), self.rule_node(r), "supports")
            self.explain(a, depth + 1)
        if definite:
            return
        for s in c.rules_for[q ^ 1] or ():
            sn = self.rule_node(s)
            self.edge(sn, self.lit_node(q), "attacks")
            self.say(depth + 1, f"attacker {self.rule_text(s)}:")
            self.beaten(q, r, s, depth + 2)

    def beaten(self, q: int, r: int, s: int, depth: int) -> None:
        c = self.c
        weak = c.S if c.propagating else c.d
        for a in c.bodies[s]:
            if weak[a] == MINUS:
                how = "unsupported" if c.propagating and c.d[a] != MINUS else "refuted"
                self.say(depth, f"its body literal {self.texts[a]} is {how}")
                self.edge(self.lit_node(a), self.rule_node(s), "refutes")
                self.explain(a, depth + 1)
                return
        winners = [
            t
            for t in c.sup_under[s]
            if c.kinds[t] != DEFEATER and all(c.d[b] == PLUS for b in c.bodies[t])
        ]
        if not c.team_defeat:
            winners = [t for t in winners if t == r]
        if winners:
            t = winners[0]
            rel = "overrules" if t == r else "team"
            self.edge(self.rule_node(t), self.rule_node(s), rel)
            if t == r:
                self.say(depth, f"overruled by the applied rule ({self.rule_text(t)} > it)")
            else:
                self.say(depth, f"beaten by the team: {self.rule_text(t)} > it")
                for b in c.bodies[t]:
                    self.edge(self.lit_node(b), self.rule_node(t), "supports")
            return
        self.say(depth, "not beaten (the attack is not decided)")

    def refuted(self, q: int, depth: int, label: str) -> None:
        c = self.c
        nq = q ^ 1
        if c.D[nq] == PLUS:
            self.say(depth, f"{label}: its complement {self.texts[nq]} is strictly proven")
            self.edge(self.lit_node(nq), self.lit_node(q), "opposes")
            self.explain(nq, depth + 1)
            return
        rules = [r for r in c.rules_for[q] or () if c.kinds[r] != DEFEATER]
        if c.unfounded[q]:
            self.say(
                depth,
                f"{label}: unfounded (every way to prove it depends on itself "
                "or on other unfounded literals: a loop)",
            )
        elif not rules:
            self.say(depth, f"{label}: no rule concludes it")
            return
        else:
            self.say(depth, f"{label}: every rule for it fails")
        for r in rules:
            rn = self.rule_node(r)
            self.edge(rn, self.lit_node(q), "concludes")
            bad = [a for a in c.bodies[r] if c.d[a] == MINUS]
            if bad:
                a = bad[0]
                self.say(
                    depth + 1, f"rule {self.rule_text(r)}: body literal {self.texts[a]} is refuted"
                )
                self.edge(self.lit_node(a), rn, "refutes")
                self.explain(a, depth + 2)
                continue
            if c.unfounded[q]:
                loop = [a for a in c.bodies[r] if c.d[a] != PLUS]
                self.say(
                    depth + 1,
                    f"rule {self.rule_text(r)}: waits on " + ", ".join(self.texts[a] for a in loop),
                )
                for a in loop:
                    self.edge(self.lit_node(a), rn, "supports")
                continue
            live = self.live_attacker(q, r)
            if live is not None:
                self.edge(self.rule_node(live), self.lit_node(q), "attacks")
                self.say(
                    depth + 1,
                    f"rule {self.rule_text(r)}: attacked by "
                    f"{self.rule_text(live)}, which no applicable superior rule overrules",
                )
            else:
                self.say(depth + 1, f"rule {self.rule_text(r)}")

    def live_attacker(self, q: int, r: int) -> int | None:
        c = self.c
        strong = c.S if c.propagating else c.d
        for s in c.rules_for[q ^ 1] or ():
            if all(strong[a] == PLUS for a in c.bodies[s]):
                if c.team_defeat:
                    if all(
                        any(c.d[b] == MINUS for b in c.bodies[t])
                        for t in c.sup_under[s]
                        if c.kinds[t] != DEFEATER
                    ):
                        return s
                elif r not in c.sup_under[s]:
                    return s
        return None

    def undecided(self, q: int, depth: int, label: str) -> None:
        c = self.c
        self.say(depth, f"{label}: neither proven nor refuted")
        for r in c.rules_for[q] or ():
            rn = self.rule_node(r)
            self.edge(rn, self.lit_node(q), "concludes")
            wait = [a for a in c.bodies[r] if c.d[a] == UNDEC]
            if wait:
                self.say(
                    depth + 1,
                    f"rule {self.rule_text(r)} waits on " + ", ".join(self.texts[a] for a in wait),
                )
        for s in c.rules_for[q ^ 1] or ():
            self.edge(self.rule_node(s), self.lit_node(q), "attacks")
            self.say(depth + 1, f"attacker {self.rule_text(s)} is not beaten")


def explain(result, literal: str | Literal) -> Explanation:
    """Build the explanation of one literal of a Result."""
    text = literal if isinstance(literal, str) else str(literal)
    i = result._id(text)
    b = _Builder(result)
    if i is None or i not in result._used_set():
        ex = Explanation(text, [])
        ex.lines.append(
            f"{text}: not a literal of the grounded theory (no rule or fact mentions it)"
        )
        return ex
    b.ex = Explanation(b.texts[i], b.tags(i))
    b.explain(i, 0)
    return b.ex
