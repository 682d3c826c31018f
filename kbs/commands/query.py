"""Remote inference on a running reasoner (kbs reasoner).

Sends the facts to kbs/reasoner/infer/THEORY and prints the answer. With --json, stdout is the
same JSON object `kbs reason --json` prints for that theory and those facts ("answers" for
--ask, "explanation" for --explain).

  kbs query pour --fact 'near(cup,bowl)' --fact=-isTilted(cup) --json
  kbs query pour --facts facts.json --ask 'canPourTo(?s,bowl)' --connect tcp/10.0.0.2:7447

--facts FILE: a JSON list of literals, a JSON object whose keys are literals (a Facts map), or
one literal per line (# comments). Exit codes: 0 answered; 1 no reasoner answered (or it was
busy); 2 unknown theory, a theory that does not load, or facts / patterns that do not parse.
With no endpoint given it connects to tcp/127.0.0.1:7447.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any


def parents() -> list[argparse.ArgumentParser]:
    """The shared flags ``kbs query`` takes: those of ``kbs reason``, and a client's."""
    from kbs.commands.common import client_parent, inference_parent

    return [inference_parent(local=False), client_parent()]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``kbs query`` of its own."""
    parser.add_argument("theory", metavar="THEORY", help="name of a theory the reasoner serves")
    parser.add_argument("--facts", metavar="FILE", help="facts from a file (see above)")


def read_facts(path: str) -> list[str]:
    """Literals from a --facts file: JSON list, JSON object (keys), or one per line."""
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    try:
        data = json.loads(text)
    except json.JSONDecodeError:
        lines = (line.split("#", 1)[0].strip() for line in text.splitlines())
        return [line.rstrip(",") for line in lines if line]
    if isinstance(data, dict) and isinstance(data.get("facts"), dict | list):
        data = data["facts"]
    if isinstance(data, dict):
        return [str(k) for k in data]
    if isinstance(data, list) and all(isinstance(x, str) for x in data):
        return list(data)
    raise ValueError(f"{path}: expected a JSON list of literals or an object of literals")


def run(args: argparse.Namespace) -> int:
    """Query, print; 1 when no reasoner answers, 2 for an unknown theory or bad facts."""
    from kbs.commands.common import ask, fail, open_client
    from protocol import ExplainRequest, InferReply, InferRequest, keys
    from protocol.keys import BadName, check_name
    from reasoner import TheoryError, parse_literal

    try:
        name = check_name(args.theory, "theory name")
        facts = list(args.fact) + (read_facts(args.facts) if args.facts else [])
        for f in facts + args.explain:
            parse_literal(f)
        for p in args.ask:
            parse_literal(p, allow_variables=True)
    except (BadName, OSError, ValueError) as exc:
        if isinstance(exc, TheoryError):
            for d in exc.diagnostics:
                print(str(d), file=sys.stderr)
            return 2
        return fail("query", 2, str(exc))
    options: dict[str, Any] = {}
    if args.ambiguity:
        options["ambiguity"] = args.ambiguity
    if args.team_defeat:
        options["team_defeat"] = args.team_defeat == "on"
    if args.well_founded:
        options["well_founded"] = args.well_founded == "on"
    if args.engine:
        options["engine"] = args.engine
    goals = list(args.goals or [])
    req = InferRequest(facts=facts, ask=list(args.ask), options=options, goals=goals)
    with open_client(args) as session:
        reply = ask("query", session, keys.infer(name), req, InferReply, args.timeout)
        if isinstance(reply, int):
            return reply
        out = dict(reply.result)
        explanations = []
        for lit in args.explain:
            ex_req = ExplainRequest(literal=lit, facts=facts, options=options)
            ex = ask("query", session, keys.explain(name), ex_req, InferReply, args.timeout)
            if isinstance(ex, int):
                return ex
            explanations.append((ex.explanations or {}).get(lit))
    if explanations:
        out["explanation"] = explanations
    if args.json:
        sys.stdout.write(json.dumps(out) + "\n")
        return 0
    _print_answer(name, reply.version, out, args.ask)
    return 0


def _print_answer(name: str, version: str, out: dict[str, Any], asks: list[str]) -> None:
    """Readable output: primitives, queries, pattern answers, explanations."""
    print(f"theory {name} version {version}")
    print("perform:", ", ".join(out.get("perform", [])) or "(none)")
    print("query:  ", ", ".join(out.get("query", [])) or "(none)")
    for tag in ("+D", "-D", "+d", "-d"):
        print(f"{tag}: {', '.join(out.get(tag, [])) or '(none)'}")
    s = out.get("stats", {})
    if s:
        print(
            f"{s.get('rules')} rules, {s.get('ground_rules')} ground; "
            f"ground {s.get('ground_ms')} ms, infer {s.get('infer_ms')} ms"
        )
    if asks:
        print("answers:")
        for a in out.get("answers", []):
            b = ", ".join(f"{k}={v}" for k, v in a["bindings"].items())
            print(f"  {a['literal']}  {{{b}}}  {' '.join(a['tags'])}")
    for ex in out.get("explanation", []):
        print()
        print((ex or {}).get("text", "(no explanation)"))
