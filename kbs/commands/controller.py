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
import logging
import os
import sys


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``kbs controller``."""
    from protocol.session import add_zenoh_arguments

    parser.add_argument("--task", required=True, help="task config: pour, drain, scrape or a .toml")
    parser.add_argument("--robot", default="pr2", choices=("pr2", "tiago"))
    parser.add_argument("--theory", help="theory the reasoner should use (default: the task's)")
    parser.add_argument("--goal", type=float, help="goal count (default: the scene's)")
    parser.add_argument("--rate-hz", type=float, default=50.0, help="control rate (default 50)")
    parser.add_argument("--reason-hz", type=float, default=10.0, help="reasoning rate (default 10)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--lockstep",
        dest="lockstep",
        action="store_true",
        default=True,
        help="wait for each decision before commanding (default)",
    )
    mode.add_argument(
        "--realtime",
        dest="lockstep",
        action="store_false",
        help="never wait; use the latest decision",
    )
    parser.add_argument(
        "--decision-timeout",
        type=float,
        default=5.0,
        help="lockstep: wall seconds to wait for the decision on each facts (default 5)",
    )
    parser.add_argument("--max-seconds", type=float, help="give up after this wall time")
    parser.add_argument("--id", default="0", help="instance id of the liveliness token")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    """Start the controller; returns 0 when the task is done or the service was stopped."""
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    from controller.config import load_task
    from controller.model import load_robot
    from controller.service import ControllerService, Options
    from protocol.keys import BadName, check_name
    from protocol.lifecycle import stop_on_signals
    from protocol.session import ENV_CONFIG, ENV_LISTEN, session_from_args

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
    if not (
        args.listen or args.zenoh_config or os.environ.get(ENV_LISTEN) or os.environ.get(ENV_CONFIG)
    ):
        # Listen on a free loopback port: peers that only connect cannot be reached by other
        # peers, so without a listener the sim and this controller, both connecting to the
        # reasoner, would never hear each other (measured: zero samples; with it, all).
        args.listen = ["tcp/127.0.0.1:0"]
    with session_from_args(args) as session:
        service = ControllerService(session, model, opts)
        stop_on_signals(service.stop_event)
        try:
            return service.run()
        finally:
            service.close()
