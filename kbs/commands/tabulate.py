"""Merge the JSON files of several `kbs eval` runs into one table.

A full table is often run as several evaluations: a row at a time side by side, or more runs a
row added later from new seeds. This merges their files when task, theory and robot agree and
no run appears twice, prints the table beside the paper's rows, and writes the merged JSON and
the report's table, CSV and row plot (the fill plot and the reasoning graphs need a live run;
each evaluation's own report folder has them).

Examples:
  kbs tabulate g10.json g40.json g100.json --json table.json --report out/table
  kbs eval pour --goal 40 --runs 7 --seed 210 --json more.json && kbs tabulate first.json more.json
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `kbs tabulate`."""
    parser.add_argument("files", type=Path, nargs="+", metavar="FILE", help="eval JSON files")
    parser.add_argument("--json", type=Path, metavar="FILE", help="write the merged runs")
    parser.add_argument("--report", type=Path, metavar="DIR", help="write table, CSV, row plot")
    parser.add_argument(
        "--robot", help="the robot, for files written before evals recorded it (pr2, tiago)"
    )


def run(args: argparse.Namespace) -> int:
    """Exit 0 with the merged table, 2 when the files cannot be read or do not make one table."""
    from kbs.evaluation import MergeError, merge
    from kbs.report import format_table, row_lines, write_summary

    docs = []
    for path in args.files:
        try:
            doc = json.loads(path.read_text())
            if not isinstance(doc, dict) or not isinstance(doc.get("runs"), list):
                raise ValueError("not an eval file (no list of runs)")
        except (OSError, ValueError) as exc:
            print(f"kbs tabulate: {path}: {exc}", file=sys.stderr)
            return 2
        docs.append((str(path), doc))
    try:
        merged, warnings = merge(docs, robot=args.robot)
    except (MergeError, KeyError) as exc:
        print(f"kbs tabulate: {exc}", file=sys.stderr)
        return 2
    for w in warnings:
        print(f"kbs tabulate: warning: {w}", file=sys.stderr)
    task, theory, rows = merged["task"], merged["theory"], merged["summary"]
    if args.json:
        args.json.write_text(json.dumps(merged, indent=2, default=float))
    if args.report:
        print(write_summary(args.report, task, theory, merged["runs"], rows))
    else:
        print(format_table(task, theory, rows))
    print("\n".join(row_lines(rows)))
    return 0
