"""Start reasoner, sim and controller together and follow the task to its end.

The compose script of the embedded default: three local processes on peer-to-peer Zenoh over a
free loopback port (no router, no Docker). Waits for the three liveliness tokens, prints a live
trace (its log folder first, each change of primitives with the rules behind it, fill level,
spill, refused and swapped theories, the sim's watchdog), stops everything cleanly on completion,
on Ctrl-C or when a child dies (reported within a second as `outcome: crashed (ROLE)`, exit 1),
and prints the outcome.

Examples:
  kbs up pour --goal 40 --seed 3
  kbs up pour --scene scenes/wide-bowl.toml --set particles.count=200
  kbs up drain --realtime --view
  kbs up pour --secure certs/      # on TLS with access control (certificates: kbs certs certs/)
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def parents() -> list[argparse.ArgumentParser]:
    """The shared flags of `kbs up` and `kbs demo` (kbs/commands/common.py)."""
    from kbs.commands.common import clock_parent, episode_parent, robot_parent, scene_parent

    # No fixed clock default (config_from_args decides): lockstep, so that a run reruns bit for
    # bit from its seed; but realtime with --view, as someone watching wants the wall clock's
    # pace, not the loop's.
    return [robot_parent(), episode_parent(), scene_parent(), clock_parent(None)]


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of `kbs up` and `kbs demo` of their own."""
    parser.add_argument("--goal", type=float, help="goal count (default: the task's)")
    parser.add_argument("--seed", type=int, default=0, help="start pose and sim seed")
    parser.add_argument("--friction", type=float, help="particle sliding friction (paper: 1, 3)")
    parser.add_argument(
        "--view", action="store_true", help="open MuJoCo's viewer (needs a display)"
    )
    parser.add_argument("--json", type=Path, metavar="FILE", help="write the outcome as JSON")
    parser.add_argument(
        "--journal",
        type=Path,
        metavar="FILE",
        help="write every reasoning cycle (facts with values, decision, measures) as JSON lines",
    )
    parser.add_argument(
        "--command-timeout",
        type=float,
        metavar="S",
        help="realtime: the sim holds the robot still after S s without a command (default 0.1)",
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="only the outcome")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of `kbs up` of its own."""
    from protocol.secure import add_secure_arguments

    parser.add_argument("task", choices=("pour", "drain", "scrape"))
    add_run_arguments(parser)
    add_secure_arguments(parser, identity=False)


def config_from_args(args: argparse.Namespace, task: str, scene=None):
    """The launcher's RunConfig from parsed arguments; ``scene``: the checked --scene/--set."""
    from kbs.launcher import RunConfig
    from kbs.outcome import DEFAULT_MAX_SIM_S

    lockstep = args.lockstep if args.lockstep is not None else not args.view
    return RunConfig(
        task=task,
        robot=args.robot,
        theory=args.theory,
        goal=args.goal,
        seed=args.seed,
        friction=args.friction,
        lockstep=lockstep,
        view=args.view,
        record=getattr(args, "record", None),
        journal=getattr(args, "journal", None),
        theories_dir=args.theories,
        max_sim_s=args.max_sim_s or DEFAULT_MAX_SIM_S[task],
        max_wall_s=args.max_wall_s,
        secure=getattr(args, "secure", None),
        command_timeout=getattr(args, "command_timeout", None),
        scene=scene,
    )


def print_event(ev) -> None:
    """One trace line: sim time, kind, text."""
    print(f"[{ev.t:7.2f} s] {ev.kind:<9} {ev.text}", flush=True)


def run(args: argparse.Namespace) -> int:
    """Run the task once; exit 0 when it succeeded, 1 otherwise."""
    from kbs.commands.common import scene_from_args
    from kbs.launcher import Launcher
    from kbs.outcome import format_outcome, summarize

    scene = scene_from_args("up", args.task, args)
    if isinstance(scene, int):
        return scene
    cfg = config_from_args(args, args.task, scene)
    if not cfg.theories_dir.is_dir():
        print(f"kbs up: no theory folder {cfg.theories_dir}", file=sys.stderr)
        return 2
    if cfg.secure is not None:
        from protocol.secure import SecureError, check_folder

        try:
            check_folder(cfg.secure, ("reasoner", "sim", "controller", "viewer"))
        except SecureError as exc:
            print(f"kbs up: --secure: {exc}", file=sys.stderr)
            return 2
    print(
        f"kbs up {cfg.task}: robot {cfg.robot}, theory {cfg.theory_name}, seed {cfg.seed}, "
        f"{'lockstep' if cfg.lockstep else 'realtime'}",
        flush=True,
    )
    result = Launcher(cfg, None if args.quiet else print_event).run()
    rec = summarize(cfg.task, cfg.goal, result, scene)
    print(format_outcome(cfg.task, rec), flush=True)
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "task": cfg.task,
                    "theory": cfg.theory_name,
                    "seed": cfg.seed,
                    **rec,
                    "decisions": result.decisions,
                },
                indent=2,
            )
        )
    return 0 if rec["success"] else 1
