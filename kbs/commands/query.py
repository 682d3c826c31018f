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

#: Where clients connect when no endpoint, config file or KBS_CONNECT/KBS_LISTEN is given.
DEFAULT_CONNECT = "tcp/127.0.0.1:7447"
#: Error codes meaning "the request is wrong" (exit 2); any other error reply exits 1.
REQUEST_ERRORS = {
    "unknown_theory",
    "theory_error",
    "bad_literal",
    "bad_name",
    "bad_field",
    "missing_field",
    "too_large",
    "swap_disabled",
}


def add_client_arguments(parser: argparse.ArgumentParser) -> None:
    """``--connect EP`` (repeatable), ``--zenoh-config FILE`` and ``--timeout S``."""
    parser.add_argument("--connect", action="append", metavar="EP", help="endpoint of a reasoner")
    parser.add_argument("--zenoh-config", metavar="FILE", help="Zenoh config file")
    parser.add_argument(
        "--timeout", type=float, default=5.0, metavar="S", help="seconds to wait (default 5)"
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``kbs query``."""
    parser.add_argument("theory", metavar="THEORY", help="name of a theory the reasoner serves")
    parser.add_argument(
        "--fact", action="append", default=[], metavar="LITERAL", help="a fact (repeatable)"
    )
    parser.add_argument("--facts", metavar="FILE", help="facts from a file (see above)")
    parser.add_argument(
        "--ask", action="append", default=[], metavar="PATTERN", help="pattern with ?variables"
    )
    parser.add_argument(
        "--explain", action="append", default=[], metavar="LITERAL", help="explain a literal"
    )
    parser.add_argument("--ambiguity", choices=("blocking", "propagating"))
    parser.add_argument("--team-defeat", choices=("on", "off"))
    parser.add_argument("--well-founded", choices=("on", "off"))
    parser.add_argument("--json", action="store_true", help="print the kbs reason --json object")
    add_client_arguments(parser)


def fail(command: str, code: int, message: str) -> int:
    """Print ``kbs COMMAND: message`` on stderr and return the exit code."""
    print(f"kbs {command}: {message}", file=sys.stderr)
    return code


def client_endpoints(args: argparse.Namespace) -> list[str]:
    """``--connect`` endpoints, or the default one when nothing else configures the session."""
    import os

    from protocol.session import ENV_CONFIG, ENV_CONNECT

    if args.connect or args.zenoh_config:
        return list(args.connect or [])
    if os.environ.get(ENV_CONFIG) or os.environ.get(ENV_CONNECT):
        return []
    return [DEFAULT_CONNECT]


def decode_reply(payload: bytes, expected: type) -> Any:
    """The reply as ``expected`` or ``ErrorReply`` (by its schema), or a ``ProtocolError``."""
    import msgpack

    from protocol import ErrorReply, ProtocolError, try_decode

    try:
        schema = msgpack.unpackb(payload, raw=False).get("schema")
    except Exception:
        return ProtocolError("not_msgpack", "the reply is not msgpack")
    return try_decode(payload, ErrorReply if schema == ErrorReply.SCHEMA else expected)


def request(session: Any, key: str, message: Any, expected: type, timeout: float) -> Any | None:
    """One get: the first decodable reply (``expected``, ``ErrorReply``) or None if none came."""
    from protocol.session import encoding, payload_bytes

    kwargs: dict[str, Any] = {"timeout": timeout}
    if message is not None:
        kwargs["payload"] = message.encode()
        kwargs["encoding"] = encoding(message.SCHEMA)
    last = None
    for reply in session.get(key, **kwargs):
        if getattr(reply, "ok", None) is None:
            continue
        msg = decode_reply(payload_bytes(reply), expected)
        if isinstance(msg, expected) or type(msg).__name__ == "ErrorReply":
            return msg
        last = msg
    return last


def ask(command: str, session: Any, key: str, message: Any, expected: type, timeout: float) -> Any:
    """``request`` with the CLI's error handling: the reply, or the exit code once reported.

    Nobody answering and unreadable replies exit 1; an ``ErrorReply`` exits as ``error_code``.
    """
    from protocol import ErrorReply

    reply = request(session, key, message, expected, timeout)
    if reply is None:
        return fail(command, 1, f"no reasoner answered on {key} within {timeout:g} s")
    if isinstance(reply, ErrorReply):
        return error_code(command, reply)
    if not isinstance(reply, expected):
        return fail(command, 1, f"unreadable reply: {reply}")
    return reply


def open_client(args: argparse.Namespace) -> Any:
    """Open the client session (a context manager that always closes)."""
    from protocol.session import open_session

    return open_session(connect=client_endpoints(args), config_file=args.zenoh_config)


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


def error_code(command: str, err: Any) -> int:
    """Print an ``ErrorReply`` and its diagnostics; 2 for a wrong request, 1 otherwise."""
    for d in err.diagnostics:
        print(d, file=sys.stderr)
    code = 2 if err.code in REQUEST_ERRORS else 1
    return fail(command, code, f"{err.code}: {err.message}")


def run(args: argparse.Namespace) -> int:
    """Query, print; 1 when no reasoner answers, 2 for an unknown theory or bad facts."""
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
    req = InferRequest(facts=facts, ask=list(args.ask), options=options)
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
