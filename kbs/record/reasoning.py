"""``reasoner/...``: each decision, the facts of its cycle, its proof graph, the theory events.

The proof is worked out here, in the recording process, by the same reasoner on the same files
(``reasoner.library``), for the version the decision names: the run's reasoner is not asked for
anything, so recording costs it nothing. A decision of a version not on disk (a remote swap) is
logged without a proof, and says so.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from kbs.record import CYCLE, SIM_TIME

#: Node colours of the proof graph, as in the SVGs (reasoner/explain.py's DOT).
RULE_COLOR, PROVEN_COLOR, UNPROVEN_COLOR = (198, 219, 239), (120, 200, 110), (240, 120, 100)


def decision_text(d: Any) -> str:
    """One decision as a text log entry: primitives with their rules, queries, theory version."""
    perform = sorted(d.perform)
    lines = [
        "perform: "
        + ("; ".join(f"{p} <= {','.join(d.rules.get(p, [])) or '?'}" for p in perform) or "nothing")
    ]
    if d.query:
        lines.append("query: " + ", ".join(d.query))
    lines.append(f"theory {d.theory or '?'} version {d.version or '?'}, facts {d.facts_seq}")
    if d.error:
        lines.append(f"error: {d.error}")
    return "\n".join(lines)


def facts_markdown(facts: dict[str, float | None], t: float, seq: int) -> str:
    """The facts of one cycle with their values, as a Markdown table."""
    rows = [f"**cycle {seq}**, sim time {t:.2f} s", "", "| fact | value |", "| --- | --- |"]
    for lit, value in sorted(facts.items()):
        shown = "" if value is None else f"{value:.4g}"
        rows.append(f"| `{lit}` | {shown} |")
    return "\n".join(rows)


class Prover:
    """The proof graph of a decision's primitives, by the theory files of the version it names."""

    def __init__(self, theories_dir: Path) -> None:
        self.theories_dir = theories_dir
        self._library: Any = None

    def _entry(self, name: str, version: str) -> Any:
        from reasoner.library import Library

        if self._library is None:
            self._library = Library(self.theories_dir)
            self._library.load_all()
        entry = self._find(name, version)
        if entry is None:  # edited since: read the files again
            self._library.load_all()
            entry = self._find(name, version)
        return entry

    def _find(self, name: str, version: str) -> Any:
        """The loaded theory of that version (any name when ``name`` is empty: a journal)."""
        entries = [self._library.get(name)] if name else self._library.entries()
        for entry in entries:
            if entry is not None and entry.version == version and entry.theory is not None:
                return entry
        return None

    def graph(self, d: Any, facts: dict[str, float | None]) -> dict[str, Any] | None:
        """Nodes and edges of the proofs of ``d.perform`` (None: its version is not on disk)."""
        entry = self._entry(d.theory, d.version)
        if entry is None:
            return None
        result = entry.theory.reason(list(facts))
        nodes: dict[str, dict[str, Any]] = {}
        edges: list[tuple[str, str]] = []
        for prim in sorted(d.perform):
            ex = result.explain(f"P_{prim}").to_json()
            for n in ex["nodes"]:
                nodes.setdefault(n["id"], n)
            for e in ex["edges"]:
                if (e["from"], e["to"]) not in edges:
                    edges.append((e["from"], e["to"]))
        return {"nodes": list(nodes.values()), "edges": edges}


class ReasoningLog:
    """Logs the decisions, the facts, the proofs and the theory events of one run."""

    def __init__(self, rec: Any, theories_dir: Path | None) -> None:
        import rerun as rr

        self.rr, self.rec = rr, rec
        self.prover = Prover(theories_dir) if theories_dir is not None else None

    def _at(self, t: float, cycle: int) -> None:
        self.rec.set_time(SIM_TIME, duration=t)
        self.rec.set_time(CYCLE, sequence=cycle)

    def decision(self, d: Any, facts: dict[str, float | None] | None) -> None:
        """One decision: its text entry, its cycle's facts and its proof graph."""
        rr, rec = self.rr, self.rec
        self._at(d.t, d.facts_seq)
        level = "ERROR" if d.error else "INFO"
        rec.log("reasoner/decision", rr.TextLog(decision_text(d), level=level))
        if facts is None:
            return
        rec.log(
            "reasoner/facts",
            rr.TextDocument(facts_markdown(facts, d.t, d.facts_seq), media_type="text/markdown"),
        )
        graph = self.prover.graph(d, facts) if self.prover is not None and d.perform else None
        if graph is None and self.prover is not None and d.perform:
            rec.log(
                "reasoner/decision",
                rr.TextLog(f"no proof: version {d.version} is not on disk", level="WARN"),
            )
            return
        self.proof(graph or {"nodes": [], "edges": []})

    def proof(self, graph: dict[str, Any]) -> None:
        """The proof graph: rules and literals as nodes, labelled as in the SVGs."""
        rr, rec = self.rr, self.rec
        ids, labels, colors = [], [], []
        for n in graph["nodes"]:
            ids.append(n["id"])
            tags = " ".join(n.get("tags", ()))
            labels.append(n["label"] + (f" [{tags}]" if tags else ""))
            if n["kind"] == "rule":
                colors.append(RULE_COLOR)
            else:
                colors.append(PROVEN_COLOR if "+d" in n.get("tags", ()) else UNPROVEN_COLOR)
        rec.log(
            "reasoner/proof",
            rr.GraphNodes(ids, labels=labels, colors=colors, show_labels=True),
            rr.GraphEdges(graph["edges"], graph_type="directed"),
        )

    def event(self, t: float, cycle: int, kind: str, text: str, lines: list[str]) -> None:
        """A theory event (hot swap, refused swap with its ``file:line:col`` diagnostics)."""
        rr = self.rr
        self._at(t, cycle)
        level = "WARN" if kind == "rejected" else "INFO"
        body = "\n".join([text, *lines])
        self.rec.log("reasoner/events", rr.TextLog(body, level=level))
