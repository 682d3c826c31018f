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
    parser.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="also trace each change of the rules behind unchanged primitives (else counted)",
    )
    add_rerun_arguments(parser)


def add_rerun_arguments(parser: argparse.ArgumentParser) -> None:
    """The Rerun recording's flags (``kbs.record``; needs the ``rerun`` extra)."""
    g = parser.add_argument_group("Rerun recording")
    g.add_argument(
        "--rerun",
        action="store_true",
        help="stream the run to a native Rerun viewer (spawned; the web viewer without a display)",
    )
    g.add_argument(
        "--rerun-connect",
        metavar="ADDR",
        help="stream to a Rerun viewer already open (rerun+http://HOST:PORT/proxy, or PORT)",
    )
    g.add_argument(
        "--rerun-web",
        action="store_true",
        help="serve the web viewer on a local port and print its URL (kept up until Ctrl-C)",
    )
    g.add_argument(
        "--record",
        dest="rrd",
        type=Path,
        metavar="FILE.rrd",
        help="write the recording to a file (open it with kbs view FILE.rrd)",
    )


def rerun_target(args: argparse.Namespace):
    """The recording's sinks from the parsed flags (None: no recording asked for)."""
    from kbs.record.sinks import RerunTarget

    target = RerunTarget(
        spawn=bool(getattr(args, "rerun", False)),
        connect=getattr(args, "rerun_connect", None),
        web=bool(getattr(args, "rerun_web", False)),
        save=getattr(args, "rrd", None),
    )
    return target if target else None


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
        rerun=rerun_target(args),
    )


def print_events(args: argparse.Namespace):
    """The trace printer of ``-q`` (None), of the default, or of ``-v`` (rule changes too)."""
    if args.quiet:
        return None
    if getattr(args, "verbose", False):
        return print_event
    return lambda ev: None if ev.kind == "rules" else print_event(ev)


def check_rerun(cfg, command: str) -> bool:
    """Whether the recording asked for can be made here; says why not on stderr."""
    if cfg.rerun is None:
        return True
    from kbs.record.sinks import RecordingUnavailable, import_rerun

    try:
        import_rerun()
    except RecordingUnavailable as exc:
        print(f"{command}: {exc}", file=sys.stderr)
        return False
    return True


def say_rule_changes(result) -> None:
    """The count of rule changes the trace did not print."""
    if result.rule_changes:
        print(
            f"({result.rule_changes} changes of the rules behind unchanged primitives; "
            "-v prints them)",
            flush=True,
        )


def keep_serving(cfg) -> None:
    """With ``--rerun-web`` (or a spawn that fell back to it), serve until Ctrl-C."""
    if cfg.rerun is None or not (cfg.rerun.web or cfg.rerun.spawn):
        return
    import time

    from kbs.record.sinks import has_display

    if cfg.rerun.spawn and has_display() and not cfg.rerun.web:
        return
    print("rerun: the web viewer stays up until Ctrl-C", flush=True)
    try:
        while True:
            time.sleep(3600)
    except KeyboardInterrupt:
        pass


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
    if not check_rerun(cfg, "kbs up"):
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
    result = Launcher(cfg, print_events(args)).run()
    rec = summarize(cfg.task, cfg.goal, result, scene)
    if not args.quiet:
        say_rule_changes(result)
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
    keep_serving(cfg)
    return 0 if rec["success"] else 1
