"""Answers of the reasoner service: request payload bytes in, a protocol message out.

No Zenoh here, so each answer can be tested alone and the wiring in ``reasoner.service`` stays a
thin layer. Every method returns a message and never raises for bad input: a payload that does
not decode, a bad name, an unknown theory, a literal that does not parse become an
``ErrorReply`` (queries) or a ``Decision`` with ``error`` set and no primitive (facts).

Every use of a library entry's theory holds that entry's lock (the reasoner's API does not
promise that one ``Theory`` may reason on two threads at once); the entry itself is taken once per
request, which is what makes a hot swap land between two inferences.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from protocol import (
    Decision,
    ErrorReply,
    ExplainRequest,
    Facts,
    InferReply,
    InferRequest,
    Message,
    ProtocolError,
    SwapReply,
    SwapRequest,
    TheoryList,
    try_decode,
)
from protocol.keys import BadName, check_name
from reasoner.library import Entry, Library

_OPTION_KEYS = {
    "ambiguity": str,
    "team_defeat": bool,
    "well_founded": bool,
    "fact_kind": str,
    "engine": str,
}
#: Primitives per decision for which rules/explanations are built (a runaway theory is capped).
MAX_EXPLAINED = 64
#: what a decision reports: the motion primitives and the perception queries
DECISION_GOALS = ("P_", "Q_")


def error_reply(code: str, message: str, diagnostics: list[str] | None = None) -> ErrorReply:
    """An ``ErrorReply`` with a protocol error code."""
    return ErrorReply(code=code, message=message, diagnostics=list(diagnostics or []))


def _from_protocol(exc: ProtocolError) -> ErrorReply:
    """The ``ErrorReply`` of a payload that did not decode."""
    return error_reply(exc.code, exc.message)


class Handlers:
    """The service's answers, computed from the library; every method returns, never raises."""

    def __init__(self, library: Library, remote_swap: bool = True) -> None:
        self.library = library
        self.remote_swap = remote_swap

    # -- names and theories --------------------------------------------------------------------

    def _entry(self, name: str) -> Entry | ErrorReply:
        """The serving entry of ``name`` or the error to answer with."""
        try:
            check_name(name, "theory name")
        except BadName as exc:
            return error_reply("bad_name", str(exc))
        entry = self.library.get(name)
        if entry is None:
            served = ", ".join(self.library.names()) or "none"
            return error_reply("unknown_theory", f"unknown theory {name!r} (served: {served})")
        if entry.theory is None:
            return error_reply(
                "theory_error",
                f"theory {name!r} does not load: {entry.error}",
                list(entry.diagnostics),
            )
        return entry

    def list_theories(self) -> TheoryList:
        """Every theory with version, status, last error, rule count, load time."""
        return TheoryList(theories=[e.info().to_wire() for e in self.library.entries()])

    def get_theory(self, name: str) -> Message:
        """One theory's status and the source of its serving version."""
        try:
            check_name(name, "theory name")
        except BadName as exc:
            return error_reply("bad_name", str(exc))
        entry = self.library.get(name)
        if entry is None:
            served = ", ".join(self.library.names()) or "none"
            return error_reply("unknown_theory", f"unknown theory {name!r} (served: {served})")
        return entry.info(with_source=True)

    # -- inference -----------------------------------------------------------------------------

    @staticmethod
    def options(raw: dict[str, Any]) -> Any:
        """``reasoner.Options`` from a request's map, or an ``ErrorReply`` naming the bad key."""
        from reasoner import Options

        for k, v in raw.items():
            want = _OPTION_KEYS.get(k)
            if want is None:
                return error_reply(
                    "bad_field", f"options: unknown key {k!r} (known: {sorted(_OPTION_KEYS)})"
                )
            if not isinstance(v, want):
                return error_reply("bad_field", f"options.{k}: expected {want.__name__}")
        try:
            return Options(**raw)
        except (ValueError, TypeError) as exc:
            return error_reply("bad_field", f"options: {exc}")

    @staticmethod
    def check_literals(lits: list[str], what: str, variables: bool = False) -> ErrorReply | None:
        """``bad_literal`` naming the first literal that does not parse, else None."""
        from reasoner import TheoryError, parse_literal

        for i, text in enumerate(lits):
            try:
                parse_literal(text, allow_variables=variables)
            except TheoryError as err:
                detail = err.diagnostics[0].message if err.diagnostics else str(err)
                return error_reply("bad_literal", f"{what}[{i}] {text[:200]!r}: {detail}")
            except RecursionError:
                return error_reply("bad_literal", f"{what}[{i}]: nested too deeply")
        return None

    def _locked(
        self, entry: Entry, work: Callable[[], Any], literals: list[tuple[list[str], str, bool]]
    ) -> Any:
        """Run ``work`` under the entry's lock; a literal that does not parse -> ``bad_literal``.

        The theory parses (and caches) the facts itself, so they are not parsed twice on the
        hot path; only when it refuses one are ``literals`` (list, name, variables allowed)
        checked one by one to name the culprit.
        """
        from reasoner import TheoryError

        try:
            with entry.lock:
                return work()
        except (TheoryError, RecursionError) as err:
            for lits, what, variables in literals:
                bad = self.check_literals(lits, what, variables)
                if bad is not None:
                    return bad
            return error_reply("bad_literal", f"a literal does not parse: {err}")

    def _prepare(self, name: str, payload: bytes, cls: type) -> tuple[Entry, Any, Any] | ErrorReply:
        """The served theory, the decoded request and its semantics options, or the error."""
        entry = self._entry(name)
        if isinstance(entry, ErrorReply):
            return entry
        req = try_decode(payload, cls)
        if isinstance(req, ProtocolError):
            return _from_protocol(req)
        options = self.options(req.options)
        if isinstance(options, ErrorReply):
            return options
        return entry, req, options

    def infer(self, name: str, payload: bytes) -> Message:
        """``InferRequest`` -> ``InferReply`` whose ``result`` is ``kbs reason --json``'s object."""
        prepared = self._prepare(name, payload, InferRequest)
        if isinstance(prepared, ErrorReply):
            return prepared
        entry, req, options = prepared

        def work() -> InferReply:
            """The inference and its reply, under the entry's lock."""
            goals = tuple(req.goals) or None  # asked for: goal-directed on any number of facts
            result = entry.theory.reason(req.facts, options, goals=goals, demand_min_facts=0)
            out = result.to_json(asks=req.ask)
            explanations = None
            if req.explain:
                explanations = {
                    p: result.explain("P_" + p).to_json() for p in result.perform[:MAX_EXPLAINED]
                }
            return InferReply(
                theory=name, version=entry.version or "", result=out, explanations=explanations
            )

        return self._locked(entry, work, [(req.facts, "facts", False), (req.ask, "ask", True)])

    def explain(self, name: str, payload: bytes) -> Message:
        """``ExplainRequest`` -> ``InferReply`` with the result and ``explanations[literal]``."""
        prepared = self._prepare(name, payload, ExplainRequest)
        if isinstance(prepared, ErrorReply):
            return prepared
        entry, req, options = prepared

        def work() -> InferReply:
            """The explanation and its reply, under the entry's lock."""
            result = entry.theory.reason(req.facts, options=options)
            ex = result.explain(req.literal).to_json()
            return InferReply(
                theory=name,
                version=entry.version or "",
                result=result.to_json(),
                explanations={req.literal: ex},
            )

        lits = [(req.facts, "facts", False), ([req.literal], "literal", False)]
        return self._locked(entry, work, lits)

    # -- swap ----------------------------------------------------------------------------------

    def swap(self, name: str, payload: bytes) -> Message:
        """``SwapRequest`` -> ``SwapReply`` (new version, or the diagnostics; nothing changed)."""
        if not self.remote_swap:
            return error_reply(
                "swap_disabled", "remote swap is off (kbs reasoner --remote-swap off)"
            )
        try:
            check_name(name, "theory name")
        except BadName as exc:
            return error_reply("bad_name", str(exc))
        req = try_decode(payload, SwapRequest)
        if isinstance(req, ProtocolError):
            return _from_protocol(req)
        outcome = self.library.swap_source(name, req.source)
        return SwapReply(
            name=name, ok=outcome.ok, version=outcome.version, diagnostics=outcome.diagnostics
        )

    # -- the control loop ----------------------------------------------------------------------

    def decide(self, robot: str, payload: bytes, seq: int, waited_ms: float = 0.0) -> Decision:
        """One ``Facts`` -> its ``Decision``; any problem gives ``error`` set and no primitive."""
        t0 = time.perf_counter()
        facts = try_decode(payload, Facts)
        if isinstance(facts, ProtocolError):
            return error_decision(robot, seq, -1, 0.0, "", "", f"{facts.code}: {facts.message}")

        def fail(msg: str, version: str = "") -> Decision:
            """This facts' decision with ``error`` set."""
            out = error_decision(robot, seq, facts.seq, facts.t, facts.theory, version, msg)
            out.epoch = facts.epoch  # echoed: the controller takes only its own epoch's answers
            return out

        if facts.robot != robot:
            return fail(f"bad_field: facts name robot {facts.robot!r} but came on {robot!r}'s key")
        entry = self._entry(facts.theory)
        if isinstance(entry, ErrorReply):
            return fail(f"{entry.code}: {entry.message}")
        lits = list(facts.facts)

        def work() -> Decision:
            """The decision, under the entry's lock."""
            # a decision needs the primitives, the queries and their proofs only: on a cluttered
            # scene the goal-directed grounding leaves out every rule they do not depend on
            goals = None if facts.conclusions else DECISION_GOALS
            result = entry.theory.reason(lits, options=None, goals=goals)
            perform, query = result.perform, result.query
            exps = {p: result.explain("P_" + p).to_json() for p in perform[:MAX_EXPLAINED]}
            conclusions = None
            if facts.conclusions:
                j = result.to_json()
                conclusions = {k: j[k] for k in ("+D", "-D", "+d", "-d")}
            stats = result.stats()
            return Decision(
                robot=robot,
                seq=seq,
                t=facts.t,
                facts_seq=facts.seq,
                theory=facts.theory,
                version=entry.version or "",
                perform=perform,
                query=query,
                rules={p: _concluding_rules(ex) for p, ex in exps.items()},
                conclusions=conclusions,
                explanations=exps if facts.explain else None,
                timing={
                    "ground_ms": stats["ground_ms"],
                    "infer_ms": stats["infer_ms"],
                    "total_ms": round((time.perf_counter() - t0) * 1e3, 3),
                    "wait_ms": round(waited_ms, 3),
                },
                epoch=facts.epoch,  # echoed: the controller takes only its own epoch's answers
            )

        out = self._locked(entry, work, [(lits, "facts", False)])
        if isinstance(out, ErrorReply):
            return fail(f"{out.code}: {out.message}", entry.version or "")
        return out


def error_decision(
    robot: str, seq: int, facts_seq: int, t: float, theory: str, version: str, error: str
) -> Decision:
    """A decision that makes the controller stop: no primitive, no query, ``error`` set."""
    return Decision(
        robot=robot,
        seq=seq,
        t=t,
        facts_seq=facts_seq,
        theory=theory,
        version=version,
        perform=[],
        query=[],
        error=error,
    )


def _concluding_rules(ex: dict[str, Any]) -> list[str]:
    """Labels of the rules that conclude the explained literal (``file:line`` if unlabelled)."""
    root = next(
        (
            n["id"]
            for n in ex.get("nodes", ())
            if n.get("kind") == "literal" and n.get("label") == ex.get("literal")
        ),
        None,
    )
    nodes = {n["id"]: n for n in ex.get("nodes", ())}
    out = []
    for e in ex.get("edges", ()):
        if e.get("relation") == "concludes" and e.get("to") == root:
            n = nodes.get(e.get("from"), {})
            label = n.get("rule") or str(n.get("label", "")).split(":", 1)[0]
            if label and label not in out:
                out.append(label)
    return out
