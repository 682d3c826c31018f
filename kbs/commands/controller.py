"""Run the knowledge-based servoing controller as a service.

Subscribes to the sim's state, publishes facts for the reasoner on reasoning ticks (10 Hz) and a
full-body joint velocity command for every state (50 Hz): SEMINT -> facts -> the reasoner's
primitives -> desired twist (eq. 1, 3) -> QP (eq. 2). Safe stop (zero velocity) while the
reasoner is silent for three periods or its liveliness token is gone; resumes when it is back.
Ends when the goal is reached and the theory concludes no primitive (outcome on the status key).

Examples:
  kbs controller --task pour --robot pr2 --goal 40 --connect tcp/127.0.0.1:7447
  kbs controller --task drain --robot pr2 --theory drain_precise --realtime
"""

from __future__ import annotations

import argparse
import sys


def parents() -> list[argparse.ArgumentParser]:
    """The shared flags ``kbs controller`` takes (kbs/commands/common.py)."""
    from kbs.commands.common import (
        clock_parent,
        id_parent,
        logging_parent,
        robot_parent,
        zenoh_parent,
    )

    # Lockstep by default: the sim's default too, and a run is then the same for the same seed;
    # the launcher and docker-compose.yml pass the mode explicitly anyway.
    return [
        robot_parent(),
        clock_parent(True, waits_for="decision"),
        id_parent(),
        logging_parent(),
        zenoh_parent(),
    ]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``kbs controller`` of its own."""
    parser.add_argument("--task", required=True, help="task config: pour, drain, scrape or a .toml")
    parser.add_argument("--theory", help="theory the reasoner should use (default: the task's)")
    parser.add_argument("--goal", type=float, help="goal count (default: the scene's)")
    parser.add_argument("--rate-hz", type=float, default=50.0, help="control rate (default 50)")
    parser.add_argument("--reason-hz", type=float, default=10.0, help="reasoning rate (default 10)")
    parser.add_argument(
        "--decision-timeout",
        type=float,
        default=5.0,
        help="lockstep: wall seconds to wait for the decision on each facts (default 5)",
    )
    parser.add_argument("--max-seconds", type=float, help="give up after this wall time")


def run(args: argparse.Namespace) -> int:
    """Start the controller; returns 0 when the task is done or the service was stopped."""
    from controller.config import load_task
    from controller.model import load_robot
    from controller.service import ControllerService, Options
    from protocol.keys import BadName, check_name
    from protocol.lifecycle import stop_on_signals
    from protocol.session import session_from_args

    try:
        task = load_task(args.task)
        theory = check_name(args.theory or task.theory, "theory name")
        opts = Options(
            robot=args.robot,
            task=task,
            theory=theory,
            goal=args.goal,
            rate_hz=args.rate_hz,
            reason_hz=args.reason_hz,
            lockstep=args.lockstep,
            max_seconds=args.max_seconds,
            decision_timeout=args.decision_timeout,
            ident=check_name(args.id, "id"),
        )
        model = load_robot(args.robot)
    except (ValueError, FileNotFoundError, BadName) as exc:
        print(f"kbs controller: {exc}", file=sys.stderr)
        return 2
    # Told no endpoint, it listens on protocol.session.DEFAULT_LISTEN (a free loopback port), so
    # gossip links it with the sim: both only connect to the reasoner.
    with session_from_args(args) as session:
        service = ControllerService(session, model, opts)
        stop_on_signals(service.stop_event)
        try:
            return service.run()
        finally:
            service.close()
