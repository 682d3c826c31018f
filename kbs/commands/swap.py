"""Send a new source text for a theory to a running reasoner (hot swap).

Reads FILE and sends its text as the new source of THEORY (kbs/reasoner/swap/THEORY). The
reasoner parses and checks it off the hot path and swaps it in between two inferences; a text
that does not parse changes nothing. Includes in the text resolve from the reasoner's folder.
The text is not written to that folder: a later change of the file there, or a restart, serves
the file again.

  kbs swap pour my_pour.dfl --connect tcp/127.0.0.1:7447

Prints the new version (exit 0), or the errors as file:line:col lines (exit 2, also when remote
swap is off); exit 1 when no reasoner answers.
"""

from __future__ import annotations

import argparse
import sys


def parents() -> list[argparse.ArgumentParser]:
    """The shared flags ``kbs swap`` takes: a reasoner client's."""
    from kbs.commands.common import client_parent

    return [client_parent()]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``kbs swap`` of its own."""
    parser.add_argument("theory", metavar="THEORY", help="name of the theory to replace")
    parser.add_argument("file", metavar="FILE", help="the new source (.dfl)")


def run(args: argparse.Namespace) -> int:
    """Swap; print the version or the diagnostics."""
    from kbs.commands.common import ask, fail, open_client
    from protocol import ProtocolError, SwapReply, SwapRequest, keys
    from protocol.keys import BadName, check_name
    from reasoner import TheoryError
    from reasoner.syntax import decode_utf8

    try:
        name = check_name(args.theory, "theory name")
        with open(args.file, "rb") as fh:
            # a file that is not UTF-8: its line and column, as the reasoner would say
            req = SwapRequest(source=decode_utf8(fh.read(), args.file))
        req.validate()
    except TheoryError as exc:
        for d in exc.diagnostics:
            print(d, file=sys.stderr)
        return 2
    except (BadName, OSError, ProtocolError) as exc:
        return fail("swap", 2, str(exc))
    with open_client(args) as session:
        reply = ask("swap", session, keys.swap(name), req, SwapReply, args.timeout)
    if isinstance(reply, int):
        return reply
    if not reply.ok:
        for d in reply.diagnostics:
            print(d, file=sys.stderr)
        kept = f"; still serving {reply.version}" if reply.version else ""
        return fail("swap", 2, f"{name} refused ({len(reply.diagnostics)} error(s)){kept}")
    print(reply.version)
    return 0
