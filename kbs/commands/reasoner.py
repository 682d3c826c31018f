"""Serve a folder of theories over Zenoh, with live hot swap.

Loads every *.dfl in DIR once (name = file stem, includes resolved; a broken file is reported and
the others served), then answers on the bus:

  kbs/reasoner/theories            get: every theory (version = content hash, status, last error)
  kbs/reasoner/theory/<name>       get: status and source; put SwapRequest: hot swap
  kbs/reasoner/infer/<name>        get InferRequest -> InferReply (the `kbs reason --json` object)
  kbs/reasoner/explain/<name>      get ExplainRequest -> InferReply with the explanation
  kbs/reasoner/swap/<name>         get SwapRequest -> SwapReply (new version or the errors)
  kbs/<robot>/facts -> kbs/<robot>/decision   the control loop (latest facts win, per robot)
  kbs/reasoner/events              TheoryEvent on every load, swap, rejection, unload
  kbs/alive/reasoner/<id>          liveliness token

A changed file is parsed and checked off the hot path and swapped in between two inferences; a
file that does not parse changes nothing (status `error`, a log line, an event). SIGTERM ends it
within a second. With no endpoint given it listens on tcp/127.0.0.1:7447.

  kbs reasoner --theories theories
  kbs reasoner --theories theories --listen tcp/127.0.0.1:7500 --remote-swap off --id lab
"""

from __future__ import annotations

import argparse
import sys


def parents() -> list[argparse.ArgumentParser]:
    """The shared flags ``kbs reasoner`` takes (kbs/commands/common.py)."""
    from kbs.commands.common import id_parent, logging_parent, zenoh_parent
    from protocol.session import REASONER_ENDPOINT

    return [id_parent(), logging_parent(), zenoh_parent(listen=REASONER_ENDPOINT)]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``kbs reasoner`` of its own."""
    from kbs.commands.common import add_on_off, add_toggle

    parser.add_argument("--theories", required=True, metavar="DIR", help="folder of *.dfl files")
    add_on_off(parser, "--remote-swap", "accept new theory sources over the bus")
    parser.add_argument(
        "--workers", type=int, default=2, help="threads answering inference queries (default 2)"
    )
    parser.add_argument(
        "--period-ms",
        type=float,
        default=100.0,
        help="the control period (default 100, 10 Hz): a theory slower than this on its own "
        "situations (DIR/tests/NAME.toml) loads with a warning",
    )
    add_toggle(parser, "--watch", "watch DIR for changed files (--no-watch: load them once)")


def run(args: argparse.Namespace) -> int:
    """Serve until SIGTERM or SIGINT; 2 when DIR or the id is unusable, 1 when Zenoh fails."""
    import contextlib
    from pathlib import Path

    from protocol.keys import BadName, check_name
    from protocol.lifecycle import stop_on_signals
    from protocol.session import REASONER_ENDPOINT, session_from_args
    from reasoner.service import ServiceOptions, serve

    folder = Path(args.theories)
    if not folder.is_dir():
        print(f"kbs reasoner: {folder} is not a folder", file=sys.stderr)
        return 2
    try:
        ident = check_name(args.id, "id")
    except BadName as exc:
        print(f"kbs reasoner: {exc}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    options = ServiceOptions(
        theories=folder,
        ident=ident,
        remote_swap=args.remote_swap == "on",
        workers=max(1, args.workers),
        watch=args.watch,
        period_ms=args.period_ms,
    )
    with contextlib.ExitStack() as stack:
        try:
            # the well-known endpoint when nothing else configures the session: clients find it
            session = stack.enter_context(session_from_args(args, default_listen=REASONER_ENDPOINT))
        except Exception as exc:  # zenoh.ZError on a bad endpoint or config file
            print(f"kbs reasoner: cannot open the Zenoh session: {exc}", file=sys.stderr)
            return 1
        return serve(session, options, stop)
