"""Closed-loop episodes back to back under injected faults, with a report (issue 19, part 7).

One reasoner, owned by the soak, serves a temporary copy of the theories for the whole soak;
each episode is a fresh sim and controller (lockstep). Faults at random times from the seed:
kill -9 and restart of the reasoner, kill -9 of the sim or the controller, bursts of bad
messages and garbage queries, broken and good remote hot swaps. Reports the episodes and how
each ended, each fault and whether it was survived or reported, decisions lost, the reaction
times of the safe stops to a reasoner kill, and each process's resident memory over time.
Exit 1 when a target is missed: a fault neither survived nor reported, an episode counted
wrongly (recounted from the sim's measures), or a process grown by more than 10 % after its
first episode.

Examples:
  kbs soak --minutes 2
  kbs soak --minutes 60 --seed 7 --json soak.json
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `kbs soak`."""
    from kbs.launcher import REPO

    parser.add_argument("--minutes", type=float, default=60.0, help="budget (default 60)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the faults and episodes")
    parser.add_argument("--task", default="pour", choices=("pour", "drain", "scrape"))
    parser.add_argument("--robot", default="pr2", choices=("pr2", "tiago"))
    parser.add_argument("--goal", type=float, default=10.0, help="goal of each episode (10)")
    parser.add_argument(
        "--theories", type=Path, default=REPO / "theories", help="theories to copy and serve"
    )
    parser.add_argument("--max-sim-s", type=float, default=120.0, help="sim budget per episode")
    parser.add_argument("--json", type=Path, metavar="FILE", help="write the full report")
    parser.add_argument("--log-dir", type=Path, help="children's logs (default: a temp folder)")


def run(args: argparse.Namespace) -> int:
    """Soak; print the report; 0 when every target is met, else 1."""
    import json

    from kbs.soak import SoakConfig, format_report, run_soak

    cfg = SoakConfig(
        minutes=args.minutes,
        seed=args.seed,
        task=args.task,
        robot=args.robot,
        goal=args.goal,
        theories=args.theories,
        max_sim_s=args.max_sim_s,
        log_dir=args.log_dir,
    )
    report = run_soak(cfg, say=lambda line: print(line, flush=True))
    print(format_report(report), flush=True)
    if args.json:
        args.json.write_text(json.dumps(report, indent=1, default=str) + "\n")
    return 0 if report["ok"] else 1
