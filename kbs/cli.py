"""The `kbs` command line: one console script fronting every service and tool.

Each subcommand lives in its own module under `kbs/commands/` and exposes two functions,
``add_arguments(parser)`` and ``run(args) -> int``, and optionally ``parents()``: the parent
parsers of the flags it shares with other commands (``kbs/commands/common.py``). Modules are
imported lazily so that ``kbs --help`` stays fast and one broken area cannot take the whole CLI
down. Logging is set up here, once, for the commands that take ``--log-level``/``-v``.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

#: (subcommand, module under kbs.commands, one-line help). Order is the order in `kbs --help`.
COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("reason", "reason", "reason locally on theory files and facts (no network)"),
    ("test-theory", "test_theory", "run a theory's own situation tests (facts in, decision out)"),
    ("reasoner", "reasoner", "serve a folder of theories over Zenoh, with live hot swap"),
    ("query", "query", "remote inference on a running reasoner"),
    ("theories", "theories", "list the theories a running reasoner serves"),
    ("swap", "swap", "send a new source text for a theory to a running reasoner"),
    ("certs", "certs", "make a local CA and per-identity certificates for the secure profile"),
    ("sim", "sim", "run a MuJoCo scene (pour, drain, scrape) as a service"),
    ("controller", "controller", "run the knowledge-based servoing controller as a service"),
    ("up", "up", "start reasoner, sim and controller together and follow the task"),
    ("demo", "demo", "the closed-loop pouring demo with a short report"),
    ("view", "view", "open a recording (.rrd) or a --journal file in the Rerun viewer"),
    ("eval", "eval", "run closed-loop episodes and tabulate them beside the paper"),
    ("soak", "soak", "closed-loop episodes back to back under injected faults, with a report"),
    ("tabulate", "tabulate", "merge the JSON files of several evals into one table"),
    ("bench", "bench", "benchmarks: reasoner, service, sim, controller"),
)


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser, letting each available command add its own arguments."""
    parser = argparse.ArgumentParser(
        prog="kbs",
        description=(
            "Knowledge-based servoing: defeasible theories decide which motion primitives a "
            "full-body controller executes. Reasoner, controller and sim talk over Zenoh."
        ),
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name, help_text in COMMANDS:
        try:
            module = importlib.import_module(f"kbs.commands.{module_name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"kbs.commands.{module_name}":
                raise
            continue
        description = (module.__doc__ or help_text).strip()
        parents = module.parents() if hasattr(module, "parents") else []
        p = sub.add_parser(
            name,
            help=help_text,
            description=description,
            formatter_class=argparse.RawDescriptionHelpFormatter,
            parents=parents,
        )
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `kbs` console script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 0
    from kbs.commands.common import setup_logging

    setup_logging(args)
    try:
        return int(args._run(args) or 0)
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
