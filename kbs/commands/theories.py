"""List the theories a running reasoner serves.

One line per theory: name, version (content hash over its files), status (`ok`, or `error` when
the last load of its files failed; the version still shown is the one serving), rule count and
the last error with file:line:col. With --json, a JSON list of objects with `name`, `version`,
`status`, `error`, `rules`, `loaded_at` and `files`.

  kbs theories --json
  kbs theories --connect tcp/10.0.0.2:7447

Exit 1 when no reasoner answers. With no endpoint given it connects to tcp/127.0.0.1:7447.
"""

from __future__ import annotations

import argparse
import json
import sys


def parents() -> list[argparse.ArgumentParser]:
    """The shared flags ``kbs theories`` takes: a reasoner client's."""
    from kbs.commands.common import client_parent

    return [client_parent()]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``kbs theories`` of its own."""
    parser.add_argument("--json", action="store_true", help="print a JSON list")


def run(args: argparse.Namespace) -> int:
    """Ask kbs/reasoner/theories and print the list; 1 when nobody answers."""
    from kbs.commands.common import ask, open_client
    from protocol import TheoryList, keys

    with open_client(args) as session:
        reply = ask("theories", session, keys.THEORIES, None, TheoryList, args.timeout)
    if isinstance(reply, int):
        return reply
    fields = ("name", "version", "status", "error", "rules", "loaded_at", "files")
    rows = [{k: t.get(k) for k in fields} for t in reply.theories]
    if args.json:
        sys.stdout.write(json.dumps(rows) + "\n")
        return 0
    width = max((len(str(r["name"])) for r in rows), default=4)
    for r in rows:
        version = r["version"] or "-"
        line = f"{r['name']:<{width}}  {version:<12}  {r['status']:<5}  {r['rules']:>5} rules"
        if r["error"]:
            line += f"  {r['error']}"
        print(line)
    if not rows:
        print("(no theories)")
    return 0
