"""Benchmarks that print the figures kept in BENCHMARKS.md.

  kbs bench reasoner [--json]     theory families 1e3..1e6 rules, and the 10 Hz control cycle
  kbs bench service [--json]      remote inference round trip, 4 clients, swap-to-effect latency
  kbs bench sim [--json]          real-time factor of a scene while pouring, and leaks
  kbs bench controller [--json]   one 50 Hz tick (SEMINT + kinematics + QP) on the full robot

`kbs bench NAME --help` lists a benchmark's own options. With --json the last line of stdout is
one JSON object with the figures.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys

#: benchmark name -> module providing add_bench_arguments(parser) and run_bench(args) -> dict
BENCHES = {
    "reasoner": "reasoner.bench",
    "service": "kbs.bench.service",
    "sim": "sim.bench",
    "controller": "controller.bench",
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The benchmark name and its own options; the options are parsed lazily in :func:`run`."""
    parser.add_argument("bench", choices=sorted(BENCHES), help="which benchmark")
    parser.add_argument("options", nargs=argparse.REMAINDER, help="the benchmark's own options")


def _parser(name: str, module: object) -> argparse.ArgumentParser:
    """The option parser of one benchmark: --json plus whatever its module adds."""
    p = argparse.ArgumentParser(prog=f"kbs bench {name}")
    p.add_argument("--json", action="store_true", help="last stdout line is a JSON object")
    add = getattr(module, "add_bench_arguments", None)
    if add is not None:
        try:
            add(p)
        except argparse.ArgumentError:
            pass  # a module that adds --json itself
    return p


def run(args: argparse.Namespace) -> int:
    """Run one benchmark and print its figures (JSON on the last line with --json)."""
    try:
        module = importlib.import_module(BENCHES[args.bench])
    except ImportError as exc:
        print(f"kbs bench {args.bench}: not available ({exc})", file=sys.stderr)
        return 1
    opts = _parser(args.bench, module).parse_args(args.options)
    figures = module.run_bench(opts)
    if opts.json:
        print(json.dumps(figures, sort_keys=True, default=float))
    return 0
