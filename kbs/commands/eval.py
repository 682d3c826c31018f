"""Run closed-loop episodes in lockstep and tabulate them beside the paper's Tables 1 and 2.

Each episode runs the real three-process loop (reasoner, sim, controller) from its own seed
(start pose 50-100 cm from the destination, either side), `--jobs` at a time, with a progress
bar. Writes a JSON file (`task`, `theory`, `runs`, `summary`) and a report folder (markdown table
beside the paper's rows, CSV, plots, reasoning graphs at the paper's three stages).

Examples:
  kbs eval pour --goal 10,40,100 --friction 1,3 --runs 10 --json pour.json --report out/pour
  kbs eval drain --goal 10,40,70,100 --runs 10 --theory drain_precise
"""

from __future__ import annotations

import argparse
import sys
import threading
from pathlib import Path


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas: {text!r}"
        ) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `kbs eval`."""
    from kbs.launcher import REPO

    parser.add_argument("task", choices=("pour", "drain", "scrape"))
    parser.add_argument("--theory", help="theory name (default: the task's own)")
    parser.add_argument("--theories", type=Path, default=REPO / "theories")
    parser.add_argument("--goal", type=_floats, help="goals, comma separated (default: the task's)")
    parser.add_argument("--friction", type=_floats, help="particle frictions, comma separated")
    parser.add_argument("--runs", type=int, default=10, help="runs per goal and friction (10)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the first run; then +1 each")
    parser.add_argument("--robot", default="pr2", choices=("pr2", "tiago"))
    parser.add_argument("--jobs", type=int, default=1, help="episodes at a time")
    parser.add_argument(
        "--max-sim-s",
        type=float,
        help="sim-time budget per run (default: pour 180, drain 600, scrape 180)",
    )
    parser.add_argument("--max-wall-s", type=float, default=1800.0, help="wall budget per run")
    parser.add_argument(
        "--json",
        type=Path,
        metavar="FILE",
        help="write runs and summary (rewritten as each run ends, complete: false until the last)",
    )
    parser.add_argument("--report", type=Path, metavar="DIR", help="write the report folder")


def run(args: argparse.Namespace) -> int:
    """Run every episode; exit 0 when every run succeeded."""
    from tqdm import tqdm

    from kbs.evaluation import plan, run_episodes, save_json, summary
    from kbs.launcher import RunConfig
    from kbs.outcome import DEFAULT_MAX_SIM_S
    from kbs.report import plot_fill, row_lines, write_graphs, write_summary

    theory = args.theory or args.task
    episodes = plan(args.task, args.goal or [None], args.friction or [None], args.runs, args.seed)
    base = RunConfig(
        task=args.task,
        robot=args.robot,
        theory=args.theory,
        theories_dir=args.theories,
        max_sim_s=args.max_sim_s or DEFAULT_MAX_SIM_S[args.task],
        max_wall_s=args.max_wall_s,
    )
    bar = tqdm(total=len(episodes), desc=f"eval {args.task}", unit="run", file=sys.stderr)
    finished: list[dict] = []
    lock = threading.Lock()

    def done(rec: dict) -> None:
        with lock:  # called from the worker threads
            bar.update(1)
            bar.set_postfix_str(f"seed {rec['seed']}: {rec['ended']}, error {rec['goal_error']:+g}")
            finished.append(rec)
            if args.json:  # what has finished survives an interrupted eval
                order = sorted(finished, key=lambda r: r["seed"])
                save_json(args.json, args.task, theory, order, complete=False, robot=args.robot)

    pairs = run_episodes(episodes, base, jobs=args.jobs, on_done=done)
    bar.close()
    records = [rec for rec, _ in pairs]
    rows = summary(records)
    if args.json:
        save_json(args.json, args.task, theory, records, robot=args.robot)
    if args.report:
        print(write_summary(args.report, args.task, theory, records, rows))
        rec0, res0 = pairs[0]
        plot_fill(
            args.report / "fill.png",
            res0,
            rec0["goal"],
            f"{args.task} seed {rec0['seed']}, theory {theory}",
        )
        if args.task in ("pour", "drain"):
            write_graphs(args.report, args.theories, theory, res0.decisions)
    print("\n".join(row_lines(rows)))
    return 0 if all(r["success"] for r in records) else 1
